//! The composable layers (`herd_nn::layers`) and Adam: every gradient against central
//! finite differences of an f64 re-implementation of the forward pass, Adam against its
//! documented update computed in f64, masks, determinism, and bit-identity across kernel
//! paths.

mod common;

use common::Lcg;
use herd_nn::adam::{Adam, clip_grad_norm};
use herd_nn::kernel::{KernelPath, on_path, supported};
use herd_nn::layers::{
    Categorical, Conv1d, DiagGaussian, GruCell, Layer, Linear, MultiHeadAttention, Params, Relu,
    Softmax, Tanh, backward_all, forward_all,
};

fn rand_vec(r: &mut Lcg, n: usize, lo: f32, hi: f32) -> Vec<f32> {
    (0..n).map(|_| r.range(lo, hi)).collect()
}

fn f64s(v: &[f32]) -> Vec<f64> {
    v.iter().map(|&x| x as f64).collect()
}

/// `(name, value, grad)` of every parameter.
fn snapshot(p: &mut dyn Params) -> Vec<(&'static str, Vec<f32>, Vec<f32>)> {
    p.params_and_grads()
        .into_iter()
        .map(|pg| (pg.name, pg.value.to_vec(), pg.grad.to_vec()))
        .collect()
}

/// Central differences of `f` at `x` (f64, step `1e-6·max(1, |x_i|)`).
fn numeric(f: &dyn Fn(&[f64]) -> f64, x: &[f64]) -> Vec<f64> {
    let mut x = x.to_vec();
    (0..x.len())
        .map(|i| {
            let h = 1e-6 * x[i].abs().max(1.0);
            let x0 = x[i];
            x[i] = x0 + h;
            let up = f(&x);
            x[i] = x0 - h;
            let dn = f(&x);
            x[i] = x0;
            (up - dn) / (2.0 * h)
        })
        .collect()
}

/// `|a − n| <= tol · max(1, max |n|)` elementwise. f32 analytic gradients carry a few ulp
/// of relative error per accumulated term; f64 central differences with `h = 1e-6` are
/// accurate to ~1e-9, so `tol = 1e-4` leaves a wide margin and still catches any wrong
/// term (those are O(1) off).
fn assert_close(what: &str, a: &[f32], n: &[f64], tol: f64) {
    assert_eq!(a.len(), n.len(), "{what}: length");
    let scale = n.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    for (i, (&a, &n)) in a.iter().zip(n).enumerate() {
        assert!(
            (a as f64 - n).abs() <= tol * scale,
            "{what}[{i}]: analytic {a} vs numeric {n}"
        );
    }
}

fn dot(c: &[f64], y: &[f64]) -> f64 {
    c.iter().zip(y).map(|(a, b)| a * b).sum()
}

/// f64 `x Wᵀ + b` over rows.
fn linear64(x: &[f64], w: &[f64], b: &[f64], rows: usize, inp: usize, out: usize) -> Vec<f64> {
    let mut y = vec![0.0; rows * out];
    for r in 0..rows {
        for o in 0..out {
            y[r * out + o] = b[o]
                + (0..inp)
                    .map(|i| w[o * inp + i] * x[r * inp + i])
                    .sum::<f64>();
        }
    }
    y
}

#[test]
fn linear_gradients_match_finite_differences() {
    for &(inp, out, rows) in &[(7, 5, 3), (20, 33, 4), (1, 1, 1)] {
        let mut r = Lcg(11 + inp as u64);
        let mut l = Linear::new(inp, out, 3);
        let x = rand_vec(&mut r, rows * inp, -2.0, 2.0);
        let c = rand_vec(&mut r, rows * out, -1.0, 1.0);
        let y = l.forward(&x, rows);
        let dx = l.backward(&c);
        let p = snapshot(&mut l);
        let (w, b) = (f64s(&p[0].1), f64s(&p[1].1));
        let (x64, c64) = (f64s(&x), f64s(&c));
        assert_close("y", &y, &linear64(&x64, &w, &b, rows, inp, out), 1e-5);
        let fx = |v: &[f64]| dot(&c64, &linear64(v, &w, &b, rows, inp, out));
        assert_close("dx", &dx, &numeric(&fx, &x64), 1e-4);
        let fw = |v: &[f64]| dot(&c64, &linear64(&x64, v, &b, rows, inp, out));
        assert_close("dW", &p[0].2, &numeric(&fw, &w), 1e-4);
        let fb = |v: &[f64]| dot(&c64, &linear64(&x64, &w, v, rows, inp, out));
        assert_close("db", &p[1].2, &numeric(&fb, &b), 1e-4);
        assert_eq!((p[0].0, p[1].0), ("weight", "bias"));
    }
}

#[test]
fn gradients_accumulate_until_zero_grad() {
    let mut r = Lcg(5);
    let mut l = Linear::new(6, 4, 1);
    let x = rand_vec(&mut r, 12, -1.0, 1.0);
    let c = rand_vec(&mut r, 8, -1.0, 1.0);
    l.forward(&x, 2);
    l.backward(&c);
    let once = snapshot(&mut l);
    l.forward(&x, 2);
    l.backward(&c);
    let twice = snapshot(&mut l);
    for (a, b) in once.iter().zip(&twice) {
        let doubled: Vec<f32> = a.2.iter().map(|g| g + g).collect();
        assert_eq!(doubled, b.2, "{}", a.0);
    }
    l.zero_grad();
    assert!(
        snapshot(&mut l)
            .iter()
            .all(|p| p.2.iter().all(|&g| g == 0.0))
    );
}

#[test]
fn weights_changed_through_params_are_used_by_the_next_forward() {
    let mut l = Linear::new(3, 2, 9);
    let x = [1.0, 2.0, 3.0];
    let before = l.forward(&x, 1);
    for p in l.params_and_grads() {
        p.value.fill(0.5);
    }
    let after = l.forward(&x, 1);
    assert_ne!(before, after);
    assert_eq!(after, vec![0.5 * 6.0 + 0.5; 2]);
}

#[test]
fn relu_and_tanh_gradients_match_finite_differences() {
    let mut r = Lcg(7);
    let (rows, dim) = (3, 9);
    // Inputs at least 0.05 from ReLU's kink (central differences step 1e-6).
    let x: Vec<f32> = (0..rows * dim)
        .map(|_| {
            let v = r.range(-2.0, 2.0);
            if v.abs() < 0.05 { 0.5 } else { v }
        })
        .collect();
    let c = rand_vec(&mut r, rows * dim, -1.0, 1.0);
    let (x64, c64) = (f64s(&x), f64s(&c));
    let mut relu = Relu::new(dim);
    let y = relu.forward(&x, rows);
    let dx = relu.backward(&c);
    let f = |v: &[f64]| dot(&c64, &v.iter().map(|&a| a.max(0.0)).collect::<Vec<_>>());
    assert_close(
        "relu y",
        &y,
        &x64.iter().map(|&a| a.max(0.0)).collect::<Vec<_>>(),
        0.0,
    );
    assert_close("relu dx", &dx, &numeric(&f, &x64), 1e-6);
    let mut tanh = Tanh::new(dim);
    let y = tanh.forward(&x, rows);
    let dx = tanh.backward(&c);
    let f = |v: &[f64]| dot(&c64, &v.iter().map(|&a| a.tanh()).collect::<Vec<_>>());
    assert_close(
        "tanh y",
        &y,
        &x64.iter().map(|&a| a.tanh()).collect::<Vec<_>>(),
        2e-7,
    );
    assert_close("tanh dx", &dx, &numeric(&f, &x64), 1e-5);
}

fn sig(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

/// f64 GRU cell step (PyTorch's equations).
struct Gru64<'a> {
    wi: &'a [f64],
    wh: &'a [f64],
    bi: &'a [f64],
    bh: &'a [f64],
    inp: usize,
    hd: usize,
    rows: usize,
}

impl<'a> Gru64<'a> {
    /// The cell with `[weight_ih, weight_hh, bias_ih, bias_hh]` (the layer's parameter order).
    fn new(p: [&'a [f64]; 4], inp: usize, hd: usize, rows: usize) -> Gru64<'a> {
        let [wi, wh, bi, bh] = p;
        Gru64 {
            wi,
            wh,
            bi,
            bh,
            inp,
            hd,
            rows,
        }
    }

    fn step(&self, x: &[f64], h: &[f64]) -> Vec<f64> {
        let (hd, rows) = (self.hd, self.rows);
        let gi = linear64(x, self.wi, self.bi, rows, self.inp, 3 * hd);
        let gh = linear64(h, self.wh, self.bh, rows, hd, 3 * hd);
        let mut out = vec![0.0; rows * hd];
        for b in 0..rows {
            for j in 0..hd {
                let o = b * 3 * hd;
                let r = sig(gi[o + j] + gh[o + j]);
                let z = sig(gi[o + hd + j] + gh[o + hd + j]);
                let n = (gi[o + 2 * hd + j] + r * gh[o + 2 * hd + j]).tanh();
                out[b * hd + j] = (1.0 - z) * n + z * h[b * hd + j];
            }
        }
        out
    }
}

#[test]
fn gru_step_and_two_step_unroll_gradients_match_finite_differences() {
    let (inp, hd, rows) = (5, 7, 3);
    let mut r = Lcg(21);
    let mut g = GruCell::new(inp, hd, 4);
    let x1 = rand_vec(&mut r, rows * inp, -1.5, 1.5);
    let x2 = rand_vec(&mut r, rows * inp, -1.5, 1.5);
    let h0 = rand_vec(&mut r, rows * hd, -0.9, 0.9);
    let c = rand_vec(&mut r, rows * hd, -1.0, 1.0);
    // Two steps, the loss on h2; backward through time in reverse order.
    let (h1, k1) = g.forward(&x1, &h0, rows);
    let (h2, k2) = g.forward(&x2, &h1, rows);
    let (dx2, dh1) = g.backward(&k2, &c);
    let (dx1, dh0) = g.backward(&k1, &dh1);
    let p = snapshot(&mut g);
    let names: Vec<_> = p.iter().map(|q| q.0).collect();
    assert_eq!(names, ["weight_ih", "weight_hh", "bias_ih", "bias_hh"]);
    let v: Vec<Vec<f64>> = p.iter().map(|q| f64s(&q.1)).collect();
    let (x1d, x2d, h0d, cd) = (f64s(&x1), f64s(&x2), f64s(&h0), f64s(&c));
    let loss = |pv: [&[f64]; 4], x1: &[f64], x2: &[f64], h0: &[f64]| {
        let m = Gru64::new(pv, inp, hd, rows);
        dot(&cd, &m.step(x2, &m.step(x1, h0)))
    };
    let pv = [&v[0][..], &v[1][..], &v[2][..], &v[3][..]];
    let m = Gru64::new(pv, inp, hd, rows);
    assert_close("h1", &h1, &m.step(&x1d, &h0d), 1e-6);
    assert_close("h2", &h2, &m.step(&x2d, &m.step(&x1d, &h0d)), 1e-6);
    assert_close(
        "dx1",
        &dx1,
        &numeric(&|q| loss(pv, q, &x2d, &h0d), &x1d),
        1e-4,
    );
    assert_close(
        "dx2",
        &dx2,
        &numeric(&|q| loss(pv, &x1d, q, &h0d), &x2d),
        1e-4,
    );
    assert_close(
        "dh0",
        &dh0,
        &numeric(&|q| loss(pv, &x1d, &x2d, q), &h0d),
        1e-4,
    );
    for t in 0..4 {
        let f = |q: &[f64]| {
            let mut pq = pv;
            pq[t] = q;
            loss(pq, &x1d, &x2d, &h0d)
        };
        assert_close(p[t].0, &p[t].2, &numeric(&f, &v[t]), 1e-4);
    }
}

fn log_softmax64(z: &[f64]) -> Vec<f64> {
    let m = z.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let lse = z.iter().map(|v| (v - m).exp()).sum::<f64>().ln() + m;
    z.iter().map(|v| v - lse).collect()
}

#[test]
fn categorical_log_prob_and_entropy_gradients_match_finite_differences() {
    let (rows, k) = (4, 5);
    let mut r = Lcg(3);
    let z = rand_vec(&mut r, rows * k, -3.0, 3.0);
    let actions = [0usize, 4, 2, 2];
    let (cl, ch) = (
        rand_vec(&mut r, rows, -1.0, 1.0),
        rand_vec(&mut r, rows, -1.0, 1.0),
    );
    let d = Categorical::new(&z, rows, k);
    let lp = d.log_prob(&actions);
    let ent = d.entropy();
    let f_lp = |zz: &[f64]| -> Vec<f64> {
        (0..rows)
            .map(|b| log_softmax64(&zz[b * k..(b + 1) * k])[actions[b]])
            .collect()
    };
    let f_h = |zz: &[f64]| -> Vec<f64> {
        (0..rows)
            .map(|b| {
                let l = log_softmax64(&zz[b * k..(b + 1) * k]);
                -l.iter().map(|v| v.exp() * v).sum::<f64>()
            })
            .collect()
    };
    let z64 = f64s(&z);
    assert_close("log_prob", &lp, &f_lp(&z64), 1e-6);
    assert_close("entropy", &ent, &f_h(&z64), 1e-6);
    let (cl64, ch64) = (f64s(&cl), f64s(&ch));
    let g = d.log_prob_grad(&actions, &cl);
    assert_close(
        "dlogp/dz",
        &g,
        &numeric(&|q| dot(&cl64, &f_lp(q)), &z64),
        1e-5,
    );
    let g = d.entropy_grad(&ch);
    assert_close("dH/dz", &g, &numeric(&|q| dot(&ch64, &f_h(q)), &z64), 1e-5);
    // Probabilities sum to 1; a huge logit gap neither overflows nor gives NaN.
    let p = d.probs();
    for b in 0..rows {
        let s: f32 = p[b * k..(b + 1) * k].iter().sum();
        assert!((s - 1.0).abs() < 1e-6);
    }
    let e = Categorical::new(&[1000.0, -1000.0, 0.0], 1, 3);
    assert_eq!(e.log_prob(&[0]), vec![0.0]);
    assert!(e.entropy()[0].abs() < 1e-30 && e.log_probs().iter().all(|v| !v.is_nan()));
    assert_eq!(e.sample(&[0.999]), vec![0]);
    assert_eq!(Categorical::new(&[0.0, 0.0], 1, 2).sample(&[0.75]), vec![1]);
}

#[test]
fn gaussian_log_prob_and_entropy_gradients_match_finite_differences() {
    let (rows, dim) = (3, 2);
    let mut r = Lcg(8);
    let mut d = DiagGaussian::new(dim, 0.0);
    for p in d.params_and_grads() {
        p.value.copy_from_slice(&[-0.7, 0.4]);
    }
    let mean = rand_vec(&mut r, rows * dim, -1.0, 1.0);
    let act = rand_vec(&mut r, rows * dim, -2.0, 2.0);
    let c = rand_vec(&mut r, rows, -1.0, 1.0);
    let logp64 = |mu: &[f64], s: &[f64]| -> Vec<f64> {
        (0..rows)
            .map(|b| {
                (0..dim)
                    .map(|j| {
                        let u = (act[b * dim + j] as f64 - mu[b * dim + j]) / s[j].exp();
                        -0.5 * u * u - s[j] - 0.5 * (2.0 * std::f64::consts::PI).ln()
                    })
                    .sum()
            })
            .collect()
    };
    let (mu64, s64, c64) = (f64s(&mean), vec![-0.7f32 as f64, 0.4f32 as f64], f64s(&c));
    assert_close(
        "log_prob",
        &d.log_prob(&mean, &act, rows),
        &logp64(&mu64, &s64),
        1e-6,
    );
    let dmean = d.log_prob_backward(&mean, &act, rows, &c);
    assert_close(
        "dmean",
        &dmean,
        &numeric(&|q| dot(&c64, &logp64(q, &s64)), &mu64),
        1e-5,
    );
    let dls = snapshot(&mut d)[0].2.clone();
    assert_close(
        "dlog_std",
        &dls,
        &numeric(&|q| dot(&c64, &logp64(&mu64, q)), &s64),
        1e-5,
    );
    let h64 = |s: &[f64]| {
        s.iter()
            .map(|v| 0.5 + 0.5 * (2.0 * std::f64::consts::PI).ln() + v)
            .sum::<f64>()
    };
    assert_close("entropy", &[d.entropy()], &[h64(&s64)], 1e-6);
    d.zero_grad();
    d.entropy_backward(2.5);
    let dls = snapshot(&mut d)[0].2.clone();
    assert_close("dH/dlog_std", &dls, &numeric(&|q| 2.5 * h64(q), &s64), 1e-6);
    let s = d.sample(&[1.0, 2.0], &[1.0, -1.0], 1);
    assert_close(
        "sample",
        &s,
        &[1.0 + (-0.7f64).exp(), 2.0 - 0.4f64.exp()],
        1e-6,
    );
}

/// PyTorch's documented Adam (no weight decay, no amsgrad) in f64.
fn adam64(theta: &mut [f64], m: &mut [f64], v: &mut [f64], g: &[f64], t: i32, lr: f64, eps: f64) {
    let (b1, b2) = (0.9f64, 0.999f64);
    for i in 0..theta.len() {
        m[i] = b1 * m[i] + (1.0 - b1) * g[i];
        v[i] = b2 * v[i] + (1.0 - b2) * g[i] * g[i];
        let mh = m[i] / (1.0 - b1.powi(t));
        let vh = v[i] / (1.0 - b2.powi(t));
        theta[i] -= lr * mh / (vh.sqrt() + eps);
    }
}

#[test]
fn adam_follows_the_documented_update_for_three_steps() {
    let mut d = DiagGaussian::new(3, 0.0);
    for p in d.params_and_grads() {
        p.value.copy_from_slice(&[0.5, -1.0, 2.0]);
    }
    let grads = [[0.1f32, -2.0, 1e-6], [0.3, -1.0, 0.0], [-0.2, 0.5, 1e-6]];
    let mut adam = Adam::new(3e-4);
    assert_eq!(adam.eps, 1e-5);
    let (mut th, mut m, mut v) = (vec![0.5f32 as f64, -1.0, 2.0], vec![0.0; 3], vec![0.0; 3]);
    for (t, g) in grads.iter().enumerate() {
        for p in d.params_and_grads() {
            p.grad.copy_from_slice(g);
        }
        adam.step(&mut d.params_and_grads());
        adam64(
            &mut th,
            &mut m,
            &mut v,
            &f64s(g),
            t as i32 + 1,
            3e-4f32 as f64,
            1e-5f32 as f64,
        );
        // Parameters near 1 in f32: one ulp is 1.2e-7; the update is ~3e-4.
        assert_close("theta", d.log_std(), &th, 3e-7);
    }
    // First step by hand: θ − lr·g/(|g| + ε) (m̂ = g, v̂ = g²).
    let mut e = DiagGaussian::new(1, 1.0);
    for p in e.params_and_grads() {
        p.grad[0] = -0.25;
    }
    let mut a = Adam::new(0.01);
    a.step(&mut e.params_and_grads());
    let want = 1.0 + 0.01 * 0.25 / (0.25 + 1e-5);
    assert!(
        (e.log_std()[0] as f64 - want).abs() < 2e-7,
        "{}",
        e.log_std()[0]
    );
}

#[test]
fn clip_grad_norm_scales_to_the_max_norm_only_when_above_it() {
    let mut d = DiagGaussian::new(2, 0.0);
    for p in d.params_and_grads() {
        p.grad.copy_from_slice(&[3.0, 4.0]);
    }
    let n = clip_grad_norm(&mut d.params_and_grads(), 10.0);
    assert_eq!(n, 5.0);
    assert_eq!(snapshot(&mut d)[0].2, vec![3.0, 4.0]);
    let mut l = Linear::new(1, 1, 0);
    let mut both: Vec<_> = d.params_and_grads();
    both.extend(l.params_and_grads());
    both[1].grad[0] = 12.0; // linear weight grad
    both[0].grad.copy_from_slice(&[3.0, 4.0]);
    // norm sqrt(9 + 16 + 144) = 13 across tensors.
    let n = clip_grad_norm(&mut both, 0.5);
    assert_eq!(n, 13.0);
    let k = 0.5f32 / (13.0 + 1e-6);
    assert_eq!(both[0].grad.to_vec(), vec![3.0 * k, 4.0 * k]);
    assert_eq!(both[1].grad[0], 12.0 * k);
}

/// Every output bit and gradient bit of an MLP + GRU + heads forward/backward.
fn run_all(seed: u64) -> Vec<u32> {
    let mut r = Lcg(seed);
    let (rows, inp) = (5, 13);
    let mut mlp: Vec<Box<dyn Layer>> = vec![
        Box::new(Linear::new(inp, 40, seed)),
        Box::new(Tanh::new(40)),
        Box::new(Linear::new(40, 24, seed + 1)),
        Box::new(Relu::new(24)),
    ];
    let mut gru = GruCell::new(24, 17, seed + 2);
    let mut head = Linear::new(17, 4, seed + 3);
    let x = rand_vec(&mut r, rows * inp, -2.0, 2.0);
    let e = forward_all(&mut mlp, &x, rows);
    let (h, k) = gru.forward(&e, &vec![0.1; rows * 17], rows);
    let logits = head.forward(&h, rows);
    let cat = Categorical::new(&logits, rows, 4);
    let g = cat.log_prob_grad(&[0, 1, 2, 3, 0], &[1.0; 5]);
    let dh = head.backward(&g);
    let (de, _) = gru.backward(&k, &dh);
    let dx = backward_all(&mut mlp, &de);
    let mut bits: Vec<u32> = logits.iter().chain(&dx).map(|v| v.to_bits()).collect();
    let mut att = MultiHeadAttention::new(6, 5, 16, 2, seed + 4);
    let (q, kv) = (
        rand_vec(&mut r, 2 * 6, -1.0, 1.0),
        rand_vec(&mut r, 2 * 3 * 5, -1.0, 1.0),
    );
    let y = att.forward(&q, &kv, &[true, false, true, true, true, false], 2, 1, 3);
    let (dq, dkv) = att.backward(&y);
    let mut conv = Conv1d::new(2, 3, 5, 2, 2, true, 18, seed + 5);
    let xc = rand_vec(&mut r, 2 * 36, -1.0, 1.0);
    let yc = conv.forward(&xc, 2);
    let dxc = conv.backward(&yc);
    bits.extend(
        y.iter()
            .chain(&dq)
            .chain(&dkv)
            .chain(&yc)
            .chain(&dxc)
            .map(|v| v.to_bits()),
    );
    for p in snapshot(&mut att).into_iter().chain(snapshot(&mut conv)) {
        bits.extend(p.2.iter().map(|v| v.to_bits()));
    }
    for l in mlp.iter_mut() {
        for p in snapshot(l.as_mut()) {
            bits.extend(p.1.iter().chain(&p.2).map(|v| v.to_bits()));
        }
    }
    for p in snapshot(&mut gru).into_iter().chain(snapshot(&mut head)) {
        bits.extend(p.2.iter().map(|v| v.to_bits()));
    }
    bits
}

#[test]
fn same_seed_gives_the_same_bits_and_another_seed_does_not() {
    assert_eq!(run_all(1), run_all(1));
    assert_ne!(run_all(1), run_all(2));
}

#[test]
fn every_kernel_path_gives_the_same_bits() {
    let (want, n) = on_path(KernelPath::Scalar, || run_all(4));
    assert!(n > 0, "no kernel call on the scalar path");
    for path in [KernelPath::Avx2Fma, KernelPath::Avx512] {
        if !supported(path) {
            eprintln!("{path:?} not supported here: skipped");
            continue;
        }
        let (got, n) = on_path(path, || run_all(4));
        assert!(n > 0, "no kernel call on {path:?}");
        assert_eq!(got, want, "{path:?} differs from scalar");
    }
}

/// f64 multi-head attention (the module's formulas), `alpha` out for the mask checks.
#[allow(clippy::too_many_arguments)]
fn attention64(
    p: &[Vec<f64>],
    query: &[f64],
    kv: &[f64],
    mask: &[bool],
    dims: (usize, usize, usize, usize),
    batch: usize,
    lq: usize,
    lk: usize,
) -> Vec<f64> {
    attention_qkv64(p, query, (kv, kv), mask, dims, (batch, lq, lk))
}

/// [`attention64`] with keys and values from different inputs.
fn attention_qkv64(
    p: &[Vec<f64>],
    query: &[f64],
    (key, value): (&[f64], &[f64]),
    mask: &[bool],
    dims: (usize, usize, usize, usize),
    (batch, lq, lk): (usize, usize, usize),
) -> Vec<f64> {
    let (qd, kd, e, nh) = dims;
    let d = e / nh;
    let qp = linear64(query, &p[0], &p[1], batch * lq, qd, e);
    let kp = linear64(key, &p[2], &p[3], batch * lk, kd, e);
    let vp = linear64(value, &p[4], &p[5], batch * lk, kd, e);
    let mut ctx = vec![0.0; batch * lq * e];
    for b in 0..batch {
        for h in 0..nh {
            for i in 0..lq {
                let valid: Vec<usize> = (0..lk).filter(|&j| mask[b * lk + j]).collect();
                let s: Vec<f64> = valid
                    .iter()
                    .map(|&j| {
                        (0..d)
                            .map(|t| {
                                qp[(b * lq + i) * e + h * d + t] * kp[(b * lk + j) * e + h * d + t]
                            })
                            .sum::<f64>()
                            / (d as f64).sqrt()
                    })
                    .collect();
                let m = s.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                let z: f64 = s.iter().map(|v| (v - m).exp()).sum();
                for (&j, &sj) in valid.iter().zip(&s) {
                    let a = (sj - m).exp() / z;
                    for t in 0..d {
                        ctx[(b * lq + i) * e + h * d + t] += a * vp[(b * lk + j) * e + h * d + t];
                    }
                }
            }
        }
    }
    linear64(&ctx, &p[6], &p[7], batch * lq, e, e)
}

#[test]
fn attention_gradients_match_finite_differences_with_masks() {
    let (qd, kd, e, nh, batch, lq, lk) = (6, 5, 8, 2, 3, 2, 4);
    let mut r = Lcg(31);
    let mut att = MultiHeadAttention::new(qd, kd, e, nh, 2);
    let query = rand_vec(&mut r, batch * lq * qd, -1.0, 1.0);
    let kv = rand_vec(&mut r, batch * lk * kd, -1.0, 1.0);
    // Sample 0: all keys valid; 1: two masked; 2: every key masked.
    let mask = [
        true, true, true, true, false, true, false, true, false, false, false, false,
    ];
    let c = rand_vec(&mut r, batch * lq * e, -1.0, 1.0);
    let y = att.forward(&query, &kv, &mask, batch, lq, lk);
    let (dq, dkv) = att.backward(&c);
    let p = snapshot(&mut att);
    let pv: Vec<Vec<f64>> = p.iter().map(|q| f64s(&q.1)).collect();
    let (q64, kv64, c64) = (f64s(&query), f64s(&kv), f64s(&c));
    let dims = (qd, kd, e, nh);
    let f = |pv: &[Vec<f64>], q: &[f64], k: &[f64]| {
        dot(&c64, &attention64(pv, q, k, &mask, dims, batch, lq, lk))
    };
    assert_close(
        "y",
        &y,
        &attention64(&pv, &q64, &kv64, &mask, dims, batch, lq, lk),
        1e-5,
    );
    assert_close("dquery", &dq, &numeric(&|q| f(&pv, q, &kv64), &q64), 1e-4);
    assert_close("dkv", &dkv, &numeric(&|k| f(&pv, &q64, k), &kv64), 1e-4);
    for t in 0..pv.len() {
        let g = |v: &[f64]| {
            let mut pq = pv.clone();
            pq[t] = v.to_vec();
            f(&pq, &q64, &kv64)
        };
        assert_close(p[t].0, &p[t].2, &numeric(&g, &pv[t]), 1e-4);
    }
    // Masked keys: weight exactly 0, no gradient to their inputs.
    let a = att.weights().unwrap();
    for b in 0..batch {
        for h in 0..nh {
            for i in 0..lq {
                let row = &a[((b * nh + h) * lq + i) * lk..][..lk];
                for j in 0..lk {
                    if !mask[b * lk + j] {
                        assert_eq!(row[j], 0.0);
                        assert!(dkv[(b * lk + j) * kd..][..kd].iter().all(|&g| g == 0.0));
                    }
                }
                let sum: f32 = row.iter().sum();
                let any = mask[b * lk..(b + 1) * lk].iter().any(|&m| m);
                assert!(if any {
                    (sum - 1.0).abs() < 1e-6
                } else {
                    sum == 0.0
                });
            }
        }
    }
    // Every key masked: the output is out_proj.bias (context zero), finite, not NaN.
    let ob = &p[7].1;
    for i in 0..lq {
        assert_eq!(&y[(2 * lq + i) * e..][..e], &ob[..]);
    }
    assert!(y.iter().chain(&dq).chain(&dkv).all(|v| v.is_finite()));
}

/// Keys and values from different inputs (CrowdNav++'s self-attention feeds
/// `q_linear(e)`, `k_linear(e)`, `v_linear(e)` to PyTorch's attention): outputs and every
/// gradient against the f64 formula and its central differences, masks included; with
/// `key == value` it gives `forward`'s bits, and `backward`'s `∂kv` is the sum.
#[test]
fn attention_with_separate_keys_and_values_matches_finite_differences() {
    let (qd, kd, e, nh, batch, lq, lk) = (5, 4, 6, 3, 3, 3, 3);
    let mut r = Lcg(77);
    let mut att = MultiHeadAttention::new(qd, kd, e, nh, 4);
    let query = rand_vec(&mut r, batch * lq * qd, -1.0, 1.0);
    let key = rand_vec(&mut r, batch * lk * kd, -1.0, 1.0);
    let value = rand_vec(&mut r, batch * lk * kd, -1.0, 1.0);
    let mask = [true, true, true, false, true, true, false, false, false];
    let c = rand_vec(&mut r, batch * lq * e, -1.0, 1.0);
    let shape = (batch, lq, lk);
    let y = att.forward_qkv(&query, (&key, &value), &mask, shape);
    let (dq, dk, dv) = att.backward_qkv(&c);
    let p = snapshot(&mut att);
    let pv: Vec<Vec<f64>> = p.iter().map(|q| f64s(&q.1)).collect();
    let (q64, k64, v64, c64) = (f64s(&query), f64s(&key), f64s(&value), f64s(&c));
    let dims = (qd, kd, e, nh);
    let f = |pv: &[Vec<f64>], q: &[f64], k: &[f64], v: &[f64]| {
        dot(&c64, &attention_qkv64(pv, q, (k, v), &mask, dims, shape))
    };
    let want = attention_qkv64(&pv, &q64, (&k64, &v64), &mask, dims, shape);
    assert_close("y", &y, &want, 1e-5);
    assert_close(
        "dquery",
        &dq,
        &numeric(&|q| f(&pv, q, &k64, &v64), &q64),
        1e-4,
    );
    assert_close(
        "dkey",
        &dk,
        &numeric(&|k| f(&pv, &q64, k, &v64), &k64),
        1e-4,
    );
    assert_close(
        "dvalue",
        &dv,
        &numeric(&|v| f(&pv, &q64, &k64, v), &v64),
        1e-4,
    );
    for t in 0..pv.len() {
        let g = |w: &[f64]| {
            let mut pq = pv.clone();
            pq[t] = w.to_vec();
            f(&pq, &q64, &k64, &v64)
        };
        assert_close(p[t].0, &p[t].2, &numeric(&g, &pv[t]), 1e-4);
    }
    // Sample 2 has every key masked: out_proj.bias, and no gradient to its keys or values.
    assert_eq!(&y[2 * lq * e..][..e], &p[7].1[..]);
    assert!(
        dk[2 * lk * kd..]
            .iter()
            .chain(&dv[2 * lk * kd..])
            .all(|&g| g == 0.0)
    );
    // key == value: forward's bits, and forward's ∂kv = ∂key + ∂value.
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let y1 = att.forward_qkv(&query, (&key, &key), &mask, shape);
    let (dq1, dk1, dv1) = att.backward_qkv(&c);
    let y2 = att.forward(&query, &key, &mask, batch, lq, lk);
    let (dq2, dkv2) = att.backward(&c);
    assert_eq!(bits(&y1), bits(&y2));
    assert_eq!(bits(&dq1), bits(&dq2));
    let sum: Vec<f32> = dk1.iter().zip(&dv1).map(|(a, b)| a + b).collect();
    assert_eq!(bits(&sum), bits(&dkv2));
}

#[test]
fn attention_from_rng_draws_what_new_draws_from_its_seed() {
    use rand::SeedableRng;
    let mut a = MultiHeadAttention::new(3, 5, 8, 2, 13);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
    let mut b = MultiHeadAttention::from_rng(3, 5, 8, 2, &mut rng);
    assert_eq!(snapshot(&mut a), snapshot(&mut b));
    let mut c = MultiHeadAttention::from_rng(3, 5, 8, 2, &mut rng);
    assert_ne!(snapshot(&mut a), snapshot(&mut c));
}

#[test]
fn attention_output_ignores_masked_key_values() {
    let mut att = MultiHeadAttention::new(4, 3, 8, 4, 5);
    let mut r = Lcg(2);
    let q = rand_vec(&mut r, 4, -1.0, 1.0);
    let mut kv = rand_vec(&mut r, 9, -1.0, 1.0);
    let mask = [true, false, true];
    let y0 = att.forward(&q, &kv, &mask, 1, 1, 3);
    kv[3..6].copy_from_slice(&[100.0, -7.0, f32::MAX]);
    assert_eq!(att.forward(&q, &kv, &mask, 1, 1, 3), y0);
}

/// f64 Conv1d (the module's formula).
#[allow(clippy::too_many_arguments)]
fn conv64(
    x: &[f64],
    w: &[f64],
    b: &[f64],
    (ic, oc, k, stride, pad, circ, len): (usize, usize, usize, usize, usize, bool, usize),
    batch: usize,
) -> Vec<f64> {
    let lo = (len + 2 * pad - k) / stride + 1;
    let mut y = vec![0.0; batch * oc * lo];
    for bb in 0..batch {
        for o in 0..oc {
            for t in 0..lo {
                let mut s = b[o];
                for c in 0..ic {
                    for kk in 0..k {
                        let i = (t * stride + kk) as isize - pad as isize;
                        let i = if circ { i.rem_euclid(len as isize) } else { i };
                        if (0..len as isize).contains(&i) {
                            s += w[(o * ic + c) * k + kk] * x[(bb * ic + c) * len + i as usize];
                        }
                    }
                }
                y[(bb * oc + o) * lo + t] = s;
            }
        }
    }
    y
}

#[test]
fn conv1d_gradients_match_finite_differences_zero_and_circular_padding() {
    for &cfg in &[
        (2, 3, 3, 1, 1, false, 9),
        (3, 4, 5, 2, 2, true, 12),
        (1, 2, 4, 3, 0, false, 10),
    ] {
        let (ic, oc, k, stride, pad, circ, len) = cfg;
        let batch = 2;
        let mut conv = Conv1d::new(ic, oc, k, stride, pad, circ, len, 6);
        let mut r = Lcg(40 + k as u64);
        let x = rand_vec(&mut r, batch * ic * len, -1.0, 1.0);
        let c = rand_vec(&mut r, batch * conv.out_dim(), -1.0, 1.0);
        let y = conv.forward(&x, batch);
        let dx = conv.backward(&c);
        let p = snapshot(&mut conv);
        let (w, b, x64, c64) = (f64s(&p[0].1), f64s(&p[1].1), f64s(&x), f64s(&c));
        assert_close("y", &y, &conv64(&x64, &w, &b, cfg, batch), 1e-5);
        assert_close(
            "dx",
            &dx,
            &numeric(&|v| dot(&c64, &conv64(v, &w, &b, cfg, batch)), &x64),
            1e-4,
        );
        assert_close(
            "dW",
            &p[0].2,
            &numeric(&|v| dot(&c64, &conv64(&x64, v, &b, cfg, batch)), &w),
            1e-4,
        );
        assert_close(
            "db",
            &p[1].2,
            &numeric(&|v| dot(&c64, &conv64(&x64, &w, v, cfg, batch)), &b),
            1e-4,
        );
    }
}

#[test]
fn circular_padding_wraps_around_the_scan() {
    // A single tap-3 all-ones kernel, zero bias: y[t] = x[t−1] + x[t] + x[t+1] (mod len).
    let mut conv = Conv1d::new(1, 1, 3, 1, 1, true, 5, 0);
    for p in conv.params_and_grads() {
        let v = if p.name == "weight" { 1.0 } else { 0.0 };
        p.value.fill(v);
    }
    let y = conv.forward(&[1.0, 2.0, 3.0, 4.0, 5.0], 1);
    assert_eq!(y, vec![5.0 + 1.0 + 2.0, 6.0, 9.0, 12.0, 4.0 + 5.0 + 1.0]);
    let mut zero = Conv1d::new(1, 1, 3, 1, 1, false, 5, 0);
    for p in zero.params_and_grads() {
        let v = if p.name == "weight" { 1.0 } else { 0.0 };
        p.value.fill(v);
    }
    assert_eq!(
        zero.forward(&[1.0, 2.0, 3.0, 4.0, 5.0], 1),
        vec![3.0, 6.0, 9.0, 12.0, 9.0]
    );
    assert_eq!(zero.params_and_grads()[0].shape, vec![1, 1, 3]);
}

#[test]
fn categorical_with_a_masked_action_has_finite_entropy_and_no_nan_gradient() {
    let z = [0.3, f32::NEG_INFINITY, -0.2, 1.1];
    let d = Categorical::new(&z, 1, 4);
    assert_eq!(d.probs()[1], 0.0);
    let h = d.entropy()[0];
    let want = -log_softmax64(&[0.3, -0.2, 1.1])
        .iter()
        .map(|l| l.exp() * l)
        .sum::<f64>();
    assert!((h as f64 - want).abs() < 1e-6, "{h} vs {want}");
    let g = d.entropy_grad(&[1.0]);
    assert!(g.iter().all(|v| v.is_finite()) && g[1] == 0.0, "{g:?}");
    let g = d.log_prob_grad(&[3], &[1.0]);
    assert!(g.iter().all(|v| v.is_finite()) && g[1] == 0.0, "{g:?}");
    assert_ne!(d.sample(&[0.5])[0], 1);
}

fn softmax64(x: &[f64]) -> Vec<f64> {
    let m = x.iter().fold(f64::NEG_INFINITY, |m, &v| m.max(v));
    let e: Vec<f64> = x.iter().map(|&v| (v - m).exp()).collect();
    let s: f64 = e.iter().sum();
    e.iter().map(|v| v / s).collect()
}

#[test]
fn softmax_gradients_match_finite_differences() {
    let mut r = Lcg(13);
    let (rows, dim) = (4, 5);
    let mut x = rand_vec(&mut r, rows * dim, -3.0, 3.0);
    // A row far from 0 (the max is subtracted: no overflow) and a row of ties.
    x[..dim].iter_mut().for_each(|v| *v += 80.0);
    x[dim..2 * dim].fill(0.25);
    let c = rand_vec(&mut r, rows * dim, -1.0, 1.0);
    let (x64, c64) = (f64s(&x), f64s(&c));
    let sm = |v: &[f64]| -> Vec<f64> { v.chunks(dim).flat_map(softmax64).collect() };
    let mut s = Softmax::new(dim);
    let y = s.forward(&x, rows);
    let dx = s.backward(&c);
    assert_close("softmax y", &y, &sm(&x64), 1e-6);
    for row in y.chunks(dim) {
        let total: f32 = row.iter().sum();
        assert!((total - 1.0).abs() < 1e-6, "row sums to {total}");
    }
    let f = |v: &[f64]| dot(&c64, &sm(v));
    assert_close("softmax dx", &dx, &numeric(&f, &x64), 1e-5);
}

#[test]
fn gru_from_rng_draws_what_new_draws_from_its_seed() {
    use rand::SeedableRng;
    let mut a = GruCell::new(3, 4, 21);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
    let mut b = GruCell::from_rng(3, 4, &mut rng);
    assert_eq!(snapshot(&mut a), snapshot(&mut b));
    let mut c = GruCell::from_rng(3, 4, &mut rng);
    assert_ne!(snapshot(&mut a), snapshot(&mut c));
}
