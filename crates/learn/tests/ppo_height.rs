//! HEIGHT's actor-critic (`herd_learn::ppo::HeightNet`): outputs and gradients through
//! time against the formula in f64 and its central finite differences, the sequence form
//! against step-by-step calls, episode starts against a zero state, seeding, masked and
//! undetected humans, the lidar's sizes, the observation on a hand-worked state, and the
//! config's checks against the world.

use herd_learn::ppo::{
    HeightConfig, HeightNet, Joint, MIN_RAYS, PolicyNet, PpoConfig, PpoNet, height_features,
    height_obs_dim, lidar_len_out,
};
use herd_nn::layers::Params;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

mod common;

use common::{
    Batch, Rollout, attend, batch_with, check_gradients_through_time, gru, lin, mha, over_rows,
    relu, scale, towers, uniform, unscale_actor_out,
};

/// Sizes small enough for finite differences in every weight; 82 rays leave the lidar
/// 82 → 37 → 17 → 7 → 2 long, so the flatten's channel-major order is exercised.
fn tiny() -> HeightConfig {
    HeightConfig {
        humans: 3,
        rays: 82,
        robot_embed: 3,
        self_attn: 4,
        heads: 2,
        human_embed: 3,
        attention: 3,
        lidar_channels: [2, 2, 3, 2],
        lidar_embed: 3,
        node_embed: 4,
        node_hidden: 4,
        head_hidden: 5,
    }
}

common::recurrent_net_tests!(|seed| HeightNet::new(&tiny(), 3, seed), batch);

/// Observations (random values, masks 0/1 with some rows detecting nobody, ranges ≥ 0),
/// an initial state and per-row loss weights.
fn batch(net: &HeightNet, steps: usize, seqs: usize, seed: u64) -> Batch {
    let n = net.config().humans;
    batch_with(net, (steps, seqs), seed, |r, row| {
        let detected = (r * 2 + 1) % (n + 2); // 1, 3, 0, 2, 4 → capped at n
        for (j, m) in row[5 + 4 * n..5 + 5 * n].iter_mut().enumerate() {
            *m = if j < detected { 1.0 } else { 0.0 };
        }
        for l in &mut row[5 + 5 * n..] {
            *l = l.abs() * 3.0; // ranges ≥ 0
        }
    })
}

/// PyTorch's `nn.Conv1d` (stride 2, no padding) on `x` `[in, len]` with `w`
/// `[out, in, k]`: `[out, len_out]`, channel-major.
fn conv(x: &[f64], ch: usize, w: &[f64], b: &[f64], k: usize) -> Vec<f64> {
    let len = x.len() / ch;
    let lo = (len - k) / 2 + 1;
    let mut y = vec![0.0; b.len() * lo];
    for (o, &bo) in b.iter().enumerate() {
        for t in 0..lo {
            let mut acc = bo;
            for c in 0..ch {
                for kk in 0..k {
                    acc += w[(o * ch + c) * k + kk] * x[c * len + t * 2 + kk];
                }
            }
            y[o * lo + t] = acc;
        }
    }
    y
}

/// The module docs' formula in f64, row by row, from the parameters in
/// `params_and_grads` order: `(head, value)` of every row.
fn reference(p: &[Vec<f64>], cfg: &HeightConfig, r: &Rollout<'_>) -> (Vec<f64>, Vec<f64>) {
    let n = cfg.humans;
    over_rows(r, |row, s| {
        let r = relu(lin(&row[..5], &p[0], &p[1]));
        let m: Vec<bool> = row[5 + 4 * n..5 + 5 * n].iter().map(|&v| v > 0.5).collect();
        let e: Vec<Vec<f64>> = (0..n)
            .map(|j| relu(lin(&row[5 + 4 * j..9 + 4 * j], &p[2], &p[3])))
            .collect();
        let q: Vec<Vec<f64>> = e.iter().map(|x| lin(x, &p[4], &p[5])).collect();
        let k: Vec<Vec<f64>> = e.iter().map(|x| lin(x, &p[6], &p[7])).collect();
        let v: Vec<Vec<f64>> = e.iter().map(|x| lin(x, &p[8], &p[9])).collect();
        let z = mha(&p[10..18], cfg.heads, (&q, &k, &v), &m);
        let sj: Vec<Vec<f64>> = z.iter().map(|x| relu(lin(x, &p[18], &p[19]))).collect();
        let temp = n as f64 / (cfg.attention as f64).sqrt();
        let att = attend(&p[20..24], &r, &sj, &m, temp);
        let mut x = row[5 + 5 * n..].to_vec();
        let mut ch = 1;
        for (c, &kk) in [10, 5, 5, 5].iter().enumerate() {
            x = relu(conv(&x, ch, &p[24 + 2 * c], &p[25 + 2 * c], kk));
            ch = cfg.lidar_channels[c];
        }
        let l = relu(lin(&x, &p[32], &p[33]));
        let u = relu(lin(&r, &p[34], &p[35]));
        let g = relu(lin(&att, &p[36], &p[37]));
        let o = relu(lin(&l, &p[38], &p[39]));
        let h = gru(&p[40..44], &[u, g, o].concat(), s);
        let (hd, v) = towers(&p[44..], &h);
        (hd, v, h)
    })
}

/// The whole network — self-attention, robot–human attention with masked and undetected
/// humans, the lidar's convolutions, the GRU through time, both towers — over 3 steps × 2
/// sequences with an episode starting in sequence 0 at step 1 and a nonzero initial state:
/// its outputs against the module docs' formula in f64, and the gradient of
/// `Σ w ⊙ head + Σ u ⊙ value` in every parameter against central differences of that
/// formula (f64, step `1e-6·max(1, |θ|)`, as `herd_nn`'s layer tests).
#[test]
fn height_gradient_through_time_matches_finite_differences() {
    let cfg = tiny();
    let mut net = HeightNet::new(&cfg, 3, 3);
    // Tensors: 44 before the towers, then the actor's three Linears (weight, bias), then
    // the critic's. Undo the actor output's 0.01 scale so its path is not all near 0.
    assert_eq!(net.params_and_grads().len(), 56);
    unscale_actor_out(&mut net, 48);
    // Sharper attention than PyTorch's init gives (its scores near 0 make every slot's
    // self-attention output nearly the same mean, so the robot–human attention's weights
    // would hardly matter): q_linear, k_linear, the self-attention's q and k projections
    // and the robot–human query and key scaled up.
    scale(&mut net, 4..8, 3.0);
    scale(&mut net, 10..14, 3.0);
    scale(&mut net, 20..24, 4.0);
    let b = batch(&net, 3, 2, 17);
    let g = check_gradients_through_time(&mut net, &b, |p, r| reference(p, &cfg, r));
    assert!(g.nonzero * 2 > g.total, "most parameters must matter");
}

/// Every slot undetected (a row HEIGHT's env never gives: it reports one dummy human):
/// finite outputs and gradients, and the humans' values do not matter.
#[test]
fn every_human_masked_gives_finite_outputs_that_ignore_the_humans() {
    let cfg = HeightConfig::default();
    let mut net = HeightNet::new(&cfg, 9, 4);
    let n = cfg.humans;
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut obs = uniform(&mut rng, net.obs_dim(), 0.0, 5.0);
    obs[5 + 4 * n..5 + 5 * n].fill(0.0);
    let mut state = vec![0.0; net.state_dim()];
    let out = net.forward(&obs, 1, 1, &mut state, &[]);
    assert!(out.head.iter().chain(&out.value).all(|v| v.is_finite()));
    net.zero_grad();
    net.backward(&[1.0; 9], &[1.0]);
    for p in net.params_and_grads() {
        assert!(p.grad.iter().all(|g| g.is_finite()), "{}", p.name);
    }
    obs[5..5 + 4 * n].fill(15.0);
    let mut s2 = vec![0.0; net.state_dim()];
    assert_eq!(net.forward(&obs, 1, 1, &mut s2, &[]), out);
    assert_eq!(s2, state);
}

/// With some humans detected, what an undetected slot holds changes nothing; what a
/// detected one holds does.
#[test]
fn an_undetected_slot_is_ignored_and_a_detected_one_is_not() {
    let cfg = tiny();
    let mut net = HeightNet::new(&cfg, 3, 6);
    let n = cfg.humans;
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let mut obs = uniform(&mut rng, net.obs_dim(), 0.0, 2.0);
    obs[5 + 4 * n..5 + 5 * n].copy_from_slice(&[1.0, 1.0, 0.0]);
    let run = |net: &mut HeightNet, o: &[f32]| {
        let mut s = vec![0.0; net.state_dim()];
        net.forward(o, 1, 1, &mut s, &[])
    };
    let base = run(&mut net, &obs);
    let mut other = obs.clone();
    other[5 + 8..5 + 12].copy_from_slice(&[9.0, -3.0, 2.0, 7.0]); // slot 2, masked
    assert_eq!(run(&mut net, &other), base);
    other[5] += 0.5; // slot 0, detected
    assert_ne!(run(&mut net, &other).value, base.value);
}

#[test]
fn the_full_size_network_has_height_s_shapes() {
    assert_eq!(lidar_len_out(180), Some(8));
    assert_eq!(lidar_len_out(MIN_RAYS), Some(1));
    assert_eq!(lidar_len_out(MIN_RAYS - 1), None);
    let cfg = HeightConfig::default();
    assert_eq!(cfg.lidar_flat(), 256, "PROTOCOLS.md's Linear(256, 64)");
    let mut net = HeightNet::new(&cfg, 9, 0);
    assert_eq!((net.obs_dim(), net.state_dim()), (5 + 11 * 5 + 180, 128));
    let shapes: Vec<Vec<usize>> = net
        .params_and_grads()
        .iter()
        .map(|p| p.shape.clone())
        .collect();
    assert_eq!(shapes.len(), 56);
    assert_eq!(shapes[0], vec![64, 5]); // robot
    assert_eq!(shapes[2], vec![128, 4]); // human embedding
    assert_eq!(
        (shapes[4].clone(), shapes[10].clone()),
        (vec![128, 128], vec![128, 128])
    );
    assert_eq!(shapes[18], vec![64, 128]); // spatial
    assert_eq!(
        (shapes[20].clone(), shapes[22].clone()),
        (vec![128, 64], vec![128, 64])
    );
    assert_eq!(shapes[24], vec![16, 1, 10]);
    assert_eq!(shapes[26], vec![32, 16, 5]);
    assert_eq!(
        (shapes[28].clone(), shapes[30].clone()),
        (vec![32, 32, 5], vec![32, 32, 5])
    );
    assert_eq!(shapes[32], vec![64, 256]); // lidar Linear
    assert_eq!(shapes[34], vec![32, 64]); // fusion: robot
    assert_eq!(shapes[36], vec![32, 64]); // humans
    assert_eq!(shapes[38], vec![64, 64]); // lidar
    assert_eq!(
        (shapes[40].clone(), shapes[41].clone()),
        (vec![384, 128], vec![384, 128])
    );
    assert_eq!(
        (shapes[44].clone(), shapes[46].clone()),
        (vec![256, 128], vec![256, 256])
    );
    assert_eq!(
        (shapes[48].clone(), shapes[54].clone()),
        (vec![9, 256], vec![1, 256])
    );
}

#[test]
fn height_config_checks_name_the_field() {
    let ok = HeightConfig::default();
    assert_eq!(ok.validate("ppo.net."), Ok(()));
    let bad = |f: fn(&mut HeightConfig), want: &str| {
        let mut c = HeightConfig::default();
        f(&mut c);
        let e = c.validate("ppo.net.").unwrap_err();
        assert!(e.starts_with(want), "{e}");
    };
    bad(|c| c.rays = 65, "ppo.net.rays = 65");
    bad(|c| c.heads = 3, "ppo.net.self_attn = 128");
    bad(|c| c.node_embed = 63, "ppo.net.node_embed = 63");
    bad(|c| c.lidar_channels[2] = 0, "ppo.net.lidar_channels");
    bad(|c| c.humans = 0, "ppo.net.humans = 0");
    let parsed: HeightConfig = toml::from_str("rays = 90\nhumans = 4").unwrap();
    assert_eq!((parsed.rays, parsed.humans, parsed.heads), (90, 4, 8));
    assert!(toml::from_str::<HeightConfig>("ray = 90").is_err());
}

/// In HEIGHT's world the defaults fit; a wrong slot count or ray count is named with the
/// fix, and a world without a lidar is refused.
#[test]
fn height_net_must_match_the_world_s_humans_and_rays() {
    let env = herd_sim::scenarios::env_config("height", &toml::Table::new()).unwrap();
    let mut cfg = PpoConfig {
        n_envs: 28,
        net: PpoNet::Height(HeightConfig::default()),
        ..PpoConfig::default()
    };
    assert_eq!(cfg.net.kind(), "height");
    assert_eq!(cfg.validate_for(&env), Ok(()));
    cfg.net = PpoNet::Height(HeightConfig {
        rays: 90,
        ..HeightConfig::default()
    });
    let e = cfg.validate_for(&env).unwrap_err();
    assert!(
        e.contains("train.net.rays = 90") && e.contains("set train.net.rays = 180"),
        "{e}"
    );
    cfg.net = PpoNet::Height(HeightConfig {
        humans: 9,
        ..HeightConfig::default()
    });
    let e = cfg.validate_for(&env).unwrap_err();
    assert!(e.contains("set train.net.humans = 11"), "{e}");
    cfg.net = PpoNet::Height(HeightConfig {
        humans: 5,
        ..HeightConfig::default()
    });
    let plain = herd_sim::EnvConfig::default();
    let e = cfg.validate_for(&plain).unwrap_err();
    assert!(
        e.contains("train.net.rays = 180: the world has no lidar"),
        "{e}"
    );
    let (dim, _) = PpoNet::Height(HeightConfig::default()).features(11);
    assert_eq!(dim, 240);
}

#[test]
fn height_features_on_a_hand_worked_joint_state() {
    // px, py, vx, vy, r, gx, gy, v_pref, θ = 0 (heading +x; HEIGHT's frame puts it at +y)
    let robot = [1.0, 2.0, 0.5, -0.5, 0.2, 4.0, 5.0, 0.5, 0.0];
    let humans = [
        2.0, 4.0, 0.1, 0.2, 0.25, // slot 0: rel (1, 2), distance 2.24
        -1.0, 0.5, 0.0, 0.0, 0.25, // slot 1: rel (-2, -1.5), distance 2.5
        9.0, 9.0, 1.0, 1.0, 0.25, // slot 2: undetected
        1.5, 2.0, 0.5, -0.25, 0.25, // slot 3: rel (0.5, 0), distance 0.5
    ];
    let lidar = [3.0, 2.5, 25.0, 0.75];
    let mask = [true, true, false, true];
    assert_eq!(height_obs_dim(4, 4), 29);
    let mut out = vec![f32::NAN; 29];
    let j = Joint {
        robot: &robot,
        humans: &humans,
        mask: Some(&mask),
        lidar: &lidar,
    };
    height_features(&j, &mut out);
    // Robot frame at θ = 0: (x, y) → (−y, x).
    let want = [
        1.0, 2.0, 4.0, 5.0, 0.0, // robot_node
        0.0, 0.5, 0.25, 0.5, // slot 3, nearest
        -2.0, 1.0, -0.2, 0.1, // slot 0
        1.5, -2.0, 0.0, 0.0, // slot 1
        15.0, 15.0, 15.0, 15.0, // undetected
        1.0, 1.0, 1.0, 0.0, // mask
        3.0, 2.5, 25.0, 0.75, // lidar
    ];
    assert_eq!(out, want);
    // Without a mask every slot is detected: slot 2 comes last (farthest).
    height_features(&Joint { mask: None, ..j }, &mut out);
    assert_eq!(&out[17..21], &[-7.0, 8.0, -1.0, 1.0]);
    assert_eq!(&out[21..25], &[1.0; 4]);
    // At any heading a human straight ahead is at +y, one to the left at −x.
    let th = 0.7f64;
    let r = [0.0, 0.0, 0.0, 0.0, 0.2, 1.0, 1.0, 0.5, th];
    let (s, c) = th.sin_cos();
    let h = [
        2.0 * c,
        2.0 * s,
        c,
        s,
        0.25,
        -3.0 * s,
        3.0 * c,
        0.0,
        0.0,
        0.25,
    ];
    let mut o = vec![0.0; height_obs_dim(2, 0)];
    height_features(
        &Joint {
            robot: &r,
            humans: &h,
            mask: None,
            lidar: &[],
        },
        &mut o,
    );
    let close = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-6);
    assert!(close(&o[5..9], &[0.0, 2.0, 0.0, 1.0]), "{:?}", &o[5..9]);
    assert!(close(&o[9..11], &[-3.0, 0.0]), "{:?}", &o[9..11]);
}
