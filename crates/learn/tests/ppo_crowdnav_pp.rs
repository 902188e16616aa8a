//! CrowdNav++'s actor-critic (`herd_learn::ppo::CrowdnavPp`): outputs and gradients through
//! time against the module docs' formula in f64 and its central differences, the sequence
//! form against step-by-step calls, episode starts against a zero state, seeding, masked
//! humans, and the observation on a hand-worked state (sorting, prediction, padding).

use herd_learn::ppo::{
    CrowdnavPp, CrowdnavPpConfig, Joint, PolicyNet, crowdnav_pp_features, crowdnav_pp_features_dt,
    crowdnav_pp_obs_dim,
};
use herd_nn::layers::Params;
use rand::{RngExt as _, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Sizes small enough for finite differences in every weight.
fn tiny() -> CrowdnavPpConfig {
    CrowdnavPpConfig {
        humans: 3,
        robot_embed: 4,
        human_embed_hidden: 3,
        self_attn: 4,
        heads: 2,
        human_embed: 3,
        attention: 3,
        node_embed: 2,
        node_hidden: 3,
        head_hidden: 4,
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

/// Random observations whose masks cycle through: every human detected, the first two,
/// none, the first one.
fn batch(net: &CrowdnavPp, steps: usize, seqs: usize, seed: u64) -> Batch {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (rows, od, n) = (steps * seqs, net.obs_dim(), net.config().humans);
    let mut obs = uniform(&mut rng, rows * od, -1.5, 1.5);
    for (r, row) in obs.chunks_mut(od).enumerate() {
        let detected = [n, 2, 0, 1][r % 4].min(n);
        for (j, m) in row[od - n..].iter_mut().enumerate() {
            *m = if j < detected { 1.0 } else { 0.0 };
        }
    }
    Batch {
        obs,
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

fn dotf(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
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

/// Softmax of `s` over the entries `valid` marks (others 0; none valid: all 0).
fn masked_softmax(s: &[f64], valid: &[bool]) -> Vec<f64> {
    let mx = s
        .iter()
        .zip(valid)
        .filter(|v| *v.1)
        .fold(f64::NEG_INFINITY, |m, v| m.max(*v.0));
    let e: Vec<f64> = s
        .iter()
        .zip(valid)
        .map(|(&v, &ok)| if ok { (v - mx).exp() } else { 0.0 })
        .collect();
    let total: f64 = e.iter().sum();
    e.iter()
        .map(|&v| if total > 0.0 { v / total } else { 0.0 })
        .collect()
}

/// One row per slot.
type Slots = [Vec<f64>];

/// PyTorch's multi-head attention (`p`: q, k, v, out projections' weight, bias) of the
/// slots' queries `q`, keys `k`, values `v` (each one row per slot), keys masked.
fn mha(
    p: &[Vec<f64>],
    (q, k, v): (&Slots, &Slots, &Slots),
    valid: &[bool],
    heads: usize,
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
                    .map(|kj| dotf(&qi[cols.clone()], &kj[cols.clone()]) / (d as f64).sqrt())
                    .collect();
                let a = masked_softmax(&s, valid);
                for (j, vj) in vp.iter().enumerate() {
                    for t in cols.clone() {
                        c[t] += a[j] * vj[t];
                    }
                }
            }
            lin(&c, &p[6], &p[7])
        })
        .collect()
}

/// One row's node-GRU input `[ReLU(W_u R), ReLU(W_g A)]` from its observation `row`.
fn node_input(p: &[Vec<f64>], cfg: &CrowdnavPpConfig, row: &[f64]) -> Vec<f64> {
    let n = cfg.humans;
    let robot = [&row[7..9], &row[..7]].concat();
    let r = relu(lin(&robot, &p[0], &p[1]));
    let valid: Vec<bool> = row[9 + 12 * n..].iter().map(|&m| m > 0.5).collect();
    let e: Vec<Vec<f64>> = (0..n)
        .map(|j| {
            let s = &row[9 + 12 * j..9 + 12 * (j + 1)];
            relu(lin(&relu(lin(s, &p[2], &p[3])), &p[4], &p[5]))
        })
        .collect();
    let proj = |k: usize| -> Vec<Vec<f64>> { e.iter().map(|x| lin(x, &p[k], &p[k + 1])).collect() };
    let (q, k, v) = (proj(6), proj(8), proj(10));
    let z = mha(&p[12..20], (&q, &k, &v), &valid, cfg.heads);
    let s: Vec<Vec<f64>> = z.iter().map(|x| relu(lin(x, &p[20], &p[21]))).collect();
    let a = lin(&r, &p[22], &p[23]);
    let temp = n as f64 / (cfg.attention as f64).sqrt();
    let sc: Vec<f64> = s
        .iter()
        .map(|sj| dotf(&a, &lin(sj, &p[24], &p[25])) * temp)
        .collect();
    let alpha = masked_softmax(&sc, &valid);
    let att: Vec<f64> = (0..cfg.human_embed)
        .map(|c| (0..n).map(|j| alpha[j] * s[j][c]).sum())
        .collect();
    let u = relu(lin(&r, &p[26], &p[27]));
    let g = relu(lin(&att, &p[28], &p[29]));
    [u, g].concat()
}

/// The module docs' formula in f64, row by row, from the parameters in `params_and_grads`
/// order: `(head, value)` of every row.
fn reference(
    p: &[Vec<f64>],
    cfg: &CrowdnavPpConfig,
    (obs, state): (&[f64], &[f64]),
    (steps, seqs): (usize, usize),
    starts: &[bool],
) -> (Vec<f64>, Vec<f64>) {
    let (od, sd) = (crowdnav_pp_obs_dim(cfg.humans), cfg.state_dim());
    let mut st: Vec<Vec<f64>> = state.chunks(sd).map(|s| s.to_vec()).collect();
    let (mut head, mut value) = (Vec::new(), Vec::new());
    for t in 0..steps {
        for (i, s) in st.iter_mut().enumerate() {
            let row = &obs[(t * seqs + i) * od..][..od];
            if starts[t * seqs + i] {
                s.fill(0.0);
            }
            let hn = gru(&p[30..34], &node_input(p, cfg, row), s);
            let o = lin(&hn, &p[34], &p[35]);
            let tower = |k: usize| {
                let a = tanh(lin(&o, &p[k], &p[k + 1]));
                let a = tanh(lin(&a, &p[k + 2], &p[k + 3]));
                lin(&a, &p[k + 4], &p[k + 5])
            };
            head.extend(tower(36));
            value.extend(tower(42));
            *s = hn;
        }
    }
    (head, value)
}

fn dot64(a: &[f64], b: &[f32]) -> f64 {
    a.iter().zip(b).map(|(&x, &y)| x * y as f64).sum()
}

/// The whole network — embeddings, self-attention with masks (all detected, some, none),
/// robot–human attention, node GRU through time, both towers — over 3 steps × 2 sequences
/// with an episode starting in sequence 0 at step 1 and a nonzero initial state: its
/// outputs against the module docs' formula in f64, and the gradient of
/// `Σ w ⊙ head + Σ u ⊙ value` in every parameter against central differences of that
/// formula (f64, step `1e-6·max(1, |θ|)`, as `herd_nn`'s layer tests).
#[test]
fn crowdnav_pp_gradient_through_time_matches_finite_differences() {
    let (steps, seqs) = (3, 2);
    let mut starts = vec![false; steps * seqs];
    starts[seqs] = true;
    let cfg = tiny();
    let mut net = CrowdnavPp::new(&cfg, 2, 3);
    // Tensors: 36 before the actor, then the actor's three Linears (weight, bias), then
    // the critic's. Undo the actor output's 0.01 scale so its path is not all near 0.
    assert_eq!(net.params_and_grads().len(), 48);
    for p in net.params_and_grads().iter_mut().skip(40).take(2) {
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
    let mut net = CrowdnavPp::new(&tiny(), 2, 8);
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
    let mut net = CrowdnavPp::new(&tiny(), 2, 5);
    let sd = net.state_dim();
    let b = batch(&net, steps, seqs, 6);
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
    let mut net = CrowdnavPp::new(&tiny(), 2, 9);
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

/// Undetected slots do not move any output: changing their 12 values (to anything, the
/// padding included) gives the same bits, in a row with some humans detected and in a row
/// with none, whose outputs and gradients stay finite.
#[test]
fn undetected_humans_do_not_move_the_outputs_and_a_row_with_none_is_finite() {
    let cfg = tiny();
    let mut net = CrowdnavPp::new(&cfg, 2, 11);
    let (od, n) = (net.obs_dim(), cfg.humans);
    // Rows: the first two humans detected (row 0 of `batch`'s cycle is all, so use 4 rows).
    let b = batch(&net, 4, 1, 12);
    let mut state = b.state.clone();
    let out = net.forward(&b.obs, 4, 1, &mut state, &[]);
    net.zero_grad();
    net.backward(&b.w, &b.u);
    let finite = out.head.iter().chain(&out.value).all(|v| v.is_finite());
    let grads_finite = net
        .params_and_grads()
        .iter()
        .all(|p| p.grad.iter().all(|g| g.is_finite()));
    assert!(finite && grads_finite);
    let mut moved = b.obs.clone();
    // Row 1: slot 2 undetected; row 2: every slot undetected.
    for (row, slots) in [(1usize, 2..n), (2, 0..n)] {
        for j in slots {
            let e = &mut moved[row * od + 9 + 12 * j..][..12];
            e.iter_mut()
                .enumerate()
                .for_each(|(t, v)| *v = 40.0 - t as f32);
        }
    }
    let mut s2 = b.state.clone();
    let out2 = net.forward(&moved, 4, 1, &mut s2, &[]);
    assert_eq!(out, out2);
    assert_eq!(state, s2);
    // A detected human does move them.
    moved[9] += 0.5;
    let mut s3 = b.state.clone();
    assert_ne!(net.forward(&moved, 4, 1, &mut s3, &[]).value, out.value);
}

fn weights(net: &mut CrowdnavPp) -> Vec<Vec<f32>> {
    net.params_and_grads()
        .iter()
        .map(|p| p.value.to_vec())
        .collect()
}

#[test]
fn the_same_seed_gives_the_same_weights_and_another_seed_does_not() {
    let cfg = tiny();
    let a = weights(&mut CrowdnavPp::new(&cfg, 2, 1));
    assert_eq!(a, weights(&mut CrowdnavPp::new(&cfg, 2, 1)));
    let b = weights(&mut CrowdnavPp::new(&cfg, 2, 2));
    assert_eq!(a.len(), b.len());
    for (k, (x, y)) in a.iter().zip(&b).enumerate() {
        assert_ne!(x, y, "tensor {k} ignores the seed");
    }
}

#[test]
fn the_full_size_network_has_crowdnav_pp_s_shapes() {
    let mut net = CrowdnavPp::new(&CrowdnavPpConfig::default(), 2, 0);
    assert_eq!((net.obs_dim(), net.state_dim()), (9 + 13 * 20, 128));
    let shapes: Vec<(&str, Vec<usize>)> = net
        .params_and_grads()
        .iter()
        .map(|p| (p.name, p.shape.clone()))
        .collect();
    let w = |k: usize| shapes[k].1.clone();
    assert_eq!(w(0), vec![256, 9]); // robot_linear
    assert_eq!((w(2), w(4)), (vec![128, 12], vec![512, 128])); // embedding_layer
    assert_eq!(
        (w(6), w(8), w(10)),
        (vec![512, 512], vec![512, 512], vec![512, 512])
    );
    assert_eq!((shapes[12].0, w(12)), ("q_proj.weight", vec![512, 512]));
    assert_eq!((shapes[18].0, w(18)), ("out_proj.weight", vec![512, 512]));
    assert_eq!(w(20), vec![256, 512]); // spatial_linear
    assert_eq!((w(22), w(24)), (vec![64, 256], vec![64, 256])); // robot–human attention
    assert_eq!((w(26), w(28)), (vec![64, 256], vec![64, 256])); // node embeddings
    assert_eq!((w(30), w(31)), (vec![384, 128], vec![384, 128])); // node GRU
    assert_eq!(w(34), vec![256, 128]); // output
    assert_eq!(
        (w(36), w(40), w(46)),
        (vec![256, 256], vec![2, 256], vec![1, 256])
    );
    assert_eq!(shapes.len(), 48);
}

#[test]
fn config_validation_names_the_field() {
    let mut c = CrowdnavPpConfig::default();
    assert_eq!(c.validate("ppo.net."), Ok(()));
    c.heads = 3;
    let e = c.validate("ppo.net.").unwrap_err();
    assert!(e.starts_with("ppo.net.self_attn = 512"), "{e}");
    c.heads = 8;
    c.attention = 0;
    let e = c.validate("ppo.net.").unwrap_err();
    assert!(e.starts_with("ppo.net.attention = 0"), "{e}");
    let unknown = toml::from_str::<CrowdnavPpConfig>("humans = 5\nhidden = 3");
    assert!(unknown.is_err());
    let some: CrowdnavPpConfig = toml::from_str("humans = 5").unwrap();
    assert_eq!((some.humans, some.self_attn), (5, 512));
}

/// Spatial edge row `k` of an observation.
fn edges(out: &[f32], k: usize) -> &[f32] {
    &out[9 + 12 * k..9 + 12 * (k + 1)]
}

#[test]
fn crowdnav_pp_features_on_a_hand_worked_joint_state() {
    // px, py, vx, vy, r, gx, gy, v_pref, θ
    let robot = [1.0, 2.0, 0.5, -0.5, 0.3, 4.0, 5.0, 1.0, 0.7];
    let humans = [
        2.0, 4.0, 0.5, 1.0, 0.3, // slot 0: 2.24 m away
        -1.0, 0.5, 0.0, 0.0, 0.3, // slot 1: 2.5 m
        9.0, 9.0, 1.0, 1.0, 0.3, // slot 2: 10.6 m
        1.5, 2.0, -1.0, 0.0, 0.3, // slot 3: 0.5 m, nearest
    ];
    let n = 4;
    assert_eq!(crowdnav_pp_obs_dim(n), 9 + 13 * 4);
    let mut out = vec![f32::NAN; crowdnav_pp_obs_dim(n)];
    let mask = [true, true, false, true];
    let j = Joint {
        robot: &robot,
        humans: &humans,
        mask: Some(&mask),
        lidar: &[],
    };
    crowdnav_pp_features(&j, &mut out);
    let node = [1.0, 2.0, 0.3, 4.0, 5.0, 1.0, 0.7, 0.5, -0.5];
    assert_eq!(&out[..9], &node);
    // p_h + 0.25·k·v_h − p_r, k = 0..5, nearest first.
    let slot3 = [
        0.5, 0.0, 0.25, 0.0, 0.0, 0.0, -0.25, 0.0, -0.5, 0.0, -0.75, 0.0,
    ];
    let slot0 = [
        1.0, 2.0, 1.125, 2.25, 1.25, 2.5, 1.375, 2.75, 1.5, 3.0, 1.625, 3.25,
    ];
    let slot1 = [-2.0, -1.5].repeat(6);
    let slot2 = [
        8.0, 7.0, 8.25, 7.25, 8.5, 7.5, 8.75, 7.75, 9.0, 8.0, 9.25, 8.25,
    ];
    assert_eq!(edges(&out, 0), &slot3);
    assert_eq!(edges(&out, 1), &slot0);
    assert_eq!(edges(&out, 2), &slot1[..]);
    assert_eq!(edges(&out, 3), &[15.0; 12]); // slot 2 undetected: padding, last
    assert_eq!(&out[9 + 48..], &[1.0, 1.0, 1.0, 0.0]);
    // Every slot detected: slot 2 joins, farthest.
    crowdnav_pp_features(&Joint { mask: None, ..j }, &mut out);
    assert_eq!(edges(&out, 3), &slot2);
    assert_eq!(&out[9 + 48..], &[1.0; 4]);
    // None detected: all padding, mask all 0.
    crowdnav_pp_features(
        &Joint {
            mask: Some(&[false; 4]),
            ..j
        },
        &mut out,
    );
    assert!(out[9..9 + 48].iter().all(|&v| v == 15.0));
    assert_eq!(&out[9 + 48..], &[0.0; 4]);
    // Another prediction step: 0.5 s apart.
    crowdnav_pp_features_dt(&j, 0.5, &mut out);
    assert_eq!(&edges(&out, 0)[..6], &[0.5, 0.0, 0.0, 0.0, -0.5, 0.0]);
}

/// `[train.net] kind = "crowdnav_pp"`: its features and network, and `humans` checked
/// against the world's slots, naming the field and the fix.
#[test]
fn kind_crowdnav_pp_builds_its_network_and_checks_the_world_s_humans() {
    use herd_learn::ppo::{Head, PpoConfig, PpoPolicy};
    use herd_nn::layers::DiagGaussian;
    let cfg: PpoConfig = toml::from_str("[net]\nkind = \"crowdnav_pp\"\nhumans = 4").unwrap();
    assert_eq!(cfg.net.kind(), "crowdnav_pp");
    assert_eq!(cfg.net.features(4).0, crowdnav_pp_obs_dim(4));
    let policy = PpoPolicy::new(&cfg, 4, Head::Gaussian(DiagGaussian::new(2, 0.0)));
    assert_eq!(policy.net.obs_dim(), crowdnav_pp_obs_dim(4));
    assert_eq!(policy.net.state_dim(), 128);
    let env = herd_sim::EnvConfig {
        humans: 4,
        ..herd_sim::EnvConfig::default()
    };
    assert_eq!(cfg.validate_for(&env), Ok(()));
    let env5 = herd_sim::EnvConfig { humans: 5, ..env };
    let e = cfg.validate_for(&env5).unwrap_err();
    assert!(
        e.contains("train.net.humans = 4") && e.contains("set train.net.humans = 5"),
        "{e}"
    );
    let bad: PpoConfig = toml::from_str("[net]\nkind = \"crowdnav_pp\"\nheads = 3").unwrap();
    assert!(bad.validate().unwrap_err().starts_with("ppo.net.self_attn"));
}
