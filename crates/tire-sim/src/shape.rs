//! The deformed-liner curvature profile of one contact-patch pass.
//!
//! Radial acceleration of a point of the inner liner is `u² κ(x)` (u: speed along the liner
//! relative to the hub, κ: local liner curvature), so normalised by the free-rolling level
//! `ω² r` it is the curvature ratio `g(x) = κ(x) r`. Off the patch g = 1; in the patch the liner
//! is flattened (rigid road, g = 0) or keeps a share of its curvature (soft media). An
//! inextensible liner must still turn through 2π per revolution, so the curvature missing in
//! the patch reappears beyond each edge: a sharp edge pulse plus a broad ring-bending shoulder
//! whose areas add up to the missing area (`∫ (g − 1) dx = 0`). Every piece has compact
//! support and is a polynomial: the per-sample cost is a handful of multiplies, and zero off
//! the patch region.

/// Integral of (1 − z²)³ over [−1, 1].
const PULSE_AREA: f64 = 32.0 / 35.0;
/// Points of the numeric tail integral (done once per pass).
const TAIL_POINTS: usize = 500;

/// Geometry of one edge, in the outward coordinate y (m) measured from the transition centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct EdgeShape {
    /// Transition half-width, m.
    pub w: f64,
    /// Centre of the sharp pulse, outward from the transition centre, m.
    pub pulse_offset: f64,
    /// Half-width of the sharp pulse, m.
    pub pulse_half: f64,
    /// Share of the curvature excess in the sharp pulse.
    pub sharp_fraction: f64,
    /// Length of the shoulder, m.
    pub shoulder: f64,
}

/// An edge with its amplitudes resolved for a given dip depth and patch length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Edge {
    /// Distance from the contact centre to the transition centre, m.
    pub centre: f64,
    inv_w: f64,
    pulse_offset: f64,
    inv_h: f64,
    p: f64,
    q: f64,
    inv_ell: f64,
    w: f64,
    /// Outermost y with a non-zero term, m.
    pub reach: f64,
}

/// Smootherstep transition: 0 for u ≤ −1, 1 for u ≥ 1, C² continuous.
#[inline]
fn smootherstep(u: f64) -> f64 {
    let t = (0.5 * (u + 1.0)).clamp(0.0, 1.0);
    t * t * t * (t * (6.0 * t - 15.0) + 10.0)
}

#[inline]
fn smootherstep_slope(u: f64) -> f64 {
    let t = 0.5 * (u + 1.0);
    if !(0.0..=1.0).contains(&t) {
        return 0.0;
    }
    30.0 * t * t * (1.0 - t) * (1.0 - t)
}

/// Unit ring-bending tail: a smooth onset across the transition (from y = −w to the pulse
/// centre), then a monotone (1 − y/ℓ)⁴ decay back to the free curvature at y = ℓ.
#[inline]
fn tail_unit(y: f64, w: f64, pulse_offset: f64, inv_ell: f64) -> f64 {
    let s = y * inv_ell;
    if y <= -w || s >= 1.0 {
        return 0.0;
    }
    let onset = smootherstep((2.0 * y - pulse_offset + w) / (pulse_offset + w));
    let r = 1.0 - s;
    let r2 = r * r;
    onset * r2 * r2
}

#[inline]
fn tail_unit_slope(y: f64, w: f64, pulse_offset: f64, ell: f64) -> f64 {
    let s = y / ell;
    if y <= -w || s >= 1.0 {
        return 0.0;
    }
    let span = pulse_offset + w;
    let u = (2.0 * y - pulse_offset + w) / span;
    let onset = smootherstep(u);
    let d_onset = smootherstep_slope(u) * 0.5 * 2.0 / span;
    let r = 1.0 - s;
    d_onset * r * r * r * r - onset * 4.0 * r * r * r / ell
}

/// Terms of one edge at outward coordinate y: (gate, sharp pulse, shoulder).
#[inline]
fn terms(e: &Edge, y: f64) -> (f64, f64, f64) {
    let gate = 1.0 - smootherstep(y * e.inv_w);
    let z = (y - e.pulse_offset) * e.inv_h;
    let pulse = if z.abs() < 1.0 {
        let b = 1.0 - z * z;
        e.p * b * b * b
    } else {
        0.0
    };
    let shoulder = e.q * tail_unit(y, e.w, e.pulse_offset, e.inv_ell);
    (gate, pulse, shoulder)
}

impl EdgeShape {
    /// Amplitudes of pulse and shoulder that return the curvature area `area` (normalised
    /// curvature × m) missing on this half of the patch.
    fn amplitudes(&self, area: f64) -> (f64, f64) {
        let p = self.sharp_fraction * area / (self.pulse_half * PULSE_AREA);
        let lo = -self.w;
        let step = (self.shoulder - lo) / TAIL_POINTS as f64;
        let inv_ell = 1.0 / self.shoulder;
        let tail_area: f64 = (0..TAIL_POINTS)
            .map(|i| {
                tail_unit(
                    lo + step * (i as f64 + 0.5),
                    self.w,
                    self.pulse_offset,
                    inv_ell,
                )
            })
            .sum::<f64>()
            * step;
        let q = (1.0 - self.sharp_fraction) * area / tail_area;
        (p, q)
    }

    /// Outward slope of the isolated edge profile E(y) = −d·gate + pulse + shoulder.
    fn slope(&self, depth: f64, p: f64, q: f64, y: f64) -> f64 {
        let mut s = depth * smootherstep_slope(y / self.w) * 0.5 / self.w;
        let z = (y - self.pulse_offset) / self.pulse_half;
        if z.abs() < 1.0 {
            let b = 1.0 - z * z;
            s += p * (-6.0 * z * b * b) / self.pulse_half;
        }
        s + q * tail_unit_slope(y, self.w, self.pulse_offset, self.shoulder)
    }

    /// Position (outward from the transition centre) of the steepest slope of the isolated
    /// noise-free edge profile: this is where the simulator puts the true patch edge.
    fn steepest_offset(&self, depth: f64, p: f64, q: f64) -> f64 {
        // Dense search then a parabola through the best three points: the profile is a fixed
        // polynomial, so 1000 points over the edge (about 40 µm apart) resolve the maximum to < 1e-6 m.
        let lo = -self.w;
        let hi = self.pulse_offset + self.pulse_half;
        const N: usize = 1000;
        let step = (hi - lo) / N as f64;
        let mut best = 0;
        let mut best_s = f64::NEG_INFINITY;
        for i in 0..=N {
            let s = self.slope(depth, p, q, lo + step * i as f64);
            if s > best_s {
                best_s = s;
                best = i;
            }
        }
        let y0 = lo + step * best as f64;
        if best == 0 || best == N {
            return y0;
        }
        let sm = self.slope(depth, p, q, y0 - step);
        let sp = self.slope(depth, p, q, y0 + step);
        let den = sm - 2.0 * best_s + sp;
        if den.abs() < 1e-300 {
            return y0;
        }
        y0 + 0.5 * step * (sm - sp) / den
    }

    /// Resolves the edge for a patch of half-length `half_len` (distance from the contact
    /// centre to the steepest point) and dip depth `depth`.
    /// `step` is the full dip (off-patch level − floor), `edge_depth · half_len` the curvature
    /// area this edge returns.
    pub(crate) fn resolve(&self, half_len: f64, step: f64, edge_depth: f64) -> Edge {
        let (p, q) = self.amplitudes(edge_depth * half_len);
        let y_star = self.steepest_offset(step, p, q);
        Edge {
            centre: half_len - y_star,
            inv_w: 1.0 / self.w,
            pulse_offset: self.pulse_offset,
            inv_h: 1.0 / self.pulse_half,
            p,
            q,
            inv_ell: 1.0 / self.shoulder,
            w: self.w,
            reach: (self.pulse_offset + self.pulse_half)
                .max(self.shoulder)
                .max(self.w),
        }
    }
}

/// Profile values at one position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ProfilePoint {
    /// Normalised radial (curvature ratio) g(x).
    pub g: f64,
    /// Dip gate (1 deep in the patch, 0 outside).
    pub gate: f64,
    /// Sum of both sharp pulses.
    pub pulse: f64,
    /// Sum of both shoulders.
    pub shoulder: f64,
}

/// Both edges of one pass plus the dip depth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PatchProfile {
    pub lead: Edge,
    pub trail: Edge,
    pub depth: f64,
    /// Off-patch level g (1 + the share of the closure spread over the free circumference).
    pub level: f64,
    /// x beyond which (ahead of the patch) every term is zero, m.
    pub support_ahead: f64,
    /// −x beyond which (behind the patch) every term is zero, m.
    pub support_behind: f64,
}

impl PatchProfile {
    /// `global_share` of the missing curvature is spread uniformly over the free part of the
    /// circumference `circumference` (it raises the off-patch level); the rest returns in the
    /// edge pulses and tails.
    pub(crate) fn new(
        lead: &EdgeShape,
        trail: &EdgeShape,
        half_len: f64,
        depth: f64,
        global_share: f64,
        circumference: f64,
    ) -> Self {
        let excess = global_share * depth * 2.0 * half_len / (circumference - 2.0 * half_len);
        let edge_depth = depth * (1.0 - global_share);
        let lead = lead.resolve(half_len, depth + excess, edge_depth);
        let trail = trail.resolve(half_len, depth + excess, edge_depth);
        PatchProfile {
            level: 1.0 + excess,
            support_ahead: lead.centre + lead.reach,
            support_behind: trail.centre + trail.reach,
            lead,
            trail,
            depth,
        }
    }

    /// Outside the support the profile is exactly g = 1 with no dip or pulse.
    #[inline]
    pub(crate) fn in_support(&self, x: f64) -> bool {
        x < self.support_ahead && x > -self.support_behind
    }

    /// Profile at x = distance of the sensor ahead of the contact centre (positive before
    /// the leading edge), m.
    #[inline]
    pub(crate) fn eval(&self, x: f64) -> ProfilePoint {
        let (gl, pl, sl) = terms(&self.lead, x - self.lead.centre);
        let (gt, pt, st) = terms(&self.trail, -x - self.trail.centre);
        let gate = gl * gt;
        let pulse = pl + pt;
        let shoulder = sl + st;
        ProfilePoint {
            g: self.level - (self.level - 1.0 + self.depth) * gate + pulse + shoulder,
            gate,
            pulse,
            shoulder,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cement() -> (EdgeShape, EdgeShape) {
        let lead = EdgeShape {
            w: 0.008,
            pulse_offset: 0.008,
            pulse_half: 0.0144,
            sharp_fraction: 0.22,
            shoulder: 0.25,
        };
        let trail = EdgeShape {
            w: 0.0092,
            pulse_offset: 0.0092,
            pulse_half: 0.0166,
            ..lead
        };
        (lead, trail)
    }

    #[test]
    fn curvature_area_is_conserved() {
        // ∫ (g − 1) dx = 0: the liner closes on itself.
        let (l, t) = cement();
        let p = PatchProfile::new(&l, &t, 0.06, 1.0, 0.4, 1.99);
        let dx = 1e-5;
        let mut x = -p.support_behind - 0.01;
        let mut area = 0.0;
        while x < p.support_ahead + 0.01 {
            area += (p.eval(x).g - 1.0) * dx;
            x += dx;
        }
        // The free rest of the circumference carries the global share.
        area += (p.level - 1.0) * (1.99 - (p.support_ahead + p.support_behind + 0.02));
        // The dip area is depth · (centre_lead + centre_trail), the excess depth · L: they
        // differ only by the steepest-point offset, a few % of the dip.
        assert!(area.abs() < 0.05 * 0.12, "area {area}");
    }

    #[test]
    fn steepest_slope_sits_at_the_nominal_edges() {
        let (l, t) = cement();
        let half = 0.06;
        let p = PatchProfile::new(&l, &t, half, 1.0, 0.4, 1.99);
        let dx = 1e-6;
        let (mut best_lead, mut best_lead_x) = (0.0, 0.0);
        let (mut best_trail, mut best_trail_x) = (0.0, 0.0);
        let mut x = -0.2;
        while x < 0.2 {
            let s = (p.eval(x + dx).g - p.eval(x - dx).g) / (2.0 * dx);
            if x > 0.0 && s > best_lead {
                best_lead = s;
                best_lead_x = x;
            }
            if x < 0.0 && -s > best_trail {
                best_trail = -s;
                best_trail_x = x;
            }
            x += 1e-6;
        }
        assert!((best_lead_x - half).abs() < 2e-6, "{best_lead_x}");
        assert!((best_trail_x + half).abs() < 2e-6, "{best_trail_x}");
    }

    #[test]
    fn flat_patch_reads_zero_and_free_liner_reads_one() {
        let (l, t) = cement();
        let p = PatchProfile::new(&l, &t, 0.06, 1.0, 0.4, 1.99);
        assert!(p.eval(0.0).g.abs() < 1e-12);
        assert_eq!(p.eval(p.support_ahead + 1e-9).g, p.level);
        assert!(p.level > 1.0 && p.level < 1.05);
    }
}
