//! `y = x Wᵀ + b` over rows, with `W` in PyTorch's `[out, in]` layout and lazily packed
//! padded copies for the GEMM (whose SIMD paths need output widths that are multiples
//! of 16). Shared by [`super::Linear`], [`super::GruCell`], [`super::Conv1d`] and
//! [`super::MultiHeadAttention`].

use crate::kernel::Gemm;
use crate::model::pad16;
use rand::RngExt as _;
use rand_chacha::ChaCha8Rng;

/// A dense map and its gradients.
#[derive(Debug, Clone)]
pub(crate) struct Dense {
    /// Input width.
    pub inp: usize,
    /// Output width.
    pub out: usize,
    /// `W`, `[out, inp]`.
    pub w: Vec<f32>,
    /// `b`, `[out]`.
    pub b: Vec<f32>,
    /// `∂L/∂W`, `[out, inp]`.
    pub gw: Vec<f32>,
    /// `∂L/∂b`, `[out]`.
    pub gb: Vec<f32>,
    /// `Wᵀ`, `[inp, pad16(out)]`, zero-padded.
    wt: Vec<f32>,
    /// `b`, `[pad16(out)]`, zero-padded.
    bp: Vec<f32>,
    /// `W`, `[out, pad16(inp)]`, zero-padded; empty where `inp` is a multiple of 16 (`W`
    /// serves as it is).
    wp: Vec<f32>,
    /// Whether `wt`, `bp`, `wp` match `w`, `b`.
    fresh: bool,
}

/// Copies `rows` rows of width `w` into rows of width `ld >= w` (zero-padded).
fn pad_rows(x: &[f32], rows: usize, w: usize, ld: usize) -> Vec<f32> {
    let mut p = vec![0.0; rows * ld];
    for r in 0..rows {
        p[r * ld..r * ld + w].copy_from_slice(&x[r * w..(r + 1) * w]);
    }
    p
}

/// The first `w` columns of `rows` rows of stride `ld`.
fn unpad_rows(x: &[f32], rows: usize, w: usize, ld: usize) -> Vec<f32> {
    let mut p = Vec::with_capacity(rows * w);
    for r in 0..rows {
        p.extend_from_slice(&x[r * ld..r * ld + w]);
    }
    p
}

impl Dense {
    /// All zeros.
    pub fn zeros(inp: usize, out: usize) -> Dense {
        Dense {
            inp,
            out,
            w: vec![0.0; out * inp],
            b: vec![0.0; out],
            gw: vec![0.0; out * inp],
            gb: vec![0.0; out],
            wt: Vec::new(),
            bp: Vec::new(),
            wp: Vec::new(),
            fresh: false,
        }
    }

    /// Draws `W` (row-major) from `U(−bound, bound)`.
    pub fn init_weight(&mut self, rng: &mut ChaCha8Rng, bound: f32) {
        for v in &mut self.w {
            *v = rng.random_range(-bound..bound);
        }
        self.fresh = false;
    }

    /// Draws `b` from `U(−bound, bound)`.
    pub fn init_bias(&mut self, rng: &mut ChaCha8Rng, bound: f32) {
        for v in &mut self.b {
            *v = rng.random_range(-bound..bound);
        }
        self.fresh = false;
    }

    fn pack(&mut self) {
        if self.fresh {
            return;
        }
        let (inp, out) = (self.inp, self.out);
        let (op, ip) = (pad16(out), pad16(inp));
        // The buffers keep their size (the padding stays zero), so a repack after every
        // optimiser step allocates nothing; `Wᵀ` is written in 16 × 16 tiles, which keeps
        // both sides of the transpose in cache.
        self.wt.resize(inp * op, 0.0);
        self.bp.resize(op, 0.0);
        const T: usize = 16;
        for o0 in (0..out).step_by(T) {
            let oh = T.min(out - o0);
            for i0 in (0..inp).step_by(T) {
                let ih = T.min(inp - i0);
                let mut tile = [[0.0f32; T]; T];
                for (oo, row) in tile.iter_mut().enumerate().take(oh) {
                    let at = (o0 + oo) * inp + i0;
                    row[..ih].copy_from_slice(&self.w[at..at + ih]);
                }
                let rows = self.wt[i0 * op..].chunks_exact_mut(op).take(ih);
                for (ii, row) in rows.enumerate() {
                    for (d, t) in row[o0..o0 + oh].iter_mut().zip(&tile) {
                        *d = t[ii];
                    }
                }
            }
        }
        // `W` itself serves where its rows need no padding (`input_grad` reads it then).
        if ip != inp {
            self.wp.resize(out * ip, 0.0);
            for o in 0..out {
                self.wp[o * ip..o * ip + inp].copy_from_slice(&self.w[o * inp..(o + 1) * inp]);
            }
        }
        self.bp[..out].copy_from_slice(&self.b);
        self.fresh = true;
    }

    /// `y = x Wᵀ + b`, `x` `[rows, inp]` → `[rows, out]`.
    pub fn forward(&mut self, x: &[f32], rows: usize) -> Vec<f32> {
        assert_eq!(x.len(), rows * self.inp, "dense forward: input length");
        self.pack();
        let op = pad16(self.out);
        let mut y = vec![0.0; rows * op];
        Gemm::nn(rows, op, self.inp, self.inp, op, op).run(x, &self.wt, &mut y, Some(&self.bp));
        if op == self.out {
            return y;
        }
        unpad_rows(&y, rows, self.out, op)
    }

    /// Adds `∂L/∂W = dyᵀ x`, `∂L/∂b = Σ_rows dy` and returns `∂L/∂x = dy W`.
    pub fn backward(&mut self, x: &[f32], dy: &[f32], rows: usize) -> Vec<f32> {
        self.grad_segments(x, dy, rows, rows.max(1));
        self.input_grad(dy, rows)
    }

    /// Adds `∂L/∂W` and `∂L/∂b` of `rows` rows taken in segments of `seg` rows, bit for bit
    /// what one [`Dense::backward`] per segment, in row order, adds: per segment `∂W +=
    /// (its own dyᵀ x, a chain from zero)`; `∂b += dy` row after row.
    pub fn grad_segments(&mut self, x: &[f32], dy: &[f32], rows: usize, seg: usize) {
        assert_eq!(dy.len(), rows * self.out, "dense backward: grad length");
        assert_eq!(x.len(), rows * self.inp, "dense backward: input length");
        let (inp, out) = (self.inp, self.out);
        let ip = pad16(inp);
        if rows == 0 {
            // One backward of no rows adds a zero matrix (turning −0 into +0).
            self.gw.iter_mut().for_each(|g| *g += 0.0);
            return;
        }
        let g = Gemm::tn(out, ip, rows, out, ip, ip).acc().segments(seg);
        if ip == inp {
            g.run(dy, x, &mut self.gw, None);
        } else {
            let xp = pad_rows(x, rows, inp, ip);
            let mut gw = pad_rows(&self.gw, out, inp, ip);
            g.run(dy, &xp, &mut gw, None);
            self.gw = unpad_rows(&gw, out, inp, ip);
        }
        for r in 0..rows {
            for o in 0..out {
                self.gb[o] += dy[r * out + o];
            }
        }
    }

    /// `∂L/∂x = dy W` (`dy` `[rows, out]` → `[rows, inp]`); adds no gradient.
    pub fn input_grad(&mut self, dy: &[f32], rows: usize) -> Vec<f32> {
        assert_eq!(dy.len(), rows * self.out, "dense backward: grad length");
        self.pack();
        let (inp, out) = (self.inp, self.out);
        let ip = pad16(inp);
        let mut dx = vec![0.0; rows * ip];
        let w = if ip == inp { &self.w } else { &self.wp };
        Gemm::nn(rows, ip, out, out, ip, ip).run(dy, w, &mut dx, None);
        if ip == inp {
            return dx;
        }
        unpad_rows(&dx, rows, inp, ip)
    }

    /// `W` and `b` with their gradients, named `wname` and `bname`; marks the packed
    /// copies stale.
    pub fn params(
        &mut self,
        wname: &'static str,
        bname: &'static str,
    ) -> [super::ParamGrad<'_>; 2] {
        self.fresh = false;
        [
            super::ParamGrad {
                name: wname,
                shape: vec![self.out, self.inp],
                value: &mut self.w,
                grad: &mut self.gw,
            },
            super::ParamGrad {
                name: bname,
                shape: vec![self.out],
                value: &mut self.b,
                grad: &mut self.gb,
            },
        ]
    }

    /// Zeroes the gradients.
    pub fn zero_grad(&mut self) {
        self.gw.fill(0.0);
        self.gb.fill(0.0);
    }
}
