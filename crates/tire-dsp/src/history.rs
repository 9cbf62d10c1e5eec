//! Fixed-size history of the aligned raw, smoothed and strain streams.
//!
//! Edge refinement and the pass-window features look back over one pass window (the patch plus
//! one patch length either side), so the chain keeps the last [`HISTORY_SAMPLES`] aligned
//! samples in rings indexed by the absolute sample index. Raw values are stored already delayed
//! by the smoothing lag so that index `i` holds raw, smoothed and strain of the same instant.

/// Length of the history rings, samples (power of two). At 8 kHz this is 1.02 s: enough for
/// a pass window of three patch lengths of up to ~0.25 s each (a 0.25 m snow patch at 5 km/h
/// lasts 0.18 s).
pub const HISTORY_SAMPLES: usize = 8192;

/// Per-sample condition bits stored next to the values.
pub(crate) mod sample_bits {
    /// The source marked the sample saturated.
    pub const SATURATED: u8 = 1;
    /// The raw value reached the configured clip level.
    pub const CLIPPED: u8 = 2;
    /// A non-finite input was replaced by the previous finite value.
    pub const NON_FINITE: u8 = 4;
    /// The source does not stand behind the sample (sensor fault, samples dropped).
    pub const SOURCE_FAULT: u8 = 8;
}

/// Aligned rings of raw radial acceleration, smoothed radial acceleration, strain and
/// per-sample condition bits.
#[derive(Debug, Clone)]
pub struct History<const H: usize = HISTORY_SAMPLES> {
    raw: [f32; H],
    smooth: [f32; H],
    strain: [f32; H],
    bits: [u8; H],
    /// First index written since construction or the last discontinuity.
    valid_from: u64,
    /// One past the newest index written.
    end: u64,
}

impl<const H: usize> Default for History<H> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const H: usize> History<H> {
    const MASK: usize = {
        assert!(H.is_power_of_two(), "history length must be a power of two");
        H - 1
    };

    /// Empty history.
    pub fn new() -> Self {
        Self {
            raw: [0.0; H],
            smooth: [0.0; H],
            strain: [0.0; H],
            bits: [0; H],
            valid_from: 0,
            end: 0,
        }
    }

    /// Capacity, samples.
    pub const fn capacity(&self) -> usize {
        H
    }

    /// Records the aligned values of sample `index`. Indices must increase; a jump (gap) marks
    /// everything before it as unavailable.
    #[inline]
    pub(crate) fn write(&mut self, index: u64, raw: f32, smooth: f32, strain: f32, bits: u8) {
        if index != self.end {
            self.valid_from = index;
        }
        let i = (index as usize) & Self::MASK;
        self.raw[i] = raw;
        self.smooth[i] = smooth;
        self.strain[i] = strain;
        self.bits[i] = bits;
        self.end = index + 1;
    }

    /// Records sample `index` with no condition bits (not saturated, clipped or replaced),
    /// for driving [`EdgeDetector`](crate::EdgeDetector) and
    /// [`FeatureExtractor`](crate::FeatureExtractor) on their own, e.g. in the per-stage
    /// benchmarks (`benches/stages.rs`). Indices must increase; a jump marks everything before
    /// it as unavailable. [`FeatureChain`](crate::FeatureChain) fills its history itself.
    #[inline]
    pub fn record(&mut self, index: u64, raw_mps2: f32, smooth_mps2: f32, strain_ue: f32) {
        self.write(index, raw_mps2, smooth_mps2, strain_ue, 0);
    }

    /// Forgets everything (time keeps running).
    pub(crate) fn clear(&mut self) {
        self.valid_from = self.end;
    }

    /// Oldest index still held and contiguous with the newest.
    #[inline]
    pub fn first(&self) -> u64 {
        self.valid_from.max(self.end.saturating_sub(H as u64))
    }

    /// One past the newest index held.
    #[inline]
    pub fn end(&self) -> u64 {
        self.end
    }

    /// True when every index in `[a, b)` is held.
    #[inline]
    pub fn holds(&self, a: u64, b: u64) -> bool {
        a >= self.first() && b <= self.end && a <= b
    }

    /// Raw (delayed, aligned) radial acceleration at `index`, m/s². Caller checks [`holds`].
    ///
    /// [`holds`]: Self::holds
    #[inline]
    pub fn raw(&self, index: u64) -> f32 {
        self.raw[(index as usize) & Self::MASK]
    }

    /// Smoothed radial acceleration at `index`, m/s².
    #[inline]
    pub fn smooth(&self, index: u64) -> f32 {
        self.smooth[(index as usize) & Self::MASK]
    }

    /// Strain at `index`, µε.
    #[inline]
    pub fn strain(&self, index: u64) -> f32 {
        self.strain[(index as usize) & Self::MASK]
    }

    #[inline]
    pub(crate) fn bits(&self, index: u64) -> u8 {
        self.bits[(index as usize) & Self::MASK]
    }

    /// Raw value at `index` after a 3-point median: removes single-sample spikes but leaves
    /// every monotone stretch (an edge) exactly as it was.
    #[inline]
    pub fn raw_despiked(&self, index: u64) -> f32 {
        let (a, b, c) = (self.raw(index - 1), self.raw(index), self.raw(index + 1));
        a.max(b).min(a.min(b).max(c))
    }
}
