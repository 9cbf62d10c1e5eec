//! A pseudo-terminal that stands in for a device, and the writer a sensor-node emulator uses.

use std::path::{Path, PathBuf};
use std::time::Duration;

use super::SerialError;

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
