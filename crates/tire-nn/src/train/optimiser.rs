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

/// One training row: normalised inputs and the label μ.
pub(super) type Row = ([f64; INPUTS], f64);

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

    fn mse(&self, rows: &[Row]) -> f64 {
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

/// The optimiser's rows: features scaled by the training bounds and clamped to [0, 1].
pub(super) fn normalised_rows(
    data: &[LabelledVector],
    rows: &[usize],
    bounds: &FeatureBounds,
    mask: [bool; INPUTS],
) -> Vec<Row> {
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
    train: &[Row],
    validation: &[Row],
    config: &TrainConfig,
    seed: u64,
    bar: &ProgressBar,
) -> Fit {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut params = Params::xavier(&mut rng);
    let mut adam = Adam::default();
    let mut order: Vec<usize> = (0..train.len()).collect();
    let mut history = Vec::with_capacity(config.max_epochs);
    let mut best = Best {
        loss: f64::INFINITY,
        params,
        epoch: 0,
    };
    let mut early_stop = EarlyStop::new(config);
    let mut stopped_early = false;

    for epoch in 1..=config.max_epochs {
        order.shuffle(&mut rng);
        for chunk in order.chunks(config.batch_size.max(1)) {
            let g = batch_gradient(&params, train, chunk);
            adam.step(&mut params, &g, config);
        }
        let loss = EpochLoss {
            train: params.mse(train),
            validation: params.mse(validation),
        };
        best.keep_if_better(&params, epoch, &loss, validation.is_empty());
        history.push(loss);
        bar.inc(1);
        if early_stop.fires(loss.train) && epoch < config.max_epochs {
            stopped_early = true;
            bar.inc((config.max_epochs - epoch) as u64);
            break;
        }
    }
    Fit {
        weights: best.params.to_weights(),
        history,
        stopped_early,
        kept_epoch: best.epoch,
    }
}

/// Mean gradient of the squared error over the training rows `chunk` (one mini-batch).
fn batch_gradient(params: &Params, train: &[Row], chunk: &[usize]) -> [f64; N_PARAMS] {
    let mut g = [0.0; N_PARAMS];
    let scale = 1.0 / chunk.len() as f64;
    for &r in chunk {
        params.accumulate_gradient(&train[r].0, train[r].1, scale, &mut g);
    }
    g
}

/// Adam's moment estimates and step count.
struct Adam {
    m: [f64; N_PARAMS],
    v: [f64; N_PARAMS],
    step: i32,
}

impl Default for Adam {
    fn default() -> Self {
        Self {
            m: [0.0; N_PARAMS],
            v: [0.0; N_PARAMS],
            step: 0,
        }
    }
}

impl Adam {
    /// One bias-corrected Adam update of `params` along the gradient `g`.
    fn step(&mut self, params: &mut Params, g: &[f64; N_PARAMS], config: &TrainConfig) {
        self.step += 1;
        let (b1, b2) = (config.beta1, config.beta2);
        let c1 = 1.0 - b1.powi(self.step);
        let c2 = 1.0 - b2.powi(self.step);
        let moments = self.m.iter_mut().zip(&mut self.v);
        for ((p, (m, v)), &g) in params.0.iter_mut().zip(moments).zip(g) {
            *m = b1 * *m + (1.0 - b1) * g;
            *v = b2 * *v + (1.0 - b2) * g * g;
            *p -= config.learning_rate * (*m / c1) / ((*v / c2).sqrt() + config.epsilon);
        }
    }
}

/// The weights kept so far: lowest validation loss (training loss without validation rows).
struct Best {
    loss: f64,
    params: Params,
    epoch: usize,
}

impl Best {
    fn keep_if_better(&mut self, params: &Params, epoch: usize, loss: &EpochLoss, no_val: bool) {
        let select = if no_val { loss.train } else { loss.validation };
        if select < self.loss {
            *self = Self {
                loss: select,
                params: *params,
                epoch,
            };
        }
    }
}

/// The early-stop rule: the best training loss so far improved by less than
/// `early_stop_delta` over the last `early_stop_patience` epochs. Best-so-far rather than the
/// raw epoch loss, because mini-batch noise makes the raw loss wander by more than 1e-5 up
/// and down while the net is still improving.
struct EarlyStop {
    best_train: Vec<f64>,
    patience: usize,
    delta: f64,
}

impl EarlyStop {
    fn new(config: &TrainConfig) -> Self {
        Self {
            best_train: Vec::with_capacity(config.max_epochs),
            patience: config.early_stop_patience.max(1),
            delta: config.early_stop_delta,
        }
    }

    /// Records an epoch's training loss; true when the rule says to stop.
    fn fires(&mut self, train_loss: f64) -> bool {
        let best = self
            .best_train
            .last()
            .map_or(train_loss, |b| b.min(train_loss));
        self.best_train.push(best);
        let n = self.best_train.len();
        n > self.patience && self.best_train[n - 1 - self.patience] - best < self.delta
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
