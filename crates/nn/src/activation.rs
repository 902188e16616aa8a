//! Deterministic `σ` and `tanh` for the LSTM's gates: IEEE basic operations only (no libm,
//! no fused multiply-add), so every machine gives the same bits, and branch-free so the
//! compiler can vectorise the gate loops (a vector lane performs the same IEEE operations
//! as the scalar code, so that changes no bit either).
//!
//! Both work in f64 on `e = e^−a` (`a >= 0`), computed as [`crate::model`]'s `exp_det`
//! does (`x = k·ln2 + r`, `|r| <= ln2/2`, degree-11 Taylor polynomial for `e^r`, times
//! `2^k`; relative error below 1e-15) except that `k` is rounded to nearest-even by adding
//! and subtracting `1.5·2⁵²` instead of calling `round`. Results are rounded to f32 once:
//!
//! ```text
//! σ(x)    = 1/(1 + e)  (x >= 0),   e/(1 + e)  (x < 0),        e = e^−|x|
//! tanh(x) = sign(x)·(1 − e)/(1 + e),                           e = e^−2|x|
//!           sign(x)·|x|·(1 − x²/3 + 2x⁴/15)   for |x| < 2⁻¹⁰ (where 1 − e would cancel)
//! ```
//!
//! No overflow: the exponent is never positive and is clamped at −708 (where `e` is still a
//! normal f64). NaN in gives NaN out.

use std::f64::consts::{LN_2, LOG2_E};

/// `1.5·2⁵²`: `(y + MAGIC) − MAGIC` rounds `y` to the nearest integer (ties to even) for
/// `|y| < 2⁵¹`, and the low bits of `y + MAGIC` hold that integer.
const MAGIC: f64 = 6_755_399_441_055_744.0;

/// `e^x` for `x <= 0` (clamped at −708), branch-free.
#[inline(always)]
fn exp_neg(x: f64) -> f64 {
    let x = if x < -708.0 { -708.0 } else { x };
    let t = x * LOG2_E + MAGIC;
    let k = t - MAGIC;
    let r = x - k * LN_2;
    let mut p = 1.0 / 39_916_800.0; // 1/11!
    for d in [
        3_628_800.0,
        362_880.0,
        40_320.0,
        5_040.0,
        720.0,
        120.0,
        24.0,
        6.0,
        2.0,
        1.0,
        1.0,
    ] {
        p = p * r + 1.0 / d;
    }
    // k = bits(t) − bits(MAGIC) is in [−1021, 0]: 2^k is a normal f64.
    let scale = f64::from_bits(t.to_bits().wrapping_sub(MAGIC.to_bits()).wrapping_add(1023) << 52);
    p * scale
}

/// `σ(x) = 1 / (1 + e^−x)` (see the module docs).
#[inline(always)]
pub(crate) fn sigmoid_det(x: f32) -> f32 {
    let x = x as f64;
    let e = exp_neg(-x.abs());
    let num = if x >= 0.0 { 1.0 } else { e };
    (num / (1.0 + e)) as f32
}

/// `tanh(x)` (see the module docs); odd, `tanh(±0) = ±0`.
#[inline(always)]
pub(crate) fn tanh_det(x: f32) -> f32 {
    let a = (x as f64).abs();
    let e = exp_neg(-2.0 * a);
    let big = (1.0 - e) / (1.0 + e);
    let a2 = a * a;
    let small = a * (1.0 - a2 * (1.0 / 3.0 - a2 * (2.0 / 15.0)));
    let t = if a < 1.0 / 1024.0 { small } else { big };
    (t as f32).copysign(x)
}

/// Which σ / tanh a slice function applies.
#[derive(Clone, Copy)]
enum Fun {
    Sigmoid,
    Tanh,
}

#[inline(always)]
fn apply(fun: Fun, z: &[f32], out: &mut [f32]) {
    match fun {
        Fun::Sigmoid => {
            for (o, &z) in out.iter_mut().zip(z) {
                *o = sigmoid_det(z);
            }
        }
        Fun::Tanh => {
            for (o, &z) in out.iter_mut().zip(z) {
                *o = tanh_det(z);
            }
        }
    }
}

/// The same loop compiled for wider vectors (more lanes, the same IEEE operations per
/// element: LLVM never fuses a multiply and an add on its own).
///
/// # Safety
/// The CPU must support AVX-512F (a `target_feature` function is unsafe to call).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn apply_avx512(fun: Fun, z: &[f32], out: &mut [f32]) {
    apply(fun, z, out)
}

/// The same loop compiled for AVX2.
///
/// # Safety
/// The CPU must support AVX2 (a `target_feature` function is unsafe to call).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn apply_avx2(fun: Fun, z: &[f32], out: &mut [f32]) {
    apply(fun, z, out)
}

/// Runs `apply` compiled for the GEMM's [`crate::kernel::active_path`] (so
/// [`crate::kernel::on_path`] also picks these loops; every path gives the same bits).
#[inline]
fn dispatch(fun: Fun, z: &[f32], out: &mut [f32]) {
    use crate::kernel::{KernelPath, active_path, count_call};
    let path = active_path();
    count_call(path);
    match path {
        // SAFETY: `active_path` only returns paths the CPU supports.
        #[cfg(target_arch = "x86_64")]
        KernelPath::Avx512 => unsafe { apply_avx512(fun, z, out) },
        // SAFETY: as above (AVX2+FMA implies AVX2).
        #[cfg(target_arch = "x86_64")]
        KernelPath::Avx2Fma => unsafe { apply_avx2(fun, z, out) },
        _ => apply(fun, z, out),
    }
}

/// `out[k] = σ(z[k])` over the shorter of the two.
pub(crate) fn sigmoid_slice(z: &[f32], out: &mut [f32]) {
    dispatch(Fun::Sigmoid, z, out)
}

/// `out[k] = tanh(z[k])` over the shorter of the two.
pub(crate) fn tanh_slice(z: &[f32], out: &mut [f32]) {
    dispatch(Fun::Tanh, z, out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sigmoid_and_tanh_are_accurate() {
        let mut x = -60.0f32;
        while x <= 60.0 {
            let xd = x as f64;
            let s = 1.0 / (1.0 + (-xd).exp());
            let got = sigmoid_det(x) as f64;
            assert!(
                (got - s).abs() <= 1.2e-7 * s + 1e-44,
                "sigmoid {x}: {got} vs {s}"
            );
            let t = xd.tanh();
            let got = tanh_det(x) as f64;
            assert!(
                (got - t).abs() <= 1.2e-7 * t.abs() + 1e-44,
                "tanh {x}: {got} vs {t}"
            );
            x += 0.00731;
        }
        for x in [
            1e-30f32, 1e-8, 1e-4, 9.7e-4, 9.8e-4, 1e-3, 0.3, 19.9, 20.1, 200.0, 1e30,
        ] {
            for x in [x, -x] {
                let t = (x as f64).tanh();
                let got = tanh_det(x) as f64;
                assert!(
                    (got - t).abs() <= 1.2e-7 * t.abs(),
                    "tanh {x}: {got} vs {t}"
                );
                assert_eq!(tanh_det(-x), -tanh_det(x));
                let s = 1.0 / (1.0 + (-(x as f64)).exp());
                let got = sigmoid_det(x) as f64;
                assert!((got - s).abs() <= 1.2e-7 * s + 1e-44, "σ {x}: {got} vs {s}");
            }
        }
        assert_eq!(tanh_det(0.0).to_bits(), 0.0f32.to_bits());
        assert_eq!(tanh_det(-0.0).to_bits(), (-0.0f32).to_bits());
        assert_eq!(sigmoid_det(0.0), 0.5);
        assert_eq!(sigmoid_det(f32::INFINITY), 1.0);
        assert_eq!(sigmoid_det(f32::NEG_INFINITY), 0.0);
        assert_eq!(tanh_det(f32::INFINITY), 1.0);
        assert_eq!(tanh_det(f32::NEG_INFINITY), -1.0);
        assert!(sigmoid_det(f32::NAN).is_nan() && tanh_det(f32::NAN).is_nan());
    }

    /// The slice forms (vectorised by the compiler, for every kernel path) give the scalar
    /// bits, whatever the length and alignment.
    #[test]
    fn slices_match_scalar_bits_on_every_path() {
        use crate::kernel::{KernelPath, on_path, supported};
        let mut z: Vec<f32> = (0..203).map(|i| (i as f32 - 101.0) * 0.173).collect();
        z.extend([0.0, -0.0, 1e-5, -3e-4, 1e30, -1e30, f32::INFINITY, f32::NAN]);
        let want = |f: fn(f32) -> f32, z: &[f32]| -> Vec<u32> {
            z.iter()
                .map(|&x| f(std::hint::black_box(x)).to_bits())
                .collect()
        };
        for path in [KernelPath::Scalar, KernelPath::Avx2Fma, KernelPath::Avx512] {
            if !supported(path) {
                continue;
            }
            for start in 0..3 {
                let z = &z[start..];
                let (mut s, mut t) = (vec![0.0; z.len()], vec![0.0; z.len()]);
                let ((), calls) = on_path(path, || {
                    sigmoid_slice(z, &mut s);
                    tanh_slice(z, &mut t);
                });
                assert_eq!(calls, 2, "{path:?} was not the path the slices ran on");
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&s), want(sigmoid_det, z), "{path:?}");
                assert_eq!(bits(&t), want(tanh_det, z), "{path:?}");
            }
        }
    }
}
