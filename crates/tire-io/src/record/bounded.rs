//! The one MCAP reading loop every recording reader goes through ([`super::Replay`],
//! [`super::read_metadata`], and through them the daemon, the CLI and the Python package).
//!
//! A recording is untrusted input: a half-copied file, a damaged disk, a file that only starts
//! like MCAP. Three rules keep such a file from taking the process down:
//!
//! - **No allocation beyond what the file can hold.** Every read request is capped at the bytes
//!   the source still has, and no record — not even one decompressed from a chunk — may be
//!   longer than the whole file (mcap's `record_length_limit`). Before a record is parsed, each
//!   of its inner length fields (strings, maps, schema data) must fit in the record, because the
//!   parser reserves a string's declared length before reading it.
//! - **Only the records replay needs are parsed**: schemas, channels, messages (or metadata,
//!   when reading metadata). Indexes, attachments and statistics are skipped unparsed.
//! - **A parser panic on malformed input is contained** and reported as damage: the mcap crate
//!   does unchecked arithmetic on some corrupt chunk fields. The process's panic hook is not
//!   called for a contained panic: the default hook prints to stderr and, with
//!   `RUST_BACKTRACE` set, resolves a backtrace, which allocates tens of megabytes of symbol
//!   tables — more than the file bound above allows — for a panic that is only damage.
//!
//! Whatever goes wrong ends the reading with one [`Damage`] and the byte offset the parser had
//! reached; everything yielded before stays valid.

use std::cell::Cell;
use std::io::{ErrorKind, Read};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Once;

use mcap::records::{Metadata, op};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::{McapError, Message};

use super::Damage;

/// What the loop is reading for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Want {
    /// Linked messages (chunks decompressed, schemas and channels tracked).
    Messages,
    /// Metadata records only (chunks skipped whole, never decompressed).
    Metadata,
}

/// One item the loop yields.
pub(super) enum Item {
    /// A message linked to its channel.
    Message(Message<'static>),
    /// A metadata record.
    Metadata(Metadata),
}

/// The bounded reading loop over any byte source of known length.
pub(super) struct BoundedReader<R> {
    source: R,
    reader: LinearReader,
    channels: mcap::read::ChannelAccumulator<'static>,
    want: Want,
    len_bytes: u64,
    offset_bytes: u64,
    done: bool,
}

impl<R: Read> BoundedReader<R> {
    /// A reader of `source`, which holds `len_bytes` bytes.
    pub(super) fn new(source: R, len_bytes: u64, want: Want) -> Self {
        let limit = usize::try_from(len_bytes).unwrap_or(usize::MAX);
        let options = LinearReaderOptions::default()
            .with_record_length_limit(limit)
            .with_validate_chunk_crcs(true)
            .with_validate_data_section_crc(true)
            .with_emit_chunks(want == Want::Metadata);
        Self {
            source,
            reader: LinearReader::new_with_options(options),
            channels: mcap::read::ChannelAccumulator::default(),
            want,
            len_bytes,
            offset_bytes: 0,
            done: false,
        }
    }

    /// Bytes of the source handed to the parser so far (where damage was found, at an error).
    pub(super) fn offset_bytes(&self) -> u64 {
        self.offset_bytes
    }

    /// The next item, `None` at the end, or the damage that ends the reading (once).
    pub(super) fn next_item(&mut self) -> Option<Result<Item, Damage>> {
        if self.done {
            return None;
        }
        let step = contained(|| self.step());
        let out = match step {
            Ok(out) => out,
            Err(panic) => Some(Err(Damage::ParserPanic(panic_text(&*panic)))),
        };
        if !matches!(out, Some(Ok(_))) {
            self.done = true;
        }
        out
    }

    fn step(&mut self) -> Option<Result<Item, Damage>> {
        loop {
            let (opcode, data) = match self.reader.next_event()? {
                Err(e) => return Some(Err(Damage::Mcap(e))),
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    // Never ask for more than the source can still deliver: a forged length
                    // then costs at most the rest of the file, and the short read ends in EOF.
                    let remaining = self.len_bytes.saturating_sub(self.offset_bytes);
                    let n = need
                        .min(usize::try_from(remaining).unwrap_or(usize::MAX))
                        .max(1);
                    let read = loop {
                        match self.source.read(self.reader.insert(n)) {
                            Ok(read) => break read,
                            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                            Err(e) => return Some(Err(Damage::Io(e))),
                        }
                    };
                    self.reader.notify_read(read);
                    self.offset_bytes += read as u64;
                    continue;
                }
                Ok(LinearReadEvent::Record { opcode, data }) => (opcode, data),
            };
            match (self.want, opcode) {
                (Want::Messages, op::SCHEMA | op::CHANNEL | op::MESSAGE)
                | (Want::Metadata, op::METADATA) => {}
                _ => continue,
            }
            if let Err(e) = check_inner_lengths(opcode, data) {
                return Some(Err(e));
            }
            let record = match mcap::parse_record(opcode, data) {
                Ok(r) => r,
                Err(e) => return Some(Err(Damage::Mcap(e))),
            };
            let linked = match record {
                mcap::records::Record::Schema { header, data } => self
                    .channels
                    .add_schema_from_slice(header, &data)
                    .map(|()| None),
                mcap::records::Record::Channel(channel) => {
                    self.channels.add_channel(channel).map(|()| None)
                }
                mcap::records::Record::Message { header, data } => {
                    match self.channels.get(header.channel_id) {
                        Some(channel) => Ok(Some(Item::Message(Message {
                            channel,
                            sequence: header.sequence,
                            log_time: header.log_time,
                            publish_time: header.publish_time,
                            data: std::borrow::Cow::Owned(data.into_owned()),
                        }))),
                        None => Err(McapError::UnknownChannel(
                            header.sequence,
                            header.channel_id,
                        )),
                    }
                }
                mcap::records::Record::Metadata(m) => Ok(Some(Item::Metadata(m))),
                _ => Ok(None),
            };
            match linked {
                Ok(Some(item)) => return Some(Ok(item)),
                Ok(None) => continue,
                Err(e) => return Some(Err(Damage::Mcap(e))),
            }
        }
    }
}

thread_local! {
    /// Set while this thread runs the parser inside [`contained`].
    static CONTAINING: Cell<bool> = const { Cell::new(false) };
}

/// Runs `f`, catching a panic without calling the process's panic hook for it. The hook is
/// wrapped once (the first time a recording is read): panics anywhere else, on any thread,
/// still reach the hook that was installed before.
fn contained<R>(f: impl FnOnce() -> R) -> std::thread::Result<R> {
    static WRAP_HOOK: Once = Once::new();
    WRAP_HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !CONTAINING.with(Cell::get) {
                previous(info);
            }
        }));
    });
    let was = CONTAINING.with(|c| c.replace(true));
    let out = catch_unwind(AssertUnwindSafe(f));
    CONTAINING.with(|c| c.set(was));
    out
}

fn panic_text(panic: &(dyn std::any::Any + Send)) -> String {
    panic
        .downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "panic without a message".to_owned())
}

/// Walks the length-prefixed fields of the records that get parsed and checks that each fits
/// in what is left of its record (the MCAP record layouts of the MCAP specification).
fn check_inner_lengths(opcode: u8, data: &[u8]) -> Result<(), Damage> {
    let mut fields = Fields { data, at: 0 };
    match opcode {
        op::SCHEMA => {
            fields.skip(2, "schema id")?;
            fields.string("schema name")?;
            fields.string("schema encoding")?;
            fields.prefixed("schema data")?;
        }
        op::CHANNEL => {
            fields.skip(4, "channel and schema ids")?;
            fields.string("channel topic")?;
            fields.string("channel message encoding")?;
            fields.string_map("channel metadata")?;
        }
        op::METADATA => {
            fields.string("metadata name")?;
            fields.string_map("metadata map")?;
        }
        _ => {}
    }
    Ok(())
}

/// A cursor over one record's bytes that only checks lengths.
struct Fields<'a> {
    data: &'a [u8],
    at: usize,
}

impl Fields<'_> {
    fn remaining(&self) -> usize {
        self.data.len() - self.at
    }

    fn skip(&mut self, n: usize, what: &'static str) -> Result<(), Damage> {
        if n > self.remaining() {
            return Err(Damage::LengthField {
                what,
                len: n as u64,
                available: self.remaining() as u64,
            });
        }
        self.at += n;
        Ok(())
    }

    fn u32(&mut self, what: &'static str) -> Result<usize, Damage> {
        let start = self.at;
        self.skip(4, what)?;
        let bytes: [u8; 4] = self.data[start..start + 4]
            .try_into()
            .expect("4 bytes were just checked");
        Ok(u32::from_le_bytes(bytes) as usize)
    }

    /// A u32 byte length, then that many bytes.
    fn prefixed(&mut self, what: &'static str) -> Result<(), Damage> {
        let len = self.u32(what)?;
        self.skip(len, what)
    }

    fn string(&mut self, what: &'static str) -> Result<(), Damage> {
        self.prefixed(what)
    }

    /// A u32 byte length, then key/value strings filling exactly that many bytes.
    fn string_map(&mut self, what: &'static str) -> Result<(), Damage> {
        let len = self.u32(what)?;
        let end = self.at;
        self.skip(len, what)?;
        let mut inner = Fields {
            data: &self.data[end..end + len],
            at: 0,
        };
        while inner.remaining() > 0 {
            inner.string(what)?;
            inner.string(what)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    #[test]
    fn a_contained_panic_skips_the_hook_and_other_panics_still_reach_it() {
        static SEEN: AtomicUsize = AtomicUsize::new(0);
        const MARK: &str = "bounded-hook-test-marker";
        let counting = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if info.to_string().contains(MARK) {
                SEEN.fetch_add(1, Ordering::SeqCst);
            } else {
                counting(info);
            }
        }));
        // The first contained call wraps the hook installed just above.
        let caught = contained(|| -> () { panic!("{MARK} inside") });
        assert_eq!(panic_text(&*caught.unwrap_err()), format!("{MARK} inside"));
        assert_eq!(
            SEEN.load(Ordering::SeqCst),
            0,
            "the hook ran for a contained panic"
        );
        assert_eq!(contained(|| 7).unwrap(), 7);
        let outside = catch_unwind(|| -> () { panic!("{MARK} outside") });
        assert!(outside.is_err());
        assert_eq!(
            SEEN.load(Ordering::SeqCst),
            1,
            "a panic outside must reach the hook"
        );
    }
}
