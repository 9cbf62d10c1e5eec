//! The BLE source against a fake BlueZ on a private D-Bus (no radio): `tests/ble_support`.
//! Every test starts its own `dbus-daemon`, its own fake (`fake_bluez.py`, dbus-fast) and its
//! own daemon on unique iceoryx2 services; the nodes stream tire-sim frames (simulated data)
//! as GATT notifications at sensor pace.
//!
//! Needs `dbus-daemon` and a Python with dbus-fast (`TIRE_TEST_PYTHON`, else `python3`);
//! scripts/test-all.sh provides both.

mod ble_support;
mod common;
mod faults_support;

use std::time::{Duration, Instant};

use ble_support::{Bus, FakeBluez, NodeFrames, PtyNodes, config, daemon_on_bus};
use faults_support::{NodeLog, Observed, flag_names, valid_across_gaps};
use serde_json::json;
use tire_daemon::payload::{EstimatePayload, SourceState, flags};
use tire_daemon::publish::{EstimateSubscriber, StatusSubscriber};

/// One test at a time: each streams up to four real-time nodes on a 2-core machine.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner())
}

/// What must be equal, bit for bit, between two runs of the same frames: everything but the
/// host times, the global sequence and the lateness flag STALE (host scheduling), which also
/// clears VALID; VALID itself follows from the other flags and the confidence compared here.
fn fingerprint(e: &EstimatePayload) -> [u64; 9] {
    [
        e.sensor_time_ns,
        u64::from(e.flags & !(flags::STALE | flags::VALID)),
        u64::from(e.mu.to_bits()),
        u64::from(e.confidence.to_bits()),
        u64::from(e.speed_mps.to_bits()),
        u64::from(e.strain_peak_ue.to_bits()),
        u64::from(e.contact_length_m.to_bits()),
        u64::from(e.accel_pp_mps2.to_bits()),
        u64::from(e.sigma_mps2.to_bits()),
    ]
}

fn ble_node(n: &NodeFrames, address: &str, dir: &std::path::Path) -> serde_json::Value {
    let frames = dir.join(format!("frames-{address}.bin").replace(':', ""));
    n.write(&frames);
    json!({
        "address": address,
        "frames": frames,
        "identity": n.identity_hex(),
    })
}

/// Subscribers to `service` and its status, with the iceoryx2 node they live on.
fn subscribers(
    service: &str,
) -> (
    EstimateSubscriber,
    StatusSubscriber,
    iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
) {
    let node = common::test_node();
    let est = EstimateSubscriber::new(&node, service).unwrap();
    let status = StatusSubscriber::new(&node, &format!("{service}/status")).unwrap();
    (est, status, node)
}

/// Observes until the fake has finished streaming (at most 40 s), calling `each` after every
/// poll with the number of statuses held before it, then `settle` longer for what is still in
/// flight; returns the fake's result.
fn observe_until_fake_done(
    obs: &mut Observed,
    est: &EstimateSubscriber,
    status: &StatusSubscriber,
    fake: &FakeBluez,
    settle: Duration,
    mut each: impl FnMut(&Observed, usize),
) -> serde_json::Value {
    let deadline = Instant::now() + Duration::from_secs(40);
    let result = loop {
        let before = obs.statuses.len();
        obs.poll(est, status);
        each(obs, before);
        if let Some(r) = fake.wait_done(Duration::ZERO) {
            break r;
        }
        assert!(
            Instant::now() < deadline,
            "the fake never finished streaming"
        );
    };
    observe_until(obs, est, status, settle, |_| false);
    result
}

/// Observes until `until` returns true or `timeout` passes.
fn observe_until(
    obs: &mut Observed,
    est: &EstimateSubscriber,
    status: &StatusSubscriber,
    timeout: Duration,
    mut until: impl FnMut(&Observed) -> bool,
) -> bool {
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        obs.poll(est, status);
        if until(obs) {
            return true;
        }
    }
    false
}

fn stop_daemon(d: common::Daemon) -> String {
    d.terminate();
    let (code, stderr) = d.wait(Duration::from_secs(10));
    assert_eq!(code.and_then(|c| c.code()), Some(0), "{stderr}");
    stderr
}

#[test]
fn four_nodes_over_the_fake_bluez_give_the_same_estimates_as_the_same_frames_over_ptys() {
    let _g = serial();
    let dir = tempfile::tempdir().unwrap();
    let speeds = [30.0, 40.0, 50.0, 60.0];
    let nodes: Vec<NodeFrames> = (0..4u8)
        .map(|w| {
            NodeFrames::simulate(
                w,
                0x7100 + u16::from(w),
                speeds[w as usize],
                40 + u64::from(w),
                4.0,
            )
        })
        .collect();
    let addresses = [
        "C0:FF:EE:00:00:01",
        "C0:FF:EE:00:00:02",
        "C0:FF:EE:00:00:03",
        "C0:FF:EE:00:00:04",
    ];

    // Over BLE: two wheels by address, two by node id (found by scanning + identity).
    let bus = Bus::start(dir.path());
    let plan: Vec<_> = nodes
        .iter()
        .zip(addresses)
        .map(|(n, a)| ble_node(n, a, dir.path()))
        .collect();
    let fake = FakeBluez::start(&bus, dir.path(), json!(plan));
    let service = common::unique_service("ble-four");
    let (est, status, _node) = subscribers(&service);
    let sources = vec![
        format!("{{ kind = \"ble\", address = {:?} }}", addresses[0]),
        format!("{{ kind = \"ble\", address = {:?} }}", addresses[1]),
        format!("{{ kind = \"ble\", node_id = 0x{:04x} }}", nodes[2].node_id),
        format!(
            "{{ kind = \"ble\", node_id = 0x{:04x}, adapter = \"hci0\" }}",
            nodes[3].node_id
        ),
    ];
    let cfg = config(dir.path(), &service, &sources);
    let daemon = daemon_on_bus(&cfg, &bus.address);
    let mut ble = Observed::default();
    let result = observe_until_fake_done(
        &mut ble,
        &est,
        &status,
        &fake,
        Duration::from_millis(500),
        |_, _| (),
    );
    let stderr = stop_daemon(daemon);
    let _ = fake.stop();
    eprintln!("{stderr}");

    // Every frame the fake sent was decoded, per wheel.
    let last = ble.last_status();
    for (i, n) in result["nodes"].as_array().unwrap().iter().enumerate() {
        let sent = n["sent_frames"].as_u64().unwrap();
        assert_eq!(
            sent,
            nodes[i].frames.len() as u64,
            "node {i} sent everything"
        );
        assert_eq!(last.wheels[i].frames, sent, "wheel {i} decoded every frame");
        assert_eq!((last.wheels[i].gaps, last.wheels[i].crc_errors), (0, 0));
    }
    // Every wheel subscribed (the state is `notifying` until the first notification turns it
    // `streaming`, usually within one status period) and streamed.
    for (i, name) in ["FL", "FR", "RL", "RR"].iter().enumerate() {
        assert!(
            stderr.contains(&format!(
                "wheel {name}: {} node 0x{:04x} wheel {i} at 8000 Hz, firmware 1.2.3: \
                 notifications on",
                addresses[i], nodes[i].node_id
            )),
            "{stderr}"
        );
        assert!(
            ble.statuses
                .iter()
                .any(|s| s.wheels[i].source_state == SourceState::Streaming as u32)
        );
    }

    // The same frames over ptys.
    let mut ptys = PtyNodes::open(4);
    let service = common::unique_service("ble-four-pty");
    let (est, status, _node) = subscribers(&service);
    let sources: Vec<String> = ptys
        .paths
        .iter()
        .map(|p| format!("{{ kind = \"serial\", device = {p:?} }}"))
        .collect();
    let cfg = config(dir.path(), &service, &sources);
    let daemon = common::Daemon::start(&cfg, &["--duration", "60"]);
    let mut pty = Observed::default();
    assert!(
        observe_until(&mut pty, &est, &status, Duration::from_secs(15), |o| {
            ptys.ping();
            o.statuses
                .last()
                .is_some_and(|s| s.wheels.iter().take(4).all(|w| w.bytes > 0))
        }),
        "the daemon never opened the ptys"
    );
    std::thread::scope(|s| {
        let feeder = s.spawn(|| ptys.stream(&nodes));
        while !feeder.is_finished() {
            pty.poll(&est, &status);
        }
    });
    observe_until(&mut pty, &est, &status, Duration::from_millis(500), |_| {
        false
    });
    let _ = stop_daemon(daemon);

    for w in 0..4u32 {
        let a: Vec<_> = ble.of(w).iter().map(fingerprint).collect();
        let b: Vec<_> = pty.of(w).iter().map(fingerprint).collect();
        eprintln!(
            "wheel {w}: {} estimates over BLE, {} over the pty",
            a.len(),
            b.len()
        );
        assert!(a.len() >= 15, "wheel {w}: only {} estimates", a.len());
        assert_eq!(a, b, "wheel {w}: BLE and pty estimates differ");
    }
}

#[test]
fn a_one_second_disconnect_is_a_measured_gap_with_stale_status_and_then_resumes() {
    let _g = serial();
    let dir = tempfile::tempdir().unwrap();
    let node = NodeFrames::simulate(0, 0x7200, 40.0, 7, 6.0);
    let bus = Bus::start(dir.path());
    let mut spec = ble_node(&node, "C0:FF:EE:00:01:01", dir.path());
    spec["disconnect_at_s"] = json!(2.0);
    spec["disconnect_for_s"] = json!(1.0);
    let fake = FakeBluez::start(&bus, dir.path(), json!([spec]));
    let service = common::unique_service("ble-drop");
    let (est, status, _node) = subscribers(&service);
    let cfg = config(
        dir.path(),
        &service,
        &["{ kind = \"ble\", address = \"C0:FF:EE:00:01:01\" }".to_owned()],
    );
    let daemon = daemon_on_bus(&cfg, &bus.address);
    let mut obs = Observed::default();
    let mut stamped: Vec<(u64, tire_daemon::DaemonStatus)> = Vec::new();
    let result = observe_until_fake_done(
        &mut obs,
        &est,
        &status,
        &fake,
        Duration::from_millis(400),
        |obs, before| {
            let now = tire_daemon::monotonic_ns();
            stamped.extend(obs.statuses[before..].iter().map(|s| (now, *s)));
        },
    );
    let stderr = stop_daemon(daemon);
    let _ = fake.stop();
    eprintln!("{stderr}");

    let n = &result["nodes"][0];
    let dropped_ns = n["dropped_ns"].as_u64().expect("the link dropped");
    let returned_ns = n["returned_ns"].as_u64().expect("the node came back");
    let resubscribed_ns = n["resubscribed_ns"]
        .as_u64()
        .expect("the daemon subscribed again");
    assert!(n["connect_calls"].as_u64().unwrap() >= 2, "{n}");
    let lost = n["lost_end_samples"].as_array().unwrap();
    assert_eq!(lost.len(), 1, "one outage: {lost:?}");
    let (a, b) = (
        lost[0][0].as_u64().unwrap() as u32,
        lost[0][1].as_u64().unwrap() as u32,
    );
    let missing = node.samples_in(a, b);

    // Measured: the gap is exactly the samples of the frames that never arrived (all frames
    // hold 27 samples), and at least those the node counted while nobody listened.
    let last = obs.last_status().wheels[0];
    assert_eq!(last.gaps, 1, "{last:?}");
    assert!(node.frames.iter().all(|f| f.1 == 27));
    let never_arrived = node.frames.len() as u64 - last.frames;
    assert_eq!(last.missing_samples, 27 * never_arrived, "{last:?}");
    assert!(
        (missing..=missing + 27 * 4).contains(&last.missing_samples),
        "outage {missing} samples, measured {}",
        last.missing_samples
    );
    // Stale (and disconnected) while away, within 200 ms of the drop.
    let stale_at = stamped
        .iter()
        .find(|(t, s)| *t > dropped_ns && s.wheels[0].stale == 1)
        .map(|(t, _)| *t)
        .expect("no stale status during the outage");
    eprintln!(
        "stale {:.0} ms after the drop; node back after {:.0} ms, subscribed again {:.0} ms later",
        (stale_at - dropped_ns) as f64 / 1e6,
        (returned_ns - dropped_ns) as f64 / 1e6,
        (resubscribed_ns - returned_ns) as f64 / 1e6
    );
    assert!(stale_at - dropped_ns < 200_000_000);
    assert!(
        stamped.iter().any(|(t, s)| *t > dropped_ns
            && s.wheels[0].source_state == SourceState::Disconnected as u32),
        "no status said disconnected"
    );
    // Resumed: subscribed again within 1 s of the node's return, VALID estimates after it.
    assert!(resubscribed_ns - returned_ns < 1_000_000_000);
    let mine = obs.of(0);
    let rate = 8000.0;
    let after: Vec<_> = mine
        .iter()
        .filter(|e| e.sensor_time_s() > f64::from(b) / rate)
        .collect();
    assert!(
        after.len() >= 5,
        "only {} estimates after the gap",
        after.len()
    );
    assert!(
        after.iter().any(|e| e.flags & flags::GAP != 0),
        "the first pass after the gap carries no GAP: {:?}",
        after.iter().map(|e| flag_names(e)).collect::<Vec<_>>()
    );
    assert!(after.iter().filter(|e| e.is_valid()).count() >= 3);
    // Nothing VALID across the gap.
    let log = NodeLog {
        skipped: vec![(u64::from(a) - 27, u64::from(b))],
        rate_hz: rate,
        ..NodeLog::default()
    };
    assert!(valid_across_gaps(&mine, &log).is_empty());
}

#[test]
fn a_node_advertising_another_service_is_ignored() {
    let _g = serial();
    let dir = tempfile::tempdir().unwrap();
    let node = NodeFrames::simulate(0, 0x7300, 40.0, 9, 2.5);
    let bus = Bus::start(dir.path());
    // The stranger even claims the same node id, on another service: never to be touched.
    let mut stranger = ble_node(&node, "C0:FF:EE:00:02:01", dir.path());
    stranger["uuids"] = json!(["0000180d-0000-1000-8000-00805f9b34fb"]);
    stranger["frames"] = json!(null);
    let ours = ble_node(&node, "C0:FF:EE:00:02:02", dir.path());
    let fake = FakeBluez::start(&bus, dir.path(), json!([stranger, ours]));
    let service = common::unique_service("ble-stranger");
    let (est, status, _node) = subscribers(&service);
    let cfg = config(
        dir.path(),
        &service,
        &[format!(
            "{{ kind = \"ble\", node_id = 0x{:04x} }}",
            node.node_id
        )],
    );
    let daemon = daemon_on_bus(&cfg, &bus.address);
    let mut obs = Observed::default();
    let result = observe_until_fake_done(
        &mut obs,
        &est,
        &status,
        &fake,
        Duration::from_millis(300),
        |_, _| (),
    );
    let _ = stop_daemon(daemon);
    let _ = fake.stop();
    let (s, o) = (&result["nodes"][0], &result["nodes"][1]);
    assert_eq!(s["connect_calls"], 0, "the stranger was connected: {s}");
    assert_eq!(s["identity_reads"], 0, "{s}");
    assert_eq!(o["connect_calls"], 1, "{o}");
    assert_eq!(
        obs.last_status().wheels[0].frames,
        o["sent_frames"].as_u64().unwrap()
    );
    assert!(obs.of(0).iter().filter(|e| e.is_valid()).count() >= 5);
}

#[test]
fn oversized_and_garbage_notifications_are_counted_and_never_stop_the_stream() {
    let _g = serial();
    let dir = tempfile::tempdir().unwrap();
    let node = NodeFrames::simulate(1, 0x7400, 40.0, 11, 3.0);
    let bus = Bus::start(dir.path());
    let mut spec = ble_node(&node, "C0:FF:EE:00:03:01", dir.path());
    // Before frame 100: a 600-byte value (no ATT value is that long) and random bytes without
    // a delimiter; before frame 300: a block that is valid COBS but no frame, and a second
    // 600-byte value.
    spec["inject"] = json!({
        "100": [600, "8f3a91c4d2e5"],
        "300": ["050102030400", 600],
    });
    let fake = FakeBluez::start(&bus, dir.path(), json!([spec]));
    let service = common::unique_service("ble-garbage");
    let (est, status, _node) = subscribers(&service);
    let cfg = config(
        dir.path(),
        &service,
        &[
            "{ kind = \"ble\", address = \"C0:FF:EE:00:03:09\" }".to_owned(),
            "{ kind = \"ble\", address = \"C0:FF:EE:00:03:01\" }".to_owned(),
        ],
    );
    let mut daemon = daemon_on_bus(&cfg, &bus.address);
    let mut obs = Observed::default();
    let result = observe_until_fake_done(
        &mut obs,
        &est,
        &status,
        &fake,
        Duration::from_millis(300),
        |_, _| (),
    );
    assert!(daemon.running(), "the daemon died");
    let stderr = stop_daemon(daemon);
    let _ = fake.stop();
    eprintln!("{stderr}");
    let n = &result["nodes"][0];
    assert_eq!(n["injected"], json!([600, 6, 6, 600]), "{n}");
    // Every real frame still decoded: the bad values cost nothing but themselves.
    let w = obs.last_status().wheels[1];
    assert_eq!(w.frames, n["sent_frames"].as_u64().unwrap(), "{w:?}");
    assert_eq!(w.gaps, 0);
    // Counted, per kind, in the wheel's summary line.
    let expected = format!(
        "wheel FR: BLE notifications: {} received, 2 oversized (dropped), 1 without delimiter, \
         0 dropped on a full queue",
        n["sent_frames"].as_u64().unwrap() + 4
    );
    assert!(stderr.contains(&expected), "want {expected:?} in\n{stderr}");
    // The estimates go on past the bad notifications.
    let late = obs
        .of(1)
        .iter()
        .filter(|e| e.is_valid() && e.sensor_time_s() > 300.0 * 27.0 / 8000.0)
        .count();
    assert!(
        late >= 3,
        "only {late} VALID estimates after the bad values"
    );
    // The wheel whose node never appears is scanning, stale, and harmless.
    let absent = obs.last_status().wheels[0];
    assert_eq!(absent.stale, 1);
    assert_eq!(absent.source_state, SourceState::Scanning as u32);
}

#[test]
fn without_bluez_on_the_bus_the_daemon_exits_2_and_says_why() {
    let _g = serial();
    let dir = tempfile::tempdir().unwrap();
    let service = common::unique_service("ble-none");
    let cfg = config(
        dir.path(),
        &service,
        &["{ kind = \"ble\", address = \"C0:FF:EE:00:04:01\" }".to_owned()],
    );
    // A bus without BlueZ, and no bus at all.
    let bus = Bus::start(dir.path());
    let missing = format!("unix:path={}", dir.path().join("no-such-socket").display());
    for address in [bus.address.clone(), missing] {
        let started = Instant::now();
        let d = daemon_on_bus(&cfg, &address);
        let (code, stderr) = d.wait(Duration::from_secs(20));
        eprintln!("{address}: {stderr}");
        assert_eq!(code.and_then(|c| c.code()), Some(2), "{stderr}");
        assert!(
            stderr.contains("BlueZ is not reachable on the system D-Bus")
                && stderr.contains(&address)
                && stderr.contains("bluetoothd"),
            "{stderr}"
        );
        assert!(started.elapsed() < Duration::from_secs(15));
    }
}
