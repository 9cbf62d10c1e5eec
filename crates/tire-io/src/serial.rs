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

use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, SyncSender};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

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

/// A pseudo-terminal for emulating a device: bytes written to [`Pty::master`] are read from
/// the slave at [`Pty::path`]. The slave end is held open for the life of the `Pty`, so the
/// path stays valid while readers come and go.
pub struct Pty {
    /// Master side: write the device's bytes here.
    pub master: serialport::TTYPort,
    _slave: serialport::TTYPort,
    path: PathBuf,
}

impl std::fmt::Debug for Pty {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pty").field("path", &self.path).finish()
    }
}

impl Pty {
    /// Creates a pty pair (raw mode). Writes to the master give up after `write_timeout`
    /// when nobody drains the slave (the kernel buffer is a few KiB).
    pub fn create(write_timeout: Duration) -> Result<Self, SerialError> {
        let (mut master, slave) =
            serialport::TTYPort::pair().map_err(|source| SerialError::Pty { source })?;
        serialport::SerialPort::set_timeout(&mut master, write_timeout)
            .map_err(|source| SerialError::Pty { source })?;
        let path = serialport::SerialPort::name(&slave)
            .map(PathBuf::from)
            .ok_or_else(|| SerialError::Pty {
                source: serialport::Error::new(
                    serialport::ErrorKind::Unknown,
                    "pty slave has no path",
                ),
            })?;
        Ok(Self {
            master,
            _slave: slave,
            path,
        })
    }

    /// Path of the slave device, for readers.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Waits until readers of the slave have taken every byte written (or `timeout`
    /// passes); returns whether they did. Closing the master hangs the pty up and discards
    /// unread input, so an emulator calls this before it exits.
    pub fn drain(&self, timeout: Duration) -> bool {
        // The kernel moves written bytes to the slave's input queue asynchronously, so an
        // empty queue counts only once it has stayed empty for a while.
        const SETTLE: Duration = Duration::from_millis(100);
        let t0 = std::time::Instant::now();
        let mut empty_since: Option<std::time::Instant> = None;
        loop {
            match serialport::SerialPort::bytes_to_read(&self._slave) {
                Ok(0) => {
                    let since = *empty_since.get_or_insert_with(std::time::Instant::now);
                    if since.elapsed() >= SETTLE {
                        return true;
                    }
                }
                Ok(_) => empty_since = None,
                Err(_) => return false,
            }
            if t0.elapsed() >= timeout {
                return false;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

/// Opens an existing serial device for writing (a sensor-node emulator's output), raw, at
/// `baud_rate`, with writes giving up after `write_timeout`.
pub fn open_writer(
    path: &Path,
    baud_rate: u32,
    write_timeout: Duration,
) -> Result<serialport::TTYPort, SerialError> {
    serialport::new(path.to_string_lossy(), baud_rate)
        .timeout(write_timeout)
        .open_native()
        .map_err(|source| SerialError::Open {
            path: path.to_path_buf(),
            source,
        })
}

/// One attempt's outcome in [`SerialDevice::read`].
#[derive(Debug)]
pub enum DeviceRead {
    /// This many bytes were copied into the buffer.
    Data(usize),
    /// Nothing is waiting in the kernel (the device is quiet, or closed and not yet reopened).
    Empty,
    /// The device went away; it is closed and reopens on [`SerialDevice::poll_open`].
    Lost(SourceEvent),
}

/// A tty read without a thread of its own, for an event loop that waits on many devices at
/// once (epoll): opened non-blocking and raw, its descriptor handed to the caller's poller,
/// read when that reports it readable, and reopened with exponential backoff when it goes
/// away. Nothing here blocks, so the loop that owns it may be the one that processes the
/// bytes. The same options as [`SerialSource`] apply (path, baud rate, exclusive, backoff);
/// the queue, read-timeout and wake options do not (there is no thread and no queue).
#[derive(Debug)]
pub struct SerialDevice {
    path: PathBuf,
    baud_rate: u32,
    exclusive: bool,
    backoff_initial: Duration,
    backoff_max: Duration,
    fd: Option<std::os::fd::OwnedFd>,
    backoff: Duration,
    attempt: u32,
    /// When the next open attempt is due (`None`: open, or never tried).
    retry_at: Option<Instant>,
    connects: u64,
    bytes_read: u64,
    disconnects: u64,
}

impl SerialDevice {
    /// A closed device with `config`'s path, baud rate, exclusivity and backoff; the first
    /// [`Self::poll_open`] opens it.
    pub fn new(config: &SerialConfig) -> Self {
        Self {
            path: config.path.clone(),
            baud_rate: config.baud_rate,
            exclusive: config.exclusive,
            backoff_initial: config.backoff_initial,
            backoff_max: config.backoff_max.max(config.backoff_initial),
            fd: None,
            backoff: config.backoff_initial,
            attempt: 0,
            retry_at: None,
            connects: 0,
            bytes_read: 0,
            disconnects: 0,
        }
    }

    /// Device path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The open descriptor, to register with a poller (`None` while closed). It changes on
    /// every reopen.
    pub fn fd(&self) -> Option<std::os::fd::BorrowedFd<'_>> {
        use std::os::fd::AsFd;
        self.fd.as_ref().map(|fd| fd.as_fd())
    }

    /// True while the device is open.
    pub fn is_open(&self) -> bool {
        self.fd.is_some()
    }

    /// When a closed device's next open attempt is due; `None` while open.
    pub fn open_due(&self) -> Option<Instant> {
        match self.fd {
            Some(_) => None,
            None => Some(self.retry_at.unwrap_or_else(Instant::now)),
        }
    }

    /// Bytes read since creation.
    pub fn bytes_read(&self) -> u64 {
        self.bytes_read
    }

    /// Successful opens since creation.
    pub fn connects(&self) -> u64 {
        self.connects
    }

    /// Disconnections seen since creation.
    pub fn disconnects(&self) -> u64 {
        self.disconnects
    }

    /// Opens a closed device whose attempt is due at `now`: [`SourceEvent::Connected`] or
    /// [`SourceEvent::OpenFailed`] (the next attempt then waits the doubled backoff). `None`
    /// when the device is open or the attempt is not due yet.
    pub fn poll_open(&mut self, now: Instant) -> Option<SourceEvent> {
        if self.fd.is_some() || self.retry_at.is_some_and(|t| now < t) {
            return None;
        }
        match open_raw(&self.path, self.baud_rate, self.exclusive) {
            Ok(fd) => {
                self.fd = Some(fd);
                self.attempt = 0;
                self.backoff = self.backoff_initial;
                self.retry_at = None;
                let reconnects = self.connects;
                self.connects += 1;
                Some(SourceEvent::Connected {
                    path: self.path.clone(),
                    reconnects,
                })
            }
            Err(error) => {
                self.attempt = self.attempt.saturating_add(1);
                let retry_in = self.backoff;
                self.retry_at = Some(now + retry_in);
                self.backoff = (self.backoff * 2).min(self.backoff_max);
                Some(SourceEvent::OpenFailed {
                    path: self.path.clone(),
                    attempt: self.attempt,
                    retry_in,
                    error,
                })
            }
        }
    }

    /// Reads what the kernel holds, up to `buf.len()` bytes; never blocks. A hang-up, end of
    /// file or I/O error closes the device ([`DeviceRead::Lost`]); the first reopen attempt
    /// is due at once.
    pub fn read(&mut self, buf: &mut [u8]) -> DeviceRead {
        let Some(fd) = &self.fd else {
            return DeviceRead::Empty;
        };
        loop {
            return match rustix::io::read(fd, &mut *buf) {
                Ok(0) if !buf.is_empty() => DeviceRead::Lost(self.lose(std::io::Error::new(
                    std::io::ErrorKind::UnexpectedEof,
                    "device returned end of file",
                ))),
                Ok(n) => {
                    self.bytes_read += n as u64;
                    DeviceRead::Data(n)
                }
                Err(rustix::io::Errno::AGAIN) => DeviceRead::Empty,
                Err(rustix::io::Errno::INTR) => continue,
                Err(e) => DeviceRead::Lost(self.lose(e.into())),
            };
        }
    }

    /// Closes the device after `error` (a poller reported a hang-up, say) and reports it.
    pub fn lose(&mut self, error: std::io::Error) -> SourceEvent {
        self.fd = None;
        self.disconnects += 1;
        self.retry_at = None;
        SourceEvent::Disconnected {
            path: self.path.clone(),
            error,
        }
    }
}

/// Opens `path` as [`serialport`] opens a tty (raw 8N1, receiver on, modem lines ignored,
/// TIOCEXCL plus an exclusive `flock` when `exclusive`, else a shared one) but leaves it
/// non-blocking, for a poller.
fn open_raw(path: &Path, baud_rate: u32, exclusive: bool) -> std::io::Result<std::os::fd::OwnedFd> {
    use rustix::fs::{FlockOperation, Mode, OFlags};
    use rustix::termios::{self, ControlModes, OptionalActions};
    let fd = rustix::fs::open(
        path,
        OFlags::RDWR | OFlags::NOCTTY | OFlags::NONBLOCK | OFlags::CLOEXEC,
        Mode::empty(),
    )?;
    if exclusive {
        termios::ioctl_tiocexcl(&fd)?;
        rustix::fs::flock(&fd, FlockOperation::NonBlockingLockExclusive)?;
    } else {
        rustix::fs::flock(&fd, FlockOperation::NonBlockingLockShared)?;
    }
    let mut t = termios::tcgetattr(&fd)?;
    t.make_raw();
    t.control_modes |= ControlModes::CREAD | ControlModes::CLOCAL;
    t.control_modes -= ControlModes::CSTOPB | ControlModes::CRTSCTS;
    t.set_speed(baud_rate)?;
    termios::tcsetattr(&fd, OptionalActions::Now, &t)?;
    Ok(fd)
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
        let mut backoff = self.config.backoff_initial;
        let mut attempt = 0u32;
        while !self.stopping() {
            let opened = serialport::new(self.config.path.to_string_lossy(), self.config.baud_rate)
                .timeout(self.config.read_timeout)
                .exclusive(self.config.exclusive)
                .open_native();
            match opened {
                Ok(mut port) => {
                    attempt = 0;
                    backoff = self.config.backoff_initial;
                    let reconnects = self.stats.connects.fetch_add(1, Ordering::Relaxed);
                    if !self.event(SourceEvent::Connected {
                        path: self.config.path.clone(),
                        reconnects,
                    }) {
                        break;
                    }
                    match self.read_loop(&mut port) {
                        ReadEnd::Stop => break,
                        ReadEnd::Lost(error) => {
                            self.stats.disconnects.fetch_add(1, Ordering::Relaxed);
                            drop(port);
                            if !self.event(SourceEvent::Disconnected {
                                path: self.config.path.clone(),
                                error,
                            }) {
                                break;
                            }
                        }
                    }
                }
                Err(e) => {
                    attempt = attempt.saturating_add(1);
                    if !self.event(SourceEvent::OpenFailed {
                        path: self.config.path.clone(),
                        attempt,
                        retry_in: backoff,
                        error: e.into(),
                    }) {
                        break;
                    }
                    self.sleep_unless_stopped(backoff);
                    backoff = (backoff * 2).min(self.config.backoff_max);
                }
            }
        }
        let _ = self.tx.try_send(SourceMessage::Event(SourceEvent::Stopped));
        self.wake();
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
                    return ReadEnd::Lost(std::io::Error::new(
                        std::io::ErrorKind::UnexpectedEof,
                        "device returned end of file",
                    ));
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
                // A buffer may have come back while the read was blocked: use it rather
                // than dropping bytes needlessly.
                match self.pool_rx.try_recv() {
                    Ok(mut b) => {
                        b[..n].copy_from_slice(&buf[..n]);
                        self.scratch = buf;
                        buf = b;
                    }
                    Err(_) => {
                        self.stats
                            .dropped_bytes
                            .fetch_add(n as u64, Ordering::Relaxed);
                        self.scratch = buf;
                        continue;
                    }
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

    fn give_back(&mut self, buf: Vec<u8>, pooled: bool) {
        if pooled {
            let _ = self.pool_tx.try_send(buf);
        } else {
            self.scratch = buf;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn wait_readable(device: &mut SerialDevice, buf: &mut [u8]) -> DeviceRead {
        let t0 = Instant::now();
        loop {
            match device.read(buf) {
                DeviceRead::Empty if t0.elapsed() < Duration::from_secs(5) => {
                    std::thread::sleep(Duration::from_millis(2));
                }
                other => return other,
            }
        }
    }

    #[test]
    fn a_device_reads_what_was_written_then_reports_the_hang_up_and_backs_off_its_reopen() {
        let mut pty = Pty::create(Duration::from_secs(1)).unwrap();
        let mut config = SerialConfig::new(pty.path());
        config.backoff_initial = Duration::from_millis(50);
        config.backoff_max = Duration::from_millis(120);
        let mut device = SerialDevice::new(&config);
        let mut buf = [0u8; 64];
        assert!(
            matches!(device.read(&mut buf), DeviceRead::Empty),
            "closed: nothing to read"
        );
        let now = Instant::now();
        assert!(matches!(
            device.poll_open(now),
            Some(SourceEvent::Connected { reconnects: 0, .. })
        ));
        assert!(device.fd().is_some() && device.open_due().is_none());
        assert!(
            matches!(device.read(&mut buf), DeviceRead::Empty),
            "a quiet device does not block"
        );

        let written = b"\x00abc\x00";
        pty.master.write_all(written).unwrap();
        let DeviceRead::Data(n) = wait_readable(&mut device, &mut buf) else {
            panic!("no data");
        };
        assert_eq!(&buf[..n], written);
        assert_eq!(device.bytes_read(), written.len() as u64);

        // Closing the master hangs the slave up and removes its path.
        drop(pty);
        assert!(matches!(
            wait_readable(&mut device, &mut buf),
            DeviceRead::Lost(SourceEvent::Disconnected { .. })
        ));
        assert!(!device.is_open());
        assert_eq!(device.disconnects(), 1);
        let t = Instant::now();
        let retries: Vec<Duration> = (0..4)
            .map(
                |_| match device.poll_open(device.open_due().unwrap().max(t)) {
                    Some(SourceEvent::OpenFailed { retry_in, .. }) => retry_in,
                    other => panic!("expected a failed open, got {other:?}"),
                },
            )
            .collect();
        assert_eq!(
            retries,
            [50, 100, 120, 120].map(Duration::from_millis),
            "the delay doubles up to its cap"
        );
        assert!(
            device.poll_open(t).is_none(),
            "no attempt before the backoff has passed"
        );
    }
}
