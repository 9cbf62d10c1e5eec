//! `tire dataset --recording`: a `tire sim --out` recording (simulated data) with labels
//! written from the simulator's own truth goes through the command, and the CSV must hold
//! exactly the features the Estimator computes from the same samples, the truth's labels, and
//! the drop counts the label layout implies. Label-file errors name file, line and field.

use std::path::{Path, PathBuf};
use std::process::Command;

use tire_cli::dataset::{self, DatasetConfig, DatasetRow, match_truth};
use tire_cli::field::{self, PassCounts};
use tire_dsp::ChainConfig;
use tire_io::WheelPosition;
use tire_io::record::{Replay, ReplayItem};
use tire_nn::{EstimateFlags, Estimator, FrictionEstimate, Model};
use tire_sim::{PassTruth, Scenario, Simulator};

const TIRE: &str = env!("CARGO_BIN_EXE_tire");

/// Runs `cmd`, which must succeed (its stderr is the failure message).
fn succeeds(cmd: &mut Command) {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Two wheels at 30 km/h, cement then fresh snow from 12 m, frames only.
fn record(dir: &Path, name: &str, seed: u64) -> PathBuf {
    let path = dir.join(format!("{name}.mcap"));
    succeeds(
        Command::new(TIRE)
            .args([
                "sim",
                "--wheels",
                "2",
                "--speed-kmh",
                "30",
                "--duration-s",
                "4",
            ])
            .args(["--road", "cement@0,fresh_snow@12", "--frames-only"])
            .args(["--seed", &seed.to_string()])
            .arg("--out")
            .arg(&path),
    );
    path
}

/// The simulator's passes of each recorded wheel, from the scenario the recording's
/// metadata carries (the recording itself holds only frames).
fn truth(path: &Path) -> Vec<(WheelPosition, Vec<PassTruth>)> {
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::read::Summary::read(&bytes).unwrap().unwrap();
    let index = summary
        .metadata_indexes
        .iter()
        .find(|i| i.name == "tire_sim")
        .unwrap();
    let meta = mcap::read::metadata(&bytes, index).unwrap().metadata;
    ["FL", "FR"]
        .iter()
        .map(|w| {
            let scenario: Scenario = serde_json::from_str(&meta[&format!("scenario_{w}")]).unwrap();
            let mut sim = Simulator::new(&scenario).unwrap();
            for _ in sim.by_ref() {}
            (field::parse_wheel(w).unwrap(), sim.take_passes())
        })
        .collect()
}

/// What the Estimator (THE per-wheel chain) says on the recording's samples, per wheel.
fn estimates(path: &Path) -> Vec<(u8, FrictionEstimate)> {
    let model = Model::load(repo().join("models/default.json")).unwrap();
    let mut est: Vec<Estimator> = (0..2)
        .map(|_| Estimator::new(model.network, &ChainConfig::default()).unwrap())
        .collect();
    let mut out = Vec::new();
    for item in Replay::open(path).unwrap() {
        if let ReplayItem::Frame(f) = item.unwrap().item {
            let w = f.header.wheel.0;
            for raw in f.samples() {
                let s = raw.chain_sample(f.header.flags);
                if let Some(e) = est[usize::from(w)].push(s) {
                    out.push((w, e));
                }
            }
        }
    }
    out
}

const MARGIN_S: f64 = 0.005;

/// Labels from truth: per wheel one cement and one snow range around the truth passes on
/// each surface. On FR the cement range is cut in two in the middle of its third pass (that
/// pass straddles), and the snow range ends before its last three passes (unlabelled).
fn labels_from_truth(truth: &[(WheelPosition, Vec<PassTruth>)], recording: &str) -> String {
    let mut text = String::from("recording,wheel,start_s,end_s,surface,mu\n");
    for (wheel, passes) in truth {
        let on = |name: &str| -> Vec<&PassTruth> {
            passes.iter().filter(|p| p.surface.name() == name).collect()
        };
        let (cement, snow) = (on("cement"), on("fresh_snow"));
        let c_end = cement.last().unwrap().exit_s + MARGIN_S;
        let s_start = snow.first().unwrap().entry_s - MARGIN_S;
        let mut s_end = snow.last().unwrap().exit_s + MARGIN_S;
        let (c, s) = (cement[0].mu, snow[0].mu);
        if *wheel == WheelPosition::FRONT_RIGHT {
            let cut = 0.5 * (cement[2].entry_s + cement[2].exit_s);
            text += &format!("{recording},FR,0,{cut},cement,{c}\n");
            text += &format!("{recording},FR,{cut},{c_end},cement,{c}\n");
            s_end = snow[snow.len() - 4].exit_s + MARGIN_S;
        } else {
            text += &format!("{recording},{wheel},0,{c_end},cement,{c}\n");
        }
        text += &format!("{recording},{wheel},{s_start},{s_end},fresh_snow,{s}\n");
    }
    text
}

fn run_dataset(args: &[&Path], out: &Path) -> std::process::Output {
    let mut cmd = Command::new(TIRE);
    cmd.arg("dataset");
    for pair in args.chunks(2) {
        cmd.arg("--recording")
            .arg(pair[0])
            .arg("--labels")
            .arg(pair[1]);
    }
    cmd.arg("--out").arg(out).output().unwrap()
}

#[test]
fn recorded_passes_carry_the_estimators_features_and_the_truths_labels() {
    let dir = tempfile::tempdir().unwrap();
    let mcap = record(dir.path(), "drive_a", 11);
    let truth = truth(&mcap);
    let labels = dir.path().join("drive_a.labels.csv");
    std::fs::write(&labels, labels_from_truth(&truth, "drive_a")).unwrap();
    let csv = dir.path().join("ds.csv");
    let out = run_dataset(&[&mcap, &labels], &csv);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let rows = dataset::read_csv(&csv).unwrap();

    // Every row is an Estimator pass, bit for bit, labelled as the truth says.
    let est = estimates(&mcap);
    let min_kmh = DatasetConfig::default().min_speed_kmh;
    for r in &rows {
        assert_eq!(r.condition, "recorded");
        assert_eq!(r.group, "drive_a");
        let w = field::parse_wheel(&r.wheel).unwrap();
        let (_, e) = est
            .iter()
            .find(|(ew, e)| *ew == w.0 && e.patch.entry_s.to_bits() == r.entry_s.to_bits())
            .unwrap_or_else(|| panic!("no estimator pass at {} on {}", r.entry_s, r.wheel));
        assert_eq!(
            e.features.to_array().map(f32::to_bits),
            r.features.to_array().map(f32::to_bits)
        );
        let passes = &truth.iter().find(|(tw, _)| *tw == w).unwrap().1;
        let pass = tire_dsp::Pass {
            patch: e.patch,
            features: e.features,
            flags: Default::default(),
        };
        let t = match_truth(&pass, passes).expect("a true pass");
        assert_eq!(r.surface, t.surface.name());
        assert_eq!(r.mu, t.mu);
        assert!(r.true_speed_mps.is_nan() && r.nominal_kmh.is_nan());
    }

    // Exactly the estimator's trusted passes inside a label are rows; counts add up.
    // What the chain does not trust (tire_dsp::PassFlags::UNTRUSTED, as estimate flags).
    let untrusted = EstimateFlags::SATURATED
        | EstimateFlags::CLIPPED
        | EstimateFlags::GAP
        | EstimateFlags::NO_SPEED
        | EstimateFlags::NON_FINITE
        | EstimateFlags::SENSOR_FAULT
        | EstimateFlags::IMPLAUSIBLE_PERIOD
        | EstimateFlags::UNVERIFIED_PERIOD;
    for (wheel, name) in [(0u8, "FL"), (1, "FR")] {
        let mine: Vec<&FrictionEstimate> = est
            .iter()
            .filter(|(w, _)| *w == wheel)
            .map(|(_, e)| e)
            .collect();
        let bad = mine
            .iter()
            .filter(|e| e.flags.intersects(untrusted))
            .count();
        let slow = mine
            .iter()
            .filter(|e| {
                !e.flags.intersects(untrusted) && f64::from(e.features.speed_mps) * 3.6 < min_kmh
            })
            .count();
        let kept = rows.iter().filter(|r| r.wheel == name).count();
        let line = stderr
            .lines()
            .find(|l| l.trim_start().starts_with(&format!("{name}:")))
            .unwrap();
        let (straddling, unlabelled) = if name == "FR" { (1, 3) } else { (0, 0) };
        assert_eq!(
            line.trim(),
            format!(
                "{name}: {} passes, {kept} kept; dropped: {bad} untrusted, {slow} too slow, {unlabelled} outside every label, {straddling} straddling a label boundary",
                mine.len()
            )
        );
        assert!(bad >= 1, "the first pass has no period and is untrusted");
        assert_eq!(kept + bad + slow + straddling + unlabelled, mine.len());
        assert!(kept >= 10, "{name}: {kept} rows");
    }
    let surfaces = |s: &str| rows.iter().filter(|r| r.surface == s).count();
    assert!(surfaces("cement") >= 6 && surfaces("fresh_snow") >= 8);
}

#[test]
fn one_label_file_can_name_several_recordings_and_the_library_counts_match() {
    let dir = tempfile::tempdir().unwrap();
    let a = record(dir.path(), "a", 21);
    let b = record(dir.path(), "b", 22);
    let mut text = labels_from_truth(&truth(&a), "a.mcap");
    text += labels_from_truth(&truth(&b), "b")
        .lines()
        .skip(1)
        .map(|l| format!("{l}\n"))
        .collect::<String>()
        .as_str();
    let labels = dir.path().join("all.labels.csv");
    std::fs::write(&labels, text).unwrap();
    let (rows, outcomes) = field::dataset_from_recordings(
        &[a.clone(), b.clone()],
        std::slice::from_ref(&labels),
        &ChainConfig::default(),
        &field::WheelCalibrations::default(),
        DatasetConfig::default().min_speed_kmh,
    )
    .unwrap();
    assert_eq!(outcomes.len(), 2);
    let groups: Vec<&str> = rows.iter().map(|r| r.group.as_str()).collect();
    assert!(groups.contains(&"a") && groups.contains(&"b"));
    for (k, o) in outcomes.iter().enumerate() {
        let t: PassCounts = o.total();
        assert_eq!(
            t.kept + t.untrusted + t.too_slow + t.unlabelled + t.straddling,
            t.passes
        );
        assert_eq!((t.straddling, t.unlabelled), (1, 3));
        assert!(o.rows.iter().all(|r| r.run == k as u32));
    }
    // The CLI writes the same rows.
    let csv = dir.path().join("ds.csv");
    succeeds(
        Command::new(TIRE)
            .arg("dataset")
            .arg("--recording")
            .arg(&a)
            .arg("--recording")
            .arg(&b)
            .arg("--labels")
            .arg(&labels)
            .arg("--out")
            .arg(&csv),
    );
    let read: Vec<DatasetRow> = dataset::read_csv(&csv).unwrap();
    assert_eq!(read.len(), rows.len());
    for (x, y) in read.iter().zip(&rows) {
        assert_eq!(
            x.features.to_array().map(f32::to_bits),
            y.features.to_array().map(f32::to_bits)
        );
        assert_eq!((x.mu, &x.surface, &x.group), (y.mu, &y.surface, &y.group));
    }
}

fn label_error(text: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.labels.csv");
    std::fs::write(&path, text).unwrap();
    field::read_labels(&path).unwrap_err().to_string()
}

#[test]
fn bad_label_files_stop_with_file_line_and_field() {
    let head = "wheel,start_s,end_s,surface,mu\n";
    for (body, line, needle) in [
        ("FL,0,5,cement,0.75\nXX,5,9,snow,0.2\n", 3, "field `wheel`"),
        ("FL,0,5,cement,abc\n", 2, "field `mu`"),
        ("FL,0,5,cement,1.5\n", 2, "field `mu`"),
        ("FL,5,4,cement,0.7\n", 2, "field `end_s`"),
        ("FL,-1,4,cement,0.7\n", 2, "field `start_s`"),
        ("FL,0,4,,0.7\n", 2, "field `surface`"),
        ("FL,0,4,ce ment,0.7\n", 2, "field `surface`"),
        ("FL,0,4,cement\n", 2, "field `mu`"),
        (
            "FL,0,5,cement,0.7\n# a comment\nFL,4,8,snow,0.2\n",
            4,
            "overlaps line 2",
        ),
    ] {
        let e = label_error(&format!("{head}{body}"));
        assert!(
            e.contains(&format!("bad.labels.csv:{line}:")) && e.contains(needle),
            "{body:?}: {e}"
        );
    }
    let e = label_error("wheel,start_s,surface,mu\nFL,0,cement,0.7\n");
    assert!(
        e.contains("bad.labels.csv:1:") && e.contains("`end_s`"),
        "{e}"
    );
    let e = label_error("wheel,start_s,end_s,surface,mu\n");
    assert!(e.contains("no label rows"), "{e}");
}

#[test]
fn labels_must_name_a_given_recording_or_pair_by_position() {
    let dir = tempfile::tempdir().unwrap();
    let labels = dir.path().join("l.csv");
    std::fs::write(
        &labels,
        "recording,wheel,start_s,end_s,surface,mu\nrun1,FL,0,5,cement,0.7\nrun9,FL,0,5,cement,0.7\n",
    )
    .unwrap();
    let recs = [dir.path().join("run1.mcap"), dir.path().join("run2.mcap")];
    let e = field::assign_labels(&recs, std::slice::from_ref(&labels))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("l.csv:3:") && e.contains("field `recording`") && e.contains("run9"),
        "{e}"
    );
    let plain = dir.path().join("p.csv");
    std::fs::write(
        &plain,
        "wheel,start_s,end_s,surface,mu\nFL,0,5,cement,0.7\n",
    )
    .unwrap();
    let e = field::assign_labels(&recs, std::slice::from_ref(&plain))
        .unwrap_err()
        .to_string();
    assert!(e.contains("p.csv") && e.contains("by position"), "{e}");
    // A missing recording is an error naming it (the reader's, passed on).
    let out = Command::new(TIRE)
        .arg("dataset")
        .arg("--recording")
        .arg(&recs[0])
        .arg("--labels")
        .arg(&plain)
        .arg("--out")
        .arg(dir.path().join("x.csv"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("run1.mcap"), "{stderr}");
    assert!(!dir.path().join("x.csv").exists());
}

#[test]
fn lost_and_faulty_frames_drop_the_revolutions_they_touch() {
    use tire_io::record::RecorderBuilder;
    use tire_io::{Frame, FrameFlags};
    let dir = tempfile::tempdir().unwrap();
    let clean = record(dir.path(), "clean", 31);
    // The same drive with frames 300–302 of FL lost on the link and frame 700 flagged
    // SENSOR_FAULT by the node.
    let faulty = dir.path().join("faulty.mcap");
    let mut rec = RecorderBuilder::new().create(&faulty).unwrap();
    let (mut lost, mut lost_s, mut fault_s) = (0u64, 0.0, 0.0);
    for item in Replay::open(&clean).unwrap() {
        let item = item.unwrap();
        let ReplayItem::Frame(f) = item.item else {
            continue;
        };
        let mut h = f.header;
        if h.wheel == WheelPosition::FRONT_LEFT && (300..=302).contains(&h.sequence) {
            lost += u64::from(h.sample_count);
            lost_s = h.first_sample_time_s();
            continue;
        }
        if h.wheel == WheelPosition::FRONT_LEFT && h.sequence == 700 {
            h.flags = h.flags | FrameFlags::SENSOR_FAULT;
            fault_s = h.first_sample_time_s();
        }
        rec.write_frame(item.log_time_ns, &Frame::new(h, f.samples()).unwrap())
            .unwrap();
    }
    rec.finish().unwrap();
    let labels = "wheel,start_s,end_s,surface,mu\nFL,0,4,cement,0.7\nFR,0,4,cement,0.7\n";
    let path = dir.path().join("l.csv");
    std::fs::write(&path, labels).unwrap();
    let labels = field::read_labels(&path).unwrap();
    let rows = |p: &Path| {
        field::recording_rows(
            p,
            &labels,
            &ChainConfig::default(),
            &field::WheelCalibrations::default(),
            9.5,
            0,
            "g",
        )
        .unwrap()
    };
    let (a, b) = (rows(&clean), rows(&faulty));
    let fl = WheelPosition::FRONT_LEFT;
    let f = b.frames[&fl];
    assert_eq!((f.gaps, f.missing_samples, f.sensor_fault), (1, lost, 1));
    assert_eq!(
        b.frames[&WheelPosition::FRONT_RIGHT],
        a.frames[&WheelPosition::FRONT_RIGHT]
    );
    assert_eq!(
        b.passes[&WheelPosition::FRONT_RIGHT],
        a.passes[&WheelPosition::FRONT_RIGHT]
    );
    // Each event costs FL at least one trusted revolution, and no kept pass begins within one
    // revolution (0.24 s at 30 km/h) after either.
    assert!(b.passes[&fl].untrusted >= a.passes[&fl].untrusted + 2);
    assert!(b.passes[&fl].kept + 2 <= a.passes[&fl].kept);
    for r in b.rows.iter().filter(|r| r.wheel == "FL") {
        for t in [lost_s, fault_s] {
            assert!(
                !(t..t + 0.24).contains(&r.entry_s),
                "pass at {} kept after the event at {t}",
                r.entry_s
            );
        }
    }
}

#[test]
fn rows_against_a_calibration_carry_its_reference_and_an_uncalibrated_wheel_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let mcap = record(dir.path(), "drive_c", 31);
    let labels = dir.path().join("drive_c.labels.csv");
    std::fs::write(&labels, labels_from_truth(&truth(&mcap), "drive_c")).unwrap();
    let model = Model::load(repo().join("models/default.json")).unwrap();
    let nominal = model.reference.unwrap().default_calibration;
    // Two installations: FR's reference is FL's with every level doubled, so a row's
    // reference must come from its own wheel's file.
    let mut fl = nominal.clone();
    fl.wheel = "FL".into();
    let mut fr = nominal.clone();
    fr.wheel = "FR".into();
    for c in &mut fr.calibration.curves {
        c.scale *= 2.0;
    }
    let (fl_path, fr_path) = (dir.path().join("FL.json"), dir.path().join("FR.json"));
    fl.save(&fl_path).unwrap();
    fr.save(&fr_path).unwrap();

    let csv = dir.path().join("ds.csv");
    succeeds(
        Command::new(TIRE)
            .arg("dataset")
            .arg("--recording")
            .arg(&mcap)
            .arg("--labels")
            .arg(&labels)
            .args(["--calibration".as_ref(), fl_path.as_os_str()])
            .args(["--calibration".as_ref(), fr_path.as_os_str()])
            .arg("--out")
            .arg(&csv),
    );
    let rows = dataset::read_csv(&csv).unwrap();
    assert!(rows.iter().any(|r| r.wheel == "FL") && rows.iter().any(|r| r.wheel == "FR"));
    for r in &rows {
        let cal = if r.wheel == "FL" { &fl } else { &fr }.calibration;
        let expected = cal.reference(r.features.speed_mps);
        // The CSV keeps f32 to its shortest round-trip text, so the value comes back exactly.
        assert_eq!(
            r.reference.map(|x| x.map(f32::to_bits)),
            Some(expected.map(f32::to_bits))
        );
        assert_eq!(
            r.net_features().to_array().map(f32::to_bits),
            cal.relative(&r.features).to_array().map(f32::to_bits)
        );
    }

    // Only FL's calibration: FR is labelled, so the command refuses and names it.
    let out = Command::new(TIRE)
        .arg("dataset")
        .arg("--recording")
        .arg(&mcap)
        .arg("--labels")
        .arg(&labels)
        .args(["--calibration".as_ref(), fl_path.as_os_str()])
        .arg("--out")
        .arg(dir.path().join("none.csv"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("wheel FR is labelled but no --calibration is for it"),
        "{stderr}"
    );
}
