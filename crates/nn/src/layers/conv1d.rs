//! PyTorch's `nn.Conv1d` (one group, no dilation) over rows `[in_ch, len]`, with zero or
//! circular padding (`padding_mode="circular"`, for a 360° lidar scan):
//!
//! ```text
//! y[o, t] = b[o] + Σ_{c, κ} W[o, c, κ] · x[c, t·stride + κ − pad]     t < len_out
//! len_out = (len + 2·pad − kernel)/stride + 1
//! ```
//!
//! where an index outside `[0, len)` reads 0 (zero padding) or wraps modulo `len`
//! (circular). Computed as im2col + one GEMM; backward is the GEMM's transpose and a
//! col2im scatter-add in a fixed order.

use super::dense::Dense;
use super::{Layer, ParamGrad, Params};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A 1-D convolution layer; `weight` `[out_ch, in_ch, kernel]`, `bias` `[out_ch]`.
#[derive(Debug, Clone)]
pub struct Conv1d {
    in_ch: usize,
    len: usize,
    kernel: usize,
    stride: usize,
    pad: usize,
    circular: bool,
    d: Dense,
    /// im2col of the last forward and its batch size.
    cache: Option<(Vec<f32>, usize)>,
    /// Every output's runs of taps ([`Conv1d::runs`]), fixed by the shape: worked out once.
    runs: Vec<(usize, usize, usize, usize)>,
}

impl Conv1d {
    /// `in_ch → out_ch` channels over inputs of length `len`; PyTorch's default
    /// initialisation (`U(±1/√(in_ch·kernel))`, weight then bias) from
    /// `ChaCha8Rng::seed_from_u64(seed)`.
    ///
    /// # Panics
    /// If `kernel == 0`, `stride == 0`, `len + 2·pad < kernel`, or circular padding wider
    /// than `len`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        in_ch: usize,
        out_ch: usize,
        kernel: usize,
        stride: usize,
        pad: usize,
        circular: bool,
        len: usize,
        seed: u64,
    ) -> Conv1d {
        assert!(
            kernel > 0 && stride > 0,
            "Conv1d: kernel and stride must be > 0"
        );
        assert!(
            len + 2 * pad >= kernel,
            "Conv1d: kernel longer than the padded input"
        );
        assert!(
            !circular || pad <= len,
            "Conv1d: circular padding wider than the input"
        );
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut d = Dense::zeros(in_ch * kernel, out_ch);
        let k = 1.0f32 / ((in_ch * kernel) as f32).sqrt();
        d.init_weight(&mut rng, k);
        d.init_bias(&mut rng, k);
        let mut conv = Conv1d {
            in_ch,
            len,
            kernel,
            stride,
            pad,
            circular,
            d,
            cache: None,
            runs: Vec::new(),
        };
        conv.runs = conv.runs();
        conv
    }

    /// Output length.
    pub fn len_out(&self) -> usize {
        (self.len + 2 * self.pad - self.kernel) / self.stride + 1
    }

    /// Where output `t` reads its taps: `(first, lo, hi)`, tap `κ ∈ lo..hi` reads input
    /// `first + κ − lo` (wrapped modulo `len` if circular), taps outside `lo..hi` read 0.
    /// With zero padding the taps read a contiguous run of the input; with circular padding
    /// every tap reads (`lo = 0`, `hi = kernel`) and the index wraps.
    fn taps(&self, t: usize) -> (usize, usize, usize) {
        let start = (t * self.stride) as isize - self.pad as isize;
        let n = self.len as isize;
        if self.circular {
            return (start.rem_euclid(n) as usize, 0, self.kernel);
        }
        let lo = (-start).clamp(0, self.kernel as isize) as usize;
        let hi = (n - start).clamp(lo as isize, self.kernel as isize) as usize;
        ((start + lo as isize) as usize, lo, hi)
    }

    /// Every output's runs of taps, `(t, κ₀, i₀, n)`: taps `κ₀..κ₀ + n` of output `t` read
    /// the inputs `i₀..i₀ + n`; in order of `t`, then `κ` (one run per output with zero
    /// padding; circular padding starts a new run where the index wraps to 0).
    fn runs(&self) -> Vec<(usize, usize, usize, usize)> {
        let mut out = Vec::with_capacity(2 * self.len_out());
        for t in 0..self.len_out() {
            let (mut i, mut kk, hi) = self.taps(t);
            while kk < hi {
                let n = (hi - kk).min(self.len - i);
                out.push((t, kk, i, n));
                kk += n;
                i = 0;
            }
        }
        out
    }

    fn im2col(&self, x: &[f32], batch: usize) -> Vec<f32> {
        let (lo, w, k) = (self.len_out(), self.in_ch * self.kernel, self.kernel);
        let mut cols = vec![0.0; batch * lo * w];
        for (xb, cb) in x
            .chunks_exact(self.in_ch * self.len)
            .zip(cols.chunks_exact_mut(lo * w))
        {
            for &(t, k0, i0, n) in &self.runs {
                let row = &mut cb[t * w..(t + 1) * w];
                for (c, xc) in xb.chunks_exact(self.len).enumerate() {
                    copy_short(&mut row[c * k + k0..c * k + k0 + n], &xc[i0..i0 + n]);
                }
            }
        }
        cols
    }

    /// `[batch, rows, cols]` → `[batch, cols, rows]`.
    fn transpose(x: &[f32], batch: usize, rows: usize, cols: usize) -> Vec<f32> {
        let mut y = vec![0.0; batch * rows * cols];
        for (xb, yb) in x
            .chunks_exact(rows * cols)
            .zip(y.chunks_exact_mut(rows * cols))
        {
            for (c, yc) in yb.chunks_exact_mut(rows).enumerate() {
                for (v, e) in yc.iter_mut().zip(xb[c..].iter().step_by(cols)) {
                    *v = *e;
                }
            }
        }
        y
    }
}

/// `dst.copy_from_slice(src)` for the few values of one run of taps (a kernel's width), as at
/// most two fixed-size moves where a call to `memcpy` per run would cost more than the copy.
#[inline(always)]
fn copy_short(dst: &mut [f32], src: &[f32]) {
    let n = dst.len();
    assert_eq!(n, src.len(), "Conv1d: run lengths");
    if n >= 16 {
        dst.copy_from_slice(src);
    } else if n >= 8 {
        dst[..8].copy_from_slice(&src[..8]);
        dst[n - 8..][..8].copy_from_slice(&src[n - 8..][..8]);
    } else if n >= 4 {
        dst[..4].copy_from_slice(&src[..4]);
        dst[n - 4..][..4].copy_from_slice(&src[n - 4..][..4]);
    } else {
        for (d, v) in dst.iter_mut().zip(src) {
            *d = *v;
        }
    }
}

impl Params for Conv1d {
    fn params_and_grads(&mut self) -> Vec<ParamGrad<'_>> {
        let (o, c, k) = (self.d.out, self.in_ch, self.kernel);
        let [mut w, b] = self.d.params("weight", "bias");
        w.shape = vec![o, c, k];
        vec![w, b]
    }
    fn zero_grad(&mut self) {
        self.d.zero_grad();
    }
}

impl Layer for Conv1d {
    fn in_dim(&self) -> usize {
        self.in_ch * self.len
    }
    fn out_dim(&self) -> usize {
        self.d.out * self.len_out()
    }
    fn forward(&mut self, x: &[f32], batch: usize) -> Vec<f32> {
        assert_eq!(
            x.len(),
            batch * self.in_dim(),
            "Conv1d::forward: input length"
        );
        let cols = self.im2col(x, batch);
        let lo = self.len_out();
        let yt = self.d.forward(&cols, batch * lo); // [batch·lo, out]
        let y = Conv1d::transpose(&yt, batch, lo, self.d.out);
        self.cache = Some((cols, batch));
        y
    }
    fn backward(&mut self, grad_out: &[f32]) -> Vec<f32> {
        let (cols, batch) = self
            .cache
            .as_ref()
            .expect("Conv1d::backward before forward");
        let batch = *batch;
        assert_eq!(
            grad_out.len(),
            batch * self.out_dim(),
            "Conv1d::backward: grad length"
        );
        let (lo, out, w) = (self.len_out(), self.d.out, self.in_ch * self.kernel);
        let dyt = Conv1d::transpose(grad_out, batch, out, lo);
        let dcols = self.d.backward(cols, &dyt, batch * lo);
        // col2im: every input's sum in the order of `t`, then `κ`.
        let k = self.kernel;
        let mut dx = vec![0.0; batch * self.in_dim()];
        for (db, gb) in dx
            .chunks_exact_mut(self.in_ch * self.len)
            .zip(dcols.chunks_exact(lo * w))
        {
            for &(t, k0, i0, n) in &self.runs {
                let row = &gb[t * w..(t + 1) * w];
                for (c, dc) in db.chunks_exact_mut(self.len).enumerate() {
                    let src = &row[c * k + k0..c * k + k0 + n];
                    for (d, r) in dc[i0..i0 + n].iter_mut().zip(src) {
                        *d += r;
                    }
                }
            }
        }
        dx
    }
}
