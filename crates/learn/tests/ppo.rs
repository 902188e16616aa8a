//! PPO (issue 20): the loss's gradient against finite differences for both heads, GAE on a
//! hand-worked trajectory, timeouts ending the sum, small worlds solved in a bounded number
//! of updates, the same seed giving the same bytes, and a diverging run's error.

use herd_learn::ppo::{
    Actions, Envs, Head, LossCoefs, PpoConfig, Targets, UpdateStats, evaluate, gae, normalise,
    ppo_loss, train,
};
use herd_nn::layers::{DiagGaussian, Params};
use herd_sim::layout::{HumanSpawn, RobotSpawn};
use herd_sim::{ActionSpace, Command, EnvConfig, Outcome, Phase};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const COEFS: LossCoefs = LossCoefs {
    clip: 0.2,
    value_clip: 0.2,
    value_coef: 0.5,
    entropy_coef: 0.05,
};

/// A minibatch whose ratios and value changes sit inside and well outside the clips, so
/// that finite differences of ±h never cross a kink.
struct Case {
    head: Head,
    out: Vec<f32>,
    value: Vec<f32>,
    actions: Actions,
    old_logp: Vec<f32>,
    old_value: Vec<f32>,
    adv: Vec<f32>,
    ret: Vec<f32>,
}

fn case(head: Head, batch: usize, seed: u64) -> Case {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let dim = head.dim();
    let out: Vec<f32> = (0..batch * dim)
        .map(|_| rng.random_range(-1.0f32..1.0))
        .collect();
    let value: Vec<f32> = (0..batch).map(|_| rng.random_range(-1.0f32..1.0)).collect();
    case_at(head, out, value, &mut rng)
}

/// A minibatch for the outputs `out`, `value` (the rollout's values fixed around them).
fn case_at(mut head: Head, out: Vec<f32>, value: Vec<f32>, rng: &mut ChaCha8Rng) -> Case {
    let batch = value.len();
    let (actions, _) = head.sample(&out, batch, rng);
    let (logp, _) = head.log_prob_entropy(&out, batch, &actions);
    // log-ratio offsets: inside the clip (ratio 0.905, 1.105) and outside (0.61, 1.65).
    let offsets = [0.1f32, -0.1, 0.5, -0.5];
    let old_logp = (0..batch).map(|b| logp[b] + offsets[b % 4]).collect();
    let vshift = [0.05f32, -0.05, 0.5, -0.5, 0.6, -0.6];
    let old_value = (0..batch).map(|b| value[b] + vshift[b % 6]).collect();
    let adv = (0..batch)
        .map(|b| if (b / 4) % 2 == 0 { 1.3 } else { -0.7 })
        .collect();
    let ret = (0..batch).map(|_| rng.random_range(-2.0f32..2.0)).collect();
    head.zero_grad();
    Case {
        head,
        out,
        value,
        actions,
        old_logp,
        old_value,
        adv,
        ret,
    }
}

fn loss_of(c: &Case, head: &Head, out: &[f32], value: &[f32]) -> f32 {
    let mut h = head.clone();
    let t = Targets {
        actions: &c.actions,
        old_logp: &c.old_logp,
        old_value: &c.old_value,
        adv: &c.adv,
        ret: &c.ret,
    };
    ppo_loss(&COEFS, &mut h, out, value, &t).0.total
}

fn close(what: &str, got: f32, want: f32) {
    let tol = 2e-3 + 2e-2 * want.abs();
    assert!(
        (got - want).abs() <= tol,
        "{what}: analytic {got} vs finite difference {want}"
    );
}

/// Checks ∂L/∂out, ∂L/∂value and (Gaussian) ∂L/∂log_std against central differences.
fn check_gradients(mut c: Case) {
    let h = 2e-3f32;
    let t = Targets {
        actions: &c.actions,
        old_logp: &c.old_logp,
        old_value: &c.old_value,
        adv: &c.adv,
        ret: &c.ret,
    };
    let mut head = c.head.clone();
    let (parts, grad) = ppo_loss(&COEFS, &mut head, &c.out, &c.value, &t);
    assert!(parts.clip_fraction > 0.0 && parts.clip_fraction < 1.0);
    let fd = |c: &Case, head: &Head, out: &[f32], value: &[f32]| loss_of(c, head, out, value);
    for i in 0..c.out.len() {
        let (mut up, mut dn) = (c.out.clone(), c.out.clone());
        up[i] += h;
        dn[i] -= h;
        let want = (fd(&c, &c.head, &up, &c.value) - fd(&c, &c.head, &dn, &c.value)) / (2.0 * h);
        close(&format!("dL/dout[{i}]"), grad.head[i], want);
    }
    let mut nonzero = 0;
    for i in 0..c.value.len() {
        let (mut up, mut dn) = (c.value.clone(), c.value.clone());
        up[i] += h;
        dn[i] -= h;
        let want = (fd(&c, &c.head, &c.out, &up) - fd(&c, &c.head, &c.out, &dn)) / (2.0 * h);
        close(&format!("dL/dvalue[{i}]"), grad.value[i], want);
        nonzero += usize::from(grad.value[i] != 0.0);
    }
    assert!(
        nonzero > 0 && nonzero < c.value.len(),
        "both value branches are exercised"
    );
    let analytic: Vec<f32> = head
        .params_and_grads()
        .iter()
        .flat_map(|p| p.grad.to_vec())
        .collect();
    for (j, &g) in analytic.iter().enumerate() {
        let shifted = |d: f32, c: &mut Case| {
            let mut hh = c.head.clone();
            hh.params_and_grads()[0].value[j] += d;
            loss_of(c, &hh, &c.out, &c.value)
        };
        let want = (shifted(h, &mut c) - shifted(-h, &mut c)) / (2.0 * h);
        close(&format!("dL/dlog_std[{j}]"), g, want);
    }
}

#[test]
fn ppo_loss_gradient_matches_finite_differences_categorical() {
    check_gradients(case(Head::Categorical { n: 5 }, 24, 7));
}

#[test]
fn ppo_loss_gradient_matches_finite_differences_gaussian() {
    let c = case(Head::Gaussian(DiagGaussian::new(2, 0.3)), 24, 8);
    check_gradients(c);
}

#[test]
fn gae_on_a_hand_worked_trajectory_with_a_terminal() {
    // Two worlds, three steps, step-major rows (t·2 + i). World 0 ends at step 1.
    // γ = 0.9, λ = 0.8.
    // World 0: t2: δ = 3 + 0.9·2 − 1.5 = 3.3, A = 3.3; t1 (done): δ = 2 − 1 = 1, A = 1;
    //          t0: δ = 1 + 0.9·1 − 0.5 = 1.4, A = 1.4 + 0.72·1 = 2.12.
    // World 1: rewards 0, 0, 1, values 0, last 0: A = 0.72², 0.72, 1.
    let rewards = [1.0, 0.0, 2.0, 0.0, 3.0, 1.0];
    let values = [0.5, 0.0, 1.0, 0.0, 1.5, 0.0];
    let done = [false, false, true, false, false, false];
    let (adv, ret) = gae(&rewards, &values, &done, &[2.0, 0.0], 0.9, 0.8);
    let want_adv = [2.12, 0.5184, 1.0, 0.72, 3.3, 1.0];
    let want_ret = [2.62, 0.5184, 2.0, 0.72, 4.8, 1.0];
    for k in 0..6 {
        assert!((adv[k] - want_adv[k]).abs() < 1e-5, "A[{k}] = {}", adv[k]);
        assert!((ret[k] - want_ret[k]).abs() < 1e-5, "R[{k}] = {}", ret[k]);
    }
    let n = normalise(&adv);
    let mean: f32 = n.iter().sum::<f32>() / 6.0;
    let var: f32 = n.iter().map(|a| (a - mean) * (a - mean)).sum::<f32>() / 5.0;
    assert!(
        mean.abs() < 1e-6 && (var - 1.0).abs() < 1e-3,
        "{mean} {var}"
    );
}

#[test]
fn a_timeout_is_an_end_the_rollout_does_not_bootstrap() {
    // The robot stands still: time_limit 2 s at dt 0.25 is a Timeout at the 5th step (the
    // time before it is 1 s ≥ 2 − 1); the world is reset in that step, so the 6th step is
    // a new episode's. The learner passes `ends` to GAE as `done`.
    let env = EnvConfig {
        humans: 0,
        time_limit: 2.0,
        ..EnvConfig::default()
    };
    let mut envs = Envs::new(&env, 1, Command::Continuous).unwrap();
    envs.reset_all(3).unwrap();
    let mut ends = Vec::new();
    for _ in 0..6 {
        let s = envs.step(&Actions::Continuous(vec![0.0, 0.0])).unwrap();
        ends.push((s.ends[0], s.outcomes[0]));
    }
    assert_eq!(ends[4], (true, Some(Outcome::Timeout)), "{ends:?}");
    assert!(ends[..4].iter().all(|e| !e.0) && !ends[5].0, "{ends:?}");
}

/// Dense shaping: −α·(distance to goal) per step, a large collision penalty (so that
/// ending an episode on the human is worse than timing out).
fn shaped(mut env: EnvConfig, alpha: f64) -> EnvConfig {
    env.reward.shaping = true;
    env.reward.shaping_alpha = alpha;
    env.reward.shaped_success_reward = 5.0;
    env.reward.shaped_collision_penalty = -5.0;
    env
}

fn empty_arena() -> EnvConfig {
    let mut env = EnvConfig {
        humans: 0,
        time_limit: 12.0,
        ..EnvConfig::default()
    };
    env.spawn.robot = RobotSpawn::Random {
        half_width: 2.0,
        min_dist: 1.5,
        max_dist: 3.5,
        random_heading: false,
        min_crossings: 0,
    };
    shaped(env, 0.1)
}

/// One static human at the origin, on the straight line from (0, −2) to (0, 2).
fn one_static_human() -> EnvConfig {
    let mut env = EnvConfig {
        humans: 0,
        static_humans: 1,
        time_limit: 12.0,
        ..EnvConfig::default()
    };
    env.spawn.humans = HumanSpawn::Regions {
        starts: vec![[-0.1, -0.1, 0.1, 0.1]],
        goals: vec![[-0.1, -0.1, 0.1, 0.1]],
        gap: 0.25,
        robot_clearance: 0.0,
    };
    env.spawn.robot = RobotSpawn::Fixed {
        start: [0.0, -2.0],
        goal: [0.0, 2.0],
        theta: None,
    };
    shaped(env, 0.02)
}

fn small(updates: u64, action_space: Option<ActionSpace>) -> PpoConfig {
    PpoConfig {
        seed: 1,
        n_envs: 16,
        n_steps: 64,
        epochs: 4,
        minibatches: 4,
        lr: 3e-4,
        total_steps: updates * 16 * 64,
        action_space,
        ..PpoConfig::default()
    }
}

fn test_success(cfg: &PpoConfig, env: &EnvConfig) -> f64 {
    let mut run = train(cfg, env).unwrap();
    let cases: Vec<u64> = (0..50).collect();
    let e = evaluate(&mut run.policy, cfg, env, Phase::Test, &cases).unwrap();
    let first = run.stats[0].row.success_rate;
    assert!(
        first < 0.5,
        "the untrained policy already succeeds: {first}"
    );
    e.success_rate
}

#[test]
fn ppo_solves_an_empty_arena_gaussian() {
    let s = test_success(&small(40, None), &empty_arena());
    assert!(s >= 0.9, "success {s} after 40 updates");
}

#[test]
fn ppo_solves_an_empty_arena_categorical() {
    let s = test_success(&small(40, Some(ActionSpace::Paper)), &empty_arena());
    assert!(s >= 0.9, "success {s} after 40 updates");
}

#[test]
fn ppo_passes_one_static_human_gaussian() {
    let s = test_success(&small(60, None), &one_static_human());
    assert!(s >= 0.9, "success {s} after 60 updates");
}

#[test]
fn ppo_passes_one_static_human_categorical() {
    let s = test_success(&small(90, Some(ActionSpace::Paper)), &one_static_human());
    assert!(s >= 0.9, "success {s} after 90 updates");
}

fn bytes(stats: &[UpdateStats]) -> String {
    let timeless: Vec<UpdateStats> = stats
        .iter()
        .map(|s| UpdateStats {
            steps_per_s: 0.0,
            ..s.clone()
        })
        .collect();
    serde_json::to_string(&timeless).unwrap()
}

#[test]
fn the_same_seed_gives_the_same_bytes() {
    for space in [None, Some(ActionSpace::Paper)] {
        let mut cfg = small(4, space);
        cfg.lr_schedule = herd_learn::ppo::LrSchedule::Linear;
        let env = one_static_human();
        let mut a = train(&cfg, &env).unwrap();
        let mut b = train(&cfg, &env).unwrap();
        assert_eq!(bytes(&a.stats), bytes(&b.stats));
        let (wa, wb) = (a.policy.weights(), b.policy.weights());
        let bits = |w: &[f32]| w.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&wa), bits(&wb));
        cfg.seed = 2;
        let mut c = train(&cfg, &env).unwrap();
        assert_ne!(
            bits(&wa),
            bits(&c.policy.weights()),
            "another seed, other weights"
        );
    }
}

#[test]
fn a_diverging_run_is_an_error_naming_the_learning_rate() {
    for space in [None, Some(ActionSpace::Paper)] {
        let mut cfg = small(20, space);
        cfg.lr = 1e30;
        cfg.max_grad_norm = 1e30;
        let err = match train(&cfg, &empty_arena()) {
            Ok(_) => panic!("lr 1e30 trained without error"),
            Err(e) => e.to_string(),
        };
        assert!(
            err.contains("diverged") && err.contains("train.lr"),
            "{err}"
        );
    }
}

#[test]
fn config_errors_name_the_field() {
    let bad = [
        ("clip = -0.1", "ppo.clip"),
        ("minibatches = 7", "ppo.minibatches"),
        ("gae_lambda = 1.5", "ppo.gae_lambda"),
        ("n_envs = 0", "ppo.n_envs"),
        ("total_steps = 10", "ppo.total_steps"),
    ];
    for (line, field) in bad {
        let cfg: PpoConfig = toml::from_str(line).unwrap();
        let err = cfg.validate().unwrap_err();
        assert!(err.contains(field), "{line}: {err}");
    }
    assert!(toml::from_str::<PpoConfig>("clipp = 0.2").is_err());
    let cfg: PpoConfig =
        toml::from_str("lr_schedule = \"linear\"\n[net]\nkind = \"mlp\"\nhidden = [32]").unwrap();
    cfg.validate().unwrap();
    assert!(
        toml::from_str::<PpoConfig>("[net]\nkind = \"mlp\"\nhidden = [32]\nwidth = 3").is_err()
    );
    let d = PpoConfig::default();
    assert_eq!(
        (d.clip, d.value_clip, d.gamma, d.gae_lambda),
        (0.2, 0.2, 0.99, 0.95)
    );
    assert_eq!((d.adam_eps, d.max_grad_norm), (1e-5, 0.5));
}

#[test]
fn the_deterministic_policy_is_the_argmax_or_the_mean() {
    let logits = [0.1, 2.0, 2.0, -1.0, 5.0, 0.0, 0.0, 0.0];
    let cat = Head::Categorical { n: 4 };
    assert_eq!(cat.mode(&logits, 2), Actions::Discrete(vec![1, 0]));
    let gauss = Head::Gaussian(DiagGaussian::new(2, 0.5));
    let mean = [0.3, -0.7, 1.5, 0.0];
    assert_eq!(gauss.mode(&mean, 2), Actions::Continuous(mean.to_vec()));
}

#[test]
fn the_linear_learning_rate_decays_from_lr_to_lr_over_updates() {
    let mut cfg = small(4, None);
    cfg.lr = 1e-3;
    assert_eq!(cfg.updates(), 4);
    assert_eq!(cfg.lr_at(3), 1e-3);
    cfg.lr_schedule = herd_learn::ppo::LrSchedule::Linear;
    let lrs: Vec<f32> = (0..4).map(|u| cfg.lr_at(u)).collect();
    assert_eq!(lrs, vec![1e-3, 7.5e-4, 5e-4, 2.5e-4]);
    let run = train(&cfg, &empty_arena()).unwrap();
    let logged: Vec<f32> = run.stats.iter().map(|s| s.row.lr).collect();
    assert_eq!(logged, lrs);
}

/// The whole chain — MLP forward, the loss, the head's backward, the MLP's backward —
/// against finite differences of the loss in every weight of a small network.
#[test]
fn ppo_loss_gradient_wrt_the_mlp_weights_matches_finite_differences() {
    use herd_learn::ppo::{MlpActorCritic, PolicyNet};
    let (obs_dim, batch) = (4, 16);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let obs: Vec<f32> = (0..batch * obs_dim)
        .map(|_| rng.random_range(-1.0f32..1.0))
        .collect();
    for head in [
        Head::Categorical { n: 3 },
        Head::Gaussian(DiagGaussian::new(3, -0.2)),
    ] {
        let mut net = MlpActorCritic::new(obs_dim, 3, &[8], 5);
        // Tensors: actor weight, bias, weight, bias; then the critic's. Undo the actor
        // output's 0.01 scale so the head's inputs are not all near 0.
        for p in net.params_and_grads().iter_mut().skip(2).take(2) {
            p.value.iter_mut().for_each(|v| *v *= 100.0);
        }
        let o = net.forward(&obs, 1, batch, &mut [], &[]);
        let c = case_at(head.clone(), o.head, o.value, &mut rng);
        let loss = |net: &mut MlpActorCritic| {
            let o = net.forward(&obs, 1, batch, &mut [], &[]);
            let mut h = head.clone();
            let t = Targets {
                actions: &c.actions,
                old_logp: &c.old_logp,
                old_value: &c.old_value,
                adv: &c.adv,
                ret: &c.ret,
            };
            let (parts, grad) = ppo_loss(&COEFS, &mut h, &o.head, &o.value, &t);
            (parts.total, grad)
        };
        net.zero_grad();
        let (_, grad) = loss(&mut net);
        net.backward(&grad.head, &grad.value);
        let analytic: Vec<Vec<f32>> = net
            .params_and_grads()
            .iter()
            .map(|p| p.grad.to_vec())
            .collect();
        assert_eq!(analytic.len(), 8);
        let h = 2e-3f32;
        for (k, g) in analytic.iter().enumerate() {
            for (i, &gi) in g.iter().enumerate() {
                let mut at = |d: f32| {
                    net.params_and_grads()[k].value[i] += d;
                    let l = loss(&mut net).0;
                    net.params_and_grads()[k].value[i] -= d;
                    l
                };
                let want = (at(h) - at(-h)) / (2.0 * h);
                close(&format!("tensor {k} [{i}]"), gi, want);
            }
        }
    }
}
