//! Serial devices: a tty opened raw at a configured baud rate, read either by an event loop
//! ([`SerialDevice`]: non-blocking, no thread, its descriptor in the caller's epoll set; what
//! the daemon uses) or on a thread of its own into a bounded queue ([`SerialSource`]).
//!
//! [`SerialSource`] in detail:
//! Buffers circulate in a fixed pool: the reader thread takes a free buffer, fills it from
//! the tty and sends it; the consumer decodes it and dropping the [`Chunk`] returns the
//! buffer to the pool. After start-up nothing is allocated per read. When the consumer falls
//! behind and the pool is empty, [`OnFull`] decides: drop the newest bytes (counted) or stop
//! reading (back-pressure to the device).
//!
//! When the device goes away (USB dongle unplugged, pty master closed) the thread reports
//! [`SourceEvent::Disconnected`] and reopens the same path with exponential backoff,
//! reporting each attempt; a new device at that path (a udev symlink, say) is picked up.

mod device;
mod pty;
mod source;

use std::path::PathBuf;
use std::time::Duration;

pub use device::{DeviceRead, SerialDevice};
pub use pty::{Pty, open_writer};
pub use source::{Chunk, OnFull, SerialSource, SourceMessage, SourceStats};

/// Configuration of a [`SerialSource`].
#[derive(Debug, Clone)]
pub struct SerialConfig {
    /// Device path (`/dev/ttyACM0`, a pty slave, or a symlink to either).
    pub path: PathBuf,
    /// Baud rate (ignored by ptys). One wheel at 8 kHz needs 70.5 kB/s = 705 kbit/s with 8N1
    /// framing, so the default is 921 600.
    pub baud_rate: u32,
    /// Longest a read waits before the thread checks for shutdown.
    pub read_timeout: Duration,
    /// Number of buffers in the pool (queue depth).
    pub queue_chunks: usize,
    /// Size of each buffer, bytes.
    pub chunk_bytes: usize,
    /// Behaviour when the pool is empty.
    pub on_full: OnFull,
    /// First reopen delay after a failure.
    pub backoff_initial: Duration,
    /// Upper bound of the reopen delay (doubles per failed attempt).
    pub backoff_max: Duration,
    /// Open the device exclusively (TIOCEXCL + flock), so a second reader fails instead of
    /// stealing bytes. Default true. Note: TIOCEXCL stays on a pty while any other process
    /// (e.g. `tire sim --pty`) holds the slave open, so a non-root reader reopening that pty
    /// needs `exclusive: false`.
    pub exclusive: bool,
    /// A thread to unpark after every message the reader queues (data or event), so the
    /// consumer can sleep in [`std::thread::park_timeout`] until input arrives instead of
    /// polling on a timer. `None` (the default): nobody is woken.
    pub wake: Option<std::thread::Thread>,
}

impl SerialConfig {
    /// Defaults for `path`: 921 600 baud, 50 ms read timeout, 64 × 4 KiB buffers (≈ 3.7 s of
    /// one wheel), drop newest when full, backoff 50 ms doubling to 2 s.
    pub fn new(path: impl Into<PathBuf>) -> Self {
        Self {
            path: path.into(),
            baud_rate: 921_600,
            read_timeout: Duration::from_millis(50),
            queue_chunks: 64,
            chunk_bytes: 4096,
            on_full: OnFull::DropNewest,
            backoff_initial: Duration::from_millis(50),
            backoff_max: Duration::from_secs(2),
            exclusive: true,
            wake: None,
        }
    }
}

/// A state change of the source.
#[derive(Debug)]
pub enum SourceEvent {
    /// The device was opened (first time or after a reconnect).
    Connected {
        /// Path opened.
        path: PathBuf,
        /// How many times it had been opened before.
        reconnects: u64,
    },
    /// The device stopped working (unplugged, hang-up, I/O error).
    Disconnected {
        /// Path.
        path: PathBuf,
        /// Cause.
        error: std::io::Error,
    },
    /// An open attempt failed; the next one follows after `retry_in`.
    OpenFailed {
        /// Path.
        path: PathBuf,
        /// Consecutive failed attempts so far.
        attempt: u32,
        /// Delay before the next attempt.
        retry_in: Duration,
        /// Cause.
        error: std::io::Error,
    },
    /// The reader thread ended (after [`SerialSource::stop`] or drop of the source).
    Stopped,
}

/// Errors starting a [`SerialSource`].
#[derive(Debug, thiserror::Error)]
pub enum SerialError {
    /// `queue_chunks` or `chunk_bytes` is zero.
    #[error("serial source for {path}: queue_chunks and chunk_bytes must be > 0")]
    EmptyQueue {
        /// Path.
        path: PathBuf,
    },
    /// A pseudo-terminal could not be created.
    #[error("cannot create a pseudo-terminal: {source}")]
    Pty {
        /// Cause.
        source: serialport::Error,
    },
    /// A device could not be opened.
    #[error("cannot open {path}: {source}")]
    Open {
        /// Path.
        path: PathBuf,
        /// Cause.
        source: serialport::Error,
    },
    /// The thread could not be spawned.
    #[error("cannot spawn the reader thread for {path}: {source}")]
    Spawn {
        /// Path.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
}

/// Reopen delays after failed attempts: `initial`, doubling per failure up to `max`; what
/// [`SerialDevice`] and [`SerialSource`] both do when a device goes away.
#[derive(Debug, Clone, Copy)]
struct Backoff {
    initial: Duration,
    max: Duration,
    next: Duration,
    attempt: u32,
}

impl Backoff {
    fn new(initial: Duration, max: Duration) -> Self {
        Self {
            initial,
            max,
            next: initial,
            attempt: 0,
        }
    }

    /// After a successful open: the next failure starts again from `initial`.
    fn reset(&mut self) {
        self.next = self.initial;
        self.attempt = 0;
    }

    /// Counts a failed attempt: the consecutive failures so far and the delay before the
    /// next attempt.
    fn fail(&mut self) -> (u32, Duration) {
        self.attempt = self.attempt.saturating_add(1);
        let retry_in = self.next;
        self.next = (self.next * 2).min(self.max);
        (self.attempt, retry_in)
    }
}

/// What a read of 0 bytes from a tty means: the other end is gone.
fn end_of_file() -> std::io::Error {
    std::io::Error::new(
        std::io::ErrorKind::UnexpectedEof,
        "device returned end of file",
    )
}
