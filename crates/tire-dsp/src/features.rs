//! The five per-revolution features of SPEC §3, in the order the network expects.

/// Number of features in a [`FeatureVector`].
pub const FEATURE_COUNT: usize = 5;

/// Feature names, in network input order (SPEC §3).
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
