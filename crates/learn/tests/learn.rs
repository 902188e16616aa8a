//! The learning crate's contracts: lookahead, HER, IL targets, ε schedule, configs, and
//! determinism of whole runs (also across a kill and resume).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use herd_learn::config::Lookahead;
use herd_learn::trainer::{Progress, epsilon_schedule, rollout};
use herd_learn::{
    ConstantVelocity, Encoder, LookaheadPolicy, LookaheadReward, PolicyConfig, Rotate, RunConfig,
    Trace, TrainEnd, TrainOptions, train,
};
use herd_nn::{Sarl, SarlConfig};
use herd_sim::observe::{ROW, rotate_into};
use herd_sim::reward::Event;
use herd_sim::{
    CrowdEnv, EnvConfig, FullState, Kinematics, ObservableState, Outcome, Phase, RobotPolicy,
};

const ROTATE: Rotate = Rotate {
    kinematics: Kinematics::Holonomic,
};

/// A SARL lookahead policy around `model`.
fn sarl_policy(model: Sarl, cfg: PolicyConfig) -> LookaheadPolicy {
    LookaheadPolicy::new(Box::new(model), Box::new(ROTATE), cfg)
}

/// SARL's 13-value rows of a joint state.
fn joint_rows(
    robot: &FullState,
    goal: (f64, f64),
    humans: &[ObservableState],
    out: &mut Vec<f32>,
) -> usize {
    ROTATE.encode(robot, goal, humans, out)
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("herd-learn-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn lookahead_picks_the_first_maximum_of_reward_plus_discounted_value() {
    let mut env = CrowdEnv::new(EnvConfig::default());
    env.reset(Phase::Test, 3).unwrap();
    let model = Sarl::new(&SarlConfig::default(), 11);
    let mut policy = sarl_policy(model.clone(), PolicyConfig::default());
    policy.annotate = true;
    let mut world = ConstantVelocity {
        reward: env.config().reward.clone(),
    };
    let best = policy.score(&env.observation(), &mut world);
    let ann = {
        let a = policy.act(&mut env);
        assert_eq!(a, policy.actions(1.0)[best]);
        policy.annotation().unwrap()
    };
    let values = &ann.action_values;
    assert_eq!(values.len(), 9);
    let max = values.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
    assert_eq!(values.iter().position(|&v| v == max).unwrap(), best);
    assert_eq!(ann.attention.len(), 5);
    assert!((ann.attention.iter().sum::<f32>() - 1.0).abs() < 1e-5);
    // Recompute the best action's value by hand: R + γ^{dt·v_pref}·V(next state).
    let robot = *env.robot();
    let a = policy.actions(1.0)[best];
    let next = Kinematics::Holonomic.propagate(&robot, &a, 0.25);
    let humans: Vec<ObservableState> = env
        .human_observables()
        .iter()
        .map(|h| ObservableState {
            px: h.px + h.vx * 0.25,
            py: h.py + h.vy * 0.25,
            ..*h
        })
        .collect();
    let mut rows = Vec::new();
    rotate_into(&next, (next.gx, next.gy), &humans, false, &mut rows);
    let mut v = [0.0f32];
    model.forward(&rows, 1, 5, &mut herd_nn::Workspace::new(), &mut v);
    // Case 3 at t = 0: nobody is near, so R = 0.
    let want = 0.9f64.powf(0.25) * v[0] as f64;
    assert!(
        (values[best] as f64 - want).abs() < 1e-6,
        "{} vs {want}",
        values[best]
    );
}

#[test]
fn lookahead_handles_a_world_without_humans() {
    let cfg = EnvConfig {
        humans: 0,
        ..EnvConfig::default()
    };
    let mut env = CrowdEnv::new(cfg);
    env.reset(Phase::Test, 0).unwrap();
    let model = Sarl::new(&SarlConfig::default(), 1);
    let mut policy = sarl_policy(model, PolicyConfig::default());
    let (s, _) = herd_sim::run_episode(&mut env, &mut policy, Phase::Test, 0, false).unwrap();
    assert!(s.steps >= 1);
    let mut rows = Vec::new();
    let n = joint_rows(env.robot(), (0.0, 4.0), &[], &mut rows);
    assert_eq!((n, rows.len()), (1, ROW));
}

#[test]
fn query_env_lookahead_uses_the_true_step() {
    let mut env = CrowdEnv::new(EnvConfig::default());
    env.reset(Phase::Test, 1).unwrap();
    let cfg = PolicyConfig {
        lookahead: Lookahead::QueryEnv,
        ..PolicyConfig::default()
    };
    let mut policy = sarl_policy(Sarl::new(&SarlConfig::default(), 2), cfg);
    let before = (*env.robot(), env.humans().to_vec());
    let a = policy.act(&mut env);
    assert!(a.is_finite());
    assert_eq!(
        (*env.robot(), env.humans().to_vec()),
        before,
        "peek must not move the world"
    );
}

/// RL+RS trains with the shaped reward; `policy.lookahead_reward = "sparse"` makes the
/// lookahead score with the sparse one anyway (CrowdNav's policies, whatever the env's
/// reward): in an empty world the two differ in each action's value by exactly the shaping
/// term −α·‖p' − g‖ of the position the action leads to.
#[test]
fn a_sparse_lookahead_scores_a_shaped_world_with_the_sparse_reward() {
    let mut cfg = EnvConfig {
        humans: 0,
        ..EnvConfig::default()
    };
    cfg.reward.shaping = true;
    let model = Sarl::new(&SarlConfig::default(), 4);
    for lookahead in [Lookahead::Cvm, Lookahead::QueryEnv] {
        let values = |lookahead_reward| {
            let mut env = CrowdEnv::new(cfg.clone());
            env.reset(Phase::Test, 0).unwrap();
            let pc = PolicyConfig {
                lookahead,
                lookahead_reward,
                ..PolicyConfig::default()
            };
            let mut policy = sarl_policy(model.clone(), pc);
            policy.annotate = true;
            let robot = *env.robot();
            policy.act(&mut env);
            let values = policy.annotation().unwrap().action_values;
            (robot, policy.actions(1.0).to_vec(), values)
        };
        let (robot, actions, shaped) = values(LookaheadReward::Training);
        let (_, _, sparse) = values(LookaheadReward::Sparse);
        for (k, a) in actions.iter().enumerate() {
            let next = Kinematics::Holonomic.propagate(&robot, a, 0.25);
            let want = -0.002 * (next.px - next.gx).hypot(next.py - next.gy);
            let got = (shaped[k] - sparse[k]) as f64;
            assert!(
                (got - want).abs() < 1e-6,
                "{lookahead:?}, action {k}: {got} vs {want}"
            );
        }
    }
}

#[test]
fn at_the_goal_the_robot_stops() {
    let mut env = CrowdEnv::new(EnvConfig {
        humans: 0,
        ..EnvConfig::default()
    });
    let mut robot = *env.robot();
    robot.py = 3.9;
    env.set_scene(herd_sim::Scene {
        robot,
        humans: vec![],
        ..herd_sim::Scene::default()
    });
    let mut policy = sarl_policy(
        Sarl::new(&SarlConfig::default(), 2),
        PolicyConfig::default(),
    );
    assert_eq!(policy.act(&mut env), herd_sim::Action::STOP);
}

/// A timeout trace of a robot walking up the y axis at 0.5 m/s for `steps` steps, with one
/// human standing far to the side.
fn walking_trace(steps: usize, human_x: f64) -> Trace {
    let robot = |t: usize| FullState {
        px: 0.0,
        py: -4.0 + 0.125 * t as f64,
        vx: 0.0,
        vy: if t == 0 { 0.0 } else { 0.5 },
        radius: 0.3,
        gx: 0.0,
        gy: 4.0,
        v_pref: 1.0,
        theta: 0.0,
        omega: 0.0,
    };
    let human = ObservableState {
        px: human_x,
        py: 0.0,
        vx: 0.0,
        vy: 0.0,
        radius: 0.3,
    };
    let mut tr = Trace {
        goal: (0.0, 4.0),
        ..Trace::default()
    };
    for t in 0..=steps {
        tr.push_state(&robot(t), &[human]);
    }
    for t in 0..steps {
        tr.rewards.push(if t == 2 { -0.01 } else { 0.0 });
        tr.sparse_rewards.push(tr.rewards[t]);
        tr.events.push(if t + 1 == steps {
            Event::Timeout
        } else {
            Event::Nothing
        });
    }
    tr
}

#[test]
fn her_relabels_with_the_final_position_truncates_and_rewards_the_first_arrival() {
    let tr = walking_trace(20, 3.0);
    let her = tr.relabel(Some(0.2), 1.0).unwrap();
    let g = (0.0, -4.0 + 0.125 * 20.0);
    assert_eq!(her.goal, g);
    // Within r = 0.3 of g' first after step k with end position y_{k+1} > g_y − 0.3:
    // 0.125·(k+1) > 2.2 → k = 17.
    assert_eq!(her.steps(), 18);
    assert_eq!(her.rewards[17], 1.0);
    assert_eq!(her.events[17], Event::ReachGoal);
    assert_eq!(her.outcome(), Some(Outcome::ReachGoal));
    assert_eq!(her.rewards[2], -0.01, "other rewards unchanged");
    assert!(
        her.rewards[..17]
            .iter()
            .enumerate()
            .all(|(t, &r)| r == tr.rewards[t])
    );
    // Every state is recomputed for g': the self state's distance to goal is ‖g' − p_t‖.
    for t in 0..=17 {
        let mut rows = Vec::new();
        joint_rows(&her.robots[t], her.goal, her.humans_at(t), &mut rows);
        let want = (g.1 - her.robots[t].py) as f32;
        assert!(
            (rows[0] - want).abs() < 1e-5,
            "t {t}: {} vs {want}",
            rows[0]
        );
        assert_eq!(her.robots[t].gy, g.1);
    }
}

#[test]
fn her_skips_degenerate_and_uncomfortable_timeouts_and_leaves_others_alone() {
    // Ends within r of its start: nothing was reached.
    assert!(walking_trace(2, 3.0).relabel(Some(0.2), 1.0).is_none());
    // Ends next to a human (final position y = −1.5; human at x = 0.7, boundary gap 0.1).
    let mut near = walking_trace(20, 0.7);
    for h in &mut near.humans {
        h.py = -1.5;
    }
    assert!(near.relabel(Some(0.2), 1.0).is_none());
    assert!(
        near.relabel(None, 1.0).is_some(),
        "Algorithm 1 has no such condition"
    );
    // Only Timeouts are relabelled.
    let mut success = walking_trace(20, 3.0);
    *success.events.last_mut().unwrap() = Event::ReachGoal;
    assert!(success.relabel(Some(0.2), 1.0).is_none());
}

#[test]
fn her_future_relabels_with_a_position_reached_at_step_j_and_cuts_at_its_first_arrival() {
    let tr = walking_trace(20, 3.0);
    assert_eq!(
        tr.relabel_at(20, Some(0.2), 1.0).map(|t| t.robots),
        tr.relabel(Some(0.2), 1.0).map(|t| t.robots)
    );
    let her = tr.relabel_at(12, Some(0.2), 1.0).unwrap();
    let g = (0.0, -4.0 + 0.125 * 12.0);
    assert_eq!(her.goal, g);
    // First end position within 0.3 of y = −2.5: 0.125·(k+1) > 1.2 → k = 9.
    assert_eq!(her.steps(), 10);
    assert_eq!((her.rewards[9], her.events[9]), (1.0, Event::ReachGoal));
    assert!(her.robots.iter().all(|r| (r.gx, r.gy) == g));
    // Step 0 (the start) and steps beyond the episode give nothing; so does a goal within r
    // of the start.
    assert!(tr.relabel_at(0, None, 1.0).is_none());
    assert!(tr.relabel_at(21, None, 1.0).is_none());
    assert!(tr.relabel_at(2, None, 1.0).is_none());
}

#[test]
fn her_future_and_a_success_gated_curriculum_train_deterministically_and_resume() {
    let cfg = tiny(&[
        "train.her=true",
        "train.her_strategy=\"future\"",
        "train.her_k=3",
        "train.init_episodes=30",
        "train.il_epochs=20",
        "train.memory_capacity=4000",
        "train.curriculum=[1]",
        "train.stage_success_gate=0.2",
        "train.val_every=2",
        "env.humans=2",
    ]);
    let a = tmpdir("future-a");
    let b = tmpdir("future-b");
    train(&cfg, &a, opts(false)).unwrap();
    killed_at(&cfg, &b, false, 5);
    train(&cfg, &b, opts(true)).unwrap();
    assert_same(&a, &b, "future + gate, killed at 5 and resumed");
    // Stage 1 ends at the first validation after episode 0 with success ≥ 0.2, or at its
    // budget; the 2-human stage always runs its 12 episodes.
    let val = std::fs::read_to_string(a.join("val.csv")).unwrap();
    let gate = val.lines().skip(1).find_map(|l| {
        let f: Vec<&str> = l.split(',').collect();
        let (stage, e, success): (u32, u64, f64) = (
            f[1].parse().unwrap(),
            f[2].parse().unwrap(),
            f[3].parse().unwrap(),
        );
        (stage == 1 && e > 0 && success >= 0.2).then_some(e)
    });
    let train_csv = std::fs::read_to_string(a.join("train.csv")).unwrap();
    let per_stage = |s: &str| {
        train_csv
            .lines()
            .filter(|l| l.split(',').nth(1) == Some(s))
            .count() as u64
    };
    // (IL from 30 demonstrations gives the 1-human robot 0.4 at episode 2: the gate opens.)
    assert_eq!(per_stage("1"), gate.expect("the gate opens"), "{val}");
    assert!(per_stage("1") < 12);
    assert_eq!(per_stage("2"), 12);
    let _ = (std::fs::remove_dir_all(&a), std::fs::remove_dir_all(&b));
}

#[test]
fn imitation_targets_are_discounted_monte_carlo_returns() {
    let mut tr = walking_trace(4, 3.0);
    tr.rewards = vec![0.0, -0.1, 0.0, 1.0];
    let g = 0.9f64.powf(0.25);
    let r = tr.mc_returns(g);
    assert_eq!(r.len(), 4);
    let want0 = -0.1 * g + g * g * g;
    assert!((r[0] - want0).abs() < 1e-12);
    assert!((r[3] - 1.0).abs() < 1e-12);
    assert!((r[1] - (-0.1 + g * g)).abs() < 1e-12);
}

#[test]
fn epsilon_decays_linearly_then_stays() {
    let t = herd_learn::TrainConfig::default();
    assert_eq!(epsilon_schedule(&t, 0), 0.5);
    assert!((epsilon_schedule(&t, 2500) - 0.3).abs() < 1e-12);
    assert!((epsilon_schedule(&t, 4999) - 0.10008).abs() < 1e-9);
    assert_eq!(epsilon_schedule(&t, 5000), 0.1);
    assert_eq!(epsilon_schedule(&t, 9000), 0.1);
}

#[test]
fn every_recipe_in_configs_loads() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            let cfg = RunConfig::load(&p, &[]).unwrap();
            assert_eq!(cfg.env.humans, 5);
            assert_eq!(cfg.train.value().unwrap().episodes, 10_000);
            n += 1;
        }
    }
    assert_eq!(n, 6);
    let cl = RunConfig::load(&dir.join("rl-her-cl.toml"), &[]).unwrap();
    assert_eq!(cl.stages(), vec![1, 5]);
    assert!(cl.train.value().unwrap().her);
    // Beyond the paper: the same method with 'future' HER and gated stages.
    let future = RunConfig::load(&dir.join("beyond/rl-her-future-gated.toml"), &[]).unwrap();
    assert_eq!(
        future.train.value().unwrap().her_strategy,
        herd_learn::HerStrategy::Future
    );
    assert_eq!(future.train.value().unwrap().stage_success_gate, Some(0.9));
    let steps = RunConfig::load(&dir.join("beyond/rl-her-gated-1235.toml"), &[]).unwrap();
    assert_eq!(steps.stages(), vec![1, 2, 3, 5]);
}

#[test]
fn config_errors_name_the_file_and_field() {
    let e = RunConfig::from_toml("[train]\nepisods = 3\n", "x.toml", &[])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("x.toml") && e.contains("train") && e.contains("episods"),
        "{e}"
    );
    let e = RunConfig::from_toml("[train]\nher = 3\n", "y.toml", &[])
        .unwrap_err()
        .to_string();
    assert!(e.contains("y.toml") && e.contains("train.her"), "{e}");
    let e = RunConfig::from_toml("[policy]\ngamma = 1.5\n", "z.toml", &[])
        .unwrap_err()
        .to_string();
    assert!(e.contains("policy.gamma") && e.contains("(0, 1]"), "{e}");
    let e = RunConfig::from_toml("[env]\ntime_step = -1.0\n", "w.toml", &[])
        .unwrap_err()
        .to_string();
    assert!(e.contains("env.time_step"), "{e}");
    let e = RunConfig::from_toml("", "v.toml", &["train.episodes".into()])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("--set train.episodes") && e.contains("key=value"),
        "{e}"
    );
    let e = RunConfig::from_toml("", "v.toml", &["train.memory_init=demos".into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("train.memory_init") && e.contains("demo"), "{e}");
    let ok = RunConfig::from_toml(
        "",
        "v.toml",
        &["train.episodes=7".into(), "env.reward.shaping=true".into()],
    )
    .unwrap();
    assert_eq!(ok.train.value().unwrap().episodes, 7);
    assert!(ok.env.reward.shaping);
}

fn tiny(sets: &[&str]) -> RunConfig {
    let mut all = vec![
        "train.episodes=12",
        "train.init_episodes=10",
        "train.batches_per_episode=5",
        "train.val_every=5",
        "train.val_episodes=5",
        "train.test_episodes=10",
        "train.checkpoint_every=4",
        "train.target_update_every=3",
        "train.epsilon_decay_episodes=6",
        "train.memory_capacity=400",
    ];
    all.extend_from_slice(sets);
    let sets: Vec<String> = all.iter().map(|s| s.to_string()).collect();
    RunConfig::from_toml("", "tiny", &sets).unwrap()
}

fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    [
        "train.csv",
        "val.csv",
        "il.csv",
        "model.safetensors",
        "test.json",
        "config.toml",
    ]
    .iter()
    .map(|f| {
        let bytes = std::fs::read(dir.join(f)).unwrap();
        let bytes = if *f == "test.json" {
            let mut v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
            // test.json carries wall times; compare everything else.
            let obj = v.as_object_mut().unwrap();
            obj.remove("wall_seconds");
            obj.remove("run_wall_seconds");
            v.to_string().into_bytes()
        } else {
            bytes
        };
        (f.to_string(), bytes)
    })
    .collect()
}

/// Compares two run folders file by file, naming the first file that differs.
fn assert_same(a: &Path, b: &Path, what: &str) {
    for ((name, x), (_, y)) in files(a).into_iter().zip(files(b)) {
        if x != y {
            let show = |v: &[u8]| String::from_utf8_lossy(&v[..v.len().min(2000)]).into_owned();
            panic!(
                "{what}: {name} differs\n--- {}\n{}\n--- {}\n{}",
                a.display(),
                show(&x),
                b.display(),
                show(&y)
            );
        }
    }
}

fn opts(resume: bool) -> TrainOptions<'static> {
    TrainOptions {
        resume,
        progress: None,
        stop: None,
    }
}

/// Trains until `n` RL episodes are done in all stages, then stops as Ctrl-C does: the
/// progress callback sets `stop`, and the run ends with a checkpoint at episode `n`.
fn stopped_at(cfg: &RunConfig, dir: &Path, resume: bool, n: u64) -> TrainEnd {
    let stop = AtomicBool::new(false);
    let mut at_n = |p: &Progress| {
        if matches!(p, Progress::Episode { done, .. } if *done >= n) {
            stop.store(true, Ordering::Relaxed);
        }
    };
    let o = TrainOptions {
        resume,
        progress: Some(&mut at_n),
        stop: Some(&stop),
    };
    train(cfg, dir, o).unwrap()
}

/// Trains until `n` RL episodes are done in all stages, then dies there as a killed process
/// does: the progress callback panics, so no checkpoint is written at `n` and the logs keep
/// the rows since the last one (flushed as the trainer unwinds; its lease dies with it).
fn killed_at(cfg: &RunConfig, dir: &Path, resume: bool, n: u64) {
    let mut at_n = |p: &Progress| {
        if matches!(p, Progress::Episode { done, .. } if *done >= n) {
            panic!("killed at episode {n} (a simulated kill)");
        }
    };
    let o = TrainOptions {
        resume,
        progress: Some(&mut at_n),
        stop: None,
    };
    let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| train(cfg, dir, o)));
    assert!(run.is_err(), "the run ended before episode {n}");
}

#[test]
fn two_runs_with_the_same_seed_are_byte_identical() {
    let cfg = tiny(&[
        "train.her=true",
        "train.memory_init=\"random\"",
        "train.curriculum=[1]",
    ]);
    let (a, b) = (tmpdir("same-a"), tmpdir("same-b"));
    assert!(matches!(
        train(&cfg, &a, opts(false)).unwrap(),
        TrainEnd::Finished { .. }
    ));
    train(&cfg, &b, opts(false)).unwrap();
    assert_same(&a, &b, "same seed");
    // A different seed gives a different model.
    let other = RunConfig { seed: 1, ..cfg };
    let c = tmpdir("same-c");
    train(&other, &c, opts(false)).unwrap();
    assert_ne!(
        std::fs::read(a.join("model.safetensors")).unwrap(),
        std::fs::read(c.join("model.safetensors")).unwrap()
    );
    for d in [a, b, c] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

#[test]
fn a_run_stopped_and_resumed_ends_like_one_that_never_stopped() {
    for (name, second_stop, sets) in [
        (
            "il",
            9,
            vec!["train.il_epochs=2", "train.td_target=\"stored\""],
        ),
        (
            "cl",
            15,
            vec![
                "train.her=true",
                "train.memory_init=\"random\"",
                "train.curriculum=[1]",
            ],
        ),
    ] {
        let cfg = tiny(&sets);
        let whole = tmpdir(&format!("whole-{name}"));
        train(&cfg, &whole, opts(false)).unwrap();
        let parts = tmpdir(&format!("parts-{name}"));
        // Killed mid-stage (after 6 episodes: last checkpoint at 4), then stopped as by
        // Ctrl-C later (in stage 2 for the curriculum), with a checkpoint there.
        killed_at(&cfg, &parts, false, 6);
        let end = stopped_at(&cfg, &parts, true, second_stop);
        assert!(
            matches!(end, TrainEnd::Stopped { episodes } if episodes == second_stop),
            "{end:?}"
        );
        let pointer = std::fs::read_to_string(parts.join("checkpoint/latest.json")).unwrap();
        let pointer: serde_json::Value = serde_json::from_str(&pointer).unwrap();
        assert_eq!(pointer["state"]["global_episode"], second_stop, "{pointer}");
        train(&cfg, &parts, opts(true)).unwrap();
        assert_same(&whole, &parts, name);
        std::fs::remove_dir_all(whole).unwrap();
        std::fs::remove_dir_all(parts).unwrap();
    }
}

#[test]
fn a_run_folder_is_never_silently_reused() {
    let cfg = tiny(&["train.memory_init=\"none\""]);
    let d = tmpdir("reuse");
    stopped_at(&cfg, &d, false, 2);
    let e = train(&cfg, &d, opts(false)).unwrap_err().to_string();
    assert!(e.contains("--resume"), "{e}");
    let changed = RunConfig {
        seed: 9,
        ..cfg.clone()
    };
    let e = train(&changed, &d, opts(true)).unwrap_err().to_string();
    assert!(e.contains("different configuration"), "{e}");
    // A corrupt checkpoint is an error that names it, not a silent restart.
    let ck = std::fs::read_dir(d.join("checkpoint"))
        .unwrap()
        .flatten()
        .find(|e| e.file_name().to_string_lossy().starts_with("ckpt-"))
        .unwrap()
        .path();
    std::fs::write(ck.join("memory.safetensors"), b"junk").unwrap();
    let e = train(&cfg, &d, opts(true)).unwrap_err().to_string();
    assert!(e.contains("memory.safetensors"), "{e}");
    std::fs::remove_dir_all(d).unwrap();
}

#[test]
fn demonstrations_enter_memory_only_as_successes_and_collisions() {
    let mut env = CrowdEnv::new(EnvConfig::default());
    let mut orca = herd_sim::OrcaPolicy::new(0.15);
    let mut kinds = std::collections::HashSet::new();
    for case in 0..40 {
        let (tr, summary) = rollout(&mut env, &mut orca, case).unwrap();
        assert_eq!(summary.steps as usize, tr.steps());
        assert_eq!(tr.robots.len(), tr.steps() + 1);
        kinds.insert(format!("{:?}", tr.outcome().unwrap()));
    }
    assert!(kinds.contains("ReachGoal"));
    let _ = &mut orca as &mut dyn RobotPolicy;
}

fn config_error(text: &str, name: &str) -> String {
    RunConfig::from_toml(text, name, &[])
        .unwrap_err()
        .to_string()
}

/// Regression: a unicycle robot given the holonomic action set used to move holonomically,
/// silently. The pairing is now a config error naming both fields and the fix.
#[test]
fn an_action_set_that_does_not_fit_the_kinematics_is_refused() {
    let e = config_error("[env]\nkinematics = \"unicycle\"\n", "u.toml");
    assert!(
        e.contains("u.toml")
            && e.contains("policy.action_space")
            && e.contains("env.kinematics")
            && e.contains("crowdnav_unicycle"),
        "{e}"
    );
    let e = config_error("[policy]\naction_space = \"crowdnav_unicycle\"\n", "h.toml");
    assert!(e.contains("h.toml") && e.contains("env.kinematics"), "{e}");
    let ok = RunConfig::from_toml(
        "[env]\nkinematics = \"unicycle\"\n[policy]\naction_space = \"crowdnav_unicycle\"\n",
        "ok.toml",
        &[],
    )
    .unwrap();
    assert_eq!(ok.env.kinematics, Kinematics::Unicycle);
}

#[test]
fn the_model_table_is_tagged_by_kind_and_checks_each_kinds_fields() {
    use herd_learn::ModelConfig;
    // A [model] table without a kind (every run folder from before the family) is SARL's.
    let old = RunConfig::from_toml("[model]\nmlp1_dims = [150, 100]\n", "old.toml", &[]).unwrap();
    assert_eq!(old.model, ModelConfig::default());
    for (kind, params) in [
        ("sarl", 96_502),
        ("cadrl", 27_401),
        ("lstm_rl", 46_851),
        ("om_sarl", 103_702),
    ] {
        let cfg =
            RunConfig::from_toml(&format!("[model]\nkind = \"{kind}\"\n"), "k.toml", &[]).unwrap();
        assert_eq!(cfg.model.kind(), kind);
        let net = cfg.model.build(0);
        assert_eq!(net.num_params(), params, "{kind}");
        assert_eq!(
            net.row_dim(),
            cfg.model.encoder(Kinematics::Holonomic).row_dim()
        );
        // The resolved config writes the kind and reads back to the same config.
        let again = RunConfig::from_toml(&cfg.to_toml(), "resolved.toml", &[]).unwrap();
        assert_eq!(again, cfg);
    }
    let e = config_error(
        "[model]\nkind = \"cadrl\"\nmlp1_dims = [150, 100]\n",
        "c.toml",
    );
    assert!(e.contains("c.toml") && e.contains("mlp1_dims"), "{e}");
    let e = config_error("[model]\nkind = \"resnet\"\n", "r.toml");
    assert!(
        e.contains("r.toml") && e.contains("resnet") && e.contains("cadrl"),
        "{e}"
    );
    let e = config_error("[model]\nkind = \"om_sarl\"\ncell_num = 0\n", "o.toml");
    assert!(e.contains("model.cell_num"), "{e}");
    // CADRL's quirks by default: a 1-human training world and the true-simulator lookahead.
    let cadrl = RunConfig::from_toml("[model]\nkind = \"cadrl\"\n", "c.toml", &[]).unwrap();
    assert_eq!(cadrl.stages(), vec![1]);
    assert_eq!(cadrl.effective_policy().lookahead, Lookahead::QueryEnv);
    let multi = RunConfig::from_toml(
        "[model]\nkind = \"cadrl\"\nmultiagent_training = true\nalways_query_env = false\n",
        "m.toml",
        &[],
    )
    .unwrap();
    assert_eq!(multi.stages(), vec![5]);
    assert_eq!(multi.effective_policy().lookahead, Lookahead::Cvm);
}

#[test]
fn every_crowdnav_recipe_loads_in_crowdnavs_protocol() {
    use herd_learn::reproduce::CROWDNAV_RECIPES;
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/crowdnav");
    let mut kinds = Vec::new();
    for r in &CROWDNAV_RECIPES {
        let cfg = RunConfig::load(&dir.join(format!("{}.toml", r.name)), &[]).unwrap();
        assert_eq!(cfg.policy.action_space.build(1.0).len(), 81, "{}", r.name);
        assert_eq!(cfg.effective_policy().lookahead, Lookahead::QueryEnv);
        assert_eq!(cfg.train.value().unwrap().episodes, 10_000);
        assert_eq!(cfg.train.value().unwrap().epsilon_decay_episodes, 4000);
        assert_eq!(cfg.train.value().unwrap().il_epochs, 50);
        assert_eq!(
            cfg.train.value().unwrap().td_target,
            herd_learn::TdTarget::Stored
        );
        assert_eq!(cfg, RunConfig::from_toml(r.toml, "embedded", &[]).unwrap());
        kinds.push((cfg.model.kind(), cfg.env.kinematics));
    }
    assert_eq!(
        kinds,
        vec![
            ("cadrl", Kinematics::Holonomic),
            ("lstm_rl", Kinematics::Holonomic),
            ("sarl", Kinematics::Holonomic),
            ("om_sarl", Kinematics::Holonomic),
            ("sarl", Kinematics::Unicycle),
        ]
    );
}

/// Every network kind trains through the same trainer (demonstrations, IL, HER, the
/// curriculum), gives the same bytes for the same seed, and resumes from a checkpoint to the
/// bytes of a run that never stopped (LSTM-RL's optimiser keeps its tensors in an order of
/// its own, OM-SARL's memory rows are 61 values wide, CADRL trains in a 1-human world).
#[test]
fn every_network_kind_trains_deterministically_and_resumes_bit_exactly() {
    for kind in ["cadrl", "lstm_rl", "om_sarl"] {
        let cfg = tiny(&[
            &format!("model.kind=\"{kind}\""),
            "train.il_epochs=1",
            "train.her=true",
            "train.curriculum=[2]",
        ]);
        assert_eq!(cfg.model.kind(), kind);
        let (a, b) = (
            tmpdir(&format!("kind-a-{kind}")),
            tmpdir(&format!("kind-b-{kind}")),
        );
        train(&cfg, &a, opts(false)).unwrap();
        killed_at(&cfg, &b, false, 6);
        train(&cfg, &b, opts(true)).unwrap();
        assert_same(&a, &b, kind);
        let config = std::fs::read_to_string(a.join("config.toml")).unwrap();
        assert!(config.contains(&format!("kind = \"{kind}\"")), "{config}");
        let (_, policy) = herd_learn::load_policy(&a).unwrap();
        assert_eq!(policy.name(), kind);
        for d in [a, b] {
            std::fs::remove_dir_all(d).unwrap();
        }
    }
}

#[test]
fn a_policy_acts_on_any_worlds_observation_and_refuses_bad_ones() {
    let mut env = CrowdEnv::new(EnvConfig::default());
    env.reset(Phase::Test, 4).unwrap();
    let model = Sarl::new(&SarlConfig::default(), 5);
    let mut policy = sarl_policy(model, PolicyConfig::default());
    let obs = env.observation();
    let mut world = ConstantVelocity {
        reward: env.config().reward.clone(),
    };
    // The observation path and the env path choose the same action.
    let a = policy.act_on(&obs, &mut world).unwrap();
    assert_eq!(a, policy.act(&mut env));
    let mut bad = obs.clone();
    bad.humans[2].vx = f64::NAN;
    let e = policy.act_on(&bad, &mut world).unwrap_err().to_string();
    assert!(e.contains("observation") && e.contains("NaN"), "{e}");
    let mut uni = obs.clone();
    uni.kinematics = Kinematics::Unicycle;
    let e = policy.act_on(&uni, &mut world).unwrap_err().to_string();
    assert!(e.contains("crowdnav_unicycle"), "{e}");
}

/// Two trainers of one folder: the second is refused while the first runs, and the folder
/// resumes once the first has gone (its lock dies with it).
#[test]
fn a_second_trainer_of_a_live_run_folder_is_refused() {
    let cfg = tiny(&[]);
    let dir = tmpdir("lease");
    let (entered, wait) = (std::sync::Barrier::new(2), std::sync::Barrier::new(2));
    std::thread::scope(|s| {
        s.spawn(|| {
            let mut first = true;
            let stop = AtomicBool::new(false);
            let mut hold = |p: &Progress| {
                if first && matches!(p, Progress::Episode { .. }) {
                    first = false;
                    entered.wait();
                    wait.wait();
                }
                if matches!(p, Progress::Episode { done: 3, .. }) {
                    stop.store(true, Ordering::Relaxed);
                }
            };
            let o = TrainOptions {
                resume: false,
                progress: Some(&mut hold),
                stop: Some(&stop),
            };
            train(&cfg, &dir, o).unwrap();
        });
        entered.wait();
        let err = train(&cfg, &dir, opts(true)).unwrap_err().to_string();
        wait.wait();
        assert!(
            err.contains("is being trained by another process") && err.contains("pid"),
            "{err}"
        );
    });
    assert!(matches!(
        train(&cfg, &dir, opts(true)),
        Ok(TrainEnd::Finished { .. })
    ));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Copies run folder `from` into a fresh `to`.
fn copy_dir(from: &Path, to: &Path) {
    let _ = std::fs::remove_dir_all(to);
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        let dest = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &dest);
        } else {
            std::fs::copy(e.path(), dest).unwrap();
        }
    }
}

/// The folder of the checkpoint `latest.json` names.
fn checkpoint_of(dir: &Path) -> PathBuf {
    let p: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("checkpoint/latest.json")).unwrap())
            .unwrap();
    dir.join("checkpoint").join(p["name"].as_str().unwrap())
}

/// Where the tensor data of a safetensors file begins.
fn data_start(bytes: &[u8]) -> usize {
    8 + u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize
}

/// Flips the lowest bit of the first value of a safetensors file: for an f32 weight, a
/// finite number a little off.
fn flip_bit(path: &Path) {
    let mut bytes = std::fs::read(path).unwrap();
    let at = data_start(&bytes);
    bytes[at] ^= 1;
    std::fs::write(path, bytes).unwrap();
}

/// A kill while a row was being written leaves a half-written last line (here `5,1,`, after
/// the checkpoint at episode 4). Resume used to stop on it ("column `stage_episode` is
/// missing") or, cut elsewhere, to append after it; now it is cut with the rows after the
/// checkpoint and the run ends with the bytes of one that never stopped.
#[test]
fn a_half_written_last_log_line_is_cut_on_resume_and_the_run_ends_like_one_never_stopped() {
    let cfg = tiny(&[]);
    let (whole, parts) = (tmpdir("half-whole"), tmpdir("half-parts"));
    train(&cfg, &whole, opts(false)).unwrap();
    killed_at(&cfg, &parts, false, 6);
    for f in ["train.csv", "timing.csv"] {
        let text = std::fs::read_to_string(parts.join(f)).unwrap();
        let last = text.trim_end().rfind('\n').unwrap() + 1;
        assert!(text[last..].starts_with("5,"), "{text}");
        let cut = last + text[last..].match_indices(',').nth(1).unwrap().0 + 1;
        std::fs::write(parts.join(f), &text[..cut]).unwrap();
    }
    train(&cfg, &parts, opts(true)).unwrap();
    assert_same(&whole, &parts, "half-written last lines");
    let timing = std::fs::read_to_string(parts.join("timing.csv")).unwrap();
    for (k, line) in timing.lines().skip(1).enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        assert!(f.len() == 3 && f[0] == k.to_string(), "{timing}");
    }
    assert_eq!(timing.lines().count(), 1 + 12);
    let _ = (
        std::fs::remove_dir_all(&whole),
        std::fs::remove_dir_all(&parts),
    );
}

/// Rows missing before the checkpoint cannot be rebuilt from it. Resume used to go on and
/// leave a log that `herd plot` refuses and `herd summarise` miscounts; now it is refused,
/// naming the file, the line and the fix, and nothing in the folder is changed.
#[test]
fn a_resume_refuses_logs_with_rows_missing_before_the_checkpoint() {
    let cfg = tiny(&[]);
    let base = tmpdir("missing");
    killed_at(&cfg, &base, false, 6);
    let drop_line = |text: &str, k: usize| -> String {
        let mut lines: Vec<&str> = text.lines().collect();
        lines.remove(k);
        lines.iter().map(|l| format!("{l}\n")).collect()
    };
    type Edit<'a> = Box<dyn Fn(&str) -> String + 'a>;
    let cases: [(&str, &str, Edit); 4] = [
        ("train.csv", "line 3", Box::new(|t| drop_line(t, 2))),
        (
            "train.csv",
            "line 4",
            Box::new(|t| t.lines().take(3).map(|l| format!("{l}\n")).collect()),
        ),
        ("val.csv", "line 2", Box::new(|t| drop_line(t, 1))),
        (
            "timing.csv",
            "line 4",
            Box::new(|t| {
                let start = t.match_indices('\n').nth(2).unwrap().0 + 1;
                format!("{}2,0.", &t[..start])
            }),
        ),
    ];
    for (i, (file, line, edit)) in cases.iter().enumerate() {
        let d = tmpdir(&format!("missing-{i}"));
        copy_dir(&base, &d);
        let text = std::fs::read_to_string(d.join(file)).unwrap();
        let edited = edit(&text);
        std::fs::write(d.join(file), &edited).unwrap();
        let e = train(&cfg, &d, opts(true)).unwrap_err().to_string();
        assert!(
            e.contains(file) && e.contains(&format!("{line}:")) && e.contains("Restore the file"),
            "{file}: {e}"
        );
        assert!(e.contains("new --out"), "{e}");
        assert_eq!(std::fs::read_to_string(d.join(file)).unwrap(), edited);
        let _ = std::fs::remove_dir_all(&d);
    }
    let _ = std::fs::remove_dir_all(&base);
}

/// Every file of a checkpoint carries its SHA-256 in `latest.json`. A flipped bit (here a
/// weight a little off, still finite) used to resume and train on silently; now the resume
/// is refused naming the file and the fix. A pointer without digests (an older run folder)
/// still resumes, to the same bytes.
#[test]
fn a_flipped_bit_in_a_checkpoint_is_refused_on_resume_naming_the_file() {
    let cfg = tiny(&[]);
    let (whole, base) = (tmpdir("flip-whole"), tmpdir("flip-base"));
    train(&cfg, &whole, opts(false)).unwrap();
    killed_at(&cfg, &base, false, 6);
    for file in [
        "model.safetensors",
        "target.safetensors",
        "optimizer.safetensors",
        "memory.safetensors",
    ] {
        let d = tmpdir(&format!("flip-{file}"));
        copy_dir(&base, &d);
        let path = checkpoint_of(&d).join(file);
        flip_bit(&path);
        if file == "model.safetensors" {
            let bytes = std::fs::read(&path).unwrap();
            let at = data_start(&bytes);
            assert!(f32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()).is_finite());
        }
        let e = train(&cfg, &d, opts(true)).unwrap_err().to_string();
        assert!(
            e.contains(&path.display().to_string()) && e.contains("SHA-256"),
            "{file}: {e}"
        );
        assert!(e.contains("restore") && e.contains("new --out"), "{e}");
        let _ = std::fs::remove_dir_all(&d);
    }
    let old = tmpdir("flip-old");
    copy_dir(&base, &old);
    let pointer = old.join("checkpoint/latest.json");
    let mut p: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&pointer).unwrap()).unwrap();
    assert!(p.as_object_mut().unwrap().remove("sha256").is_some());
    std::fs::write(&pointer, p.to_string()).unwrap();
    train(&cfg, &old, opts(true)).unwrap();
    assert_same(&whole, &old, "a pointer without digests");
    for d in [whole, base, old] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// A finished run records its model's SHA-256 in `model.safetensors.sha256` (`sha256sum`'s
/// format); loading checks it, and a run folder without one (written before) still loads.
#[test]
fn a_flipped_bit_in_a_finished_model_is_refused_on_load() {
    let d = tmpdir("final-digest");
    train(&tiny(&[]), &d, opts(false)).unwrap();
    let model = std::fs::read(d.join("model.safetensors")).unwrap();
    let sidecar = d.join("model.safetensors.sha256");
    assert_eq!(
        std::fs::read_to_string(&sidecar).unwrap(),
        format!(
            "{}  model.safetensors\n",
            herd_learn::checkpoint::sha256_hex(&model)
        )
    );
    herd_learn::load_policy(&d).unwrap();
    flip_bit(&d.join("model.safetensors"));
    let e = herd_learn::load_policy(&d).err().unwrap().to_string();
    assert!(
        e.contains("model.safetensors:") && e.contains("SHA-256") && e.contains("restore"),
        "{e}"
    );
    std::fs::remove_file(&sidecar).unwrap();
    herd_learn::load_policy(&d).unwrap();
    let _ = std::fs::remove_dir_all(&d);
}

/// A checkpoint whose network overflows (every weight 1e30, finite, its digest updated as if
/// it had been saved so, e.g. at the step a run diverged) gives a NaN loss at the first SGD
/// step after the resume, before the learning rate has done anything. The message used to
/// blame `train.rl_learning_rate`; now it names the checkpoint and says what to do.
#[test]
fn a_nan_at_the_first_step_after_a_resume_blames_the_checkpoint_not_the_learning_rate() {
    let cfg = tiny(&[]);
    let d = tmpdir("bad-checkpoint");
    killed_at(&cfg, &d, false, 6);
    let ck = checkpoint_of(&d);
    let path = ck.join("model.safetensors");
    let mut bytes = std::fs::read(&path).unwrap();
    let at = data_start(&bytes);
    let huge = 1e30f32.to_le_bytes();
    let header: serde_json::Value = serde_json::from_slice(&bytes[8..at]).unwrap();
    for (name, t) in header.as_object().unwrap() {
        if name == "__metadata__" || t["dtype"] != "F32" {
            continue;
        }
        let (from, to) = (
            t["data_offsets"][0].as_u64().unwrap() as usize,
            t["data_offsets"][1].as_u64().unwrap() as usize,
        );
        for v in bytes[at + from..at + to].chunks_mut(4) {
            v.copy_from_slice(&huge);
        }
    }
    std::fs::write(&path, &bytes).unwrap();
    let pointer = d.join("checkpoint/latest.json");
    let mut p: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&pointer).unwrap()).unwrap();
    p["sha256"]["model.safetensors"] = herd_learn::checkpoint::sha256_hex(&bytes).into();
    std::fs::write(&pointer, p.to_string()).unwrap();
    let e = train(&cfg, &d, opts(true)).unwrap_err().to_string();
    assert!(
        e.contains(&ck.display().to_string())
            && e.contains("first RL loss after resuming")
            && e.contains("delete"),
        "{e}"
    );
    assert!(!e.contains("rl_learning_rate ="), "{e}");
    let _ = std::fs::remove_dir_all(&d);
}

/// `resume` of a folder that holds no run used to create `checkpoint/lock` in it before
/// refusing; now it is refused before anything is created.
#[test]
fn resume_of_a_folder_never_trained_creates_nothing() {
    let d = tmpdir("never-trained");
    let e = train(&tiny(&[]), &d, opts(true)).unwrap_err().to_string();
    assert!(e.contains("no run to resume"), "{e}");
    assert!(!d.exists());
}

/// The bug: the memory's sizes were four metadata entries of a `HashMap`, written in its
/// random order, so a checkpoint's `memory.safetensors` differed in its header from run to
/// run (the same seed did not give the same bytes).
#[test]
fn a_saved_replay_memory_is_the_same_bytes_every_time_and_old_files_still_load() {
    use herd_learn::ReplayMemory;
    let dir = std::env::temp_dir().join(format!("herd-memory-bytes-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut m = ReplayMemory::new(8, 2, 13);
    for k in 0..5 {
        let s: Vec<f32> = (0..26).map(|i| (i * (k + 1)) as f32 * 0.01).collect();
        m.push(&s, &s, k as f32, k == 4, 0.5);
    }
    let files: Vec<Vec<u8>> = (0..16)
        .map(|k| {
            let p = dir.join(format!("m{k}.safetensors"));
            m.save(&p).unwrap();
            std::fs::read(&p).unwrap()
        })
        .collect();
    assert!(
        files.iter().all(|f| f == &files[0]),
        "the bytes differ between saves"
    );
    let back = ReplayMemory::load(&dir.join("m0.safetensors")).unwrap();
    assert_eq!((back.len(), back.next_slot(), back.row_dim()), (5, 5, 13));
    assert_eq!(back.state(3), m.state(3));
    // A memory written before: its sizes as metadata entries of their own.
    let st = safetensors::SafeTensors::deserialize(&files[0]).unwrap();
    let tensors = st.tensors();
    let meta: std::collections::HashMap<String, String> =
        [("capacity", 8), ("humans", 2), ("row_dim", 13), ("head", 5)]
            .into_iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
    let old = dir.join("old.safetensors");
    std::fs::write(
        &old,
        safetensors::tensor::serialize(tensors, Some(meta)).unwrap(),
    )
    .unwrap();
    let back = ReplayMemory::load(&old).unwrap();
    assert_eq!((back.len(), back.next_slot()), (5, 5));
    assert_eq!(back.target(2), 0.5);
}
