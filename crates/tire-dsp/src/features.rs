//! The five per-revolution features of docs/method.md §3, in the order the network expects.

use crate::history::History;

/// Number of features in a [`FeatureVector`].
pub const FEATURE_COUNT: usize = 5;

/// Feature names, in network input order (docs/method.md §3).
pub const FEATURE_NAMES: [&str; FEATURE_COUNT] = ["V", "eps_peak", "W", "A_pp", "sigma"];

/// Units of each feature, in network input order. The contact length `W` is carried in
/// metres in code (SI); the paper quotes it in mm.
pub const FEATURE_UNITS: [&str; FEATURE_COUNT] = ["m/s", "µε", "m", "m/s²", "m/s²"];

/// One feature vector per contact-patch pass (one per tire revolution).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FeatureVector {
    /// `V`: vehicle speed, m/s (rolling circumference / revolution period, or external).
    pub speed_mps: f32,
    /// `eps_peak`: largest absolute strain during the pass, µε, reported positive.
    pub strain_peak_ue: f32,
    /// `W`: contact-patch length along the rolling direction, (t_exit − t_entry) × V, m.
    pub contact_length_m: f32,
    /// `A_pp`: peak-to-peak of the smoothed radial acceleration over the pass window, m/s².
    pub accel_pp_mps2: f32,
    /// `sigma`: standard deviation of (raw − smoothed) radial acceleration over the pass
    /// window, m/s².
    pub sigma_mps2: f32,
}

impl FeatureVector {
    /// The features as an array in network input order ([`FEATURE_NAMES`]).
    #[inline]
    pub const fn to_array(&self) -> [f32; FEATURE_COUNT] {
        [
            self.speed_mps,
            self.strain_peak_ue,
            self.contact_length_m,
            self.accel_pp_mps2,
            self.sigma_mps2,
        ]
    }

    /// Builds a vector from an array in network input order ([`FEATURE_NAMES`]).
    #[inline]
    pub const fn from_array(a: [f32; FEATURE_COUNT]) -> Self {
        Self {
            speed_mps: a[0],
            strain_peak_ue: a[1],
            contact_length_m: a[2],
            accel_pp_mps2: a[3],
            sigma_mps2: a[4],
        }
    }

    /// True when every feature is a finite number.
    #[inline]
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|x| x.is_finite())
    }
}

/// Computes a [`FeatureVector`] over a pass window of a [`History`].
///
/// The **pass window** is the patch plus one patch length on either side:
/// `[entry − (exit − entry), exit + (exit − entry)]`, in samples. It holds both edge pulses
/// and a stretch of off-patch signal of the same length, so `A_pp` spans the leading-edge
/// peak to the in-patch minimum and `sigma` sees the tread vibration around the patch.
///
/// - `V`: the given speed (external, or circumference / period), m/s; 0 when unknown.
/// - `eps_peak`: max |strain| over the window, µε.
/// - `W`: (t_exit − t_entry) × V, m.
/// - `A_pp`: max − min of the smoothed radial acceleration over the window, m/s².
/// - `sigma`: population standard deviation (divide by n) of raw − smoothed radial
///   acceleration over the window, m/s² (two-pass in `f64`).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FeatureExtractor;

/// Condition bits seen inside a pass window.
pub(crate) struct WindowBits(pub u8);

impl FeatureExtractor {
    /// Features of the pass `[window_start, window_end)` with edge times `entry_s`/`exit_s`.
    /// Indices outside the history are skipped (the caller flags an incomplete window).
    pub fn extract<const H: usize>(
        &self,
        hist: &History<H>,
        window_start: u64,
        window_end: u64,
        duration_s: f64,
        speed_mps: Option<f32>,
    ) -> FeatureVector {
        self.extract_with_bits(hist, window_start, window_end, duration_s, speed_mps)
            .0
    }

    pub(crate) fn extract_with_bits<const H: usize>(
        &self,
        hist: &History<H>,
        window_start: u64,
        window_end: u64,
        duration_s: f64,
        speed_mps: Option<f32>,
    ) -> (FeatureVector, WindowBits) {
        let a = window_start.max(hist.first());
        let b = window_end.min(hist.end());
        let mut bits = 0u8;
        let mut max_y = f32::NEG_INFINITY;
        let mut min_y = f32::INFINITY;
        let mut eps = 0.0f32;
        let mut sum = 0.0f64;
        let mut n = 0u64;
        for i in a..b {
            let y = hist.smooth(i);
            max_y = max_y.max(y);
            min_y = min_y.min(y);
            eps = eps.max(hist.strain(i).abs());
            sum += (hist.raw(i) - y) as f64;
            bits |= hist.bits(i);
            n += 1;
        }
        let mut var = 0.0f64;
        if n > 0 {
            let mean = sum / n as f64;
            for i in a..b {
                let d = (hist.raw(i) - hist.smooth(i)) as f64 - mean;
                var += d * d;
            }
            var /= n as f64;
        }
        let v = speed_mps.unwrap_or(0.0);
        let fv = FeatureVector {
            speed_mps: v,
            strain_peak_ue: eps,
            contact_length_m: (duration_s * v as f64) as f32,
            accel_pp_mps2: if n > 0 { max_y - min_y } else { 0.0 },
            sigma_mps2: libm::sqrt(var) as f32,
        };
        (fv, WindowBits(bits))
    }
}
