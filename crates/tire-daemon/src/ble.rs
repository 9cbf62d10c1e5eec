//! The BLE source: sensor nodes read over Bluetooth LE through BlueZ's D-Bus API, with
//! `bluer` (BlueZ's own Rust binding) on one thread running a single-threaded tokio runtime.
//! The GATT profile it speaks is normative in `docs/protocol.md` (section 9).
//!
//! Per BLE wheel, one task: scan for the node (by address, or by the service UUID and the
//! node id in its identity characteristic), connect, wait for the services, read the
//! identity, subscribe to the frame characteristic, and hand every notification, stamped
//! with its receive time, to the processing loop, which feeds it to the same sans-io decoder
//! as serial bytes. A lost link is reported as [`SourceState::Disconnected`] (the loop then
//! measures the gap from the node's sample counter) and retried with back-off.
//!
//! The D-Bus messages are parsed, and allocate, on this thread; the loop receives each
//! notification by value in a fixed buffer and never allocates for it.

use std::cell::RefCell;
use std::collections::HashSet;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, SyncSender, TrySendError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use bluer::{Adapter, AdapterEvent, Address, Device, DeviceEvent, DeviceProperty, Session};
use futures_util::StreamExt;
use futures_util::future::join_all;

use crate::gatt::{self, BleMessage, MAX_NOTIFICATION, NodeIdentity, Notification};
use crate::payload::SourceState;
use crate::poller::Waker;
use crate::sys;

/// Primary service every node advertises ([`gatt::SERVICE_UUID`]).
pub const SERVICE_UUID: bluer::Uuid = bluer::Uuid::from_u128(gatt::SERVICE_UUID);
/// Frame characteristic (notify) ([`gatt::FRAMES_UUID`]).
pub const FRAMES_UUID: bluer::Uuid = bluer::Uuid::from_u128(gatt::FRAMES_UUID);
/// Identity characteristic (read) ([`gatt::IDENTITY_UUID`]).
pub const IDENTITY_UUID: bluer::Uuid = bluer::Uuid::from_u128(gatt::IDENTITY_UUID);

/// Notifications queued per wheel between the BLE thread and the loop (about 1.7 s of full
/// frames at 8 kHz). Beyond that the newest are dropped, as serial chunks are: the decoder
/// then measures the gap.
const QUEUE_NOTIFICATIONS: usize = 512;
/// First delay before reconnecting; doubles per failed attempt up to [`BACKOFF_MAX`].
const BACKOFF_MIN: Duration = Duration::from_millis(100);
/// Longest delay between two connection attempts: a node that comes back is reconnected
/// within about this long (plus the connection itself).
const BACKOFF_MAX: Duration = Duration::from_millis(500);
/// Longest wait for `Connect`, service resolution, or the identity read.
const STEP_TIMEOUT: Duration = Duration::from_secs(10);
/// How often the scan re-reads BlueZ's device list (besides reacting to new devices).
const SCAN_PERIOD: Duration = Duration::from_millis(250);

/// Which node a BLE wheel reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// The node with this Bluetooth address.
    Address(Address),
    /// The node advertising the service whose identity carries this node id.
    NodeId(u16),
}

/// One BLE wheel of the configuration.
#[derive(Debug, Clone)]
pub struct BleWheel {
    /// Wheel name (logs).
    pub name: String,
    /// Wheel index (the slot; compared with the identity's wheel).
    pub index: u32,
    /// The node.
    pub target: Target,
    /// BlueZ adapter name, e.g. `hci0`.
    pub adapter: String,
}

/// The BLE source could not start.
#[derive(Debug, thiserror::Error)]
pub enum BleError {
    /// The system bus or BlueZ on it cannot be reached.
    #[error(
        "BlueZ is not reachable on the system D-Bus ({bus}): {reason}. Is bluetoothd running \
         (systemctl status bluetooth), and does the D-Bus policy let this user talk to \
         org.bluez? (see README, \"BLE through BlueZ\")"
    )]
    NoBluez {
        /// The bus address used.
        bus: String,
        /// What failed.
        reason: String,
    },
    /// A configured adapter does not exist.
    #[error("wheel {wheel}: BlueZ has no adapter {adapter:?} (adapters: {available:?})")]
    NoAdapter {
        /// Wheel name.
        wheel: String,
        /// Configured adapter.
        adapter: String,
        /// Adapters BlueZ has.
        available: Vec<String>,
    },
    /// The runtime or thread could not be created.
    #[error("cannot start the BLE thread: {0}")]
    Thread(std::io::Error),
}

/// The system bus address libdbus connects to, for messages.
fn bus_address() -> String {
    std::env::var("DBUS_SYSTEM_BUS_ADDRESS")
        .unwrap_or_else(|_| "unix:path=/run/dbus/system_bus_socket (default)".to_owned())
}

/// Starts the BLE thread for `wheels`; returns one receiver per wheel (in order) and the
/// thread, which ends when `stop` is set. Fails (before returning) when BlueZ or an adapter
/// is missing.
#[allow(clippy::type_complexity)]
pub fn start(
    wheels: Vec<BleWheel>,
    wake: Waker,
    stop: Arc<AtomicBool>,
) -> Result<(Vec<mpsc::Receiver<BleMessage>>, JoinHandle<()>), BleError> {
    let mut txs = Vec::new();
    let mut rxs = Vec::new();
    for _ in &wheels {
        let (tx, rx) = mpsc::sync_channel(QUEUE_NOTIFICATIONS);
        txs.push(tx);
        rxs.push(rx);
    }
    let (ready_tx, ready_rx) = mpsc::channel::<Result<(), BleError>>();
    let handle = std::thread::Builder::new()
        .name("ble".to_owned())
        .spawn(move || {
            let rt = match tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
            {
                Ok(rt) => rt,
                Err(e) => {
                    let _ = ready_tx.send(Err(BleError::Thread(e)));
                    return;
                }
            };
            rt.block_on(run(wheels, txs, wake, stop, ready_tx));
        })
        .map_err(BleError::Thread)?;
    match ready_rx.recv() {
        Ok(Ok(())) => Ok((rxs, handle)),
        Ok(Err(e)) => {
            let _ = handle.join();
            Err(e)
        }
        Err(_) => {
            let _ = handle.join();
            Err(BleError::NoBluez {
                bus: bus_address(),
                reason: "the BLE thread ended during start-up".to_owned(),
            })
        }
    }
}

async fn run(
    wheels: Vec<BleWheel>,
    txs: Vec<SyncSender<BleMessage>>,
    wake: Waker,
    stop: Arc<AtomicBool>,
    ready: mpsc::Sender<Result<(), BleError>>,
) {
    let no_bluez = |reason: String| BleError::NoBluez {
        bus: bus_address(),
        reason,
    };
    let session = match tokio::time::timeout(STEP_TIMEOUT, Session::new()).await {
        Ok(Ok(s)) => s,
        Ok(Err(e)) => {
            let _ = ready.send(Err(no_bluez(e.to_string())));
            return;
        }
        Err(_) => {
            let _ = ready.send(Err(no_bluez("no answer from the bus".to_owned())));
            return;
        }
    };
    // Asking BlueZ's object manager for its adapters proves org.bluez is on the bus.
    let available = match tokio::time::timeout(STEP_TIMEOUT, session.adapter_names()).await {
        Ok(Ok(names)) => names,
        Ok(Err(e)) => {
            let _ = ready.send(Err(no_bluez(e.to_string())));
            return;
        }
        Err(_) => {
            let _ = ready.send(Err(no_bluez("org.bluez did not answer".to_owned())));
            return;
        }
    };
    for w in &wheels {
        if !available.contains(&w.adapter) {
            let _ = ready.send(Err(BleError::NoAdapter {
                wheel: w.name.clone(),
                adapter: w.adapter.clone(),
                available: available.clone(),
            }));
            return;
        }
    }
    let _ = ready.send(Ok(()));

    // Configured addresses are taken from the start, so a wheel that scans by node id never
    // connects (and then drops) another wheel's node to read its identity.
    let reserved = wheels
        .iter()
        .filter_map(|w| match w.target {
            Target::Address(a) => Some(a),
            Target::NodeId(_) => None,
        })
        .collect();
    let shared = Shared {
        session,
        claimed: RefCell::new(reserved),
        connected: RefCell::new(HashSet::new()),
    };
    let tasks = wheels.into_iter().zip(txs).map(|(w, tx)| {
        let feed = Feed {
            tx,
            wake: wake.clone(),
            wheel: w.name.clone(),
            counts: Counts::default(),
        };
        run_wheel(w, feed, &shared)
    });
    let stopper = async {
        while !stop.load(Ordering::Relaxed) {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    };
    tokio::select! {
        _ = join_all(tasks) => {}
        () = stopper => {}
    }
    // Leave the nodes free for the next central (and stop their radios' notifications).
    let addresses: Vec<(String, Address)> = shared.connected.borrow().iter().cloned().collect();
    for (adapter, addr) in addresses {
        if let Ok(d) = shared
            .session
            .adapter(&adapter)
            .and_then(|a| a.device(addr))
        {
            let _ = tokio::time::timeout(Duration::from_secs(1), d.disconnect()).await;
        }
    }
}

/// State the wheel tasks share (one thread: plain `RefCell`s).
struct Shared {
    session: Session,
    /// Devices a wheel has taken (or is checking), so two wheels never read one node.
    claimed: RefCell<HashSet<Address>>,
    /// (adapter, device) pairs currently connected by this daemon.
    connected: RefCell<HashSet<(String, Address)>>,
}

/// Per-wheel notification counters, logged when something odd arrives and at the end.
#[derive(Debug, Default, Clone, Copy)]
struct Counts {
    notifications: u64,
    /// Longer than [`MAX_NOTIFICATION`] (no ATT value is): dropped.
    oversized: u64,
    /// Not ending in the frame delimiter `0x00`: passed on, with a delimiter appended.
    unterminated: u64,
    /// Dropped because the loop's queue was full.
    queue_full: u64,
}

/// The sending end of one wheel's queue.
struct Feed {
    tx: SyncSender<BleMessage>,
    wake: Waker,
    wheel: String,
    counts: Counts,
}

impl Feed {
    /// Queues a state change (retried briefly: a state must not be lost to a full queue).
    async fn state(&self, state: SourceState, line: String) {
        let mut msg = BleMessage::State(state, line);
        for _ in 0..200 {
            match self.tx.try_send(msg) {
                Ok(()) => {
                    self.wake.wake();
                    return;
                }
                Err(TrySendError::Disconnected(_)) => return,
                Err(TrySendError::Full(m)) => {
                    msg = m;
                    self.wake.wake();
                    tokio::time::sleep(Duration::from_millis(5)).await;
                }
            }
        }
    }

    /// Queues one notification's value.
    async fn notification(&mut self, value: &[u8], received_at: Instant) {
        self.counts.notifications += 1;
        if value.len() > MAX_NOTIFICATION {
            self.counts.oversized += 1;
            if self.counts.oversized == 1 || self.counts.oversized.is_multiple_of(100) {
                self.log(format!(
                    "notification of {} bytes dropped: longer than any ATT value ({} bytes); \
                     {} such so far",
                    value.len(),
                    MAX_NOTIFICATION,
                    self.counts.oversized
                ))
                .await;
            }
            return;
        }
        let unterminated = value.last().is_some_and(|&b| b != 0);
        if unterminated {
            self.counts.unterminated += 1;
            if self.counts.unterminated == 1 || self.counts.unterminated.is_multiple_of(100) {
                self.log(format!(
                    "notification of {} bytes does not end in the frame delimiter 0x00; \
                     passed to the decoder delimited; {} such so far",
                    value.len(),
                    self.counts.unterminated
                ))
                .await;
            }
        }
        let n = Notification::new(value, unterminated, received_at);
        match self.tx.try_send(BleMessage::Data(n)) {
            Ok(()) => self.wake.wake(),
            Err(TrySendError::Full(_)) => {
                self.counts.queue_full += 1;
                self.wake.wake();
            }
            Err(TrySendError::Disconnected(_)) => {}
        }
    }

    /// A log line through the loop (which prefixes the wheel name), state unchanged.
    async fn log(&self, line: String) {
        let mut msg = BleMessage::Log(line);
        for _ in 0..20 {
            match self.tx.try_send(msg) {
                Ok(()) => {
                    self.wake.wake();
                    return;
                }
                Err(TrySendError::Full(m)) => {
                    msg = m;
                    tokio::time::sleep(Duration::from_millis(5)).await;
                }
                Err(TrySendError::Disconnected(_)) => return,
            }
        }
    }

    fn summary(&self) -> String {
        let c = self.counts;
        format!(
            "BLE notifications: {} received, {} oversized (dropped), {} without delimiter, {} \
             dropped on a full queue",
            c.notifications, c.oversized, c.unterminated, c.queue_full
        )
    }
}

impl Drop for Feed {
    fn drop(&mut self) {
        // The loop may be gone already at shutdown; the summary then goes to stderr directly.
        let line = self.summary();
        if self.tx.try_send(BleMessage::Log(line.clone())).is_err() {
            eprintln!("tire-daemon: wheel {}: {line}", self.wheel);
        } else {
            self.wake.wake();
        }
    }
}

/// Why a connection ended or could not be made.
enum Outcome {
    /// The device is not the configured node (identity): look further.
    NotOurs(Address),
    /// Try again after the back-off.
    Retry(String),
}

async fn run_wheel(w: BleWheel, mut feed: Feed, shared: &Shared) {
    // The device this wheel settled on (from the configuration or the first identity match).
    let mut known = match w.target {
        Target::Address(a) => Some(a),
        Target::NodeId(_) => None,
    };
    let mut rejected: HashSet<Address> = HashSet::new();
    let mut backoff = BACKOFF_MIN;
    let adapter = match shared.session.adapter(&w.adapter) {
        Ok(a) => a,
        Err(e) => {
            feed.state(SourceState::Failed, format!("adapter {}: {e}", w.adapter))
                .await;
            return;
        }
    };
    loop {
        // A node found by scanning comes claimed: held while its identity is checked.
        let addr = scan(&adapter, &w, known, &rejected, shared, &feed).await;
        let device = match adapter.device(addr) {
            Ok(d) => d,
            Err(e) => {
                feed.state(SourceState::Failed, format!("device {addr}: {e}"))
                    .await;
                return;
            }
        };
        let started = Instant::now();
        let outcome = session(&w, &device, &mut feed, shared, &mut known).await;
        shared
            .connected
            .borrow_mut()
            .remove(&(w.adapter.clone(), addr));
        if known.is_none() {
            // Not identified as this wheel's node: free it for the other wheels.
            shared.claimed.borrow_mut().remove(&addr);
        }
        match outcome {
            Outcome::NotOurs(a) => {
                rejected.insert(a);
                continue;
            }
            Outcome::Retry(why) => {
                // A link that streamed for a while starts the back-off afresh.
                if started.elapsed() > Duration::from_secs(5) {
                    backoff = BACKOFF_MIN;
                }
                feed.state(
                    SourceState::Disconnected,
                    format!("{addr}: {why}; retrying in {backoff:?}"),
                )
                .await;
            }
        }
        tokio::time::sleep(backoff).await;
        backoff = (backoff * 2).min(BACKOFF_MAX);
    }
}

/// Does the device advertise the tire-friction service (per BlueZ's `Device1.UUIDs`)?
async fn advertises_service(device: &Device) -> bool {
    matches!(device.uuids().await, Ok(Some(u)) if u.contains(&SERVICE_UUID))
}

/// Waits until a device for this wheel is known to BlueZ and advertises the service; keeps a
/// discovery session running while it waits.
async fn scan(
    adapter: &Adapter,
    w: &BleWheel,
    known: Option<Address>,
    rejected: &HashSet<Address>,
    shared: &Shared,
    feed: &Feed,
) -> Address {
    let candidate = |addr: Address| async move {
        if known.is_some_and(|k| k != addr)
            || rejected.contains(&addr)
            || (known.is_none() && shared.claimed.borrow().contains(&addr))
        {
            return false;
        }
        match adapter.device(addr) {
            Ok(d) => advertises_service(&d).await,
            Err(_) => false,
        }
    };
    // A node BlueZ already knows needs no discovery.
    if let Some(k) = known
        && adapter
            .device_addresses()
            .await
            .is_ok_and(|all| all.contains(&k))
        && candidate(k).await
    {
        return k;
    }
    let what = match w.target {
        Target::Address(a) => format!("scanning for {a}"),
        Target::NodeId(id) => format!(
            "scanning for node 0x{id:04x} (service {SERVICE_UUID}) on {}",
            w.adapter
        ),
    };
    feed.state(SourceState::Scanning, what).await;
    let mut discovery = match adapter.discover_devices().await {
        Ok(d) => Some(d),
        Err(e) => {
            // BlueZ refuses a second discovery client only in odd states; scanning its
            // device list still finds nodes another client's discovery turned up.
            feed.log(format!("cannot start discovery on {}: {e}", w.adapter))
                .await;
            None
        }
    };
    let mut tick = tokio::time::interval(SCAN_PERIOD);
    loop {
        let mut fresh: Vec<Address> = Vec::new();
        tokio::select! {
            ev = async {
                match discovery.as_mut() {
                    Some(d) => d.next().await,
                    None => std::future::pending().await,
                }
            } => match ev {
                Some(AdapterEvent::DeviceAdded(a)) => fresh.push(a),
                Some(_) => {}
                None => discovery = adapter.discover_devices().await.ok(),
            },
            _ = tick.tick() => {
                fresh = adapter.device_addresses().await.unwrap_or_default();
            }
        }
        for a in fresh {
            // The claim is taken here, after the awaits of `candidate`: two wheels scanning by
            // node id must never both pass the check and open one node.
            if candidate(a).await && (known == Some(a) || shared.claimed.borrow_mut().insert(a)) {
                return a;
            }
        }
    }
}

/// One connection: connect, resolve, check the identity (setting `known` when a node found
/// by scanning turns out to be this wheel's), stream until the link ends.
async fn session(
    w: &BleWheel,
    device: &Device,
    feed: &mut Feed,
    shared: &Shared,
    known: &mut Option<Address>,
) -> Outcome {
    let addr = device.address();
    feed.state(
        SourceState::BleConnecting,
        format!("connecting to {addr} on {}", w.adapter),
    )
    .await;
    // Watch the link before connecting, so a drop during set-up is not missed.
    let mut events = match device.events().await {
        Ok(e) => Box::pin(e),
        Err(e) => return Outcome::Retry(format!("cannot watch the device: {e}")),
    };
    match tokio::time::timeout(STEP_TIMEOUT, device.connect()).await {
        Ok(Ok(())) => {}
        Ok(Err(e)) => return Outcome::Retry(format!("connect failed: {e}")),
        Err(_) => return Outcome::Retry(format!("connect timed out after {STEP_TIMEOUT:?}")),
    }
    shared
        .connected
        .borrow_mut()
        .insert((w.adapter.clone(), addr));
    feed.state(
        SourceState::BleConnected,
        format!("{addr} connected; resolving services"),
    )
    .await;
    let (frames, identity) =
        match tokio::time::timeout(STEP_TIMEOUT, find_characteristics(device)).await {
            Ok(Ok(c)) => c,
            Ok(Err(why)) => {
                let _ = tokio::time::timeout(STEP_TIMEOUT, device.disconnect()).await;
                return Outcome::Retry(why);
            }
            Err(_) => {
                let _ = tokio::time::timeout(STEP_TIMEOUT, device.disconnect()).await;
                return Outcome::Retry("services not resolved in time".to_owned());
            }
        };
    let id = match tokio::time::timeout(STEP_TIMEOUT, identity.read()).await {
        Ok(Ok(bytes)) => match NodeIdentity::parse(&bytes) {
            Ok(id) => id,
            Err(why) => {
                let _ = tokio::time::timeout(STEP_TIMEOUT, device.disconnect()).await;
                return Outcome::Retry(format!("identity characteristic: {why}"));
            }
        },
        Ok(Err(e)) => return Outcome::Retry(format!("cannot read the identity: {e}")),
        Err(_) => return Outcome::Retry("identity read timed out".to_owned()),
    };
    if let Target::NodeId(want) = w.target
        && id.node_id != want
    {
        feed.log(format!(
            "{addr} is node 0x{:04x}, not 0x{want:04x}; leaving it",
            id.node_id
        ))
        .await;
        // Leave it to the wheel it belongs to, disconnected before the claim on it is
        // released, so that wheel's fresh link is never cut by this one.
        let _ = tokio::time::timeout(STEP_TIMEOUT, device.disconnect()).await;
        return Outcome::NotOurs(addr);
    }
    *known = Some(addr);
    if id.wheel != 255 && u32::from(id.wheel) != w.index {
        // Its frames will be rejected by the wheel-position check (and counted); say why here.
        feed.log(format!(
            "{addr} (node 0x{:04x}) says it is wheel {}, this slot is wheel {}",
            id.node_id, id.wheel, w.index
        ))
        .await;
    }
    let mut values = match tokio::time::timeout(STEP_TIMEOUT, frames.notify()).await {
        Ok(Ok(v)) => Box::pin(v),
        Ok(Err(e)) => return Outcome::Retry(format!("StartNotify failed: {e}")),
        Err(_) => return Outcome::Retry("StartNotify timed out".to_owned()),
    };
    feed.state(
        SourceState::Notifying,
        format!(
            "{addr} node 0x{:04x} wheel {} at {} Hz, firmware {}.{}.{}: notifications on",
            id.node_id, id.wheel, id.sample_rate_hz, id.firmware.0, id.firmware.1, id.firmware.2
        ),
    )
    .await;
    loop {
        tokio::select! {
            v = values.next() => match v {
                Some(value) => {
                    let received_at = Instant::now();
                    feed.notification(&value, received_at).await;
                }
                None => return Outcome::Retry("notifications ended".to_owned()),
            },
            e = events.next() => match e {
                Some(DeviceEvent::PropertyChanged(DeviceProperty::Connected(false))) => {
                    return Outcome::Retry(format!(
                        "link lost at {} ns (monotonic)",
                        sys::monotonic_ns()
                    ));
                }
                Some(_) => {}
                None => return Outcome::Retry("device removed".to_owned()),
            },
        }
    }
}

/// The frame and identity characteristics of the tire-friction service.
async fn find_characteristics(
    device: &Device,
) -> Result<
    (
        bluer::gatt::remote::Characteristic,
        bluer::gatt::remote::Characteristic,
    ),
    String,
> {
    let services = device
        .services()
        .await
        .map_err(|e| format!("services: {e}"))?;
    for s in services {
        if s.uuid().await.ok() != Some(SERVICE_UUID) {
            continue;
        }
        let mut frames = None;
        let mut identity = None;
        for c in s
            .characteristics()
            .await
            .map_err(|e| format!("characteristics: {e}"))?
        {
            match c.uuid().await {
                Ok(u) if u == FRAMES_UUID => frames = Some(c),
                Ok(u) if u == IDENTITY_UUID => identity = Some(c),
                _ => {}
            }
        }
        return match (frames, identity) {
            (Some(f), Some(i)) => Ok((f, i)),
            (None, _) => Err(format!(
                "the service has no frame characteristic {FRAMES_UUID}"
            )),
            (_, None) => Err(format!(
                "the service has no identity characteristic {IDENTITY_UUID}"
            )),
        };
    }
    Err(format!("the device has no service {SERVICE_UUID}"))
}
