//! `tire sim`: the sensor emulator. It composes the simulator (tire-sim, which knows nothing
//! of frames) with the frame encoder (tire-io): each wheel's simulated samples become
//! [`RawSample`](tire_io::RawSample)s, are framed like a node would frame them, and go to an MCAP file
//! (`--out`), a new pseudo-terminal (`--pty`) or an existing serial device (`--tty`).
//!
//! All data are simulated. Four wheels share one road: the rear wheels run one wheelbase
//! behind the front ones (`tire_sim::Scenario::for_wheel`), so they meet a surface change
//! later, as on a car; each wheel has its own seed (nuisance draw, phase, noise).

use std::collections::BTreeMap;
use std::error::Error;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use clap::Args;
use tire_dsp::ChainConfig;
use tire_io::node::{Interleaver, NodeStats, Pacing};
use tire_io::record::{RecordError, RecorderBuilder};
use tire_io::records::{EstimateRecord, FeatureRecord, RecordedEstimate};
use tire_io::serial::open_writer;
use tire_io::sim::{SimulatedNode, WireSamples, sensor_node};
use tire_io::{EncoderConfig, Layout, WheelPosition};
use tire_nn::{Estimator, FrictionEstimate};
use tire_sim::{
    BrakeStart, Road, RoadSegment, Scenario, Simulator, SpeedProfile, SurfaceKind, kmh_to_mps,
};

/// Write timeout of pty/tty output: a frame that cannot be written within it is dropped
/// (counted), as a node's radio would drop it, instead of stalling the emulator.
const WRITE_TIMEOUT: Duration = Duration::from_millis(50);

/// Options of `tire sim`.
#[derive(Debug, Args)]
pub struct SimArgs {
    /// Write the frames of every wheel to this MCAP file (as fast as possible).
    #[arg(long, value_name = "FILE.mcap", group = "sink")]
    pub out: Option<PathBuf>,
    /// Create a pseudo-terminal, print its device path on stdout, and stream frames into it
    /// in real time like a sensor node (all wheels interleaved on one line).
    #[arg(long, group = "sink")]
    pub pty: bool,
    /// Stream frames in real time to an existing serial device.
    #[arg(long, value_name = "PATH", group = "sink")]
    pub tty: Option<PathBuf>,
    /// Baud rate for --tty (one wheel at 8 kHz needs about 705 kbit/s in layout 1, 264 kbit/s
    /// in layout 2).
    #[arg(long, default_value_t = 921_600)]
    pub baud: u32,
    /// With --pty/--tty: write as fast as the device accepts instead of in real time.
    #[arg(long)]
    pub unpaced: bool,
    /// Vehicle speed, km/h (the initial speed when braking).
    #[arg(long, default_value_t = 30.0)]
    pub speed_kmh: f64,
    /// Brake at μ·g from --speed-kmh, starting --brake-at-m along the road.
    #[arg(long)]
    pub braking: bool,
    /// Road position where braking starts, m: each wheel brakes when it gets there, so the
    /// rear wheels meet the surfaces at the front wheels' speed (paper: 3.2 m before the
    /// snow).
    #[arg(long, default_value_t = tire_sim::PAPER_SNOW_START_M - 3.2)]
    pub brake_at_m: f64,
    /// Road layout: `paper` (cement, 5 m of fresh snow from 10 m, cement) or segments
    /// `SURFACE@START_M,…`, e.g. `cement@0,ice@20,cement@30`. Surfaces: cement, fresh_snow,
    /// wet_asphalt, compacted_snow, ice.
    #[arg(long, default_value = "paper")]
    pub road: String,
    /// Seed of the run (wheel k uses seed + k).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Duration, s (default: long enough to cross the paper's site and 6 m beyond; braking:
    /// until standstill or 30 s).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Number of wheels: 1 = FL, 2 = FL FR, 3 = FL FR RL, 4 = all.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=4))]
    pub wheels: u8,
    /// Sample rate, Hz.
    #[arg(long, default_value_t = 8000)]
    pub sample_rate_hz: u16,
    /// Node id of the front-left node; wheel k gets node id + k.
    #[arg(long, default_value_t = 1)]
    pub node_id: u16,
    /// Frame layout (docs/protocol.md): `1` = x/y/z + strain as i16, up to 27 samples per
    /// frame (research recordings); `2` = radial + strain packed in 12 bits, up to 74 samples
    /// (a quarter of layout 1's airtime, so four wheels fit one LE 2M radio). One value for
    /// every wheel, or one per wheel, comma-separated (`1,2,2,2`).
    #[arg(long, default_value = "1")]
    pub layout: String,
    /// Samples per frame (default: as many as fill a BLE notification, 27 in layout 1, 74 in
    /// layout 2).
    #[arg(long)]
    pub samples_per_frame: Option<u8>,
    /// Nominal tire and sensor (no nuisance draw).
    #[arg(long)]
    pub nominal: bool,
    /// With --out: model file for the feature and estimate channels, which the recording
    /// gets by running each wheel's decoded samples through the estimator (tire-nn).
    /// Default: the built-in model (the committed models/default.json).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// With --out: record only the raw frames (no features, no estimates, no model needed).
    #[arg(long)]
    pub frames_only: bool,
}

/// The JSON records of one estimate. The stream's sample counter starts at 0 with the
/// estimator, so the patch entry on the estimator's clock is the one on the stream's.
pub fn estimate_records(
    wheel: WheelPosition,
    node_id: u16,
    e: &FrictionEstimate,
) -> (FeatureRecord, EstimateRecord) {
    RecordedEstimate {
        wheel,
        node_id,
        entry_s: e.patch.entry_s,
        features: &e.features,
        mu: e.mu,
        confidence: e.confidence,
        flags: u32::from(e.flags.bits()),
        flag_names: e
            .flags
            .iter_names()
            .map(|(name, _)| name.to_owned())
            .collect(),
    }
    .records()
}

/// Parses `--layout`: one layout for every wheel, or one per wheel.
pub fn parse_layouts(text: &str, wheels: u8) -> Result<Vec<Layout>, Box<dyn Error>> {
    let parsed = text
        .split(',')
        .map(|part| {
            part.trim()
                .parse::<u8>()
                .ok()
                .and_then(Layout::from_data_id)
                .ok_or_else(|| format!("--layout {text:?}: {part:?} is not a layout (1 or 2)"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    match parsed.len() {
        1 => Ok(vec![parsed[0]; usize::from(wheels)]),
        n if n == usize::from(wheels) => Ok(parsed),
        n => Err(format!(
            "--layout {text:?}: {n} layouts for {wheels} wheel(s); give one or one per wheel"
        )
        .into()),
    }
}

fn surface_named(name: &str) -> Option<SurfaceKind> {
    SurfaceKind::ALL.into_iter().find(|k| k.name() == name)
}

/// Parses `--road`.
pub fn parse_road(text: &str) -> Result<Road, Box<dyn Error>> {
    if text == "paper" {
        return Ok(Road::paper_site());
    }
    let mut segments = Vec::new();
    for part in text.split(',') {
        let (name, start) = part
            .split_once('@')
            .ok_or_else(|| format!("--road {text:?}: segment {part:?} is not SURFACE@START_M"))?;
        let surface = surface_named(name.trim()).ok_or_else(|| {
            format!("--road {text:?}: unknown surface {name:?} (cement, fresh_snow, wet_asphalt, compacted_snow, ice)")
        })?;
        let start_m: f64 = start
            .trim()
            .parse()
            .map_err(|e| format!("--road {text:?}: start of {part:?}: {e}"))?;
        segments.push(RoadSegment { start_m, surface });
    }
    Ok(Road::new(segments).map_err(|e| format!("--road {text:?}: {e}"))?)
}

/// The scenario of wheel `k` (0 FL, 1 FR, 2 RL, 3 RR).
pub fn wheel_scenario(a: &SimArgs, k: u8) -> Result<Scenario, Box<dyn Error>> {
    let road = parse_road(&a.road)?;
    let seed = a.seed.wrapping_add(u64::from(k));
    let mut s = if a.braking {
        let mut s = Scenario::paper_braking(a.speed_kmh, seed);
        s.road = road;
        s
    } else {
        let mut s = Scenario::paper_constant(a.speed_kmh, seed);
        s.road = road;
        s
    };
    if a.braking {
        s.speed = SpeedProfile::Braking {
            initial_mps: kmh_to_mps(a.speed_kmh),
            start: BrakeStart::AtPosition {
                position_m: a.brake_at_m,
            },
            ramp_s: 0.0,
        };
    }
    s.sample_rate_hz = f64::from(a.sample_rate_hz);
    // Rear wheels one wheelbase behind, braking where the front wheels brake. A duration
    // given on the command line holds for every wheel.
    s = s.for_wheel(k);
    if let Some(d) = a.duration_s {
        s.duration_s = d;
    }
    if a.nominal {
        s = s.without_nuisance();
    }
    Ok(s)
}

/// One wheel's stream: encoder identity, its simulator, and the scenario behind it.
type WheelStream = (EncoderConfig, Simulator, Scenario);

fn streams(a: &SimArgs) -> Result<Vec<WheelStream>, Box<dyn Error>> {
    let layouts = parse_layouts(&a.layout, a.wheels)?;
    (0..a.wheels)
        .map(|k| {
            let scenario = wheel_scenario(a, k)?;
            let sim = Simulator::new(&scenario)
                .map_err(|e| format!("simulator, wheel {}: {e}", WheelPosition(k)))?;
            let layout = layouts[usize::from(k)];
            let config = EncoderConfig {
                node_id: a.node_id.wrapping_add(u16::from(k)),
                wheel: WheelPosition(k),
                sample_rate_hz: a.sample_rate_hz,
                samples_per_frame: a.samples_per_frame.unwrap_or(layout.max_samples() as u8),
                layout,
            };
            Ok((config, sim, scenario))
        })
        .collect()
}

fn record(a: &SimArgs, path: &PathBuf) -> Result<(), Box<dyn Error>> {
    let t0 = Instant::now();
    let mut frames = Interleaver::new();
    let mut rec = RecorderBuilder::new().create(path)?;
    let mut meta = BTreeMap::new();
    meta.insert(
        "note".to_string(),
        "simulated data (tire-sim); no real sensor".to_string(),
    );
    meta.insert(
        "command".to_string(),
        std::env::args().collect::<Vec<_>>().join(" "),
    );
    for (config, sim, scenario) in streams(a)? {
        meta.insert(
            format!("scenario_{}", config.wheel.short_name()),
            serde_json::to_string(&scenario)?,
        );
        frames = frames.stream(config, WireSamples::new(sim, config.layout))?;
    }
    rec.write_metadata("tire_sim", meta)?;
    let mut estimators = if a.frames_only {
        Vec::new()
    } else {
        let model = tire_cli::load_model(a.model.as_deref())
            .map_err(|e| format!("{e} (use --frames-only to record without a model)"))?;
        let config = ChainConfig {
            sample_rate_hz: f32::from(a.sample_rate_hz),
            ..ChainConfig::default()
        };
        (0..a.wheels)
            .map(|_| Estimator::new(model.network, &config))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| format!("signal chain configuration: {e}"))?
    };
    let mut samples = 0u64;
    let mut estimates = 0u64;
    for f in frames {
        // Log time: when the frame's last sample is acquired, on the run's clock.
        let frame = f.wire.frame();
        rec.write_frame(f.due.as_nanos() as u64, frame)?;
        samples += frame.samples().len() as u64;
        let Some(estimator) = estimators.get_mut(f.stream) else {
            continue;
        };
        for sample in frame.chain_samples() {
            if let Some(e) = estimator.push(sample) {
                let (features, estimate) =
                    estimate_records(frame.header.wheel, frame.header.node_id, &e);
                // Log time: when the estimate became available; the records carry the
                // pass's patch entry.
                let t_ns = (e.time_s * 1e9) as u64;
                // A non-finite record is refused and counted by the recorder; keep going.
                for written in [
                    rec.write_features(t_ns, &features),
                    rec.write_estimate(t_ns, &estimate),
                ] {
                    match written {
                        Ok(()) | Err(RecordError::NonFinite { .. }) => {}
                        Err(e) => return Err(e.into()),
                    }
                }
                estimates += 1;
            }
        }
    }
    let stats = rec.finish()?;
    eprintln!(
        "wrote {} frames ({samples} samples, {} wheel(s)) and {estimates} estimates ({} refused as non-finite), simulated, to {} in {:.2} s",
        stats.frames,
        a.wheels,
        stats.rejected_non_finite,
        path.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

fn pacing(a: &SimArgs) -> Pacing {
    if a.unpaced {
        Pacing::Unpaced
    } else {
        Pacing::RealTime
    }
}

fn wheels(a: &SimArgs) -> Result<Vec<(EncoderConfig, Simulator)>, Box<dyn Error>> {
    Ok(streams(a)?
        .into_iter()
        .map(|(config, sim, _)| (config, sim))
        .collect())
}

fn report(stats: &NodeStats, t0: Instant) {
    eprintln!(
        "sent {} frames ({} bytes, {} samples; {} dropped because the reader was not draining) in {:.2} s (simulated data)",
        stats.frames_written,
        stats.bytes_written,
        stats.samples,
        stats.frames_dropped,
        t0.elapsed().as_secs_f64()
    );
}

/// Runs `tire sim`.
pub fn run(a: SimArgs) -> Result<(), Box<dyn Error>> {
    if let Some(path) = &a.out {
        return record(&a, path);
    }
    let t0 = Instant::now();
    if let Some(path) = &a.tty {
        let port = open_writer(path, a.baud, WRITE_TIMEOUT)?;
        let stats = sensor_node(port, pacing(&a), wheels(&a)?)?.run(None)?;
        report(&stats, t0);
        return Ok(());
    }
    if a.pty {
        let mut node = SimulatedNode::create(WRITE_TIMEOUT)?;
        // The path is the only thing on stdout, so scripts can read it.
        println!("{}", node.path().display());
        use std::io::Write as _;
        std::io::stdout().flush()?;
        let stats = node.run(pacing(&a), wheels(&a)?, None)?;
        // Closing the pty discards what the reader has not read yet; give it a moment.
        if !node.drain(Duration::from_secs(2)) {
            eprintln!("warning: the reader did not take the last bytes within 2 s");
        }
        report(&stats, t0);
        return Ok(());
    }
    Err("tire sim needs one of --out FILE.mcap, --pty, --tty PATH".into())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        sim: SimArgs,
    }

    fn args(extra: &[&str]) -> SimArgs {
        let mut v = vec!["tire-sim"];
        v.extend_from_slice(extra);
        Cli::parse_from(v).sim
    }

    #[test]
    fn layouts_parse_per_wheel_and_bad_ones_name_the_problem() {
        assert_eq!(parse_layouts("2", 4).unwrap(), vec![Layout::Compact; 4]);
        assert_eq!(
            parse_layouts("1,2", 2).unwrap(),
            vec![Layout::Full, Layout::Compact]
        );
        let e = parse_layouts("3", 1).unwrap_err().to_string();
        assert!(e.contains("\"3\" is not a layout"), "{e}");
        let e = parse_layouts("1,2", 3).unwrap_err().to_string();
        assert!(e.contains("2 layouts for 3 wheel(s)"), "{e}");
    }

    #[test]
    fn road_layouts_parse_and_bad_ones_name_the_problem() {
        let r = parse_road("cement@0,ice@20,cement@30").unwrap();
        assert_eq!(r.segments().len(), 3);
        assert_eq!(r.surface_at(25.0), SurfaceKind::Ice);
        let e = parse_road("cement@0,lava@3").unwrap_err().to_string();
        assert!(e.contains("lava"), "{e}");
        assert!(parse_road("cement@5,ice@1").is_err());
    }

    #[test]
    fn rear_wheels_start_one_wheelbase_behind() {
        let a = args(&["--wheels", "4", "--braking"]);
        let front = wheel_scenario(&a, 0).unwrap();
        let rear = wheel_scenario(&a, 3).unwrap();
        let wb = front.vehicle.wheelbase_m;
        assert_eq!(rear.start_position_m, front.start_position_m - wb);
        assert_ne!(front.seed, rear.seed);
    }
}
