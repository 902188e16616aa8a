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
        Conv1d {
            in_ch,
            len,
            kernel,
            stride,
            pad,
            circular,
            d,
            cache: None,
        }
    }

    /// Output length.
    pub fn len_out(&self) -> usize {
        (self.len + 2 * self.pad - self.kernel) / self.stride + 1
    }

    /// Input index read by output `t`, tap `κ`, or `None` (zero padding).
    fn src(&self, t: usize, kk: usize) -> Option<usize> {
        let i = (t * self.stride + kk) as isize - self.pad as isize;
        let n = self.len as isize;
        if self.circular {
            Some(i.rem_euclid(n) as usize)
        } else {
            (0..n).contains(&i).then_some(i as usize)
        }
    }

    fn im2col(&self, x: &[f32], batch: usize) -> Vec<f32> {
        let (lo, w) = (self.len_out(), self.in_ch * self.kernel);
        let mut cols = vec![0.0; batch * lo * w];
        for b in 0..batch {
            for t in 0..lo {
                for c in 0..self.in_ch {
                    for kk in 0..self.kernel {
                        if let Some(i) = self.src(t, kk) {
                            cols[(b * lo + t) * w + c * self.kernel + kk] =
                                x[(b * self.in_ch + c) * self.len + i];
                        }
                    }
                }
            }
        }
        cols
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
        let out = self.d.out;
        let mut y = vec![0.0; batch * out * lo];
        for b in 0..batch {
            for t in 0..lo {
                for o in 0..out {
                    y[(b * out + o) * lo + t] = yt[(b * lo + t) * out + o];
                }
            }
        }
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
        let mut dyt = vec![0.0; batch * lo * out];
        for b in 0..batch {
            for t in 0..lo {
                for o in 0..out {
                    dyt[(b * lo + t) * out + o] = grad_out[(b * out + o) * lo + t];
                }
            }
        }
        let dcols = self.d.backward(cols, &dyt, batch * lo);
        let mut dx = vec![0.0; batch * self.in_dim()];
        for b in 0..batch {
            for t in 0..lo {
                for c in 0..self.in_ch {
                    for kk in 0..self.kernel {
                        if let Some(i) = self.src(t, kk) {
                            dx[(b * self.in_ch + c) * self.len + i] +=
                                dcols[(b * lo + t) * w + c * self.kernel + kk];
                        }
                    }
                }
            }
        }
        dx
    }
}
