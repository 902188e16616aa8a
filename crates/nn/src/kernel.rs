//! Single-threaded f32 GEMM with a fused bias + ReLU epilogue.
//!
//! Computes, for `i < m`, `j < n`:
//!
//! ```text
//! C[i, j] = mask?( relu?( (acc ? C[i, j] : 0) ⊕_{p = 0..k} A(i, p)·B[p, j]  + bias[j] ) )
//! ```
//!
//! where `mask?` optionally zeroes `C[i, j]` unless `M[i·ldm + j] > 0` (the ReLU
//! derivative when `M` is the layer's ReLU output).
//!
//! With segments of `seg` rows of `B` (`Gemm::segments`), each segment's chain starts
//! from zero and is then added to `C` in turn (what one accumulating call per segment
//! into a zeroed buffer, then `C += buffer`, computes), with `C` kept in cache across the
//! segments:
//!
//! ```text
//! C[i, j] = (…((C[i, j] + S_0) + S_1) + …),   S_s = 0 ⊕_{p in segment s} A(i, p)·B[p, j]
//! ```
//!
//! where `A(i, p) = a[i·rsa + p·csa]` (any strides, read as broadcast scalars),
//! `B` is row-major with row stride `ldb` (contiguous in `j`), and `C` is row-major
//! with row stride `ldc`. `⊕` is a *sequential* chain of fused multiply-adds in
//! increasing `p`, starting from the initial value (0 or the old `C`); the bias is
//! added after the chain, then ReLU. Every code path (AVX-512, AVX2+FMA, scalar
//! `f32::mul_add`) performs exactly this sequence of IEEE operations per element, so
//! results are bit-identical across machines and independent of blocking.
//!
//! The SIMD paths need `n` to be a multiple of 16 (callers pad feature dimensions);
//! the scalar path accepts any `n`. The kernel is register-blocked (`MR` rows ×
//! `NV` vectors of output held in registers over the whole `k` loop). `B` is not packed
//! (the matrices of the SARL network are small enough to live in L1/L2); `A` strided in
//! `p` (the `Aᵀ·B` weight gradients) is copied once into panels of `MR` rows read in
//! order of `p`, and a segmented GEMM runs in blocks of whole segments over `p` whose
//! panels fit in L1. Neither changes a value or the order of any operation.

/// Which GEMM implementation runs. Chosen at run time by CPU feature detection
/// (cached by `std`), unless a thread overrides it with [`on_path`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KernelPath {
    /// AVX-512F, 16-lane vectors, 6 rows × 4 vectors register block.
    Avx512,
    /// AVX2 + FMA, 8-lane vectors, 6 rows × 2 vectors register block (12 accumulators,
    /// two B vectors and a broadcast: 15 of the 16 registers; 4 × 3 took all 16 and the
    /// compiler spilled an accumulator to the stack in the inner loop, at half the speed).
    Avx2Fma,
    /// Portable scalar loops with `f32::mul_add` (same bits, slower).
    Scalar,
}

impl KernelPath {
    fn index(self) -> usize {
        match self {
            KernelPath::Avx512 => 0,
            KernelPath::Avx2Fma => 1,
            KernelPath::Scalar => 2,
        }
    }
}

thread_local! {
    /// The path [`on_path`] forces on this thread, if any.
    static FORCED: std::cell::Cell<Option<KernelPath>> = const { std::cell::Cell::new(None) };
    /// Kernel calls (GEMMs and activation loops) this thread ran, per path ([`KernelPath::index`]).
    static CALLS: [std::cell::Cell<u64>; 3] = const { [const { std::cell::Cell::new(0) }; 3] };
}

/// Counts one kernel call on `path` (this thread): one thread-local increment, no
/// initialisation check (const-initialised), on every GEMM and activation loop.
#[inline]
pub(crate) fn count_call(path: KernelPath) {
    CALLS.with(|c| {
        let n = &c[path.index()];
        n.set(n.get() + 1);
    });
}

/// Kernel calls (GEMMs and activation loops) that ran on `path` in this thread so far.
pub fn calls_on(path: KernelPath) -> u64 {
    CALLS.with(|c| c[path.index()].get())
}

/// Runs `f` with every GEMM and activation loop it calls on this thread on `path`, and
/// returns its result and how many kernel calls ran on `path` meanwhile (so a test can tell
/// that it exercised the path). All paths give bit-identical results, so this only changes
/// speed; it exists to test that claim on one machine. It affects this thread only (tests
/// running in parallel keep their own paths) and is undone when `f` returns or unwinds.
///
/// # Panics
/// If the CPU does not support `path`.
pub fn on_path<R>(path: KernelPath, f: impl FnOnce() -> R) -> (R, u64) {
    assert!(
        supported(path),
        "kernel path {path:?} not supported by this CPU"
    );
    struct Restore(Option<KernelPath>);
    impl Drop for Restore {
        fn drop(&mut self) {
            FORCED.with(|c| c.set(self.0));
        }
    }
    let _restore = Restore(FORCED.with(|c| c.replace(Some(path))));
    let before = calls_on(path);
    let out = f();
    (out, calls_on(path) - before)
}

/// Whether the running CPU can execute `path`.
pub fn supported(path: KernelPath) -> bool {
    match path {
        KernelPath::Scalar => true,
        #[cfg(target_arch = "x86_64")]
        KernelPath::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
        #[cfg(target_arch = "x86_64")]
        KernelPath::Avx2Fma => {
            std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
        }
        #[cfg(not(target_arch = "x86_64"))]
        _ => false,
    }
}

/// The path GEMMs use now on this thread: the one [`on_path`] forces, else the fastest the
/// CPU supports.
pub fn active_path() -> KernelPath {
    FORCED.with(|c| c.get()).unwrap_or_else(detected_path)
}

/// The fastest path supported by the running CPU.
pub fn detected_path() -> KernelPath {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            return KernelPath::Avx512;
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            return KernelPath::Avx2Fma;
        }
    }
    KernelPath::Scalar
}

/// Rows of B (values of `p`) per block of a segmented GEMM (whole segments; see
/// [`Gemm::run_with`]): 192 rows of a 16-wide B panel and a 6-row A panel take 17 KiB.
const K_BLOCK: usize = 192;

/// Arguments of one GEMM call (see the module docs for the formula).
#[derive(Clone, Copy)]
pub(crate) struct Gemm {
    pub m: usize,
    pub n: usize,
    pub k: usize,
    /// Row stride of A (elements).
    pub rsa: usize,
    /// Column stride of A (elements).
    pub csa: usize,
    /// Row stride of B.
    pub ldb: usize,
    /// Row stride of C.
    pub ldc: usize,
    /// Start from the existing C instead of zero.
    pub accumulate: bool,
    /// Apply ReLU after the bias.
    pub relu: bool,
    /// Segment length in `p` (0: one chain over all of `k`); see the module docs.
    pub seg: usize,
}

impl Gemm {
    /// Plain row-major `C (m×n) = A (m×k) · B (k×n)` with A row stride `lda`.
    pub fn nn(m: usize, n: usize, k: usize, lda: usize, ldb: usize, ldc: usize) -> Self {
        Gemm {
            m,
            n,
            k,
            rsa: lda,
            csa: 1,
            ldb,
            ldc,
            accumulate: false,
            relu: false,
            seg: 0,
        }
    }

    /// `C (m×n) = Aᵀ · B` where `A` is row-major `k×m` with row stride `lda`.
    pub fn tn(m: usize, n: usize, k: usize, lda: usize, ldb: usize, ldc: usize) -> Self {
        Gemm {
            m,
            n,
            k,
            rsa: 1,
            csa: lda,
            ldb,
            ldc,
            accumulate: false,
            relu: false,
            seg: 0,
        }
    }

    pub fn relu(mut self, on: bool) -> Self {
        self.relu = on;
        self
    }

    pub fn acc(mut self) -> Self {
        self.accumulate = true;
        self
    }

    /// Chains of `seg` values of `p` (the last may be shorter), each from zero, added to `C`
    /// one after another (module docs); `seg > 0`, without bias, ReLU or mask.
    pub fn segments(mut self, seg: usize) -> Self {
        assert!(seg > 0, "gemm: segment length 0");
        self.seg = seg;
        self
    }

    /// Runs with the detected path. Panics if a slice is too short.
    #[inline]
    pub fn run(&self, a: &[f32], b: &[f32], c: &mut [f32], bias: Option<&[f32]>) {
        self.run_with(active_path(), a, b, c, bias, None)
    }

    /// Runs with the detected path, zeroing outputs where `mask[i·ldm + j] <= 0`.
    #[inline]
    pub fn run_masked(&self, a: &[f32], b: &[f32], c: &mut [f32], mask: &[f32], ldm: usize) {
        self.run_with(active_path(), a, b, c, None, Some((mask, ldm)))
    }

    /// Runs with an explicit path (which must be supported by the CPU).
    pub fn run_with(
        &self,
        path: KernelPath,
        a: &[f32],
        b: &[f32],
        c: &mut [f32],
        bias: Option<&[f32]>,
        mask: Option<(&[f32], usize)>,
    ) {
        let g = *self;
        if g.m == 0 || g.n == 0 {
            return;
        }
        if g.k > 0 {
            assert!(
                (g.m - 1) * g.rsa + (g.k - 1) * g.csa < a.len(),
                "gemm: A too short"
            );
            assert!((g.k - 1) * g.ldb + g.n <= b.len(), "gemm: B too short");
        }
        assert!((g.m - 1) * g.ldc + g.n <= c.len(), "gemm: C too short");
        if let Some(bias) = bias {
            assert!(g.n <= bias.len(), "gemm: bias too short");
        }
        if let Some((m, ldm)) = mask {
            assert!((g.m - 1) * ldm + g.n <= m.len(), "gemm: mask too short");
        }
        assert!(
            g.seg == 0 || (bias.is_none() && mask.is_none() && !g.relu),
            "gemm: segments take no bias, ReLU or mask"
        );
        count_call(path);
        if g.seg > 0 && g.k > K_BLOCK {
            // Blocks of whole segments with C stored between them: every element still adds
            // its segments in order, and a block's panels of A and B stay in L1.
            let kb = g.seg * (K_BLOCK / g.seg).max(1);
            for p0 in (0..g.k).step_by(kb) {
                let acc = g.accumulate || p0 > 0;
                let sub = Gemm {
                    k: kb.min(g.k - p0),
                    accumulate: acc,
                    ..g
                };
                sub.dispatch(path, &a[p0 * g.csa..], &b[p0 * g.ldb..], c, None, None);
            }
            return;
        }
        g.dispatch(path, a, b, c, bias, mask)
    }

    /// [`Gemm::run_with`] after its checks.
    fn dispatch(
        &self,
        path: KernelPath,
        a: &[f32],
        b: &[f32],
        c: &mut [f32],
        bias: Option<&[f32]>,
        mask: Option<(&[f32], usize)>,
    ) {
        let g = *self;
        let bias_ptr = bias.map_or(std::ptr::null(), |s| s.as_ptr());
        let (mask_ptr, ldm) = mask.map_or((std::ptr::null(), 0), |(m, l)| (m.as_ptr(), l));
        match path {
            #[cfg(target_arch = "x86_64")]
            KernelPath::Avx512 => {
                assert!(std::arch::is_x86_feature_detected!("avx512f"));
                assert!(g.n.is_multiple_of(16), "gemm: n must be a multiple of 16");
                // SAFETY: feature checked; bounds checked above.
                unsafe {
                    avx512::gemm(
                        &g,
                        a.as_ptr(),
                        b.as_ptr(),
                        c.as_mut_ptr(),
                        bias_ptr,
                        mask_ptr,
                        ldm,
                    )
                }
            }
            #[cfg(target_arch = "x86_64")]
            KernelPath::Avx2Fma => {
                assert!(
                    std::arch::is_x86_feature_detected!("avx2")
                        && std::arch::is_x86_feature_detected!("fma")
                );
                assert!(g.n.is_multiple_of(8), "gemm: n must be a multiple of 8");
                // SAFETY: features checked; bounds checked above.
                unsafe {
                    avx2::gemm(
                        &g,
                        a.as_ptr(),
                        b.as_ptr(),
                        c.as_mut_ptr(),
                        bias_ptr,
                        mask_ptr,
                        ldm,
                    )
                }
            }
            _ => scalar(&g, a, b, c, bias, mask),
        }
    }
}

fn scalar(
    g: &Gemm,
    a: &[f32],
    b: &[f32],
    c: &mut [f32],
    bias: Option<&[f32]>,
    mask: Option<(&[f32], usize)>,
) {
    for i in 0..g.m {
        for j in 0..g.n {
            let ci = i * g.ldc + j;
            let mut s = if g.accumulate { c[ci] } else { 0.0 };
            if g.seg == 0 {
                for p in 0..g.k {
                    s = a[i * g.rsa + p * g.csa].mul_add(b[p * g.ldb + j], s);
                }
            }
            for p0 in (0..g.k).step_by(g.seg.max(1)).filter(|_| g.seg > 0) {
                let mut t = 0.0f32;
                for p in p0..(p0 + g.seg).min(g.k) {
                    t = a[i * g.rsa + p * g.csa].mul_add(b[p * g.ldb + j], t);
                }
                s += t;
            }
            if let Some(bias) = bias {
                s += bias[j];
            }
            if g.relu {
                s = s.max(0.0);
            }
            // Keep only where the mask is > 0 (NaN masks zero, like the SIMD compare).
            if let Some((m, ldm)) = mask
                && m[i * ldm + j].partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
            {
                s = 0.0;
            }
            c[ci] = s;
        }
    }
}

/// Splits `nv` vectors into at most-`max` sized chunks as evenly as possible.
#[inline]
fn chunks(nv: usize, max: usize) -> impl Iterator<Item = (usize, usize)> {
    let count = nv.div_ceil(max);
    let base = nv / count.max(1);
    let extra = nv % count.max(1);
    let mut start = 0;
    (0..count).map(move |c| {
        let len = base + usize::from(c < extra);
        let s = start;
        start += len;
        (s, len)
    })
}

macro_rules! simd_gemm {
    ($modname:ident, $feat:literal, $vt:ty, $lanes:expr, $mr:expr, $nvmax:expr,
     $zero:ident, $load:ident, $store:ident, $set1:ident, $fma:ident, $add:ident, $max:ident,
     $keep:ident) => {
        #[cfg(target_arch = "x86_64")]
        mod $modname {
            use super::Gemm;
            use std::arch::x86_64::*;

            const LANES: usize = $lanes;
            const MR: usize = $mr;

            /// The segmented form of [`micro`] (see the module docs): per segment, a chain
            /// from zero in registers, then added to the `R × V` block of C.
            ///
            /// # Safety
            /// As [`micro`].
            #[target_feature(enable = $feat)]
            #[allow(clippy::too_many_arguments)]
            unsafe fn micro_seg<const R: usize, const V: usize>(
                k: usize,
                seg: usize,
                a: *const f32,
                (rsa, csa): (usize, usize),
                b: *const f32,
                ldb: usize,
                c: *mut f32,
                ldc: usize,
                accumulate: bool,
            ) {
                unsafe {
                    if !accumulate {
                        for i in 0..R {
                            for j in 0..V {
                                $store(c.add(i * ldc + j * LANES), $zero());
                            }
                        }
                    }
                    let mut off = [0usize; R];
                    for i in 0..R {
                        off[i] = i * rsa;
                    }
                    let (mut ap, mut bp, mut left) = (a, b, k);
                    while left > 0 {
                        let len = seg.min(left);
                        let mut acc: [[$vt; V]; R] = [[$zero(); V]; R];
                        for _ in 0..len {
                            let mut bv: [$vt; V] = [$zero(); V];
                            for j in 0..V {
                                bv[j] = $load(bp.add(j * LANES));
                            }
                            for i in 0..R {
                                let av = $set1(*ap.add(off[i]));
                                for j in 0..V {
                                    acc[i][j] = $fma(av, bv[j], acc[i][j]);
                                }
                            }
                            ap = ap.add(csa);
                            bp = bp.add(ldb);
                        }
                        for i in 0..R {
                            for j in 0..V {
                                let cp = c.add(i * ldc + j * LANES);
                                $store(cp, $add($load(cp), acc[i][j]));
                            }
                        }
                        left -= len;
                    }
                }
            }

            /// Register-blocked micro-kernel: `R` rows × `V` vectors of C.
            ///
            /// # Safety
            /// The CPU must support the target feature; `a` must be readable at
            /// `i·rsa + p·csa` for `i < R`, `p < k`; `b` at `p·ldb + j` for `p < k`,
            /// `j < V·LANES`; `c` readable and writable at `i·ldc + j` for `i < R`,
            /// `j < V·LANES`; `bias` null or readable at `j < V·LANES`; `mask` null or
            /// readable at `i·ldm + j` for the same `i`, `j`.
            #[target_feature(enable = $feat)]
            #[allow(clippy::too_many_arguments)]
            unsafe fn micro<const R: usize, const V: usize>(
                k: usize,
                a: *const f32,
                rsa: usize,
                csa: usize,
                b: *const f32,
                ldb: usize,
                c: *mut f32,
                ldc: usize,
                accumulate: bool,
                bias: *const f32,
                relu: bool,
                mask: *const f32,
                ldm: usize,
            ) {
                unsafe {
                    let mut acc: [[$vt; V]; R] = [[$zero(); V]; R];
                    if accumulate {
                        for i in 0..R {
                            for j in 0..V {
                                acc[i][j] = $load(c.add(i * ldc + j * LANES));
                            }
                        }
                    }
                    let mut off = [0usize; R];
                    for i in 0..R {
                        off[i] = i * rsa;
                    }
                    let mut ap = a;
                    let mut bp = b;
                    for _ in 0..k {
                        let mut bv: [$vt; V] = [$zero(); V];
                        for j in 0..V {
                            bv[j] = $load(bp.add(j * LANES));
                        }
                        for i in 0..R {
                            let av = $set1(*ap.add(off[i]));
                            for j in 0..V {
                                acc[i][j] = $fma(av, bv[j], acc[i][j]);
                            }
                        }
                        ap = ap.add(csa);
                        bp = bp.add(ldb);
                    }
                    if !bias.is_null() {
                        for j in 0..V {
                            let bb = $load(bias.add(j * LANES));
                            for i in 0..R {
                                acc[i][j] = $add(acc[i][j], bb);
                            }
                        }
                    }
                    if relu {
                        let z = $zero();
                        for i in 0..R {
                            for j in 0..V {
                                acc[i][j] = $max(acc[i][j], z);
                            }
                        }
                    }
                    if !mask.is_null() {
                        for i in 0..R {
                            for j in 0..V {
                                let m = $load(mask.add(i * ldm + j * LANES));
                                acc[i][j] = super::$keep(acc[i][j], m);
                            }
                        }
                    }
                    for i in 0..R {
                        for j in 0..V {
                            $store(c.add(i * ldc + j * LANES), acc[i][j]);
                        }
                    }
                }
            }

            /// `R` rows of C, `v` vectors wide (`1 ≤ v ≤ NVMAX`), by one micro-kernel.
            ///
            /// # Safety
            /// As [`micro`] with `k = g.k` and the strides of `g`, for `v` vectors.
            #[target_feature(enable = $feat)]
            #[allow(clippy::too_many_arguments)]
            unsafe fn rows<const R: usize>(
                v: usize,
                g: &Gemm,
                a: *const f32,
                b: *const f32,
                c: *mut f32,
                bias: *const f32,
                mask: *const f32,
                ldm: usize,
            ) {
                macro_rules! go {
                    ($v:literal) => {
                        if g.seg > 0 {
                            micro_seg::<R, $v>(
                                g.k,
                                g.seg,
                                a,
                                (g.rsa, g.csa),
                                b,
                                g.ldb,
                                c,
                                g.ldc,
                                g.accumulate,
                            )
                        } else {
                            micro::<R, $v>(
                                g.k,
                                a,
                                g.rsa,
                                g.csa,
                                b,
                                g.ldb,
                                c,
                                g.ldc,
                                g.accumulate,
                                bias,
                                g.relu,
                                mask,
                                ldm,
                            )
                        }
                    };
                }
                unsafe {
                    match v {
                        1 => go!(1),
                        2 => go!(2),
                        3 => go!(3),
                        4 if $nvmax >= 4 => go!(4),
                        _ => unreachable!(),
                    }
                }
            }

            /// # Safety
            /// The CPU must support the target feature; all accesses described by `g`
            /// must be in bounds; `g.n % LANES == 0`.
            #[target_feature(enable = $feat)]
            pub(super) unsafe fn gemm(
                g: &Gemm,
                a: *const f32,
                b: *const f32,
                c: *mut f32,
                bias: *const f32,
                mask: *const f32,
                ldm: usize,
            ) {
                let nv = g.n / LANES;
                unsafe {
                    // A strided in `p` (`Aᵀ` products): copied once into panels of `MR` rows
                    // read in order of `p` (the same values: no bit changes).
                    let packed = if g.csa != 1 && g.k > 1 {
                        super::pack_a::<MR>(g, a)
                    } else {
                        std::ptr::null()
                    };
                    let blk = |i: usize, r: usize| {
                        if packed.is_null() {
                            (a.add(i * g.rsa), *g)
                        } else {
                            (
                                packed.add(i * g.k),
                                Gemm {
                                    rsa: 1,
                                    csa: r,
                                    ..*g
                                },
                            )
                        }
                    };
                    for (j0, v) in super::chunks(nv, $nvmax) {
                        let col = j0 * LANES;
                        let bj = b.add(col);
                        let biasj = if bias.is_null() { bias } else { bias.add(col) };
                        let mk = |i: usize| {
                            if mask.is_null() {
                                mask
                            } else {
                                mask.add(i * ldm + col)
                            }
                        };
                        let mut i = 0;
                        while i + MR <= g.m {
                            let ((ai, gi), ci) = (blk(i, MR), c.add(i * g.ldc + col));
                            rows::<MR>(v, &gi, ai, bj, ci, biasj, mk(i), ldm);
                            i += MR;
                        }
                        let rem = g.m - i;
                        if rem > 0 {
                            let ((ai, gi), ci, mi) = (blk(i, rem), c.add(i * g.ldc + col), mk(i));
                            let gi = &gi;
                            match rem {
                                1 => rows::<1>(v, gi, ai, bj, ci, biasj, mi, ldm),
                                2 => rows::<2>(v, gi, ai, bj, ci, biasj, mi, ldm),
                                3 => rows::<3>(v, gi, ai, bj, ci, biasj, mi, ldm),
                                4 => rows::<4>(v, gi, ai, bj, ci, biasj, mi, ldm),
                                5 => rows::<5>(v, gi, ai, bj, ci, biasj, mi, ldm),
                                6 => rows::<6>(v, gi, ai, bj, ci, biasj, mi, ldm),
                                7 => rows::<7>(v, gi, ai, bj, ci, biasj, mi, ldm),
                                _ => unreachable!(),
                            }
                        }
                    }
                }
            }
        }
    };
}

#[cfg(target_arch = "x86_64")]
thread_local! {
    /// This thread's panels of A ([`pack_a`]), grown to the largest GEMM seen and reused (so
    /// the hot paths allocate nothing after a warm-up).
    static PACKED_A: std::cell::RefCell<Vec<f32>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// Copies `A`'s `m × k` values into this thread's [`PACKED_A`] in panels of `MR` rows (the
/// last may be shorter): rows `i0..i0 + r` at `i0·k`, laid out `[p][r]` (so a panel reads
/// in order of `p`); returns where they start. The pointer stays valid until the next call
/// on this thread (the GEMMs, which are not re-entrant, use it before that).
///
/// # Safety
/// `a` readable at `i·rsa + p·csa` for `i < m`, `p < k`.
#[cfg(target_arch = "x86_64")]
unsafe fn pack_a<const MR: usize>(g: &Gemm, a: *const f32) -> *const f32 {
    PACKED_A.with(|cell| {
        let mut out = cell.borrow_mut();
        if out.len() < g.m * g.k {
            out.resize(g.m * g.k, 0.0);
        }
        // SAFETY: as this function's contract.
        unsafe { fill_panels::<MR>(g, a, &mut out) };
        out.as_ptr()
    })
}

/// The copy of [`pack_a`] into `out` (at least `m·k` long). Where A's rows are contiguous
/// in `i` (`rsa = 1`, every `Aᵀ` product), each value of `p` copies `MR` adjacent values per
/// full panel as one fixed-size move; the last panel and other strides go value by value.
///
/// # Safety
/// As [`pack_a`].
#[cfg(target_arch = "x86_64")]
unsafe fn fill_panels<const MR: usize>(g: &Gemm, a: *const f32, out: &mut [f32]) {
    assert!(out.len() >= g.m * g.k, "gemm: panel buffer too short");
    let full = if g.rsa == 1 { g.m / MR * MR } else { 0 };
    let dst = out.as_mut_ptr();
    for p in 0..g.k {
        let mut i0 = 0;
        while i0 < full {
            // SAFETY: `i0 + MR ≤ m`, `p < k` (the caller's promise on `a`); the panel's
            // `MR` values at `i0·k + p·MR` lie below `m·k` (asserted above).
            unsafe {
                let src = a.add(i0 + p * g.csa).cast::<[f32; MR]>().read_unaligned();
                dst.add(i0 * g.k + p * MR)
                    .cast::<[f32; MR]>()
                    .write_unaligned(src);
            }
            i0 += MR;
        }
        while i0 < g.m {
            let r = MR.min(g.m - i0);
            for ii in 0..r {
                // SAFETY: `i0 + ii < m` and `p < k`, as the caller promises; the index is
                // below `m·k`.
                unsafe {
                    *dst.add(i0 * g.k + p * r + ii) = *a.add((i0 + ii) * g.rsa + p * g.csa);
                }
            }
            i0 += r;
        }
    }
}

/// `v` where `m > 0`, else +0.0.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
fn keep_pos512(
    v: std::arch::x86_64::__m512,
    m: std::arch::x86_64::__m512,
) -> std::arch::x86_64::__m512 {
    use std::arch::x86_64::*;
    _mm512_maskz_mov_ps(_mm512_cmp_ps_mask::<_CMP_GT_OQ>(m, _mm512_setzero_ps()), v)
}

/// `v` where `m > 0`, else +0.0.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
fn keep_pos256(
    v: std::arch::x86_64::__m256,
    m: std::arch::x86_64::__m256,
) -> std::arch::x86_64::__m256 {
    use std::arch::x86_64::*;
    _mm256_and_ps(v, _mm256_cmp_ps::<_CMP_GT_OQ>(m, _mm256_setzero_ps()))
}

simd_gemm!(
    avx512,
    "avx512f",
    __m512,
    16,
    6,
    4,
    _mm512_setzero_ps,
    _mm512_loadu_ps,
    _mm512_storeu_ps,
    _mm512_set1_ps,
    _mm512_fmadd_ps,
    _mm512_add_ps,
    _mm512_max_ps,
    keep_pos512
);

simd_gemm!(
    avx2,
    "avx2,fma",
    __m256,
    8,
    6,
    2,
    _mm256_setzero_ps,
    _mm256_loadu_ps,
    _mm256_storeu_ps,
    _mm256_set1_ps,
    _mm256_fmadd_ps,
    _mm256_add_ps,
    _mm256_max_ps,
    keep_pos256
);

#[cfg(test)]
mod tests {
    use super::*;

    /// The bug: `force_path` was one process-wide switch, so a test on another thread could
    /// reset it (or set another path) mid-run, and a "same bits on every path" test then
    /// compared one path with itself and passed without testing anything.
    #[test]
    fn a_forced_path_holds_on_its_own_thread_only() {
        let detected = detected_path();
        let ((), calls) = on_path(KernelPath::Scalar, || {
            let other = std::thread::spawn(active_path).join().unwrap();
            assert_eq!(other, detected, "another thread saw this thread's path");
            assert_eq!(active_path(), KernelPath::Scalar);
            let g = Gemm::nn(2, 16, 3, 3, 16, 16);
            let mut c = vec![0.0; 32];
            g.run(&[1.0; 6], &[1.0; 48], &mut c, None);
            assert_eq!(c[0], 3.0);
        });
        assert_eq!(calls, 1, "the GEMM did not run on the forced path");
        assert_eq!(active_path(), detected, "on_path did not restore the path");
    }

    fn lcg(seed: &mut u64) -> f32 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 40) as f32 / (1u64 << 24) as f32) - 0.5
    }

    fn paths() -> Vec<KernelPath> {
        let mut v = vec![KernelPath::Scalar];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                v.push(KernelPath::Avx2Fma);
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                v.push(KernelPath::Avx512);
            }
        }
        v
    }

    /// Segments give what one zeroed GEMM per segment, then `C += it`, gives (on every
    /// path, with and without `accumulate`, `k` not a multiple of the segment), and not
    /// what one chain over all of `k` gives (so the comparison can tell them apart).
    #[test]
    fn segments_add_one_chain_per_segment_to_c() {
        let mut seed = 3u64;
        let (m, n, k, seg) = (13, 48, 23, 5);
        let a: Vec<f32> = (0..k * m).map(|_| lcg(&mut seed)).collect();
        let b: Vec<f32> = (0..k * n).map(|_| lcg(&mut seed)).collect();
        let c0: Vec<f32> = (0..m * n).map(|_| lcg(&mut seed)).collect();
        for accumulate in [false, true] {
            let mut want = if accumulate {
                c0.clone()
            } else {
                vec![0.0; m * n]
            };
            for p0 in (0..k).step_by(seg) {
                let len = seg.min(k - p0);
                let mut part = vec![0.0; m * n];
                Gemm::tn(m, n, len, m, n, n).run_with(
                    KernelPath::Scalar,
                    &a[p0 * m..],
                    &b[p0 * n..],
                    &mut part,
                    None,
                    None,
                );
                for (w, p) in want.iter_mut().zip(&part) {
                    *w += p;
                }
            }
            let mut one = c0.clone();
            let mut g1 = Gemm::tn(m, n, k, m, n, n);
            g1.accumulate = accumulate;
            g1.run_with(KernelPath::Scalar, &a, &b, &mut one, None, None);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_ne!(
                bits(&one),
                bits(&want),
                "one chain and segments agree: no test"
            );
            let mut g = Gemm::tn(m, n, k, m, n, n).segments(seg);
            g.accumulate = accumulate;
            for p in paths() {
                let mut c = c0.clone();
                g.run_with(p, &a, &b, &mut c, None, None);
                assert_eq!(bits(&c), bits(&want), "{p:?}, accumulate {accumulate}");
            }
        }
    }

    #[test]
    fn chunking_is_even() {
        let c: Vec<_> = chunks(10, 4).collect();
        assert_eq!(c, vec![(0, 4), (4, 3), (7, 3)]);
        let c: Vec<_> = chunks(7, 4).collect();
        assert_eq!(c, vec![(0, 4), (4, 3)]);
        let c: Vec<_> = chunks(1, 3).collect();
        assert_eq!(c, vec![(0, 1)]);
    }

    /// Every path gives the same bits, for both A orientations, accumulate, bias, relu,
    /// and awkward sizes.
    #[test]
    fn all_paths_bit_identical() {
        let mut seed = 7u64;
        for &(m, n, k) in &[
            (1, 16, 1),
            (13, 48, 7),
            (500, 112, 150),
            (37, 160, 13),
            (8, 64, 0),
        ] {
            for &(trans, accumulate, relu, with_bias) in &[
                (false, false, false, false),
                (true, true, true, true),
                (false, true, false, true),
                (true, false, true, false),
            ] {
                let lda = if trans { m + 3 } else { k + 2 };
                let a: Vec<f32> = (0..(m.max(k) + 3) * (m.max(k) + 3))
                    .map(|_| lcg(&mut seed))
                    .collect();
                let ldb = n + 16;
                let b: Vec<f32> = (0..k.max(1) * ldb).map(|_| lcg(&mut seed)).collect();
                let bias: Vec<f32> = (0..n).map(|_| lcg(&mut seed)).collect();
                let ldc = n + 16;
                let c0: Vec<f32> = (0..m * ldc).map(|_| lcg(&mut seed)).collect();
                let mut g = if trans {
                    Gemm::tn(m, n, k, lda, ldb, ldc)
                } else {
                    Gemm::nn(m, n, k, lda, ldb, ldc)
                };
                g.accumulate = accumulate;
                g.relu = relu;
                let mut results = Vec::new();
                let ldm = n + 5;
                let maskv: Vec<f32> = (0..m * ldm).map(|_| lcg(&mut seed)).collect();
                let use_mask = relu && accumulate;
                for p in paths() {
                    let mut c = c0.clone();
                    let mk = use_mask.then_some((&maskv[..], ldm));
                    g.run_with(p, &a, &b, &mut c, with_bias.then_some(&bias[..]), mk);
                    results.push((p, c));
                }
                // Reference in f64 for sanity.
                for i in 0..m {
                    for j in 0..n {
                        let mut s = if accumulate {
                            c0[i * ldc + j] as f64
                        } else {
                            0.0
                        };
                        for p in 0..k {
                            s += a[i * g.rsa + p * g.csa] as f64 * b[p * ldb + j] as f64;
                        }
                        if with_bias {
                            s += bias[j] as f64;
                        }
                        if relu {
                            s = s.max(0.0);
                        }
                        if use_mask && maskv[i * ldm + j] <= 0.0 {
                            s = 0.0;
                        }
                        let got = results[0].1[i * ldc + j] as f64;
                        assert!((got - s).abs() < 1e-4 * (1.0 + s.abs()), "{got} vs {s}");
                    }
                }
                for (p, c) in &results[1..] {
                    let same = c
                        .iter()
                        .zip(&results[0].1)
                        .all(|(x, y)| x.to_bits() == y.to_bits());
                    assert!(same, "path {p:?} differs from scalar for m={m} n={n} k={k}");
                }
            }
        }
    }
}
