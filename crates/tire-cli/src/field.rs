//! Training data from the user's own recordings: `tire dataset --recording RUN.mcap --labels
//! RUN.labels.csv` (docs/field-data.md).
//!
//! A recording's raw frames (`/tire/W/frames`, read with [`tire_io::record::Replay`]) are
//! tracked by the stream tracker inside the daemon's [`tire_io::Decoder`] (they were checked
//! when read, so they need no framing) and pushed sample by sample
//! through [`tire_dsp::FeatureChain`], the chain inside [`tire_nn::Estimator`]. Each pass the
//! chain finds is labelled from the user's label file by wheel and sensor time, and becomes
//! one [`DatasetRow`] of the CSV `tire train` reads.
//!
//! Sensor time is the node's sample counter divided by its sample rate (the frame header's
//! `first_sample` / `sample_rate_hz`): the clock of a frame message's MCAP `publish_time` and
//! of the daemon's `sensor_time_ns`. It does not depend on when the host received the frame.
//!
//! A pass is dropped, and counted, when the chain does not trust its features (gap,
//! saturation, clipping, non-finite input, no speed), when it is slower than the dataset's
//! minimum speed, when no label range holds it, or when it straddles a label boundary.
//! Samples of frames the node flagged [`FrameFlags::SENSOR_FAULT`] are not evidence: the chain
//! sees them as lost samples, so the revolution they touch is dropped too.
//!
//! With [`WheelCalibrations`] (`tire dataset --calibration FILE`), every row also carries its
//! wheel's calibration reference at the pass's V, so `tire train` builds a reference-relative
//! model from the user's own drives (docs/calibration.md); without, rows are absolute.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use tire_dsp::{ChainConfig, FeatureChain};
use tire_io::record::Replay;
use tire_io::track::StreamTracker;
use tire_io::{Continuity, Frame, FrameFlags, WheelPosition};
use tire_nn::{Calibration, CalibrationRecord};

use crate::CliError;
use crate::dataset::{DatasetRow, csv_error, read_text};

/// Value of the `condition` column for rows extracted from a recording.
pub const RECORDED_CONDITION: &str = "recorded";

/// Columns a label file must have, in any order (`recording` is optional).
pub const LABEL_COLUMNS: [&str; 5] = ["wheel", "start_s", "end_s", "surface", "mu"];

/// One labelled stretch of a drive: on `wheel`, from `start_s` to `end_s` sensor time, the
/// tire rolled on `surface` whose friction coefficient is `mu`.
#[derive(Debug, Clone, PartialEq)]
pub struct Label {
    /// Recording the row names (`recording` column: file name or stem), if any.
    pub recording: Option<String>,
    /// Wheel position.
    pub wheel: WheelPosition,
    /// Start of the range, s of sensor time.
    pub start_s: f64,
    /// End of the range, s of sensor time (> `start_s`).
    pub end_s: f64,
    /// Surface name (a class of the trained model).
    pub surface: String,
    /// Friction coefficient, in (0, 1).
    pub mu: f32,
    /// Label file and 1-based line, for messages.
    pub origin: (PathBuf, usize),
}

/// Parses a wheel name as the project writes it: `FL`, `FR`, `RL`, `RR`, or `W4`… for further
/// axles (case-insensitive).
pub fn parse_wheel(text: &str) -> Option<WheelPosition> {
    let t = text.trim().to_ascii_uppercase();
    match t.as_str() {
        "FL" => Some(WheelPosition::FRONT_LEFT),
        "FR" => Some(WheelPosition::FRONT_RIGHT),
        "RL" => Some(WheelPosition::REAR_LEFT),
        "RR" => Some(WheelPosition::REAR_RIGHT),
        _ => t
            .strip_prefix('W')
            .and_then(|n| n.parse::<u8>().ok())
            .filter(|&n| (4..255).contains(&n))
            .map(WheelPosition),
    }
}

/// Reads a label file: a CSV with a header naming [`LABEL_COLUMNS`] (and optionally
/// `recording`), one range per line; blank lines and lines starting with `#` are skipped.
/// Every error names the file, the line and the field. Overlapping ranges on the same
/// recording and wheel are refused: a pass in the overlap would have two labels.
pub fn read_labels(path: &Path) -> Result<Vec<Label>, CliError> {
    let text = read_text(path)?;
    let bad = |line: usize, message: String| csv_error(path, line, message);
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(k, l)| (k + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let (header_line, header) = lines.next().ok_or_else(|| {
        bad(
            1,
            format!(
                "no header: expected the columns {} (and optionally recording)",
                LABEL_COLUMNS.join(",")
            ),
        )
    })?;
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let col = |name: &str| names.iter().position(|n| *n == name);
    let mut idx = [0usize; 5];
    for (i, name) in LABEL_COLUMNS.iter().enumerate() {
        idx[i] = col(name)
            .ok_or_else(|| bad(header_line, format!("header: missing column `{name}`")))?;
    }
    let recording_col = col("recording");
    let mut labels = Vec::new();
    for (lineno, line) in lines {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let field = |c: usize, name: &str| -> Result<&str, CliError> {
            cells
                .get(c)
                .copied()
                .filter(|s| !s.is_empty())
                .ok_or_else(|| bad(lineno, format!("field `{name}`: missing value")))
        };
        let wheel_text = field(idx[0], "wheel")?;
        let wheel = parse_wheel(wheel_text).ok_or_else(|| {
            bad(
                lineno,
                format!("field `wheel`: {wheel_text:?} is not a wheel (FL, FR, RL, RR, W4…)"),
            )
        })?;
        let time = |c: usize, name: &str| -> Result<f64, CliError> {
            let s = field(c, name)?;
            s.parse::<f64>()
                .ok()
                .filter(|t| t.is_finite() && *t >= 0.0)
                .ok_or_else(|| {
                    bad(
                        lineno,
                        format!("field `{name}`: {s:?} is not a time ≥ 0 in seconds"),
                    )
                })
        };
        let start_s = time(idx[1], "start_s")?;
        let end_s = time(idx[2], "end_s")?;
        if end_s <= start_s {
            return Err(bad(
                lineno,
                format!("field `end_s`: {end_s} is not after start_s {start_s}"),
            ));
        }
        let surface = field(idx[3], "surface")?;
        if !surface
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err(bad(
                lineno,
                format!("field `surface`: {surface:?} must be letters, digits, `_` or `-`"),
            ));
        }
        let mu_text = field(idx[4], "mu")?;
        let mu = mu_text
            .parse::<f32>()
            .ok()
            .filter(|m| m.is_finite() && *m > 0.0 && *m < 1.0)
            .ok_or_else(|| {
                bad(
                    lineno,
                    format!(
                        "field `mu`: {mu_text:?} is not a friction coefficient in (0, 1) (the network's output range)"
                    ),
                )
            })?;
        let recording = match recording_col {
            Some(c) => Some(field(c, "recording")?.to_owned()),
            None => None,
        };
        labels.push(Label {
            recording,
            wheel,
            start_s,
            end_s,
            surface: surface.to_owned(),
            mu,
            origin: (path.to_path_buf(), lineno),
        });
    }
    if labels.is_empty() {
        return Err(bad(header_line, "no label rows after the header".into()));
    }
    check_overlaps(&labels)?;
    Ok(labels)
}

fn check_overlaps(labels: &[Label]) -> Result<(), CliError> {
    let mut sorted: Vec<&Label> = labels.iter().collect();
    sorted.sort_by(|a, b| {
        (&a.recording, a.wheel)
            .cmp(&(&b.recording, b.wheel))
            .then(a.start_s.total_cmp(&b.start_s))
    });
    for w in sorted.windows(2) {
        let (a, b) = (w[0], w[1]);
        if a.recording == b.recording && a.wheel == b.wheel && b.start_s < a.end_s {
            return Err(CliError::Csv {
                path: b.origin.0.clone(),
                line: b.origin.1,
                message: format!(
                    "field `start_s`: range {}–{} s on {} overlaps line {} ({}–{} s)",
                    b.start_s, b.end_s, b.wheel, a.origin.1, a.start_s, a.end_s
                ),
            });
        }
    }
    Ok(())
}

/// The group name of a recording: its file stem (`drives/2026-01-12_a.mcap` →
/// `2026-01-12_a`).
pub fn recording_group(path: &Path) -> String {
    path.file_stem().map_or_else(
        || path.display().to_string(),
        |s| s.to_string_lossy().into_owned(),
    )
}

/// Distributes the label files' rows over the recordings.
///
/// A label file with a `recording` column assigns each row to the recording whose file name
/// or stem it names. A file without one needs the pairing by position: as many `--labels` as
/// `--recording`, the k-th file labelling the k-th recording. Returns one label list per
/// recording, in the order given.
pub fn assign_labels(
    recordings: &[PathBuf],
    label_files: &[PathBuf],
) -> Result<Vec<Vec<Label>>, CliError> {
    if recordings.is_empty() {
        return Err(CliError::Usage("give at least one --recording".into()));
    }
    let groups: Vec<String> = recordings.iter().map(|p| recording_group(p)).collect();
    for (i, g) in groups.iter().enumerate() {
        if let Some(j) = groups[..i].iter().position(|h| h == g) {
            return Err(CliError::Usage(format!(
                "recordings {} and {} have the same file stem `{g}`, which names the group; rename one",
                recordings[j].display(),
                recordings[i].display()
            )));
        }
    }
    let mut out: Vec<Vec<Label>> = vec![Vec::new(); recordings.len()];
    for (k, file) in label_files.iter().enumerate() {
        for label in read_labels(file)? {
            let target = match &label.recording {
                Some(name) => recordings
                    .iter()
                    .position(|p| {
                        p.file_name().is_some_and(|f| f.to_string_lossy() == *name)
                            || recording_group(p) == *name
                    })
                    .ok_or_else(|| CliError::Csv {
                        path: label.origin.0.clone(),
                        line: label.origin.1,
                        message: format!(
                            "field `recording`: {name:?} is none of the recordings given ({})",
                            groups.join(", ")
                        ),
                    })?,
                None if label_files.len() == recordings.len() => k,
                None => {
                    return Err(CliError::Csv {
                        path: label.origin.0.clone(),
                        line: 1,
                        message: format!(
                            "header: no `recording` column, so this file must pair with one recording by position, but {} label files were given for {} recordings",
                            label_files.len(),
                            recordings.len()
                        ),
                    });
                }
            };
            out[target].push(label);
        }
    }
    Ok(out)
}

/// The calibrations recorded rows are expressed against, one per wheel.
///
/// Each file applies to the wheel its `wheel` field names; a file whose `wheel` is empty
/// applies to every wheel no other file names. Each wheel's passes are extracted with the
/// rolling circumference its calibration was made with (when the file records one), because
/// V and W, and so the reference they are divided by, depend on it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct WheelCalibrations {
    by_wheel: BTreeMap<WheelPosition, (PathBuf, CalibrationRecord)>,
    any_wheel: Option<(PathBuf, CalibrationRecord)>,
}

impl WheelCalibrations {
    /// Loads calibration files. Two files for one wheel, two files without a wheel, or a
    /// `wheel` field that names no wheel position are errors naming the files.
    pub fn load(paths: &[PathBuf]) -> Result<Self, CliError> {
        let mut out = Self::default();
        for path in paths {
            let record = CalibrationRecord::load(path)?;
            out.insert(path.clone(), record)?;
        }
        Ok(out)
    }

    /// Adds one calibration (`path` labels messages).
    pub fn insert(&mut self, path: PathBuf, record: CalibrationRecord) -> Result<(), CliError> {
        let name = record.wheel.trim();
        let slot = if name.is_empty() {
            &mut self.any_wheel
        } else {
            let wheel = parse_wheel(name).ok_or_else(|| {
                CliError::Usage(format!(
                    "{}: field `wheel` is {name:?}, not a wheel position (FL, FR, RL, RR, W4…)",
                    path.display()
                ))
            })?;
            match self.by_wheel.entry(wheel) {
                std::collections::btree_map::Entry::Vacant(e) => {
                    e.insert((path, record));
                    return Ok(());
                }
                std::collections::btree_map::Entry::Occupied(e) => {
                    return Err(CliError::Usage(format!(
                        "{} and {} are both calibrations of wheel {wheel}",
                        e.get().0.display(),
                        path.display()
                    )));
                }
            }
        };
        if let Some((first, _)) = slot {
            return Err(CliError::Usage(format!(
                "{} and {} both name no wheel: set `wheel` in one of them, or give one",
                first.display(),
                path.display()
            )));
        }
        *slot = Some((path, record));
        Ok(())
    }

    /// True when no calibration was given (rows stay absolute).
    pub fn is_empty(&self) -> bool {
        self.by_wheel.is_empty() && self.any_wheel.is_none()
    }

    /// The calibration of `wheel` and the file it came from.
    pub fn get(&self, wheel: WheelPosition) -> Option<(&Path, &CalibrationRecord)> {
        self.by_wheel
            .get(&wheel)
            .or(self.any_wheel.as_ref())
            .map(|(p, r)| (p.as_path(), r))
    }

    /// `chain` with the rolling circumference `wheel`'s calibration was made with.
    fn chain_for(&self, wheel: WheelPosition, chain: &ChainConfig) -> ChainConfig {
        let mut c = *chain;
        if let Some((_, r)) = self.get(wheel)
            && r.rolling_circumference_m > 0.0
        {
            c.circumference_m = r.rolling_circumference_m;
        }
        c
    }

    fn calibration(&self, wheel: WheelPosition) -> Option<&Calibration> {
        self.get(wheel).map(|(_, r)| &r.calibration)
    }

    fn names(&self) -> String {
        let mut v: Vec<String> = self
            .by_wheel
            .keys()
            .map(|w| w.short_name().to_string())
            .collect();
        if self.any_wheel.is_some() {
            v.push("any wheel".into());
        }
        v.join(", ")
    }
}

/// What happened to the passes of a recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PassCounts {
    /// Passes the chain completed.
    pub passes: u64,
    /// Kept as dataset rows.
    pub kept: u64,
    /// Dropped: the chain did not trust the features (gap, saturation, clipping, non-finite
    /// input, no speed).
    pub untrusted: u64,
    /// Dropped: slower than the minimum speed (measured V).
    pub too_slow: u64,
    /// Dropped: the pass lies outside every label range of its wheel.
    pub unlabelled: u64,
    /// Dropped: the pass straddles a label boundary (partly in a range, partly outside).
    pub straddling: u64,
}

impl std::ops::AddAssign for PassCounts {
    fn add_assign(&mut self, o: Self) {
        self.passes += o.passes;
        self.kept += o.kept;
        self.untrusted += o.untrusted;
        self.too_slow += o.too_slow;
        self.unlabelled += o.unlabelled;
        self.straddling += o.straddling;
    }
}

/// What the stream checks did to a recording's frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FrameCounts {
    /// Frames read.
    pub frames: u64,
    /// Gaps in the sample counter (lost frames or a node FIFO overrun).
    pub gaps: u64,
    /// Samples missing in those gaps.
    pub missing_samples: u64,
    /// Node restarts (the chain started afresh).
    pub restarts: u64,
    /// Frames the stream tracker refused (duplicates, late frames).
    pub refused: u64,
    /// Frames from a second node on a wheel already followed, skipped.
    pub foreign: u64,
    /// Frames flagged SENSOR_FAULT by the node: their samples were treated as lost.
    pub sensor_fault: u64,
}

/// One recording turned into dataset rows.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingRows {
    /// The rows kept, in time order per wheel, wheels in position order.
    pub rows: Vec<DatasetRow>,
    /// Pass counts per wheel.
    pub passes: BTreeMap<WheelPosition, PassCounts>,
    /// Frame counts per wheel.
    pub frames: BTreeMap<WheelPosition, FrameCounts>,
}

impl RecordingRows {
    /// Pass counts over all wheels.
    pub fn total(&self) -> PassCounts {
        let mut t = PassCounts::default();
        for c in self.passes.values() {
            t += *c;
        }
        t
    }
}

/// One wheel's replay state: the daemon's stream handling in miniature.
struct WheelReplay {
    tracker: StreamTracker,
    chain: FeatureChain,
    /// Node id followed on this wheel (the first one seen).
    node_id: Option<u16>,
    /// Sensor time of the chain's sample 0, s.
    origin_s: f64,
    frames: FrameCounts,
    passes: Vec<(f64, tire_dsp::Pass)>,
}

/// Replays `path` and returns the labelled rows of every wheel's trusted passes.
///
/// `run` and `group` fill the `run` and `group` columns; `min_speed_kmh` is the slowest pass
/// kept (the dataset's [`crate::dataset::DatasetConfig::min_speed_kmh`]). Frames at another
/// sample rate than `chain` is configured for stop with an error: every time, period, V and
/// W would be off by the ratio. Errors of the reader come back with the file name.
///
/// With `calibrations` not empty, every labelled wheel must have one (else an error naming
/// the wheel), and its rows carry that calibration's reference.
pub fn recording_rows(
    path: &Path,
    labels: &[Label],
    chain: &ChainConfig,
    calibrations: &WheelCalibrations,
    min_speed_kmh: f64,
    run: u32,
    group: &str,
) -> Result<RecordingRows, CliError> {
    let replay_err = |e: tire_io::record::ReplayError| {
        CliError::Dataset(format!("recording {}: {e}", path.display()))
    };
    let replay = Replay::open(path).map_err(replay_err)?;
    let mut wheels: BTreeMap<WheelPosition, WheelReplay> = BTreeMap::new();
    for item in replay.frames() {
        let (_, frame) = item.map_err(replay_err)?;
        let h = frame.header;
        if (f64::from(h.sample_rate_hz) - f64::from(chain.sample_rate_hz)).abs() > 0.5 {
            return Err(CliError::Dataset(format!(
                "recording {}: wheel {} samples at {} Hz, the chain is configured for {} Hz",
                path.display(),
                h.wheel,
                h.sample_rate_hz,
                chain.sample_rate_hz
            )));
        }
        let w = match wheels.entry(h.wheel) {
            std::collections::btree_map::Entry::Occupied(e) => e.into_mut(),
            std::collections::btree_map::Entry::Vacant(e) => e.insert(WheelReplay {
                tracker: StreamTracker::default(),
                chain: FeatureChain::new(&calibrations.chain_for(h.wheel, chain))
                    .map_err(CliError::Chain)?,
                node_id: None,
                origin_s: 0.0,
                frames: FrameCounts::default(),
                passes: Vec::new(),
            }),
        };
        w.frames.frames += 1;
        if *w.node_id.get_or_insert(h.node_id) != h.node_id {
            w.frames.foreign += 1;
            continue;
        }
        // Checked when read: only the stream's continuity is left to judge.
        match w.tracker.track(&frame.header) {
            Ok(continuity) => w.frame(&frame, continuity),
            Err(_) => w.frames.refused += 1,
        }
    }
    let mut out = RecordingRows {
        rows: Vec::new(),
        passes: BTreeMap::new(),
        frames: BTreeMap::new(),
    };
    for (wheel, w) in wheels {
        let ranges: Vec<&Label> = labels.iter().filter(|l| l.wheel == wheel).collect();
        let calibration = calibrations.calibration(wheel);
        if !calibrations.is_empty() && calibration.is_none() && !ranges.is_empty() {
            return Err(CliError::Usage(format!(
                "{}: wheel {wheel} is labelled but no --calibration is for it (given: {})",
                path.display(),
                calibrations.names()
            )));
        }
        let mut counts = PassCounts::default();
        for (origin_s, p) in &w.passes {
            counts.passes += 1;
            if !p.flags.trusted() {
                counts.untrusted += 1;
                continue;
            }
            if f64::from(p.features.speed_mps) * 3.6 < min_speed_kmh {
                counts.too_slow += 1;
                continue;
            }
            let (t0, t1) = (origin_s + p.patch.entry_s, origin_s + p.patch.exit_s);
            let touching: Vec<&&Label> = ranges
                .iter()
                .filter(|l| l.start_s < t1 && t0 < l.end_s)
                .collect();
            let label = match touching.as_slice() {
                [] => {
                    counts.unlabelled += 1;
                    continue;
                }
                [l] if l.start_s <= t0 && t1 <= l.end_s => *l,
                _ => {
                    counts.straddling += 1;
                    continue;
                }
            };
            counts.kept += 1;
            out.rows.push(DatasetRow {
                run,
                run_seed: 0,
                condition: RECORDED_CONDITION.to_owned(),
                nominal_kmh: f64::NAN,
                surface: label.surface.clone(),
                entry_s: t0,
                exit_s: t1,
                features: p.features,
                mu: label.mu,
                true_speed_mps: f32::NAN,
                true_contact_length_m: f32::NAN,
                true_entry_s: f64::NAN,
                true_exit_s: f64::NAN,
                wheel: wheel.short_name().to_string(),
                group: group.to_owned(),
                reference: calibration.map(|c| c.reference(p.features.speed_mps)),
            });
        }
        out.passes.insert(wheel, counts);
        out.frames.insert(wheel, w.frames);
    }
    Ok(out)
}

impl WheelReplay {
    /// One checked frame: continuity first (as the daemon handles it), then its samples.
    fn frame(&mut self, frame: &Frame, continuity: Continuity) {
        let h = frame.header;
        let fs = f64::from(h.sample_rate_hz.max(1));
        match continuity {
            Continuity::First => self.origin_s = f64::from(h.first_sample) / fs,
            Continuity::InOrder => {}
            Continuity::Gap {
                missing_samples, ..
            } => {
                self.frames.gaps += 1;
                self.frames.missing_samples += u64::from(missing_samples);
                self.chain.gap(u64::from(missing_samples));
            }
            Continuity::Restart => {
                self.frames.restarts += 1;
                self.chain.reset();
                self.origin_s = f64::from(h.first_sample) / fs;
            }
        }
        let samples = frame.samples();
        if h.flags.contains(FrameFlags::SENSOR_FAULT) {
            // The node says these samples are not measurements: the revolution they touch
            // must not become a training row, exactly as if they had been lost.
            self.frames.sensor_fault += 1;
            self.chain.gap(samples.len() as u64);
            return;
        }
        for raw in samples {
            // The one mapping from a wire sample and its frame's flags to what the chain sees
            // (the daemon's too): saturation, clipping and a source fault travel with it.
            if let Some(p) = self.chain.push(raw.chain_sample(h.flags)) {
                self.passes.push((self.origin_s, p));
            }
        }
    }
}

/// The per-recording summary `tire dataset --recording` prints.
pub fn describe_recording(path: &Path, r: &RecordingRows) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{}:", path.display());
    if r.passes.is_empty() {
        let _ = writeln!(s, "  no frames");
    }
    for (wheel, c) in &r.passes {
        let f = r.frames.get(wheel).copied().unwrap_or_default();
        let _ = writeln!(
            s,
            "  {wheel}: {} passes, {} kept; dropped: {} untrusted, {} too slow, {} outside every label, {} straddling a label boundary",
            c.passes, c.kept, c.untrusted, c.too_slow, c.unlabelled, c.straddling
        );
        let _ = writeln!(
            s,
            "      {} frames: {} gaps ({} samples), {} restarts, {} refused, {} from another node, {} flagged SENSOR_FAULT",
            f.frames, f.gaps, f.missing_samples, f.restarts, f.refused, f.foreign, f.sensor_fault
        );
    }
    s
}

/// Labels that name a wheel the recording has no frames for: almost always a typo (FL for
/// FR), so `tire dataset` warns about them.
pub fn labels_without_frames<'a>(labels: &'a [Label], r: &RecordingRows) -> Vec<&'a Label> {
    labels
        .iter()
        .filter(|l| !r.passes.contains_key(&l.wheel))
        .collect()
}

/// Builds the dataset of several recordings: recording k gets `run` k and its file stem as
/// `group`; rows are expressed against `calibrations` as in [`recording_rows`]. Returns the rows and each recording's outcome, in the order given.
pub fn dataset_from_recordings(
    recordings: &[PathBuf],
    label_files: &[PathBuf],
    chain: &ChainConfig,
    calibrations: &WheelCalibrations,
    min_speed_kmh: f64,
) -> Result<(Vec<DatasetRow>, Vec<RecordingRows>), CliError> {
    let labels = assign_labels(recordings, label_files)?;
    let mut rows = Vec::new();
    let mut outcomes = Vec::new();
    for (k, (path, labels)) in recordings.iter().zip(&labels).enumerate() {
        let r = recording_rows(
            path,
            labels,
            chain,
            calibrations,
            min_speed_kmh,
            k as u32,
            &recording_group(path),
        )?;
        rows.extend(r.rows.iter().cloned());
        outcomes.push(r);
    }
    Ok((rows, outcomes))
}
