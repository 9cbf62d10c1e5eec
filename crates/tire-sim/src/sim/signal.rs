//! Signal generators of the simulator: a normalised band-pass biquad and a unit phasor
//! advanced by rotation, both free of per-sample transcendental calls on the common path.

use std::f64::consts::TAU;

/// RBJ band-pass biquad, normalised so that white unit-variance input gives unit variance.
#[derive(Debug, Clone, Copy)]
pub(super) struct Biquad {
    b0: f64,
    b2: f64,
    a1: f64,
    a2: f64,
    x1: f64,
    x2: f64,
    y1: f64,
    y2: f64,
}

impl Biquad {
    pub(super) fn band_pass(centre_hz: f64, q: f64, fs: f64) -> Biquad {
        let w0 = TAU * centre_hz / fs;
        let alpha = w0.sin() / (2.0 * q);
        let a0 = 1.0 + alpha;
        let mut f = Biquad {
            b0: alpha / a0,
            b2: -alpha / a0,
            a1: -2.0 * w0.cos() / a0,
            a2: (1.0 - alpha) / a0,
            x1: 0.0,
            x2: 0.0,
            y1: 0.0,
            y2: 0.0,
        };
        // Output variance for white input = Σ h²; measure it on the impulse response.
        let mut probe = f;
        let mut energy = 0.0;
        for i in 0..32768 {
            let y = probe.step(if i == 0 { 1.0 } else { 0.0 });
            energy += y * y;
        }
        let g = 1.0 / energy.sqrt();
        f.b0 *= g;
        f.b2 *= g;
        f
    }

    #[inline]
    pub(super) fn step(&mut self, x: f64) -> f64 {
        let y = self.b0 * x + self.b2 * self.x2 - self.a1 * self.y1 - self.a2 * self.y2;
        self.x2 = self.x1;
        self.x1 = x;
        self.y2 = self.y1;
        self.y1 = y;
        y
    }
}

/// cos and sin of a small angle by Taylor series (|a| ≤ 0.4 rad: error < 1e-10; the
/// simulator's increments are ≤ 0.03 rad for the wheel, error < 1e-16).
#[inline]
fn small_cos_sin(a: f64) -> (f64, f64) {
    let a2 = a * a;
    let c = 1.0 - a2 / 2.0 * (1.0 - a2 / 12.0 * (1.0 - a2 / 30.0 * (1.0 - a2 / 56.0)));
    let s = a * (1.0 - a2 / 6.0 * (1.0 - a2 / 20.0 * (1.0 - a2 / 42.0 * (1.0 - a2 / 72.0))));
    (c, s)
}

/// A unit phasor advanced by rotation (no per-sample transcendental calls).
#[derive(Debug, Clone, Copy)]
pub(super) struct Phasor {
    pub(super) c: f64,
    pub(super) s: f64,
}

impl Phasor {
    pub(super) fn at(angle: f64) -> Phasor {
        let (s, c) = angle.sin_cos();
        Phasor { c, s }
    }

    #[inline]
    pub(super) fn rotate(&mut self, da: f64) {
        let (dc, ds) = if da.abs() <= 0.4 {
            small_cos_sin(da)
        } else {
            let (s, c) = da.sin_cos();
            (c, s)
        };
        let c = self.c * dc - self.s * ds;
        let s = self.s * dc + self.c * ds;
        // One Newton step back onto the unit circle keeps hours of rotation exact to 1e-15.
        let k = 1.5 - 0.5 * (c * c + s * s);
        self.c = c * k;
        self.s = s * k;
    }
}
