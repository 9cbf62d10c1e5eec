//! The threaded serial source: a reader thread, a fixed pool of buffers and a bounded queue
//! (see the [`serial`](super) module docs).

use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, SyncSender};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::{Backoff, SerialConfig, SerialError, SourceEvent, end_of_file};

/// What to do when the consumer has not returned any buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OnFull {
    /// Keep reading and discard what was read (counted in [`SourceStats::dropped_bytes`]).
    /// Right for live control: the chain never lags behind the sensor.
    DropNewest,
    /// Stop reading until a buffer comes back; the device (or the kernel's tty buffer) then
    /// holds or loses the data. Right for recording and tests.
    Block,
}

/// Bytes read from the device. Dropping it returns the buffer to the pool.
pub struct Chunk {
    buf: Vec<u8>,
    len: usize,
    received_at: Instant,
    pool: SyncSender<Vec<u8>>,
}

impl Chunk {
    /// When the read that returned these bytes came back (monotonic clock, taken on the
    /// reader thread right after `read`): the host arrival time of the newest byte, give or
    /// take the kernel's tty latency. Latency figures start here.
    #[inline]
    pub fn received_at(&self) -> Instant {
        self.received_at
    }
}

impl std::ops::Deref for Chunk {
    type Target = [u8];
    fn deref(&self) -> &[u8] {
        &self.buf[..self.len]
    }
}

impl std::fmt::Debug for Chunk {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Chunk").field("len", &self.len).finish()
    }
}

impl Drop for Chunk {
    fn drop(&mut self) {
        // The pool has room for every buffer, so this never blocks; if the source is gone
        // the buffer is simply freed.
        let _ = self.pool.try_send(std::mem::take(&mut self.buf));
    }
}

/// What the queue delivers.
#[derive(Debug)]
pub enum SourceMessage {
    /// Bytes, in device order.
    Data(Chunk),
    /// A state change.
    Event(SourceEvent),
}

/// Counters shared with the reader thread.
#[derive(Debug, Default)]
pub struct SourceStats {
    bytes_read: AtomicU64,
    dropped_bytes: AtomicU64,
    connects: AtomicU64,
    disconnects: AtomicU64,
}

impl SourceStats {
    /// Bytes read from the device.
    pub fn bytes_read(&self) -> u64 {
        self.bytes_read.load(Ordering::Relaxed)
    }
    /// Bytes discarded because the pool was empty ([`OnFull::DropNewest`]).
    pub fn dropped_bytes(&self) -> u64 {
        self.dropped_bytes.load(Ordering::Relaxed)
    }
    /// Successful opens.
    pub fn connects(&self) -> u64 {
        self.connects.load(Ordering::Relaxed)
    }
    /// Disconnections seen.
    pub fn disconnects(&self) -> u64 {
        self.disconnects.load(Ordering::Relaxed)
    }
}

/// A tty read on its own thread. See the module docs.
pub struct SerialSource {
    rx: Receiver<SourceMessage>,
    stop: Arc<AtomicBool>,
    stats: Arc<SourceStats>,
    thread: Option<JoinHandle<()>>,
    path: PathBuf,
}

impl std::fmt::Debug for SerialSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SerialSource")
            .field("path", &self.path)
            .field("stats", &self.stats)
            .finish()
    }
}

impl SerialSource {
    /// Starts the reader thread; the device is opened on that thread (failures arrive as
    /// [`SourceEvent::OpenFailed`] and are retried), so this returns at once.
    pub fn spawn(config: SerialConfig) -> Result<Self, SerialError> {
        if config.queue_chunks == 0 || config.chunk_bytes == 0 {
            return Err(SerialError::EmptyQueue { path: config.path });
        }
        // Data queue: one slot per buffer plus room for events, so a send of data never
        // fails for lack of space while the pool still had a buffer.
        let (tx, rx) = mpsc::sync_channel(config.queue_chunks + 16);
        let (pool_tx, pool_rx) = mpsc::sync_channel(config.queue_chunks);
        for _ in 0..config.queue_chunks {
            let _ = pool_tx.try_send(vec![0u8; config.chunk_bytes]);
        }
        let stop = Arc::new(AtomicBool::new(false));
        let stats = Arc::new(SourceStats::default());
        let path = config.path.clone();
        let worker = Worker {
            config,
            tx,
            pool_tx,
            pool_rx,
            stop: Arc::clone(&stop),
            stats: Arc::clone(&stats),
            scratch: Vec::new(),
        };
        let thread = std::thread::Builder::new()
            .name(format!("serial {}", path.display()))
            .spawn(move || worker.run())
            .map_err(|source| SerialError::Spawn {
                path: path.clone(),
                source,
            })?;
        Ok(Self {
            rx,
            stop,
            stats,
            thread: Some(thread),
            path,
        })
    }

    /// The next message if one is queued; never blocks.
    pub fn try_recv(&self) -> Option<SourceMessage> {
        self.rx.try_recv().ok()
    }

    /// The next message, waiting up to `timeout`.
    pub fn recv_timeout(&self, timeout: Duration) -> Option<SourceMessage> {
        self.rx.recv_timeout(timeout).ok()
    }

    /// Counters.
    pub fn stats(&self) -> &SourceStats {
        &self.stats
    }

    /// Device path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Stops the thread and waits for it (at most about one read timeout).
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        // Drain so a thread blocked on a full queue can make progress and see the flag.
        while self.rx.try_recv().is_ok() {}
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for SerialSource {
    fn drop(&mut self) {
        self.shutdown();
    }
}

struct Worker {
    config: SerialConfig,
    tx: SyncSender<SourceMessage>,
    pool_tx: SyncSender<Vec<u8>>,
    pool_rx: Receiver<Vec<u8>>,
    stop: Arc<AtomicBool>,
    stats: Arc<SourceStats>,
    scratch: Vec<u8>,
}

enum ReadEnd {
    Stop,
    Lost(std::io::Error),
}

impl Worker {
    fn stopping(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }

    /// Sends an event; waits for room (events are rare and must not be lost) but gives up
    /// when the source is stopping or gone.
    fn event(&self, event: SourceEvent) -> bool {
        let mut msg = SourceMessage::Event(event);
        loop {
            match self.tx.try_send(msg) {
                Ok(()) => {
                    self.wake();
                    return true;
                }
                Err(mpsc::TrySendError::Disconnected(_)) => return false,
                Err(mpsc::TrySendError::Full(m)) => {
                    if self.stopping() {
                        return false;
                    }
                    msg = m;
                    std::thread::sleep(Duration::from_millis(1));
                }
            }
        }
    }

    /// Tells the consumer that a message is queued. Cheap when it is not parked (one atomic
    /// swap); one futex wake when it is.
    #[inline]
    fn wake(&self) {
        if let Some(t) = &self.config.wake {
            t.unpark();
        }
    }

    fn sleep_unless_stopped(&self, d: Duration) {
        let step = Duration::from_millis(10);
        let mut left = d;
        while !left.is_zero() && !self.stopping() {
            let s = left.min(step);
            std::thread::sleep(s);
            left -= s;
        }
    }

    fn run(mut self) {
        let mut backoff = Backoff::new(self.config.backoff_initial, self.config.backoff_max);
        while !self.stopping() {
            let opened = serialport::new(self.config.path.to_string_lossy(), self.config.baud_rate)
                .timeout(self.config.read_timeout)
                .exclusive(self.config.exclusive)
                .open_native();
            let go_on = match opened {
                Ok(port) => {
                    backoff.reset();
                    self.session(port)
                }
                Err(e) => {
                    let (attempt, retry_in) = backoff.fail();
                    let told = self.event(SourceEvent::OpenFailed {
                        path: self.config.path.clone(),
                        attempt,
                        retry_in,
                        error: e.into(),
                    });
                    if told {
                        self.sleep_unless_stopped(retry_in);
                    }
                    told
                }
            };
            if !go_on {
                break;
            }
        }
        let _ = self.tx.try_send(SourceMessage::Event(SourceEvent::Stopped));
        self.wake();
    }

    /// One connection: reports it, reads until the device goes away and reports that.
    /// Returns whether the thread should go on (reopen).
    fn session(&mut self, mut port: serialport::TTYPort) -> bool {
        let reconnects = self.stats.connects.fetch_add(1, Ordering::Relaxed);
        if !self.event(SourceEvent::Connected {
            path: self.config.path.clone(),
            reconnects,
        }) {
            return false;
        }
        match self.read_loop(&mut port) {
            ReadEnd::Stop => false,
            ReadEnd::Lost(error) => {
                self.stats.disconnects.fetch_add(1, Ordering::Relaxed);
                drop(port);
                self.event(SourceEvent::Disconnected {
                    path: self.config.path.clone(),
                    error,
                })
            }
        }
    }

    fn take_buffer(&mut self) -> Option<Vec<u8>> {
        match self.config.on_full {
            OnFull::DropNewest => self.pool_rx.try_recv().ok(),
            OnFull::Block => loop {
                match self.pool_rx.recv_timeout(self.config.read_timeout) {
                    Ok(b) => return Some(b),
                    Err(RecvTimeoutError::Timeout) if !self.stopping() => continue,
                    Err(_) => return None,
                }
            },
        }
    }

    fn read_loop(&mut self, port: &mut serialport::TTYPort) -> ReadEnd {
        loop {
            if self.stopping() {
                return ReadEnd::Stop;
            }
            let buffer = self.take_buffer();
            let pooled = buffer.is_some();
            let mut buf = match buffer {
                Some(b) => b,
                None if self.stopping() => return ReadEnd::Stop,
                None => {
                    // Pool empty: read into the scratch buffer so the device keeps being
                    // drained, and count what is discarded.
                    let mut s = std::mem::take(&mut self.scratch);
                    s.resize(self.config.chunk_bytes, 0);
                    s
                }
            };
            let result = port.read(&mut buf);
            let received_at = Instant::now();
            let n = match result {
                Ok(0) => {
                    self.give_back(buf, pooled);
                    return ReadEnd::Lost(end_of_file());
                }
                Ok(n) => n,
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::TimedOut | std::io::ErrorKind::Interrupted
                    ) =>
                {
                    self.give_back(buf, pooled);
                    continue;
                }
                Err(e) => {
                    self.give_back(buf, pooled);
                    return ReadEnd::Lost(e);
                }
            };
            self.stats.bytes_read.fetch_add(n as u64, Ordering::Relaxed);
            if !pooled {
                match self.rescue(buf, n) {
                    Some(b) => buf = b,
                    None => continue,
                }
            }
            let chunk = Chunk {
                buf,
                len: n,
                received_at,
                pool: self.pool_tx.clone(),
            };
            match self.tx.try_send(SourceMessage::Data(chunk)) {
                Ok(()) => self.wake(),
                Err(mpsc::TrySendError::Full(_)) => {
                    // Only events can fill the spare slots; the chunk went back to the pool.
                    self.stats
                        .dropped_bytes
                        .fetch_add(n as u64, Ordering::Relaxed);
                }
                Err(mpsc::TrySendError::Disconnected(_)) => return ReadEnd::Stop,
            }
        }
    }

    /// Bytes read into the scratch buffer because the pool was empty: a buffer may have come
    /// back while the read was blocked, so they move into it rather than being dropped
    /// needlessly. `None` (the bytes counted as dropped) when none came back.
    fn rescue(&mut self, scratch: Vec<u8>, n: usize) -> Option<Vec<u8>> {
        let pooled = self.pool_rx.try_recv().ok();
        if let Some(mut b) = pooled {
            b[..n].copy_from_slice(&scratch[..n]);
            self.scratch = scratch;
            return Some(b);
        }
        self.stats
            .dropped_bytes
            .fetch_add(n as u64, Ordering::Relaxed);
        self.scratch = scratch;
        None
    }

    fn give_back(&mut self, buf: Vec<u8>, pooled: bool) {
        if pooled {
            let _ = self.pool_tx.try_send(buf);
        } else {
            self.scratch = buf;
        }
    }
}
