//! Adam on the mean squared error with early stopping, on an f64 copy of the network.

use indicatif::ProgressBar;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::network::{FeatureBounds, HIDDEN, INPUTS, Weights};

use super::{LabelledVector, TrainConfig};

/// Losses of one epoch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpochLoss {
    /// Training-split MSE after the epoch.
    pub train: f64,
    /// Validation-split MSE after the epoch (NaN without a validation split).
    pub validation: f64,
}

/// One fitted network and how it got there.
#[derive(Debug, Clone, PartialEq)]
pub struct Fit {
    /// The kept weights (best validation loss, or last epoch without validation), as f32.
    pub weights: Weights,
    /// Loss per epoch run.
    pub history: Vec<EpochLoss>,
    /// True when the early-stop rule fired before the epoch limit.
    pub stopped_early: bool,
    /// Epoch (1-based) whose weights were kept.
    pub kept_epoch: usize,
}

impl Fit {
    /// Epochs actually run.
    pub fn epochs_run(&self) -> usize {
        self.history.len()
    }
}

const N_PARAMS: usize = HIDDEN * INPUTS + HIDDEN + HIDDEN + 1;
const B1: usize = HIDDEN * INPUTS;
const W2: usize = B1 + HIDDEN;
const B2: usize = W2 + HIDDEN;

/// The f64 training copy of the network, parameters in one flat array for Adam.
#[derive(Clone, Copy)]
struct Params([f64; N_PARAMS]);

impl Params {
    /// Xavier/Glorot uniform weights, zero biases.
    fn xavier(rng: &mut ChaCha8Rng) -> Self {
        let mut p = [0.0; N_PARAMS];
        let l1 = (6.0 / (INPUTS + HIDDEN) as f64).sqrt();
        let l2 = (6.0 / (HIDDEN + 1) as f64).sqrt();
        for w in &mut p[..B1] {
            *w = rng.random_range(-l1..l1);
        }
        for w in &mut p[W2..B2] {
            *w = rng.random_range(-l2..l2);
        }
        Self(p)
    }

    #[inline]
    fn forward(&self, z: &[f64; INPUTS], h: &mut [f64; HIDDEN]) -> f64 {
        let p = &self.0;
        let mut o = p[B2];
        for j in 0..HIDDEN {
            let mut a = p[B1 + j];
            for i in 0..INPUTS {
                a += p[j * INPUTS + i] * z[i];
            }
            h[j] = a.tanh();
            o += p[W2 + j] * h[j];
        }
        1.0 / (1.0 + (-o).exp())
    }

    /// Adds the gradient of (y − t)² · scale to `g`.
    #[inline]
    fn accumulate_gradient(&self, z: &[f64; INPUTS], t: f64, scale: f64, g: &mut [f64; N_PARAMS]) {
        let mut h = [0.0; HIDDEN];
        let y = self.forward(z, &mut h);
        let d_o = 2.0 * (y - t) * y * (1.0 - y) * scale;
        g[B2] += d_o;
        for j in 0..HIDDEN {
            g[W2 + j] += d_o * h[j];
            let d_h = d_o * self.0[W2 + j] * (1.0 - h[j] * h[j]);
            g[B1 + j] += d_h;
            for i in 0..INPUTS {
                g[j * INPUTS + i] += d_h * z[i];
            }
        }
    }

    fn mse(&self, rows: &[([f64; INPUTS], f64)]) -> f64 {
        if rows.is_empty() {
            return f64::NAN;
        }
        let mut h = [0.0; HIDDEN];
        rows.iter()
            .map(|(z, t)| {
                let e = self.forward(z, &mut h) - t;
                e * e
            })
            .sum::<f64>()
            / rows.len() as f64
    }

    fn to_weights(self) -> Weights {
        let p = &self.0;
        let mut w = Weights::default();
        for j in 0..HIDDEN {
            for i in 0..INPUTS {
                w.hidden_weights[j][i] = p[j * INPUTS + i] as f32;
            }
            w.hidden_biases[j] = p[B1 + j] as f32;
            w.output_weights[j] = p[W2 + j] as f32;
        }
        w.output_bias = p[B2] as f32;
        w
    }
}

pub(super) fn normalised_rows(
    data: &[LabelledVector],
    rows: &[usize],
    bounds: &FeatureBounds,
    mask: [bool; INPUTS],
) -> Vec<([f64; INPUTS], f64)> {
    rows.iter()
        .map(|&r| {
            let s = bounds.scale(&data[r].features.to_array());
            let mut z = [0.0; INPUTS];
            for i in 0..INPUTS {
                // A masked (ablated) feature is held at 0: its weights then get no gradient,
                // which is the same as training a net without that input.
                z[i] = if mask[i] {
                    f64::from(s[i].clamp(0.0, 1.0))
                } else {
                    0.0
                };
            }
            (z, f64::from(data[r].mu))
        })
        .collect()
}

/// Trains one network with Adam on `train`, selecting the weights with the lowest loss on
/// `validation` (or the last epoch if it is empty).
pub(super) fn fit_rows(
    train: &[([f64; INPUTS], f64)],
    validation: &[([f64; INPUTS], f64)],
    config: &TrainConfig,
    seed: u64,
    bar: &ProgressBar,
) -> Fit {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut params = Params::xavier(&mut rng);
    let mut m = [0.0; N_PARAMS];
    let mut v = [0.0; N_PARAMS];
    let mut step = 0i32;
    let mut order: Vec<usize> = (0..train.len()).collect();
    let mut history = Vec::with_capacity(config.max_epochs);
    let mut best = (f64::INFINITY, params, 0usize);
    let mut stopped_early = false;
    let mut best_train: Vec<f64> = Vec::with_capacity(config.max_epochs);
    let batch = config.batch_size.max(1);

    for epoch in 1..=config.max_epochs {
        order.shuffle(&mut rng);
        for chunk in order.chunks(batch) {
            let mut g = [0.0; N_PARAMS];
            let scale = 1.0 / chunk.len() as f64;
            for &r in chunk {
                params.accumulate_gradient(&train[r].0, train[r].1, scale, &mut g);
            }
            step += 1;
            let c1 = 1.0 - config.beta1.powi(step);
            let c2 = 1.0 - config.beta2.powi(step);
            for k in 0..N_PARAMS {
                m[k] = config.beta1 * m[k] + (1.0 - config.beta1) * g[k];
                v[k] = config.beta2 * v[k] + (1.0 - config.beta2) * g[k] * g[k];
                params.0[k] -=
                    config.learning_rate * (m[k] / c1) / ((v[k] / c2).sqrt() + config.epsilon);
            }
        }
        let loss = EpochLoss {
            train: params.mse(train),
            validation: params.mse(validation),
        };
        let select = if validation.is_empty() {
            loss.train
        } else {
            loss.validation
        };
        if select < best.0 {
            best = (select, params, epoch);
        }
        history.push(loss);
        bar.inc(1);
        // Early stop: the best training loss so far improved by less than
        // `early_stop_delta` over the last `early_stop_patience` epochs. Best-so-far rather
        // than the raw epoch loss, because mini-batch noise makes the raw loss wander by more
        // than 1e-5 up and down while the net is still improving.
        best_train.push(
            best_train
                .last()
                .map_or(loss.train, |b: &f64| b.min(loss.train)),
        );
        let p = config.early_stop_patience.max(1);
        if best_train.len() > p && epoch < config.max_epochs {
            let improvement =
                best_train[best_train.len() - 1 - p] - best_train[best_train.len() - 1];
            if improvement < config.early_stop_delta {
                stopped_early = true;
                bar.inc((config.max_epochs - epoch) as u64);
                break;
            }
        }
    }
    Fit {
        weights: best.1.to_weights(),
        history,
        stopped_early,
        kept_epoch: best.2,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradient_matches_finite_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let p = Params::xavier(&mut rng);
        let z = [0.1, 0.9, 0.4, 0.3, 0.7];
        let t = 0.6;
        let mut g = [0.0; N_PARAMS];
        p.accumulate_gradient(&z, t, 1.0, &mut g);
        let loss = |q: &Params| {
            let mut h = [0.0; HIDDEN];
            let e = q.forward(&z, &mut h) - t;
            e * e
        };
        for (k, gk) in g.iter().enumerate() {
            let mut a = p;
            let mut b = p;
            a.0[k] += 1e-6;
            b.0[k] -= 1e-6;
            let numeric = (loss(&a) - loss(&b)) / 2e-6;
            assert!(
                (numeric - *gk).abs() < 1e-7,
                "param {k}: {numeric} vs {}",
                *gk
            );
        }
    }
}
