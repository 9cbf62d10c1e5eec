//! [`PeriodCheck`]: is a revolution period one the wheel's recent history allows?
//!
//! `V` is the rolling circumference over the time between two successive contact-patch
//! entries. A pass the detector misses makes that time two revolutions (V halves, W follows);
//! a spurious pass splits one revolution (V doubles or more). Neither shows in the features
//! themselves, and a model fed a halved V can return a confident, wrong μ. Physics bounds how
//! fast the period may change, so a period is judged against the last one judged plausible.
//!
//! **The bound.** The mean speed over a revolution is `v̄ = C / T`. For any speed history whose
//! longitudinal acceleration never exceeds `a_max` in magnitude, the mean speeds of two
//! revolutions whose middles are `Δt` apart differ by at most `a_max · Δt`: writing `v(t)` from
//! the boundary between them, each mean departs from the boundary speed by at most
//! `a_max · T / 2`, and for revolutions further apart the time between them adds `a_max` per
//! second. So a new period `T` is plausible after an anchor period `T₀` when
//!
//! ```text
//! |C/T − C/T₀| ≤ a_max · (t_mid − t_mid₀) + v̄₀ · 2·δ/T₀
//! ```
//!
//! where `δ` ([`ENTRY_TIMING_TOLERANCE_S`]) allows for the timing error of the two entries.
//! With `a_max` = 1.2 g (more than a tyre on a dry road transmits) and `C` = 1.99 m, a
//! missed pass (`T = 2T₀`, `Δt = 1.5 T₀`) is caught when `v̄₀² > 3 · a_max · C`, i.e. above
//! 30 km/h; a spurious pass that halves the period (`Δt = 0.75 T₀`) above 15 km/h (the longer
//! part of an uneven split, e.g. 0.7 T₀, above about 30 km/h). Below
//! those speeds braking at 1.2 g could itself halve the speed within a revolution (at 20 km/h
//! it stops the car in 1.3 m, less than one circumference), so physics alone cannot tell and
//! the period passes: the check never flags braking a tyre can do.
//!
//! **History.** The anchor is the newest plausible period. A gap keeps it (time keeps
//! running, so the bound widens by `a_max` per second of the gap). After the chain starts
//! (or is reset) there is no anchor: the first period is *unverified* and becomes a
//! candidate. A period that fails against the anchor also becomes the candidate; the next
//! period re-anchors the check when it agrees with the anchor (the failing one was the odd
//! one out) or with the candidate (a good pair: the old anchor was the odd one out).

use crate::chain::STANDARD_GRAVITY_MPS2;

/// Largest longitudinal acceleration assumed, in units of g: braking or accelerating harder
/// than this needs more grip than a tyre has on any road (dry asphalt gives μ ≈ 1.0–1.1).
pub const MAX_ACCEL_G: f32 = 1.2;

/// Timing error allowed on each contact-patch entry, s. The edges are timed to well under
/// 0.1 ms on clean signals; 1 ms leaves room for noise and odd edge shapes while staying far
/// below the ±50 % a missed or spurious pass makes (0.7 % of the period at 50 km/h).
pub const ENTRY_TIMING_TOLERANCE_S: f64 = 1e-3;

/// One revolution as the check remembers it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Revolution {
    /// Middle of the revolution, s (entry minus half the period).
    mid_s: f64,
    period_s: f64,
}

/// What [`PeriodCheck::judge`] says of a period.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PeriodVerdict {
    /// Consistent with the anchor (or with the candidate before it: a good pair).
    Plausible,
    /// Contradicts the anchor by more than a tyre can brake or accelerate (and agrees with
    /// no candidate): a missed or a spurious pass.
    Implausible,
    /// Nothing to check it against yet (first period since the chain started, or the one
    /// after an unverified one that disagreed with it).
    Unverified,
}

/// Judges revolution periods against the wheel's recent history (see the module doc for the
/// bound). Fixed-size, allocation-free, never panics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeriodCheck {
    circumference_m: f64,
    max_accel_mps2: f64,
    anchor: Option<Revolution>,
    candidate: Option<Revolution>,
}

impl PeriodCheck {
    /// A check for a wheel of rolling circumference `circumference_m` whose longitudinal
    /// acceleration stays within `max_accel_mps2` (see [`MAX_ACCEL_G`]).
    pub fn new(circumference_m: f32, max_accel_mps2: f32) -> Self {
        Self {
            circumference_m: f64::from(circumference_m),
            max_accel_mps2: f64::from(max_accel_mps2),
            anchor: None,
            candidate: None,
        }
    }

    /// The check with the default bound, [`MAX_ACCEL_G`].
    pub fn with_default_bound(circumference_m: f32) -> Self {
        Self::new(circumference_m, MAX_ACCEL_G * STANDARD_GRAVITY_MPS2)
    }

    /// Forgets the history (the chain started afresh).
    pub fn reset(&mut self) {
        self.anchor = None;
        self.candidate = None;
    }

    /// The newest plausible period, s.
    pub fn anchor_period_s(&self) -> Option<f64> {
        self.anchor.map(|r| r.period_s)
    }

    /// Judges the period `period_s` that ends at the entry at `entry_s` (both s) and updates
    /// the history. Non-finite or non-positive periods are implausible.
    pub fn judge(&mut self, entry_s: f64, period_s: f64) -> PeriodVerdict {
        if !(period_s.is_finite() && period_s > 0.0 && entry_s.is_finite()) {
            return PeriodVerdict::Implausible;
        }
        let new = Revolution {
            mid_s: entry_s - 0.5 * period_s,
            period_s,
        };
        let verdict = match (self.anchor, self.candidate) {
            (Some(a), _) if self.consistent(a, new) => PeriodVerdict::Plausible,
            (_, Some(c)) if self.consistent(c, new) => PeriodVerdict::Plausible,
            (Some(_), _) => PeriodVerdict::Implausible,
            (None, _) => PeriodVerdict::Unverified,
        };
        if verdict == PeriodVerdict::Plausible {
            self.anchor = Some(new);
            self.candidate = None;
        } else {
            self.candidate = Some(new);
        }
        verdict
    }

    /// True when `new` is within what the acceleration bound allows after `old`.
    fn consistent(&self, old: Revolution, new: Revolution) -> bool {
        let c = self.circumference_m;
        let v_old = c / old.period_s;
        let v_new = c / new.period_s;
        let dt = (new.mid_s - old.mid_s).abs();
        let timing = v_old * 2.0 * ENTRY_TIMING_TOLERANCE_S / old.period_s;
        (v_new - v_old).abs() <= self.max_accel_mps2 * dt + timing
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const C: f32 = 1.99;

    /// Entry times of a wheel at constant speed `v`, m/s.
    fn periods_at(v: f64) -> f64 {
        f64::from(C) / v
    }

    #[test]
    fn a_missed_pass_is_implausible_above_30_kmh_and_the_next_period_re_anchors() {
        for kmh in [32.0, 36.0, 50.0, 80.0] {
            let t = periods_at(kmh / 3.6);
            let mut check = PeriodCheck::with_default_bound(C);
            let mut entry = 0.0;
            let mut judge = |dt: f64| {
                entry += dt;
                check.judge(entry, dt)
            };
            assert_eq!(judge(t), PeriodVerdict::Unverified);
            assert_eq!(judge(t), PeriodVerdict::Plausible);
            assert_eq!(judge(2.0 * t), PeriodVerdict::Implausible, "{kmh} km/h");
            assert_eq!(judge(t), PeriodVerdict::Plausible, "{kmh} km/h");
        }
    }

    #[test]
    fn a_spurious_pass_is_implausible_above_15_kmh() {
        for kmh in [16.0, 30.0, 50.0] {
            let t = periods_at(kmh / 3.6);
            let mut check = PeriodCheck::with_default_bound(C);
            check.judge(t, t);
            assert_eq!(check.judge(2.0 * t, t), PeriodVerdict::Plausible);
            // A false entry 30 % into the revolution splits it into two short periods; the
            // shorter always fails, the longer (V × 1.43) only from 30 km/h up.
            assert_eq!(check.judge(2.3 * t, 0.3 * t), PeriodVerdict::Implausible);
            let second = check.judge(3.0 * t, 0.7 * t);
            if kmh >= 30.0 {
                assert_eq!(second, PeriodVerdict::Implausible, "{kmh} km/h");
            }
            assert_eq!(
                check.judge(4.0 * t, t),
                PeriodVerdict::Plausible,
                "{kmh} km/h"
            );
        }
    }

    /// Braking and accelerating at the bound, simulated revolution by revolution from the
    /// kinematics, never trips the check, from 80 km/h down to 8 km/h.
    #[test]
    fn braking_or_accelerating_at_the_bound_is_always_plausible() {
        let a = f64::from(MAX_ACCEL_G * STANDARD_GRAVITY_MPS2);
        for sign in [-1.0, 1.0] {
            let mut check = PeriodCheck::with_default_bound(C);
            let (mut v, mut t, mut last_entry) = (if sign < 0.0 { 22.2 } else { 2.2 }, 0.0, 0.0);
            let dt = 1e-5;
            let mut distance = 0.0;
            let mut judged = 0;
            while (2.2..=22.3).contains(&v) {
                v += sign * a * dt;
                distance += v * dt;
                t += dt;
                if distance >= f64::from(C) {
                    distance -= f64::from(C);
                    if last_entry > 0.0 {
                        let verdict = check.judge(t, t - last_entry);
                        assert_ne!(verdict, PeriodVerdict::Implausible, "v {v:.2} m/s");
                        judged += 1;
                    }
                    last_entry = t;
                }
            }
            assert!(judged >= 8, "{judged}");
        }
    }

    #[test]
    fn a_gap_widens_the_bound_by_the_time_it_lasted() {
        let t = periods_at(50.0 / 3.6);
        let mut check = PeriodCheck::with_default_bound(C);
        check.judge(t, t);
        check.judge(2.0 * t, t);
        // 2 s later (a gap), at half the speed: 1.2 g allows 23 m/s in that time.
        assert_eq!(
            check.judge(2.0 * t + 2.0 + 2.0 * t, 2.0 * t),
            PeriodVerdict::Plausible
        );
    }

    #[test]
    fn after_a_reset_the_first_period_is_unverified_and_garbage_is_implausible() {
        let mut check = PeriodCheck::with_default_bound(C);
        assert_eq!(check.judge(0.2, 0.2), PeriodVerdict::Unverified);
        assert_eq!(
            check.judge(0.6, 0.4),
            PeriodVerdict::Unverified,
            "disagrees"
        );
        assert_eq!(
            check.judge(1.0, 0.4),
            PeriodVerdict::Plausible,
            "a good pair"
        );
        check.reset();
        assert_eq!(check.anchor_period_s(), None);
        assert_eq!(check.judge(2.0, 0.2), PeriodVerdict::Unverified);
        for bad in [f64::NAN, -1.0, 0.0, f64::INFINITY] {
            assert_eq!(check.judge(3.0, bad), PeriodVerdict::Implausible);
        }
    }
}
