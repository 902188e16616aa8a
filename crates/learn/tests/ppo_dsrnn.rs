//! DS-RNN's actor-critic (`herd_learn::ppo::DsRnn`): gradients through time against
//! central finite differences, the sequence form against step-by-step calls, episode
//! starts against a zero state, seeding, and the observation on a hand-worked state.

mod common;

use common::{
    Batch, Rollout, attend, batch_with, check_gradients_through_time, gru, lin, over_rows, relu,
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

common::recurrent_net_tests!(|seed| DsRnn::new(&tiny(), 2, seed), batch);

fn batch(net: &DsRnn, steps: usize, seqs: usize, seed: u64) -> Batch {
    batch_with(net, (steps, seqs), seed, |_, _| {})
}

/// The module docs' formula in f64, row by row, from the parameters in `params_and_grads`
/// order: `(head, value)` of every row.
fn reference(p: &[Vec<f64>], cfg: &DsRnnConfig, r: &Rollout<'_>) -> (Vec<f64>, Vec<f64>) {
    let (n, hd) = (cfg.humans, cfg.edge_hidden);
    over_rows(r, |row, s| {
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
        (h, v, [ht, hs.concat(), hn].concat())
    })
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
    let cfg = tiny();
    let mut net = DsRnn::new(&cfg, 2, 3);
    // Tensors: 28 before the actor, then the actor's three Linears (weight, bias), then
    // the critic's. Undo the actor output's 0.01 scale so its path is not all near 0.
    assert_eq!(net.params_and_grads().len(), 40);
    unscale_actor_out(&mut net, 32);
    let b = batch(&net, 3, 2, 17);
    check_gradients_through_time(&mut net, &b, |p, r| reference(p, &cfg, r));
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

#[test]
fn attention_weights_are_a_distribution_over_the_human_slots() {
    let cfg = tiny();
    let mut net = DsRnn::new(&cfg, 2, 5);
    assert!(net.attention().is_empty());
    let b = batch(&net, 3, 2, 6);
    let mut state = b.state.clone();
    net.forward(&b.obs, 3, 2, &mut state, &[]);
    let w = net.attention();
    assert_eq!(w.len(), 3 * 2 * cfg.humans);
    for row in w.chunks(cfg.humans) {
        assert!((row.iter().sum::<f32>() - 1.0).abs() < 1e-6, "{row:?}");
        assert!(row.iter().all(|&x| x > 0.0));
    }
}
