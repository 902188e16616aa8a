//! CrowdNav++'s actor-critic (`herd_learn::ppo::CrowdnavPp`): outputs and gradients through
//! time against the module docs' formula in f64 and its central differences, the sequence
//! form against step-by-step calls, episode starts against a zero state, seeding, masked
//! humans, and the observation on a hand-worked state (sorting, prediction, padding).

use herd_learn::ppo::{
    CrowdnavPp, CrowdnavPpConfig, Joint, PolicyNet, crowdnav_pp_features, crowdnav_pp_features_dt,
    crowdnav_pp_obs_dim,
};
use herd_nn::layers::Params;

mod common;

use common::{
    Batch, Rollout, attend, batch_with, check_gradients_through_time, gru, lin, mha, over_rows,
    relu, scale, towers, unscale_actor_out,
};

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

common::recurrent_net_tests!(|seed| CrowdnavPp::new(&tiny(), 2, seed), batch);

/// Random observations whose masks cycle through: every human detected, the first two,
/// none, the first one.
fn batch(net: &CrowdnavPp, steps: usize, seqs: usize, seed: u64) -> Batch {
    let (od, n) = (net.obs_dim(), net.config().humans);
    batch_with(net, (steps, seqs), seed, |r, row| {
        let detected = [n, 2, 0, 1][r % 4].min(n);
        for (j, m) in row[od - n..].iter_mut().enumerate() {
            *m = if j < detected { 1.0 } else { 0.0 };
        }
    })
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
    let z = mha(&p[12..20], cfg.heads, (&q, &k, &v), &valid);
    let s: Vec<Vec<f64>> = z.iter().map(|x| relu(lin(x, &p[20], &p[21]))).collect();
    let temp = n as f64 / (cfg.attention as f64).sqrt();
    let att = attend(&p[22..26], &r, &s, &valid, temp);
    let u = relu(lin(&r, &p[26], &p[27]));
    let g = relu(lin(&att, &p[28], &p[29]));
    [u, g].concat()
}

/// The module docs' formula in f64, row by row, from the parameters in `params_and_grads`
/// order: `(head, value)` of every row.
fn reference(p: &[Vec<f64>], cfg: &CrowdnavPpConfig, r: &Rollout<'_>) -> (Vec<f64>, Vec<f64>) {
    over_rows(r, |row, s| {
        let hn = gru(&p[30..34], &node_input(p, cfg, row), s);
        let o = lin(&hn, &p[34], &p[35]);
        let (h, v) = towers(&p[36..], &o);
        (h, v, hn)
    })
}

/// The whole network — embeddings, self-attention with masks (all detected, some, none),
/// robot–human attention, node GRU through time, both towers — over 3 steps × 2 sequences
/// with an episode starting in sequence 0 at step 1 and a nonzero initial state: its
/// outputs against the module docs' formula in f64, and the gradient of
/// `Σ w ⊙ head + Σ u ⊙ value` in every parameter against central differences of that
/// formula (f64, step `1e-6·max(1, |θ|)`, as `herd_nn`'s layer tests).
#[test]
fn crowdnav_pp_gradient_through_time_matches_finite_differences() {
    let cfg = tiny();
    let mut net = CrowdnavPp::new(&cfg, 2, 3);
    // Tensors: 36 before the actor, then the actor's three Linears (weight, bias), then
    // the critic's. Undo the actor output's 0.01 scale so its path is not all near 0.
    assert_eq!(net.params_and_grads().len(), 48);
    unscale_actor_out(&mut net, 40);
    // Sharper attention than PyTorch's init gives (its scores near 0 make every slot's
    // self-attention output nearly the same mean, so the robot–human attention's weights
    // would hardly matter): q_linear, k_linear, the self-attention's q and k projections
    // and the robot–human query and key scaled up.
    scale(&mut net, 6..10, 3.0);
    scale(&mut net, 12..16, 3.0);
    scale(&mut net, 22..26, 4.0);
    let b = batch(&net, 3, 2, 17);
    check_gradients_through_time(&mut net, &b, |p, r| reference(p, &cfg, r));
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

#[test]
fn attention_weights_are_per_human_slot_zero_where_undetected() {
    let cfg = tiny();
    let mut net = CrowdnavPp::new(&cfg, 2, 11);
    let n = cfg.humans;
    assert!(net.attention().is_empty());
    let b = batch(&net, 4, 1, 12);
    let mut state = b.state.clone();
    net.forward(&b.obs, 4, 1, &mut state, &[]);
    let w = net.attention().to_vec();
    assert_eq!(w.len(), 4 * n);
    // `batch`'s rows cycle through detections: row 0 all, row 1 the first two, row 2 none.
    let sum = |row: usize| w[row * n..(row + 1) * n].iter().sum::<f32>();
    assert!((sum(0) - 1.0).abs() < 1e-6 && w[..n].iter().all(|&x| x > 0.0));
    assert!((sum(1) - 1.0).abs() < 1e-6 && w[n + 2..2 * n].iter().all(|&x| x == 0.0));
    assert!(w[2 * n..3 * n].iter().all(|&x| x == 0.0));
}
