//! The confidence model: the training distribution per surface class, and the distance and
//! margin scores a prediction's confidence is made of.

use core::fmt;

use super::{INPUTS, MAX_CLASSES, MIN_SPREAD};

/// One surface class of the training set, as the confidence model sees it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SurfaceClass {
    /// Mean μ label of the class (e.g. 0.75 for dry cement).
    pub mu: f32,
    /// Mean of each normalised feature over the class's training vectors.
    pub centroid: [f32; INPUTS],
    /// Standard deviation of each normalised feature over the class (≥ [`MIN_SPREAD`]).
    pub spread: [f32; INPUTS],
}

/// Why a [`ConfidenceModel`] could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConfidenceError {
    /// No class was given, or more than [`MAX_CLASSES`].
    ClassCount {
        /// Number of classes given.
        found: usize,
    },
    /// A class has a non-finite number, a μ outside (0, 1) or a spread below [`MIN_SPREAD`].
    BadClass {
        /// Index of the offending class.
        index: usize,
    },
    /// Two classes have the same μ, so there is no decision boundary between them.
    DuplicateMu {
        /// Index of the second class with that μ.
        index: usize,
    },
    /// The free distance is not a finite positive number.
    FreeDistance,
}

impl fmt::Display for ConfidenceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::ClassCount { found } => {
                write!(f, "{found} surface classes given, need 1..={MAX_CLASSES}")
            }
            Self::BadClass { index } => write!(
                f,
                "surface class {index} has a non-finite value, μ outside (0, 1) or a spread below {MIN_SPREAD}"
            ),
            Self::DuplicateMu { index } => {
                write!(f, "surface class {index} repeats the μ of another class")
            }
            Self::FreeDistance => write!(f, "free distance must be finite and > 0"),
        }
    }
}

impl core::error::Error for ConfidenceError {}

/// The training distribution, summarised per surface class, from which the confidence of a
/// prediction is derived (see [`Network::predict`](super::Network::predict)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConfidenceModel {
    /// Classes sorted by ascending μ; only the first `len` are meaningful.
    classes: [SurfaceClass; MAX_CLASSES],
    len: usize,
    free_distance: f32,
}

impl ConfidenceModel {
    /// Builds the model from 1..=[`MAX_CLASSES`] classes (any order; kept sorted by μ).
    pub fn new(classes: &[SurfaceClass], free_distance: f32) -> Result<Self, ConfidenceError> {
        if classes.is_empty() || classes.len() > MAX_CLASSES {
            return Err(ConfidenceError::ClassCount {
                found: classes.len(),
            });
        }
        if !(free_distance.is_finite() && free_distance > 0.0) {
            return Err(ConfidenceError::FreeDistance);
        }
        for (index, c) in classes.iter().enumerate() {
            let ok = c.mu.is_finite()
                && c.mu > 0.0
                && c.mu < 1.0
                && c.centroid.iter().all(|v| v.is_finite())
                && c.spread.iter().all(|s| s.is_finite() && *s >= MIN_SPREAD);
            if !ok {
                return Err(ConfidenceError::BadClass { index });
            }
            if classes[..index].iter().any(|o| o.mu == c.mu) {
                return Err(ConfidenceError::DuplicateMu { index });
            }
        }
        let mut sorted = [SurfaceClass::default(); MAX_CLASSES];
        sorted[..classes.len()].copy_from_slice(classes);
        sorted[..classes.len()].sort_unstable_by(|a, b| a.mu.total_cmp(&b.mu));
        Ok(Self {
            classes: sorted,
            len: classes.len(),
            free_distance,
        })
    }

    /// The classes, sorted by ascending μ.
    pub fn classes(&self) -> &[SurfaceClass] {
        &self.classes[..self.len]
    }

    /// Distance (largest per-feature z-score) inside which the distance score is 1.
    pub fn free_distance(&self) -> f32 {
        self.free_distance
    }

    /// Distance from the normalised (unclamped) input to the nearest class: for each class
    /// the largest per-feature |z-score| (z in that class's spreads), then the smallest over
    /// the classes.
    #[inline]
    pub fn distance(&self, z: &[f32; INPUTS]) -> f32 {
        let mut best = f32::INFINITY;
        for c in self.classes() {
            let worst = z
                .iter()
                .zip(&c.centroid)
                .zip(&c.spread)
                .fold(0.0f32, |worst, ((x, m), s)| {
                    worst.max(libm::fabsf((x - m) / s))
                });
            best = best.min(worst);
        }
        best
    }

    /// Distance score in [0, 1]: 1 within the free distance, then exp(−½ (d − d₀)²).
    #[inline]
    pub fn distance_score(&self, distance: f32) -> f32 {
        let excess = distance - self.free_distance;
        if excess <= 0.0 {
            1.0
        } else {
            libm::expf(-0.5 * excess * excess)
        }
    }

    /// Margin score in [0, 1]: 1 − (|μ̂ − μₖ| / h)², clamped at 0, where μₖ is the nearest
    /// class μ and h is half the gap from μₖ to its neighbour class on μ̂'s side (the
    /// decision boundary). A μ̂ on the boundary between two surfaces scores 0. Beyond the
    /// outermost class the half gap to its only neighbour is used; with one class the score
    /// is 1.
    #[inline]
    pub fn margin_score(&self, mu: f32) -> f32 {
        let classes = self.classes();
        if classes.len() < 2 {
            return 1.0;
        }
        let mut k = 0;
        for (i, c) in classes.iter().enumerate() {
            if libm::fabsf(mu - c.mu) < libm::fabsf(mu - classes[k].mu) {
                k = i;
            }
        }
        let neighbour = if mu >= classes[k].mu {
            if k + 1 < classes.len() { k + 1 } else { k - 1 }
        } else if k > 0 {
            k - 1
        } else {
            k + 1
        };
        let half_gap = 0.5 * libm::fabsf(classes[neighbour].mu - classes[k].mu);
        let r = libm::fabsf(mu - classes[k].mu) / half_gap;
        (1.0 - r * r).max(0.0)
    }
}
