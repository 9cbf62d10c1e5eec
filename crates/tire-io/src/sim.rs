//! Simulated sensor nodes (feature `sim`): the simulator (tire-sim, which knows nothing of
//! frames) composed with the frame encoder and the paced writer of [`crate::node`]. Every
//! emulator in the workspace — the daemon's `sim` source, `tire sim`, the load-test feeder,
//! the fault tests — takes its samples through [`raw_sample`], and those that stream onto a
//! pseudo-terminal use [`SimulatedNode`]. All data from here are simulated.

use std::io::Write;
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use tire_sim::{SimSample, Simulator};

use crate::encode::EncoderConfig;
use crate::node::{NodeError, NodeStats, Pacing, SensorNode};
use crate::protocol::{Layout, RawSample};
use crate::serial::{Pty, SerialError};

/// The sample as a node puts it on the wire in `layout`: the simulator already produces
/// ADXL372 counts (quantised, clipped); strain is rounded once, from µε, to the layout's
/// resolution (0.5 µε in layout 1, 1 µε in layout 2), and layout 2 keeps only what it
/// carries ([`Layout::quantise`]).
#[inline]
pub fn raw_sample(s: &SimSample, layout: Layout) -> RawSample {
    layout.quantise(RawSample {
        accel_counts: s.accel_counts,
        strain_counts: layout.strain_counts_from_ue(s.strain_ue),
    })
}

/// A simulator's samples as wire samples of one layout.
#[derive(Debug)]
pub struct WireSamples {
    sim: Simulator,
    layout: Layout,
}

impl WireSamples {
    /// The samples of `sim` in `layout`.
    pub fn new(sim: Simulator, layout: Layout) -> Self {
        Self { sim, layout }
    }
}

impl Iterator for WireSamples {
    type Item = RawSample;

    #[inline]
    fn next(&mut self) -> Option<RawSample> {
        self.sim.next().map(|s| raw_sample(&s, self.layout))
    }
}

/// A [`SensorNode`] writing the frames of simulated wheels to `out`: one stream per
/// `(config, simulator)`, each in its encoder's layout, interleaved as behind one dongle.
pub fn sensor_node<W: Write>(
    out: W,
    pacing: Pacing,
    wheels: impl IntoIterator<Item = (EncoderConfig, Simulator)>,
) -> Result<SensorNode<W, WireSamples>, NodeError> {
    let mut node = SensorNode::new(out, pacing);
    for (config, sim) in wheels {
        let samples = WireSamples::new(sim, config.layout);
        node = node.stream(config, samples)?;
    }
    Ok(node)
}

/// A simulated node on a pseudo-terminal: readers open [`SimulatedNode::path`] exactly as
/// they open a BLE dongle or UART bridge, so everything from the tty onward is the
/// production path.
pub struct SimulatedNode {
    pty: Pty,
}

impl SimulatedNode {
    /// Creates the pseudo-terminal. A frame that cannot be written within `write_timeout`
    /// (nobody drains the slave) is dropped and counted, as a node's radio would drop it.
    pub fn create(write_timeout: Duration) -> Result<Self, SerialError> {
        Ok(Self {
            pty: Pty::create(write_timeout)?,
        })
    }

    /// Path of the device readers open.
    pub fn path(&self) -> &Path {
        self.pty.path()
    }

    /// Streams the simulated wheels until they end or `stop` becomes true. Can be called
    /// again (a further run: new encoders, so the reader sees the node restart).
    pub fn run(
        &mut self,
        pacing: Pacing,
        wheels: impl IntoIterator<Item = (EncoderConfig, Simulator)>,
        stop: Option<&AtomicBool>,
    ) -> Result<NodeStats, NodeError> {
        sensor_node(&mut self.pty.master, pacing, wheels)?.run(stop)
    }

    /// Waits until readers have taken every byte written (or `timeout` passes); returns
    /// whether they did. Dropping the node hangs the pty up and discards unread bytes.
    pub fn drain(&self, timeout: Duration) -> bool {
        self.pty.drain(timeout)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Decoder;
    use tire_sim::Scenario;

    #[test]
    fn sim_samples_keep_their_counts_and_strain_to_the_layouts_resolution() {
        let mut scenario = Scenario::paper_constant(30.0, 1);
        scenario.duration_s = 0.05;
        for s in Simulator::new(&scenario).unwrap() {
            let r = raw_sample(&s, Layout::Full);
            assert_eq!(r.accel_counts, s.accel_counts);
            assert!((r.strain_ue() - s.strain_ue).abs() <= 0.25 + 1e-3);
            assert_eq!(r.accel_saturated(), s.saturated);
            // Layout 2: the radial count unchanged, strain to the nearest µε, no x or y.
            let c = raw_sample(&s, Layout::Compact);
            assert_eq!(c.accel_counts, [0, 0, s.accel_counts[2]]);
            assert!((c.strain_ue() - s.strain_ue).abs() <= 0.5 + 1e-3);
            assert_eq!(c.strain_counts % 2, 0);
        }
    }

    #[test]
    fn a_simulated_node_frames_every_sample_of_the_simulator() {
        let mut scenario = Scenario::paper_constant(30.0, 2);
        scenario.duration_s = 0.1;
        let expected: Vec<RawSample> = Simulator::new(&scenario)
            .unwrap()
            .map(|s| raw_sample(&s, Layout::Compact))
            .collect();
        let mut wire = Vec::new();
        let config = EncoderConfig::full_frames(Layout::Compact);
        let stats = sensor_node(
            &mut wire,
            Pacing::Unpaced,
            [(config, Simulator::new(&scenario).unwrap())],
        )
        .unwrap()
        .run(None)
        .unwrap();
        assert_eq!(stats.samples, expected.len() as u64);
        let mut decoder = Decoder::default();
        let got: Vec<RawSample> = decoder
            .feed(&wire)
            .flat_map(|d| d.unwrap().frame.samples().to_vec())
            .collect();
        assert_eq!(got, expected);
    }
}
