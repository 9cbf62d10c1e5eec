//! The instruction set the chain's vector kernels run with: AVX2 where the CPU has it
//! (detected at run time, once), else the build's baseline (SSE2 on x86-64, NEON on aarch64).
//!
//! The kernels are the bodies of [`real::dot_sliding`](crate::real::dot_sliding) (the
//! chain's block smoothing, eight outputs side by side in vector lanes), of
//! [`FeatureChain::push_block`](crate::FeatureChain::push_block) (its per-sample part:
//! ingest, history, the edge detector between passes), of the edge templates' slope at every
//! grid point (`OddSlope::on_grid`, the per-pass refinement's inner loop) and of their mean
//! update (`EdgeTemplate::accumulate`). Each copy inlines what its body inlines; what the
//! body calls out of line runs on the baseline. The vector loops put independent outputs in
//! independent lanes and do, per output, the scalar operations in the scalar order; AVX2 only
//! makes the lanes wider (eight `f32` or four `f64` per register instead of four or two) and
//! the instructions three-operand. Rust never fuses a multiply and an add by itself, and AVX2
//! alone enables no FMA, so the results are bit-identical on either path: tests compare them
//! bit for bit, here and on whole simulated runs (`tests/isa_paths.rs`), and the golden
//! passes (`tests/edges_vs_sim.rs`, last recorded on AVX2) hold on the baseline too.
//!
//! A build for a CPU that has AVX2 anyway (`-C target-cpu=native`) compiles every path with
//! it; detection then changes nothing. Detection uses the `cpufeatures` crate (CPUID and the
//! OS's saved-state check, no_std).
//!
//! [`set_vector_extensions`] switches AVX2 off for the whole process (and on again where the
//! CPU has it): for benchmarks of the two paths side by side and for the equality tests. It
//! changes no result, only the speed.
// Calling a `#[target_feature]` function is `unsafe`: each call below is guarded by the
// run-time detection of that feature.
#![allow(unsafe_code)]

use core::sync::atomic::{AtomicU8, Ordering::Relaxed};

use crate::real::Real;

/// The instruction set the vector kernels use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    /// What the build targets (SSE2 on a generic x86-64 build, NEON on aarch64).
    Baseline,
    /// AVX2, detected at run time (x86 and x86-64).
    Avx2,
}

impl Isa {
    /// Lower-case name, as benchmarks and docs print it.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Baseline => "baseline",
            Isa::Avx2 => "avx2",
        }
    }
}

#[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
cpufeatures::new!(avx2_cpu, "avx2");

/// Not yet decided; AVX2; the baseline (no AVX2, or switched off).
const UNDECIDED: u8 = 0;
const AVX2: u8 = 1;
const BASELINE: u8 = 2;
static STATE: AtomicU8 = AtomicU8::new(UNDECIDED);

/// The instruction set the kernels run with now (the first call detects the CPU).
#[inline]
pub fn active() -> Isa {
    match STATE.load(Relaxed) {
        AVX2 => Isa::Avx2,
        BASELINE => Isa::Baseline,
        _ => decide(),
    }
}

#[cold]
fn decide() -> Isa {
    let avx2 = cpu_has_avx2();
    STATE.store(if avx2 { AVX2 } else { BASELINE }, Relaxed);
    if avx2 { Isa::Avx2 } else { Isa::Baseline }
}

fn cpu_has_avx2() -> bool {
    #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
    {
        avx2_cpu::init().get()
    }
    #[cfg(not(any(target_arch = "x86", target_arch = "x86_64")))]
    {
        false
    }
}

/// Lets the kernels use AVX2 where the CPU has it (`true`, the default), or keeps them on the
/// baseline (`false`), for the whole process; returns the instruction set now in use. Results
/// are the same either way.
pub fn set_vector_extensions(enabled: bool) -> Isa {
    STATE.store(if enabled { UNDECIDED } else { BASELINE }, Relaxed);
    active()
}

/// [`real::dot_sliding`](crate::real::dot_sliding) on the active instruction set. Its own
/// `#[target_feature]` copy rather than [`with_active_isa`]: through the closure, this
/// generic body came out without AVX2 (callgrind: 13.6 → 29.9 M instructions for the
/// smoothing of 20 s at 50 km/h).
#[inline]
pub(crate) fn dot_sliding<T: Real>(h: &[T], x: &[T], y: &mut [T]) -> usize {
    #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
    if active() == Isa::Avx2 {
        // SAFETY: `active` is `Avx2` only when CPUID (with the OS's support check) said so.
        return unsafe { dot_sliding_avx2(h, x, y) };
    }
    crate::real::dot_sliding_body(h, x, y)
}

#[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
#[target_feature(enable = "avx2")]
fn dot_sliding_avx2<T: Real>(h: &[T], x: &[T], y: &mut [T]) -> usize {
    crate::real::dot_sliding_body(h, x, y)
}

/// Runs `body` (an `#[inline(always)]` closure over an `#[inline(always)]` body) compiled for
/// AVX2 when that is active: what the closure inlines gets the wider instructions, what it
/// calls out of line does not.
#[inline]
pub(crate) fn with_active_isa<R>(body: impl FnOnce() -> R) -> R {
    #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
    if active() == Isa::Avx2 {
        // SAFETY: as in `dot_sliding`.
        return unsafe { run_avx2(body) };
    }
    body()
}

#[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
#[target_feature(enable = "avx2")]
#[inline]
fn run_avx2<R>(body: impl FnOnce() -> R) -> R {
    body()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::real::sliding_tests::signal;

    #[test]
    fn both_paths_of_the_sliding_dot_product_are_bit_identical() {
        if !cpu_has_avx2() {
            return; // Nothing to compare on this CPU.
        }
        for w in [1usize, 5, 8, 11, 51, 64, 201] {
            let h = signal(w, 7 + w as u32);
            let x = signal(600, 3);
            for len in [w, w + 7, w + 8, 300, 600] {
                let (mut a, mut b) = ([0.0f32; 600], [0.0f32; 600]);
                let na = crate::real::dot_sliding_body(&h[..w], &x[..len], &mut a);
                // SAFETY: guarded by the detection above.
                let nb = unsafe { dot_sliding_avx2(&h[..w], &x[..len], &mut b) };
                assert_eq!(na, nb);
                for i in 0..na {
                    assert_eq!(a[i].to_bits(), b[i].to_bits(), "w {w}, len {len}, i {i}");
                }
                // The same in f64.
                let h64: [f64; 201] = core::array::from_fn(|i| f64::from(h[i]));
                let x64: [f64; 600] = core::array::from_fn(|i| f64::from(x[i]) * 1.000_1);
                let (mut a, mut b) = ([0.0f64; 600], [0.0f64; 600]);
                let na = crate::real::dot_sliding_body(&h64[..w], &x64[..len], &mut a);
                // SAFETY: guarded by the detection above.
                let nb = unsafe { dot_sliding_avx2(&h64[..w], &x64[..len], &mut b) };
                assert_eq!(na, nb);
                for i in 0..na {
                    assert_eq!(
                        a[i].to_bits(),
                        b[i].to_bits(),
                        "f64 w {w}, len {len}, i {i}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_switch_selects_the_baseline_and_back() {
        assert_eq!(set_vector_extensions(false), Isa::Baseline);
        assert_eq!(active(), Isa::Baseline);
        let want = if cpu_has_avx2() {
            Isa::Avx2
        } else {
            Isa::Baseline
        };
        assert_eq!(set_vector_extensions(true), want);
        assert_eq!(active(), want);
    }
}
