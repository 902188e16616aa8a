//! The value-based family in worlds whose observed crowd varies (issue 19): CrowdNav++'s
//! world (20 humans, a 5 m sensor) and a circle world whose crowd is drawn from
//! `min_humans..=humans`. The trace holds what the robot observed, the encoder pads every
//! joint state to the world's most humans with placeholders (in acting and in training
//! alike), and SARL, CADRL, LSTM-RL and OM-SARL train, resume to the same bytes and test.
//! With `policy.obstacle_rows`, a world's fixed obstacles are rows too.

use std::path::{Path, PathBuf};

use herd_learn::encoder::{ObstacleRows, Padded, nearest_on_segment, placeholder};
use herd_learn::trainer::Progress;
use herd_learn::{
    ByDistance, Encoder, LookaheadPolicy, OccupancyMaps, ReplayMemory, Rotate, RunConfig,
    TrainOptions, TrueStep, WorldModel, train,
};
use herd_sim::{
    Action, CrowdEnv, EnvConfig, EpisodeObserver, FullState, Kinematics, ObservableState,
    Observation, OrcaPolicy, Phase, StepInfo,
};

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("herd-worlds-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A built-in scenario's world with episodes of at most 80 steps (for test time).
fn scenario(name: &str) -> EnvConfig {
    let mut over = toml::Table::new();
    over.insert("time_limit".into(), toml::Value::Float(20.0));
    herd_sim::scenarios::env_config(name, &over).unwrap()
}

/// CrowdNav++'s world (20 humans, a 5 m sensor), short episodes.
fn crowdnav_pp() -> EnvConfig {
    scenario("crowdnav_pp")
}

/// A tiny run (a few episodes, a small memory that wraps) with `sets`, in `env` if given.
fn tiny(sets: &[&str], env: Option<EnvConfig>) -> RunConfig {
    let mut all = vec![
        "train.episodes=8",
        "train.init_episodes=6",
        "train.batches_per_episode=4",
        "train.val_every=4",
        "train.val_episodes=3",
        "train.test_episodes=3",
        "train.checkpoint_every=3",
        "train.target_update_every=3",
        "train.epsilon_decay_episodes=4",
        "train.memory_capacity=300",
        "train.her=true",
    ];
    all.extend_from_slice(sets);
    let sets: Vec<String> = all.iter().map(|s| s.to_string()).collect();
    let mut cfg = RunConfig::from_toml("", "tiny", &sets).unwrap();
    if let Some(env) = env {
        cfg.env = env;
    }
    cfg.validate().unwrap();
    cfg
}

fn opts(resume: bool) -> TrainOptions<'static> {
    TrainOptions {
        resume,
        progress: None,
        stop: None,
    }
}

/// Trains until `n` RL episodes are done, then dies there as a killed process does (no
/// checkpoint at `n`; the logs keep the rows since the last one).
fn killed_at(cfg: &RunConfig, dir: &Path, n: u64) {
    let mut at_n = |p: &Progress| {
        if matches!(p, Progress::Episode { done, .. } if *done >= n) {
            panic!("killed at episode {n} (a simulated kill)");
        }
    };
    let o = TrainOptions {
        resume: false,
        progress: Some(&mut at_n),
        stop: None,
    };
    let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| train(cfg, dir, o)));
    assert!(run.is_err(), "the run ended before episode {n}");
}

/// The files of a run folder that must be the same bytes (test.json without wall times).
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let names = [
        "train.csv",
        "val.csv",
        "il.csv",
        "model.safetensors",
        "config.toml",
    ];
    let mut out: Vec<(String, Vec<u8>)> = names
        .iter()
        .map(|f| (f.to_string(), std::fs::read(dir.join(f)).unwrap()))
        .collect();
    let test = std::fs::read(dir.join("test.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_slice(&test).unwrap();
    let obj = v.as_object_mut().unwrap();
    obj.remove("wall_seconds");
    obj.remove("run_wall_seconds");
    out.push(("test.json".into(), v.to_string().into_bytes()));
    out
}

fn assert_same(a: &Path, b: &Path, what: &str) {
    for ((name, x), (_, y)) in files(a).into_iter().zip(files(b)) {
        assert!(x == y, "{what}: {name} differs between {a:?} and {b:?}");
    }
}

/// The rows per state of the replay memory in a run folder's checkpoint.
fn memory_rows(dir: &Path) -> usize {
    let pointer = std::fs::read_to_string(dir.join("checkpoint/latest.json")).unwrap();
    let pointer: serde_json::Value = serde_json::from_str(&pointer).unwrap();
    let name = pointer["name"].as_str().unwrap();
    let memory = dir.join("checkpoint").join(name).join("memory.safetensors");
    ReplayMemory::load(&memory).unwrap().humans()
}

/// Trains `cfg` whole and killed-then-resumed, checks the two folders hold the same bytes
/// and the memory (and the loaded policy's encoder) `rows` rows per state, then tests the trained policy as `herd test` does
/// (loaded from the folder, annotating each decision) on 3 test cases.
fn trains_resumes_and_tests(cfg: &RunConfig, name: &str, rows: usize) {
    let (a, b) = (tmpdir(&format!("{name}-a")), tmpdir(&format!("{name}-b")));
    train(cfg, &a, opts(false)).unwrap();
    killed_at(cfg, &b, 5);
    train(cfg, &b, opts(true)).unwrap();
    assert_same(&a, &b, name);
    assert_eq!(memory_rows(&a), rows, "{name}: memory rows");
    let (run, mut trained) = herd_learn::load_policy(&a).unwrap();
    let policy = trained.as_value_mut().expect("a value run");
    assert_eq!(
        policy.encoder().rows(0),
        rows,
        "{name}: the loaded policy's rows"
    );
    policy.annotate = true;
    let m = herd_learn::evaluate(policy, &run.env, Phase::Test, 0..3).unwrap();
    assert_eq!(m.episodes, 3, "{name}");
    let sum = m.success_rate + m.collision_rate + m.timeout_rate;
    assert!((sum - 1.0).abs() < 1e-9, "{name}: {m:?}");
    for d in [a, b] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

fn robot_at(px: f64, py: f64, gx: f64, gy: f64) -> FullState {
    FullState {
        px,
        py,
        vx: 0.3,
        vy: -0.2,
        radius: 0.3,
        gx,
        gy,
        v_pref: 1.0,
        theta: 0.4,
        omega: 0.0,
    }
}

fn human(px: f64, py: f64, vx: f64, vy: f64) -> ObservableState {
    ObservableState {
        px,
        py,
        vx,
        vy,
        radius: 0.35,
    }
}

/// `humans` followed by placeholders of (robot, goal), `to` in all.
fn with_placeholders(
    robot: &FullState,
    goal: (f64, f64),
    humans: &[ObservableState],
    to: usize,
) -> Vec<ObservableState> {
    let mut all = humans.to_vec();
    while all.len() < to {
        all.push(placeholder(robot, goal));
    }
    all
}

/// Every kind's encoder: SARL's and CADRL's, LSTM-RL's, OM-SARL's.
fn encoders() -> Vec<Box<dyn Encoder>> {
    vec![
        Box::new(Rotate {
            kinematics: Kinematics::Holonomic,
        }),
        Box::new(ByDistance {
            kinematics: Kinematics::Unicycle,
        }),
        Box::new(OccupancyMaps {
            kinematics: Kinematics::Holonomic,
            cell_num: 4,
            cell_size: 1.0,
            channels: 3,
        }),
    ]
}

#[test]
fn padded_rows_are_the_rows_of_the_observed_humans_followed_by_placeholders() {
    let robot = robot_at(0.5, -3.0, 0.0, 4.0);
    let humans = [human(1.0, -1.0, 0.5, 0.1), human(-0.5, -2.5, -0.2, 0.6)];
    let five: Vec<ObservableState> = (0..5)
        .map(|i| human(i as f64 - 2.0, 1.0, 0.1 * i as f64, -0.3))
        .collect();
    for inner in encoders() {
        let what = format!("{inner:?}");
        let reference = encoders()
            .into_iter()
            .find(|e| format!("{e:?}") == what)
            .unwrap();
        let padded = Padded { inner, humans: 5 };
        assert_eq!(padded.rows(2), 5, "{what}");
        assert_eq!(padded.rows(7), 7, "{what}");
        // One state, for two goals (HER re-encodes a trace for a new goal): the placeholders
        // are those of the goal encoded, 10 m behind the robot away from it.
        for goal in [(0.0, 4.0), (3.0, -3.0)] {
            let (mut got, mut want) = (Vec::new(), Vec::new());
            let rows = padded.encode(&robot, goal, &humans, &mut got);
            let all = with_placeholders(&robot, goal, &humans, 5);
            reference.encode(&robot, goal, &all, &mut want);
            assert_eq!(rows, 5, "{what}");
            assert_eq!(got, want, "{what}, goal {goal:?}");
        }
        let (mut a, mut b) = (Vec::new(), Vec::new());
        padded.encode(&robot, (0.0, 4.0), &humans, &mut a);
        padded.encode(&robot, (3.0, -3.0), &humans, &mut b);
        assert_ne!(a, b, "{what}: the placeholders follow the goal");
        // A full crowd is encoded as it is.
        let (mut got, mut want) = (Vec::new(), Vec::new());
        padded.encode(&robot, (0.0, 4.0), &five, &mut got);
        reference.encode(&robot, (0.0, 4.0), &five, &mut want);
        assert_eq!(got, want, "{what}: 5 of 5 humans");
        // The lookahead's candidates: each padded for its own robot and goal.
        let now = Observation {
            robot,
            humans: humans.to_vec(),
            time_step: 0.25,
            kinematics: Kinematics::Holonomic,
            obstacles: Default::default(),
        };
        let robots: Vec<FullState> = (0..3)
            .map(|k| robot_at(0.5 + 0.1 * k as f64, -2.9, 0.0, 4.0))
            .collect();
        let predicted: Vec<ObservableState> = robots
            .iter()
            .enumerate()
            .flat_map(|(k, _)| {
                humans.map(|h| ObservableState {
                    px: h.px + 0.01 * k as f64,
                    ..h
                })
            })
            .collect();
        let (mut got, mut want) = (Vec::new(), Vec::new());
        let rows = padded.encode_candidates(&now, &robots, &predicted, &mut got);
        let padded_now = Observation {
            humans: with_placeholders(&robot, (0.0, 4.0), &humans, 5),
            ..now.clone()
        };
        let padded_predicted: Vec<ObservableState> = robots
            .iter()
            .enumerate()
            .flat_map(|(k, r)| with_placeholders(r, (r.gx, r.gy), &predicted[2 * k..2 * k + 2], 5))
            .collect();
        reference.encode_candidates(&padded_now, &robots, &padded_predicted, &mut want);
        assert_eq!(rows, 5, "{what}");
        assert_eq!(got, want, "{what}: candidates");
    }
}

#[test]
fn the_papers_worlds_are_not_padded_and_worlds_with_varying_crowds_are() {
    let model = herd_learn::ModelConfig::default();
    let robot = robot_at(0.0, -4.0, 0.0, 4.0);
    let three = [
        human(1.0, 0.0, 0.0, 0.0),
        human(-1.0, 0.0, 0.0, 0.0),
        human(0.0, 1.0, 0.0, 0.0),
    ];
    let paper = model.world_encoder(&EnvConfig::default());
    let (mut got, mut want) = (Vec::new(), Vec::new());
    assert_eq!(paper.encode(&robot, (0.0, 4.0), &three, &mut got), 3);
    Rotate {
        kinematics: Kinematics::Holonomic,
    }
    .encode(&robot, (0.0, 4.0), &three, &mut want);
    assert_eq!(got, want);
    let varying = EnvConfig {
        min_humans: Some(2),
        ..EnvConfig::default()
    };
    assert!(!varying.is_crowdnav_world());
    let padded = model.world_encoder(&varying);
    assert_eq!(padded.rows(2), 5);
    assert_eq!(
        padded.encode(&robot, (0.0, 4.0), &three, &mut Vec::new()),
        5
    );
    assert_eq!(model.world_encoder(&crowdnav_pp()).rows(3), 20);
}

/// The humans the env says the robot observes, after the reset and after every step.
#[derive(Default)]
struct Observed(Vec<Vec<ObservableState>>);

impl EpisodeObserver for Observed {
    fn start(&mut self, env: &CrowdEnv, _policy: &dyn herd_sim::RobotPolicy) {
        self.0 = vec![env.observed_humans().to_vec()];
    }
    fn step(&mut self, env: &CrowdEnv, _step: &StepInfo) {
        self.0.push(env.observed_humans().to_vec());
    }
}

#[test]
fn the_trace_records_the_humans_the_robot_observed_not_the_truth() {
    let mut env = CrowdEnv::new(crowdnav_pp());
    let mut orca = OrcaPolicy::new(0.15);
    let mut trace = herd_learn::Trace::default();
    let mut seen = Observed::default();
    herd_sim::play_episode(
        &mut env,
        &mut orca,
        Phase::Train,
        3,
        &mut [&mut trace, &mut seen],
    )
    .unwrap();
    assert_eq!(seen.0.len(), trace.steps() + 1);
    for (t, observed) in seen.0.iter().enumerate() {
        assert_eq!(trace.humans_at(t), &observed[..], "state {t}");
    }
    // The 5 m sensor misses some of the 20 humans, so the truth would differ.
    let counts: Vec<usize> = seen.0.iter().map(Vec::len).collect();
    assert!(counts.iter().any(|&n| n < 20), "{counts:?}");
    assert!(counts.iter().any(|&n| n != counts[0]), "{counts:?}");
    // The encoded trace fits a memory of 20 rows per state: every state padded to 20.
    let cfg = tiny(&[], Some(crowdnav_pp()));
    let encoder = cfg.model.world_encoder(&cfg.env);
    for t in 0..=trace.steps() {
        let mut rows = Vec::new();
        let n = encoder.encode(&trace.robots[t], trace.goal, trace.humans_at(t), &mut rows);
        assert_eq!((n, rows.len()), (20, 20 * encoder.row_dim()), "state {t}");
    }
}

#[test]
fn the_true_step_lookahead_predicts_only_the_humans_the_robot_observes() {
    let mut env = CrowdEnv::new(crowdnav_pp());
    env.reset(Phase::Test, 1).unwrap();
    let obs = env.observation();
    let mask = env.detected().unwrap().to_vec();
    assert!(obs.humans.len() < mask.len(), "some human is out of range");
    let action = Action::XY { vx: 0.5, vy: 0.5 };
    let truth = env.peek(&action);
    let mut prediction = herd_learn::Prediction::default();
    TrueStep {
        env: &mut env,
        sparse: false,
    }
    .predict(&obs, &action, &mut prediction);
    let want: Vec<ObservableState> = truth
        .humans
        .iter()
        .zip(&mask)
        .filter(|&(_, &seen)| seen)
        .map(|(h, _)| *h)
        .collect();
    assert_eq!(prediction.humans, want);
    assert_eq!(prediction.reward, truth.result.train_reward);
}

#[test]
fn a_trained_policy_acts_on_padded_states_in_a_world_with_fewer_humans_observed() {
    let cfg = tiny(&[], Some(crowdnav_pp()));
    let encoder = cfg.model.world_encoder(&cfg.env);
    let net = cfg.model.build(3);
    let mut policy = LookaheadPolicy::new(net, encoder, cfg.effective_policy());
    policy.annotate = true;
    let mut env = CrowdEnv::new(cfg.env.clone());
    env.reset(Phase::Test, 1).unwrap();
    let observed = env.observed_humans().len();
    assert!(observed < 20);
    herd_sim::RobotPolicy::act(&mut policy, &mut env);
    let ann = herd_sim::RobotPolicy::annotation(&policy).unwrap();
    // One attention weight per observed human (the placeholders' are not reported).
    assert_eq!(ann.attention.len(), observed);
}

#[test]
fn every_value_network_trains_resumes_and_tests_in_a_circle_world_with_a_varying_crowd() {
    for kind in ["sarl", "cadrl", "lstm_rl", "om_sarl"] {
        // A curriculum stage of 1 human below min_humans = 2: the stage's range shrinks.
        let cfg = tiny(
            &[
                &format!("model.kind=\"{kind}\""),
                "env.min_humans=2",
                "train.il_epochs=1",
                "train.curriculum=[1]",
            ],
            None,
        );
        assert_eq!(cfg.env.humans, 5);
        trains_resumes_and_tests(&cfg, &format!("circle-{kind}"), 5);
    }
}

#[test]
fn sarl_and_cadrl_train_resume_and_test_in_crowdnav_pp() {
    // CADRL looks ahead with the true step (CrowdNav's quirk): the sensed humans only.
    for kind in ["sarl", "cadrl"] {
        let cfg = tiny(&[&format!("model.kind=\"{kind}\"")], Some(crowdnav_pp()));
        trains_resumes_and_tests(&cfg, &format!("pp-{kind}"), 20);
    }
}

#[test]
fn sarl_trains_resumes_and_tests_in_dsrnns_world() {
    // 5 humans always seen, but random starts and changing goals: padded to 5, a no-op.
    let env = scenario("dsrnn");
    assert!(!env.is_crowdnav_world());
    let cfg = tiny(&[], Some(env));
    trains_resumes_and_tests(&cfg, "dsrnn-sarl", 5);
}

#[test]
fn the_nearest_point_of_a_segment_is_its_foot_or_its_nearer_end() {
    assert_eq!(
        nearest_on_segment([0.0, 0.0], [-5.0, 2.0], [5.0, 2.0]),
        [0.0, 2.0]
    );
    assert_eq!(
        nearest_on_segment([1.0, 0.0], [3.0, 1.0], [3.0, 4.0]),
        [3.0, 1.0]
    );
    assert_eq!(
        nearest_on_segment([9.0, 9.0], [3.0, 1.0], [3.0, 4.0]),
        [3.0, 4.0]
    );
    assert_eq!(
        nearest_on_segment([0.0, 0.0], [1.0, 1.0], [1.0, 1.0]),
        [1.0, 1.0]
    );
}

/// A human at rest of radius 0 at `(px, py)`: an obstacle row's state.
fn point(px: f64, py: f64) -> ObservableState {
    ObservableState {
        px,
        py,
        vx: 0.0,
        vy: 0.0,
        radius: 0.0,
    }
}

#[test]
fn obstacle_rows_are_each_edges_point_nearest_to_the_robot_encoded_as_a_human_at_rest() {
    const ROT: Rotate = Rotate {
        kinematics: Kinematics::Holonomic,
    };
    let rows = ObstacleRows {
        inner: Box::new(ROT),
        edges: vec![([-5.0, 2.0], [5.0, 2.0]), ([3.0, 1.0], [3.0, 4.0])],
    };
    assert_eq!(rows.rows(1), 3);
    let robot = robot_at(0.0, 0.0, 0.0, 4.0);
    let h = human(-1.0, -1.0, 0.2, 0.0);
    let (mut got, mut want) = (Vec::new(), Vec::new());
    assert_eq!(rows.encode(&robot, (0.0, 4.0), &[h], &mut got), 3);
    ROT.encode(
        &robot,
        (0.0, 4.0),
        &[h, point(0.0, 2.0), point(3.0, 1.0)],
        &mut want,
    );
    assert_eq!(got, want);
    // Each candidate sees the points nearest to where it would be.
    let robots = [robot_at(1.0, 0.5, 0.0, 4.0), robot_at(-1.0, 3.0, 0.0, 4.0)];
    let now = Observation {
        robot,
        humans: vec![h],
        time_step: 0.25,
        kinematics: Kinematics::Holonomic,
        obstacles: Default::default(),
    };
    let (mut got, mut want) = (Vec::new(), Vec::new());
    rows.encode_candidates(&now, &robots, &[h, h], &mut got);
    ROT.encode(
        &robots[0],
        (0.0, 4.0),
        &[h, point(1.0, 2.0), point(3.0, 1.0)],
        &mut want,
    );
    ROT.encode(
        &robots[1],
        (0.0, 4.0),
        &[h, point(-1.0, 2.0), point(3.0, 3.0)],
        &mut want,
    );
    assert_eq!(got, want);
}

#[test]
fn a_run_with_obstacle_rows_has_one_row_per_fixed_edge_and_refuses_random_boxes() {
    let hallway = scenario("hallway");
    let plain = tiny(&[], Some(hallway.clone()));
    assert_eq!(plain.encoder().unwrap().rows(0), 6);
    let with = tiny(&["policy.obstacle_rows=true"], Some(hallway));
    // The hallway's walls: one rectangle, 4 edges, after the 6 humans.
    assert_eq!(with.encoder().unwrap().rows(0), 10);
    assert!(!plain.to_toml().contains("obstacle_rows"));
    assert!(with.to_toml().contains("obstacle_rows = true"));
    let mut height = RunConfig::from_toml("[policy]\nobstacle_rows = true\n", "h", &[]).unwrap();
    height.env = scenario("height");
    height.policy.action_space = herd_sim::ActionSpace::Turtlebot;
    let e = height.validate().unwrap_err();
    assert!(
        e.contains("random_boxes") && e.contains("policy.obstacle_rows"),
        "{e}"
    );
}

#[test]
fn sarl_with_obstacle_rows_trains_resumes_and_tests_in_the_hallway() {
    let cfg = tiny(&["policy.obstacle_rows=true"], Some(scenario("hallway")));
    trains_resumes_and_tests(&cfg, "hallway-obstacles", 10);
}

/// The bug: the constant-velocity lookahead scored a step into a wall as safe (its reward
/// knew only humans), so a SARL robot imitating ORCA in the hallway drove into the walls
/// (0.91 collisions at its first validation).
#[test]
fn the_lookahead_predicts_a_collision_with_a_wall() {
    use herd_learn::policy::{ConstantVelocity, Prediction, WorldModel};
    let mut cfg = herd_sim::scenarios::env_config("hallway", &toml::Table::new()).unwrap();
    cfg.humans = 0;
    let mut env = herd_sim::CrowdEnv::new(cfg.clone());
    env.reset(herd_sim::Phase::Test, 0).unwrap();
    let obs = env.observation();
    assert_eq!(obs.obstacles.len(), 1, "the hallway's walls");
    let mut world = ConstantVelocity {
        reward: cfg.reward.clone(),
    };
    let mut out = Prediction::default();
    // From (-6, 0): 1.4 m up in one step of 0.25 s puts the robot's disc across the wall at
    // y = 1.5; 0.4 m up does not.
    world.predict(&obs, &herd_sim::Action::XY { vx: 0.0, vy: 5.6 }, &mut out);
    assert!(out.terminal);
    assert_eq!(out.reward, cfg.reward.collision_penalty);
    world.predict(&obs, &herd_sim::Action::XY { vx: 0.0, vy: 1.6 }, &mut out);
    assert!(!out.terminal);
}
