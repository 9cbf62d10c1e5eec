//! The thread-free serial device: a tty opened non-blocking and raw (termios through rustix),
//! read when the caller's poller says it is readable.

use std::path::{Path, PathBuf};
use std::time::Instant;

use super::{Backoff, SerialConfig, SourceEvent, end_of_file};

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
/// bytes. The same options as [`SerialSource`](super::SerialSource) apply (path, baud rate, exclusive, backoff);
/// the queue, read-timeout and wake options do not (there is no thread and no queue).
#[derive(Debug)]
pub struct SerialDevice {
    path: PathBuf,
    baud_rate: u32,
    exclusive: bool,
    fd: Option<std::os::fd::OwnedFd>,
    backoff: Backoff,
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
            fd: None,
            backoff: Backoff::new(
                config.backoff_initial,
                config.backoff_max.max(config.backoff_initial),
            ),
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
                self.backoff.reset();
                self.retry_at = None;
                let reconnects = self.connects;
                self.connects += 1;
                Some(SourceEvent::Connected {
                    path: self.path.clone(),
                    reconnects,
                })
            }
            Err(error) => {
                let (attempt, retry_in) = self.backoff.fail();
                self.retry_at = Some(now + retry_in);
                Some(SourceEvent::OpenFailed {
                    path: self.path.clone(),
                    attempt,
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
                Ok(0) if !buf.is_empty() => DeviceRead::Lost(self.lose(end_of_file())),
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::serial::Pty;
    use std::io::Write;
    use std::time::Duration;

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
