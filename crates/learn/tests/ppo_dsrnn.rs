//! DS-RNN's actor-critic (`herd_learn::ppo::DsRnn`): gradients through time against
//! central finite differences, the sequence form against step-by-step calls, episode
//! starts against a zero state, seeding, and the observation on a hand-worked state.

mod common;

use common::{
    Batch, attend, batch_with, check_gradients, check_mid_batch_start_forgets, check_seeding,
    check_start_gives_zero_state, check_steps_at_once_equal_single_steps, f64s, gru, lin, relu,
    towers, unscale_actor_out,
};
use herd_learn::ppo::{DsRnn, DsRnnConfig, PolicyNet, dsrnn_features, dsrnn_obs_dim};
use herd_nn::layers::Params;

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

fn batch(net: &DsRnn, steps: usize, seqs: usize, seed: u64) -> Batch {
    batch_with(net, (steps, seqs), seed, |_, _| {})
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
            let temp = n as f64 / (cfg.attention as f64).sqrt();
            let att = attend(&p[12..16], &ht, &hs, &vec![true; n], temp);
            let u = relu(lin(&lin(&row[..7], &p[16], &p[17]), &p[18], &p[19]));
            let g = relu(lin(&[ht.clone(), att].concat(), &p[20], &p[21]));
            let hn = gru(&p[22..26], &[u, g].concat(), &s[hd * (1 + n)..]);
            let o = lin(&hn, &p[26], &p[27]);
            let (h, v) = towers(&p[28..], &o);
            head.extend(h);
            value.extend(v);
            *s = [ht, hs.concat(), hn].concat();
        }
    }
    (head, value)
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
    unscale_actor_out(&mut net, 32);
    let b = batch(&net, steps, seqs, 17);
    let (obs, state0) = (f64s(&b.obs), f64s(&b.state));
    check_gradients(&mut net, &b, (steps, seqs), &starts, |p| {
        reference(p, &cfg, (&obs, &state0), (steps, seqs), &starts)
    });
}

/// The same rows, steps and starts in one call and in one call per step carrying `state`.
#[test]
fn three_steps_at_once_equal_three_single_steps_bit_for_bit() {
    let mut net = DsRnn::new(&tiny(), 2, 8);
    let b = batch(&net, 3, 2, 4);
    check_steps_at_once_equal_single_steps(&mut net, &b);
}

/// A row that starts an episode sees a zero state, whatever `state` held: its outputs,
/// the rows after it and the final state equal a run from a zero state.
#[test]
fn an_episode_start_gives_what_a_zero_state_gives() {
    let mut net = DsRnn::new(&tiny(), 2, 5);
    let b = batch(&net, 3, 2, 6);
    check_start_gives_zero_state(&mut net, &b);
}

/// An episode starting mid-batch: the rows from the start on equal a fresh run of those
/// rows from a zero state.
#[test]
fn an_episode_start_mid_batch_forgets_the_rows_before_it() {
    let mut net = DsRnn::new(&tiny(), 2, 9);
    let b = batch(&net, 3, 1, 10);
    check_mid_batch_start_forgets(&mut net, &b);
}

#[test]
fn the_same_seed_gives_the_same_weights_and_another_seed_does_not() {
    let cfg = tiny();
    check_seeding(|seed| DsRnn::new(&cfg, 2, seed));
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
