//! DS-RNN's actor-critic (`herd_learn::ppo::DsRnn`): gradients through time against
//! central finite differences, the sequence form against step-by-step calls, episode
//! starts against a zero state, seeding, and the observation on a hand-worked state.

use herd_learn::ppo::{DsRnn, DsRnnConfig, PolicyNet, dsrnn_features, dsrnn_obs_dim};
use herd_nn::layers::Params;
use rand::{RngExt as _, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Sizes small enough for finite differences in every weight.
fn tiny() -> DsRnnConfig {
    DsRnnConfig {
        humans: 2,
        edge_embed: 3,
        edge_hidden: 4,
        attention: 3,
        node_hidden: 4,
        node_embed: 3,
        head_hidden: 5,
    }
}

fn uniform(rng: &mut ChaCha8Rng, n: usize, lo: f32, hi: f32) -> Vec<f32> {
    (0..n).map(|_| rng.random_range(lo..hi)).collect()
}

/// Observations, an initial state and per-row loss weights for `rows` rows.
struct Batch {
    obs: Vec<f32>,
    state: Vec<f32>,
    w: Vec<f32>,
    u: Vec<f32>,
}

fn batch(net: &DsRnn, steps: usize, seqs: usize, seed: u64) -> Batch {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let rows = steps * seqs;
    Batch {
        obs: uniform(&mut rng, rows * net.obs_dim(), -1.5, 1.5),
        state: uniform(&mut rng, seqs * net.state_dim(), -0.8, 0.8),
        w: uniform(&mut rng, rows * net.head_dim(), -1.0, 1.0),
        u: uniform(&mut rng, rows, -1.0, 1.0),
    }
}

fn f64s(v: &[f32]) -> Vec<f64> {
    v.iter().map(|&x| x as f64).collect()
}

fn lin(x: &[f64], w: &[f64], b: &[f64]) -> Vec<f64> {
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

fn relu(x: Vec<f64>) -> Vec<f64> {
    x.into_iter().map(|v| v.max(0.0)).collect()
}

fn tanh(x: Vec<f64>) -> Vec<f64> {
    x.into_iter().map(f64::tanh).collect()
}

fn sig(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

/// PyTorch's GRU cell (gates r, z, n) from `[weight_ih, weight_hh, bias_ih, bias_hh]`.
fn gru(p: &[Vec<f64>], x: &[f64], h: &[f64]) -> Vec<f64> {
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

/// The module docs' formula in f64, row by row, from the parameters in `params_and_grads`
/// order: `(head, value)` of every row.
fn reference(
    p: &[Vec<f64>],
    cfg: &DsRnnConfig,
    (obs, state): (&[f64], &[f64]),
    (steps, seqs): (usize, usize),
    starts: &[bool],
) -> (Vec<f64>, Vec<f64>) {
    let (n, hd) = (cfg.humans, cfg.edge_hidden);
    let (od, sd) = (dsrnn_obs_dim(n), cfg.state_dim());
    let mut st: Vec<Vec<f64>> = state.chunks(sd).map(|s| s.to_vec()).collect();
    let (mut head, mut value) = (Vec::new(), Vec::new());
    for t in 0..steps {
        for (i, s) in st.iter_mut().enumerate() {
            let row = &obs[(t * seqs + i) * od..][..od];
            if starts[t * seqs + i] {
                s.fill(0.0);
            }
            let ht = gru(&p[2..6], &relu(lin(&row[7..9], &p[0], &p[1])), &s[..hd]);
            let hs: Vec<Vec<f64>> = (0..n)
                .map(|j| {
                    let x = relu(lin(&row[9 + 2 * j..11 + 2 * j], &p[6], &p[7]));
                    gru(&p[8..12], &x, &s[hd * (1 + j)..hd * (2 + j)])
                })
                .collect();
            let q = lin(&ht, &p[12], &p[13]);
            let temp = n as f64 / (cfg.attention as f64).sqrt();
            let sc: Vec<f64> = hs
                .iter()
                .map(|h| {
                    q.iter()
                        .zip(lin(h, &p[14], &p[15]))
                        .map(|(a, b)| a * b)
                        .sum::<f64>()
                        * temp
                })
                .collect();
            let mx = sc.iter().fold(f64::NEG_INFINITY, |m, &v| m.max(v));
            let e: Vec<f64> = sc.iter().map(|v| (v - mx).exp()).collect();
            let total: f64 = e.iter().sum();
            let att: Vec<f64> = (0..hd)
                .map(|c| (0..n).map(|j| e[j] / total * hs[j][c]).sum())
                .collect();
            let u = relu(lin(&lin(&row[..7], &p[16], &p[17]), &p[18], &p[19]));
            let g = relu(lin(&[ht.clone(), att].concat(), &p[20], &p[21]));
            let hn = gru(&p[22..26], &[u, g].concat(), &s[hd * (1 + n)..]);
            let o = lin(&hn, &p[26], &p[27]);
            let tower = |k: usize| {
                let a = tanh(lin(&o, &p[k], &p[k + 1]));
                let a = tanh(lin(&a, &p[k + 2], &p[k + 3]));
                lin(&a, &p[k + 4], &p[k + 5])
            };
            head.extend(tower(28));
            value.extend(tower(34));
            *s = [ht, hs.concat(), hn].concat();
        }
    }
    (head, value)
}

fn dot64(a: &[f64], b: &[f32]) -> f64 {
    a.iter().zip(b).map(|(&x, &y)| x * y as f64).sum()
}

/// The whole network — edge GRUs through time, attention, node GRU through time, both
/// towers — over 3 steps × 2 sequences with an episode starting in sequence 0 at step 1
/// and a nonzero initial state: its outputs against the module docs' formula in f64, and
/// the gradient of `Σ w ⊙ head + Σ u ⊙ value` in every parameter against central
/// differences of that formula (f64, step `1e-6·max(1, |θ|)`, as `herd_nn`'s layer tests).
/// f32 outputs and gradients carry a few ulp per accumulated term; any wrong term is off
/// by far more than the tolerances.
#[test]
fn dsrnn_gradient_through_time_matches_finite_differences() {
    let (steps, seqs) = (3, 2);
    let mut starts = vec![false; steps * seqs];
    starts[seqs] = true;
    let cfg = tiny();
    let mut net = DsRnn::new(&cfg, 2, 3);
    // Tensors: 28 before the actor, then the actor's three Linears (weight, bias), then
    // the critic's. Undo the actor output's 0.01 scale so its path is not all near 0.
    assert_eq!(net.params_and_grads().len(), 40);
    for p in net.params_and_grads().iter_mut().skip(32).take(2) {
        p.value.iter_mut().for_each(|v| *v *= 100.0);
    }
    let b = batch(&net, steps, seqs, 17);
    net.zero_grad();
    let mut state = b.state.clone();
    let out = net.forward(&b.obs, steps, seqs, &mut state, &starts);
    net.backward(&b.w, &b.u);
    let (analytic, mut p): (Vec<Vec<f32>>, Vec<Vec<f64>>) = net
        .params_and_grads()
        .iter()
        .map(|p| (p.grad.to_vec(), f64s(p.value)))
        .unzip();
    let (obs, state0) = (f64s(&b.obs), f64s(&b.state));
    let (head, value) = reference(&p, &cfg, (&obs, &state0), (steps, seqs), &starts);
    for (what, got, want) in [("head", &out.head, &head), ("value", &out.value, &value)] {
        for (k, (&g, &w)) in got.iter().zip(want).enumerate() {
            assert!(
                (g as f64 - w).abs() <= 1e-5 * (1.0 + w.abs()),
                "{what}[{k}]: {g} vs {w}"
            );
        }
    }
    let loss = |p: &[Vec<f64>]| {
        let (h, v) = reference(p, &cfg, (&obs, &state0), (steps, seqs), &starts);
        dot64(&h, &b.w) + dot64(&v, &b.u)
    };
    let mut worst = 0.0f64;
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
            assert!(
                err <= 1e-6 + 1e-3 * want.abs(),
                "tensor {k} [{i}]: analytic {gi} vs numeric {want}"
            );
        }
    }
    println!("worst relative error {worst:.2e}");
}

/// The same rows, steps and starts in one call and in one call per step carrying `state`.
#[test]
fn three_steps_at_once_equal_three_single_steps_bit_for_bit() {
    let (steps, seqs) = (3, 2);
    let starts = [false, false, true, false, false, true];
    let mut net = DsRnn::new(&tiny(), 2, 8);
    let b = batch(&net, steps, seqs, 4);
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

/// A row that starts an episode sees a zero state, whatever `state` held: its outputs,
/// the rows after it and the final state equal a run from a zero state.
#[test]
fn an_episode_start_gives_what_a_zero_state_gives() {
    let (steps, seqs) = (3, 2);
    let mut net = DsRnn::new(&tiny(), 2, 5);
    let sd = net.state_dim();
    let b = batch(&net, steps, seqs, 6);
    // Sequence 0 starts at step 0, sequence 1 carries its state.
    let mut starts = vec![false; steps * seqs];
    starts[0] = true;
    let mut state = b.state.clone();
    let got = net.forward(&b.obs, steps, seqs, &mut state, &starts);
    let mut zeroed = b.state.clone();
    zeroed[..sd].fill(0.0);
    let mut zstate = zeroed.clone();
    let want = net.forward(&b.obs, steps, seqs, &mut zstate, &[]);
    assert_eq!(got, want);
    assert_eq!(state, zstate);
    // Without the start, sequence 0's outputs differ (the state matters).
    let mut s = b.state.clone();
    let carried = net.forward(&b.obs, steps, seqs, &mut s, &[]);
    assert_ne!(carried.value[0], want.value[0]);
    assert_eq!(carried.value[1], want.value[1]);
}

/// An episode starting mid-batch: the rows from the start on equal a fresh run of those
/// rows from a zero state.
#[test]
fn an_episode_start_mid_batch_forgets_the_rows_before_it() {
    let (steps, seqs) = (3, 1);
    let mut net = DsRnn::new(&tiny(), 2, 9);
    let b = batch(&net, steps, seqs, 10);
    let od = net.obs_dim();
    let mut state = b.state.clone();
    let got = net.forward(&b.obs, steps, seqs, &mut state, &[false, true, false]);
    let mut fresh = vec![0.0; net.state_dim()];
    let want = net.forward(&b.obs[od..], 2, seqs, &mut fresh, &[]);
    assert_eq!(&got.value[1..], &want.value[..]);
    assert_eq!(&got.head[2..], &want.head[..]);
    assert_eq!(state, fresh);
}

fn weights(net: &mut DsRnn) -> Vec<Vec<f32>> {
    net.params_and_grads()
        .iter()
        .map(|p| p.value.to_vec())
        .collect()
}

#[test]
fn the_same_seed_gives_the_same_weights_and_another_seed_does_not() {
    let cfg = tiny();
    let a = weights(&mut DsRnn::new(&cfg, 2, 1));
    assert_eq!(a, weights(&mut DsRnn::new(&cfg, 2, 1)));
    let b = weights(&mut DsRnn::new(&cfg, 2, 2));
    assert_eq!(a.len(), b.len());
    for (k, (x, y)) in a.iter().zip(&b).enumerate() {
        assert_ne!(x, y, "tensor {k} ignores the seed");
    }
}

#[test]
fn the_full_size_network_has_ds_rnn_s_shapes() {
    let mut net = DsRnn::new(&DsRnnConfig::default(), 2, 0);
    assert_eq!((net.obs_dim(), net.state_dim()), (19, 256 * 6 + 128));
    let shapes: Vec<(&str, Vec<usize>)> = net
        .params_and_grads()
        .iter()
        .map(|p| (p.name, p.shape.clone()))
        .collect();
    let w = |k: usize| shapes[k].1.clone();
    assert_eq!(w(0), vec![64, 2]); // temporal input
    assert_eq!(w(2), vec![768, 64]); // temporal GRU weight_ih
    assert_eq!(w(3), vec![768, 256]); // weight_hh
    assert_eq!(w(9), vec![768, 256]); // spatial GRU weight_hh
    assert_eq!((w(12), w(14)), (vec![64, 256], vec![64, 256])); // query, key
    assert_eq!((w(16), w(18)), (vec![3, 7], vec![64, 3])); // node
    assert_eq!(w(20), vec![64, 512]); // edge embedding
    assert_eq!((w(22), w(23)), (vec![384, 128], vec![384, 128])); // node GRU
    assert_eq!(w(26), vec![256, 128]); // output
    assert_eq!(
        (w(28), w(32), w(38)),
        (vec![256, 256], vec![2, 256], vec![1, 256])
    );
    assert_eq!(shapes.len(), 40);
}

#[test]
fn dsrnn_features_on_a_hand_worked_joint_state() {
    // px, py, vx, vy, r, gx, gy, v_pref, θ
    let robot = [1.0, 2.0, 0.5, -0.5, 0.3, 4.0, 5.0, 1.0, 0.7];
    let humans = [
        2.0, 4.0, 0.1, 0.2, 0.3, // slot 0
        -1.0, 0.5, 0.0, 0.0, 0.3, // slot 1
        9.0, 9.0, 1.0, 1.0, 0.3, // slot 2
    ];
    assert_eq!(dsrnn_obs_dim(3), 15);
    let mut out = vec![f32::NAN; 15];
    dsrnn_features(&robot, &humans, Some(&[true, true, false]), &mut out);
    let want = [
        1.0, 2.0, 0.3, 4.0, 5.0, 1.0, 0.7, // robot_node
        0.5, -0.5, // temporal edge
        1.0, 2.0, -2.0, -1.5, 15.0, 15.0, // spatial edges, slot 2 absent
    ];
    assert_eq!(out, want);
    dsrnn_features(&robot, &humans, None, &mut out);
    assert_eq!(&out[13..], &[8.0, 7.0]);
}
