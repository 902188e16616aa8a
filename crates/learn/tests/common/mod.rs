//! What the recurrent networks' tests (`ppo_dsrnn`, `ppo_crowdnav_pp`, `ppo_height`) share:
//! random batches, the f64 reference pieces (Linear, ReLU, tanh, PyTorch's GRU cell, masked
//! softmax, multi-head and robot–human attention, the towers), the gradient check against
//! central differences and the sequence, episode-start and seeding checks any
//! [`PolicyNet`] must pass.
#![allow(dead_code)] // each test binary uses its own subset

use herd_learn::ppo::PolicyNet;
use rand::{RngExt as _, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub fn uniform(rng: &mut ChaCha8Rng, n: usize, lo: f32, hi: f32) -> Vec<f32> {
    (0..n).map(|_| rng.random_range(lo..hi)).collect()
}

/// Observations, an initial state and per-row loss weights `w` (head) and `u` (value).
pub struct Batch {
    pub obs: Vec<f32>,
    pub state: Vec<f32>,
    pub w: Vec<f32>,
    pub u: Vec<f32>,
}

/// `steps × seqs` rows of observations uniform in ±1.5, each row then passed to
/// `fix(row index, row)`; a state uniform in ±0.8, loss weights in ±1 (drawn in that order
/// from `ChaCha8Rng::seed_from_u64(seed)`).
pub fn batch_with(
    net: &dyn PolicyNet,
    (steps, seqs): (usize, usize),
    seed: u64,
    mut fix: impl FnMut(usize, &mut [f32]),
) -> Batch {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (rows, od) = (steps * seqs, net.obs_dim());
    let mut obs = uniform(&mut rng, rows * od, -1.5, 1.5);
    for (r, row) in obs.chunks_mut(od).enumerate() {
        fix(r, row);
    }
    Batch {
        obs,
        state: uniform(&mut rng, seqs * net.state_dim(), -0.8, 0.8),
        w: uniform(&mut rng, rows * net.head_dim(), -1.0, 1.0),
        u: uniform(&mut rng, rows, -1.0, 1.0),
    }
}

pub fn f64s(v: &[f32]) -> Vec<f64> {
    v.iter().map(|&x| x as f64).collect()
}

pub fn lin(x: &[f64], w: &[f64], b: &[f64]) -> Vec<f64> {
    b.iter()
        .enumerate()
        .map(|(o, &bo)| {
            bo + x
                .iter()
                .zip(&w[o * x.len()..])
                .map(|(a, c)| a * c)
                .sum::<f64>()
        })
        .collect()
}

pub fn relu(x: Vec<f64>) -> Vec<f64> {
    x.into_iter().map(|v| v.max(0.0)).collect()
}

pub fn tanh(x: Vec<f64>) -> Vec<f64> {
    x.into_iter().map(f64::tanh).collect()
}

fn sig(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// `Σ a_i b_i` of an f64 and an f32 vector.
pub fn dot64(a: &[f64], b: &[f32]) -> f64 {
    a.iter().zip(b).map(|(&x, &y)| x * y as f64).sum()
}

/// PyTorch's GRU cell (gates r, z, n) from `[weight_ih, weight_hh, bias_ih, bias_hh]`.
pub fn gru(p: &[Vec<f64>], x: &[f64], h: &[f64]) -> Vec<f64> {
    let (gi, gh) = (lin(x, &p[0], &p[2]), lin(h, &p[1], &p[3]));
    let hd = h.len();
    (0..hd)
        .map(|j| {
            let r = sig(gi[j] + gh[j]);
            let z = sig(gi[hd + j] + gh[hd + j]);
            let n = (gi[2 * hd + j] + r * gh[2 * hd + j]).tanh();
            (1.0 - z) * n + z * h[j]
        })
        .collect()
}

/// Softmax of `s` over the entries `m` marks (others 0; all 0 when none is marked).
pub fn masked_softmax(s: &[f64], m: &[bool]) -> Vec<f64> {
    if !m.iter().any(|&v| v) {
        return vec![0.0; s.len()];
    }
    let mx = s
        .iter()
        .zip(m)
        .filter(|p| *p.1)
        .fold(f64::NEG_INFINITY, |a, (&v, _)| a.max(v));
    let e: Vec<f64> = s
        .iter()
        .zip(m)
        .map(|(&v, &k)| if k { (v - mx).exp() } else { 0.0 })
        .collect();
    let t: f64 = e.iter().sum();
    e.into_iter().map(|v| v / t).collect()
}

/// Rows of one set.
pub type Rows = [Vec<f64>];

/// PyTorch's `nn.MultiheadAttention` over one set (`q`, `k`, `v` rows of width E, key
/// mask), from `[q_proj.w, q_proj.b, k…, v…, out_proj.w, out_proj.b]`; a query with no
/// valid key gets `out_proj`'s bias.
pub fn mha(
    p: &[Vec<f64>],
    heads: usize,
    (q, k, v): (&Rows, &Rows, &Rows),
    m: &[bool],
) -> Vec<Vec<f64>> {
    let qp: Vec<Vec<f64>> = q.iter().map(|x| lin(x, &p[0], &p[1])).collect();
    let kp: Vec<Vec<f64>> = k.iter().map(|x| lin(x, &p[2], &p[3])).collect();
    let vp: Vec<Vec<f64>> = v.iter().map(|x| lin(x, &p[4], &p[5])).collect();
    let e = qp[0].len();
    let d = e / heads;
    qp.iter()
        .map(|qi| {
            let mut c = vec![0.0; e];
            for h in 0..heads {
                let cols = h * d..(h + 1) * d;
                let s: Vec<f64> = kp
                    .iter()
                    .map(|kj| dot(&qi[cols.clone()], &kj[cols.clone()]) / (d as f64).sqrt())
                    .collect();
                let a = masked_softmax(&s, m);
                for (j, vj) in vp.iter().enumerate() {
                    for col in cols.clone() {
                        c[col] += a[j] * vj[col];
                    }
                }
            }
            lin(&c, &p[6], &p[7])
        })
        .collect()
}

/// The robot–human attention from `p` = `[query.w, query.b, key.w, key.b]`:
/// `Σ_j α_j v_j`, `α = softmax over the marked j of (W_q x + b_q)·(W_k v_j + b_k)·temp`.
pub fn attend(p: &[Vec<f64>], x: &[f64], values: &Rows, m: &[bool], temp: f64) -> Vec<f64> {
    let q = lin(x, &p[0], &p[1]);
    let sc: Vec<f64> = values
        .iter()
        .map(|v| dot(&q, &lin(v, &p[2], &p[3])) * temp)
        .collect();
    let alpha = masked_softmax(&sc, m);
    (0..values[0].len())
        .map(|c| values.iter().zip(&alpha).map(|(v, a)| a * v[c]).sum())
        .collect()
}

/// The actor's and the critic's tanh towers over `x` from `p` (the actor's three Linears'
/// weight and bias, then the critic's): `(head, [value])`.
pub fn towers(p: &[Vec<f64>], x: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let tower = |k: usize| {
        let a = tanh(lin(x, &p[k], &p[k + 1]));
        let a = tanh(lin(&a, &p[k + 2], &p[k + 3]));
        lin(&a, &p[k + 4], &p[k + 5])
    };
    (tower(0), tower(6))
}

/// What the f64 reference runs over: observations `[steps·seqs, od]` and the initial
/// state `[seqs, sd]` (as f64), the shape and the episode starts `[steps·seqs]`.
pub struct Rollout<'a> {
    pub obs: Vec<f64>,
    pub state: Vec<f64>,
    pub steps: usize,
    pub seqs: usize,
    pub starts: &'a [bool],
}

/// `row(observation, state) → (head, value, next state)` over the rollout's rows in time
/// order, each sequence's state carried (zeroed where `starts` says): every row's head and
/// value.
pub fn over_rows(
    r: &Rollout<'_>,
    row: impl Fn(&[f64], &[f64]) -> (Vec<f64>, Vec<f64>, Vec<f64>),
) -> (Vec<f64>, Vec<f64>) {
    let (od, sd) = (r.obs.len() / (r.steps * r.seqs), r.state.len() / r.seqs);
    let mut st: Vec<Vec<f64>> = r.state.chunks(sd).map(|s| s.to_vec()).collect();
    let (mut head, mut value) = (Vec::new(), Vec::new());
    for t in 0..r.steps {
        for (i, s) in st.iter_mut().enumerate() {
            if r.starts[t * r.seqs + i] {
                s.fill(0.0);
            }
            let (h, v, next) = row(&r.obs[(t * r.seqs + i) * od..][..od], s);
            head.extend(h);
            value.extend(v);
            *s = next;
        }
    }
    (head, value)
}

/// The gradient check through time: [`check_gradients`] over `b` (3 steps × 2 sequences,
/// an episode starting in sequence 0 at step 1, `b.state` nonzero) against `reference`
/// (the parameters, the rollout → every row's head and value).
pub fn check_gradients_through_time<N: PolicyNet>(
    net: &mut N,
    b: &Batch,
    reference: impl Fn(&[Vec<f64>], &Rollout<'_>) -> (Vec<f64>, Vec<f64>),
) -> GradCheck {
    let (steps, seqs) = (3, 2);
    let mut starts = vec![false; steps * seqs];
    starts[seqs] = true;
    let r = Rollout {
        obs: f64s(&b.obs),
        state: f64s(&b.state),
        steps,
        seqs,
        starts: &starts,
    };
    check_gradients(net, b, (steps, seqs), &starts, |p| reference(p, &r))
}

/// What [`check_gradients`] found: the worst relative error, how many of the gradients
/// the differences give exceed 1e-6 in size, and how many there are.
pub struct GradCheck {
    pub worst: f64,
    pub nonzero: usize,
    pub total: usize,
}

/// The network's forward over `b` (`steps × seqs`, `starts`) against `reference` (the
/// parameters in `params_and_grads` order, as f64 → `(head, value)` of every row) within
/// 1e-5 relative, and the gradient of `Σ w ⊙ head + Σ u ⊙ value` in every parameter
/// against central differences of `reference` (f64, step `1e-6·max(1, |θ|)`, as
/// `herd_nn`'s layer tests) within `1e-6 + 1e-3·|∂|`. f32 outputs and gradients carry a
/// few ulp per accumulated term; any wrong term is off by far more than the tolerances.
pub fn check_gradients<N: PolicyNet>(
    net: &mut N,
    b: &Batch,
    (steps, seqs): (usize, usize),
    starts: &[bool],
    reference: impl Fn(&[Vec<f64>]) -> (Vec<f64>, Vec<f64>),
) -> GradCheck {
    net.zero_grad();
    let mut state = b.state.clone();
    let out = net.forward(&b.obs, steps, seqs, &mut state, starts);
    net.backward(&b.w, &b.u);
    let (analytic, mut p): (Vec<Vec<f32>>, Vec<Vec<f64>>) = net
        .params_and_grads()
        .iter()
        .map(|p| (p.grad.to_vec(), f64s(p.value)))
        .unzip();
    let (head, value) = reference(&p);
    for (what, got, want) in [("head", &out.head, &head), ("value", &out.value, &value)] {
        assert_eq!(got.len(), want.len(), "{what} length");
        for (k, (&g, &w)) in got.iter().zip(want).enumerate() {
            assert!(
                (g as f64 - w).abs() <= 1e-5 * (1.0 + w.abs()),
                "{what}[{k}]: {g} vs {w}"
            );
        }
    }
    let loss = |p: &[Vec<f64>]| {
        let (h, v) = reference(p);
        dot64(&h, &b.w) + dot64(&v, &b.u)
    };
    let (mut worst, mut nonzero) = (0.0f64, 0);
    for (k, g) in analytic.iter().enumerate() {
        for (i, &gi) in g.iter().enumerate() {
            let x0 = p[k][i];
            let h = 1e-6 * x0.abs().max(1.0);
            p[k][i] = x0 + h;
            let up = loss(&p);
            p[k][i] = x0 - h;
            let dn = loss(&p);
            p[k][i] = x0;
            let want = (up - dn) / (2.0 * h);
            let err = (gi as f64 - want).abs();
            worst = worst.max(err / (1e-6 + want.abs()));
            nonzero += usize::from(want.abs() > 1e-6);
            assert!(
                err <= 1e-6 + 1e-3 * want.abs(),
                "tensor {k} [{i}]: analytic {gi} vs numeric {want}"
            );
        }
    }
    let total = analytic.iter().map(Vec::len).sum();
    println!("worst relative error {worst:.2e}, {nonzero} of {total} gradients nonzero");
    GradCheck {
        worst,
        nonzero,
        total,
    }
}

/// Multiplies the parameter tensors `tensors` (indices in `params_and_grads` order) by
/// `factor`.
pub fn scale(net: &mut dyn PolicyNet, tensors: std::ops::Range<usize>, factor: f32) {
    let n = tensors.len();
    for p in net
        .params_and_grads()
        .iter_mut()
        .skip(tensors.start)
        .take(n)
    {
        p.value.iter_mut().for_each(|v| *v *= factor);
    }
}

/// Multiplies tensors `k`, `k + 1` (the actor's last Linear) by 100, undoing its 0.01
/// initial scale so the actor's path is not all near 0.
pub fn unscale_actor_out(net: &mut dyn PolicyNet, k: usize) {
    scale(net, k..k + 2, 100.0);
}

/// The same rows, steps and starts (3 steps × 2 sequences) in one call and in one call per
/// step carrying `state`: the same bits.
pub fn check_steps_at_once_equal_single_steps(net: &mut dyn PolicyNet, b: &Batch) {
    let (steps, seqs) = (3, 2);
    let starts = [false, false, true, false, false, true];
    let mut all_state = b.state.clone();
    let all = net.forward(&b.obs, steps, seqs, &mut all_state, &starts);
    let (od, hd) = (net.obs_dim(), net.head_dim());
    let mut state = b.state.clone();
    let (mut head, mut value) = (Vec::new(), Vec::new());
    for t in 0..steps {
        let rows = t * seqs..(t + 1) * seqs;
        let obs = &b.obs[rows.start * od..rows.end * od];
        let o = net.forward(obs, 1, seqs, &mut state, &starts[rows]);
        head.extend(o.head);
        value.extend(o.value);
    }
    assert_eq!(head.len(), steps * seqs * hd);
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&head), bits(&all.head));
    assert_eq!(bits(&value), bits(&all.value));
    assert_eq!(bits(&state), bits(&all_state));
    assert_ne!(state, b.state, "the state moved");
}

/// A row that starts an episode (sequence 0 at step 0 of 3 steps × 2 sequences) sees a zero
/// state, whatever `state` held: its outputs, the rows after it and the final state equal
/// a run from a zero state; without the start sequence 0's outputs differ.
pub fn check_start_gives_zero_state(net: &mut dyn PolicyNet, b: &Batch) {
    let (steps, seqs) = (3, 2);
    let sd = net.state_dim();
    let mut starts = vec![false; steps * seqs];
    starts[0] = true;
    let mut state = b.state.clone();
    let got = net.forward(&b.obs, steps, seqs, &mut state, &starts);
    let mut zstate = b.state.clone();
    zstate[..sd].fill(0.0);
    let want = net.forward(&b.obs, steps, seqs, &mut zstate, &[]);
    assert_eq!(got, want);
    assert_eq!(state, zstate);
    let mut s = b.state.clone();
    let carried = net.forward(&b.obs, steps, seqs, &mut s, &[]);
    assert_ne!(carried.value[0], want.value[0]);
    assert_eq!(carried.value[1], want.value[1]);
}

/// An episode starting mid-batch (3 steps × 1 sequence, at step 1): the rows from the start
/// on equal a fresh run of those rows from a zero state.
pub fn check_mid_batch_start_forgets(net: &mut dyn PolicyNet, b: &Batch) {
    let (od, hd) = (net.obs_dim(), net.head_dim());
    let mut state = b.state.clone();
    let got = net.forward(&b.obs, 3, 1, &mut state, &[false, true, false]);
    let mut fresh = vec![0.0; net.state_dim()];
    let want = net.forward(&b.obs[od..], 2, 1, &mut fresh, &[]);
    assert_eq!(&got.value[1..], &want.value[..]);
    assert_eq!(&got.head[hd..], &want.head[..]);
    assert_eq!(state, fresh);
}

/// Every parameter tensor's values.
pub fn weights(net: &mut dyn PolicyNet) -> Vec<Vec<f32>> {
    net.params_and_grads()
        .iter()
        .map(|p| p.value.to_vec())
        .collect()
}

/// The checks every recurrent network passes, as tests: `new(seed)` builds the network,
/// `batch(&net, steps, seqs, seed)` its random batch.
macro_rules! recurrent_net_tests {
    ($new:expr, $batch:path) => {
        /// The same rows, steps and starts in one call and in one call per step carrying
        /// `state`.
        #[test]
        fn three_steps_at_once_equal_three_single_steps_bit_for_bit() {
            let mut net = $new(8);
            let b = $batch(&net, 3, 2, 4);
            common::check_steps_at_once_equal_single_steps(&mut net, &b);
        }

        /// A row that starts an episode sees a zero state, whatever `state` held: its
        /// outputs, the rows after it and the final state equal a run from a zero state.
        #[test]
        fn an_episode_start_gives_what_a_zero_state_gives() {
            let mut net = $new(5);
            let b = $batch(&net, 3, 2, 6);
            common::check_start_gives_zero_state(&mut net, &b);
        }

        /// An episode starting mid-batch: the rows from the start on equal a fresh run of
        /// those rows from a zero state.
        #[test]
        fn an_episode_start_mid_batch_forgets_the_rows_before_it() {
            let mut net = $new(9);
            let b = $batch(&net, 3, 1, 10);
            common::check_mid_batch_start_forgets(&mut net, &b);
        }

        #[test]
        fn the_same_seed_gives_the_same_weights_and_another_seed_does_not() {
            common::check_seeding($new);
        }
    };
}
pub(crate) use recurrent_net_tests;

/// `new(seed)` twice with seed 1 gives the same weights; seed 2 changes every tensor.
pub fn check_seeding<N: PolicyNet>(new: impl Fn(u64) -> N) {
    let a = weights(&mut new(1));
    assert_eq!(a, weights(&mut new(1)));
    let b = weights(&mut new(2));
    assert_eq!(a.len(), b.len());
    for (k, (x, y)) in a.iter().zip(&b).enumerate() {
        assert_ne!(x, y, "tensor {k} ignores the seed");
    }
}
