//! systemd readiness and watchdog notification (`sd_notify`), without libsystemd: one
//! datagram per message to the socket named by `NOTIFY_SOCKET`.

use std::io;
use std::os::unix::net::UnixDatagram;
use std::time::Duration;

/// A connection to the service manager, present only when `NOTIFY_SOCKET` is set.
#[derive(Debug)]
pub struct Notifier {
    socket: UnixDatagram,
    path: String,
    watchdog: Option<Duration>,
}

impl Notifier {
    /// Connects to `$NOTIFY_SOCKET` if the daemon runs under systemd (`Type=notify`);
    /// `Ok(None)` otherwise. Abstract sockets (`@name`) are not supported by std and are
    /// reported as an error.
    pub fn from_env() -> io::Result<Option<Self>> {
        let Some(path) = std::env::var_os("NOTIFY_SOCKET") else {
            return Ok(None);
        };
        let path = path.to_string_lossy().into_owned();
        if path.starts_with('@') {
            return Err(io::Error::new(
                io::ErrorKind::Unsupported,
                format!("abstract NOTIFY_SOCKET {path} is not supported"),
            ));
        }
        let socket = UnixDatagram::unbound()?;
        // systemd sets WATCHDOG_USEC when WatchdogSec= is configured; WATCHDOG_PID, when
        // present, must be ours.
        let pid_ok = std::env::var("WATCHDOG_PID")
            .ok()
            .and_then(|p| p.parse::<u32>().ok())
            .is_none_or(|p| p == std::process::id());
        let watchdog = std::env::var("WATCHDOG_USEC")
            .ok()
            .and_then(|u| u.parse::<u64>().ok())
            .filter(|&u| u > 0 && pid_ok)
            .map(Duration::from_micros);
        Ok(Some(Self {
            socket,
            path,
            watchdog,
        }))
    }

    /// The watchdog period systemd asked for, if any; ping at half of it.
    pub fn watchdog_period(&self) -> Option<Duration> {
        self.watchdog
    }

    /// Sends one `sd_notify` state string, e.g. `READY=1`.
    pub fn send(&self, state: &str) -> io::Result<()> {
        self.socket
            .send_to(state.as_bytes(), &self.path)
            .map(|_| ())
    }

    /// `READY=1` plus a status line.
    pub fn ready(&self, status: &str) -> io::Result<()> {
        self.send(&format!("READY=1\nSTATUS={status}"))
    }

    /// `WATCHDOG=1`: the processing loop is alive.
    pub fn watchdog(&self) -> io::Result<()> {
        self.send("WATCHDOG=1")
    }

    /// `STOPPING=1`.
    pub fn stopping(&self) -> io::Result<()> {
        self.send("STOPPING=1")
    }
}
