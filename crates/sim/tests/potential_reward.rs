//! The DS-RNN / CrowdNav++ / HEIGHT family's training reward (`[env.reward] potential`,
//! PROTOCOLS.md "Rewards"): each branch worked by hand, the d_prev quirk, resets, peeks, the
//! config's bytes and refusals, and the vector env's reward.

use herd_sim::sensing::Obstacle;
use herd_sim::{
    Action, ActionSpace, Autoreset, Command, Commands, CrowdEnv, EnvConfig, Event, FullState,
    ObsLayout, ObsOut, Phase, RandomPolicy, RobotPolicy, Scene, Worlds,
};

/// DS-RNN's reward constants (PROTOCOLS.md), CrowdNav's world otherwise.
fn dsrnn_reward(humans: usize) -> EnvConfig {
    let mut cfg = EnvConfig {
        humans,
        ..EnvConfig::default()
    };
    let r = &mut cfg.reward;
    r.success_reward = 10.0;
    r.collision_penalty = -20.0;
    r.discomfort_dist = 0.25;
    r.discomfort_penalty_factor = 10.0;
    r.potential = Some(2.0);
    cfg
}

fn agent(px: f64, py: f64, gx: f64, gy: f64) -> FullState {
    FullState {
        px,
        py,
        vx: 0.0,
        vy: 0.0,
        radius: 0.3,
        gx,
        gy,
        v_pref: 1.0,
        theta: 0.0,
        omega: 0.0,
    }
}

/// The robot at `(x, y)` heading for (0, 4), with `statics` static humans and `obstacles`.
fn scene(
    cfg: EnvConfig,
    robot: (f64, f64),
    statics: &[(f64, f64)],
    obstacles: Vec<Obstacle>,
) -> CrowdEnv {
    let mut env = CrowdEnv::new(cfg);
    env.set_scene(Scene {
        robot: agent(robot.0, robot.1, 0.0, 4.0),
        humans: statics.iter().map(|&(x, y)| agent(x, y, x, y)).collect(),
        static_humans: statics.len(),
        obstacles,
    });
    env
}

const UP: Action = Action::XY { vx: 0.0, vy: 1.0 };
const DOWN: Action = Action::XY { vx: 0.0, vy: -1.0 };

/// A static human 0.845 m right of the robot's line at y = −3.625: the robot going up from
/// (0, −4) passes it in its second step (dmin 0.845 − 0.6 = 0.245 < 0.25, Danger), its first
/// and third steps ending √(0.845² + 0.125²) − 0.6 ≈ 0.2542 from it (free).
fn passing_a_human() -> CrowdEnv {
    scene(dsrnn_reward(1), (0.0, -4.0), &[(0.845, -3.625)], Vec::new())
}

#[test]
fn a_free_step_earns_k_times_the_progress_to_the_goal() {
    let mut env = passing_a_human();
    assert_eq!(env.potential_prev(), 8.0);
    let r = env.step(&UP);
    assert_eq!(r.event, Event::Nothing);
    assert_eq!(r.reward, 0.0, "the sparse reward is unchanged");
    // 2 · (8 − 7.75)
    assert_eq!(r.train_reward, 0.5);
    assert_eq!(env.potential_prev(), 7.75);
    // Moving away from the goal costs as much.
    let r = env.step(&DOWN);
    assert_eq!(r.event, Event::Nothing);
    assert_eq!(r.train_reward, -0.5);
    assert_eq!(env.potential_prev(), 8.0);
}

#[test]
fn the_potential_term_after_a_danger_step_spans_both_steps() {
    let mut env = passing_a_human();
    assert_eq!(env.step(&UP).train_reward, 0.5);
    let danger = env.step(&UP);
    let Event::Danger { dmin } = danger.event else {
        panic!("expected Danger, got {:?}", danger.event);
    };
    assert!((dmin - 0.245).abs() < 1e-12, "{dmin}");
    // (dmin − 0.25)·10·dt, as the sparse reward's discomfort
    assert_eq!(danger.train_reward, (dmin - 0.25) * 10.0 * 0.25);
    assert_eq!(danger.train_reward, danger.reward);
    assert_eq!(env.potential_prev(), 7.75, "a Danger step keeps d_prev");
    let free = env.step(&UP);
    assert_eq!(free.event, Event::Nothing);
    // 2 · (7.75 − 7.25): from the distance before the Danger step, not 2 · (7.5 − 7.25).
    assert_eq!(free.train_reward, 1.0);
    assert_eq!(env.potential_prev(), 7.25);
}

#[test]
fn reaching_the_goal_earns_the_success_reward_alone() {
    let mut env = scene(dsrnn_reward(0), (0.0, 3.8), &[], Vec::new());
    let r = env.step(&UP);
    assert_eq!(r.event, Event::ReachGoal);
    assert_eq!(r.train_reward, 10.0);
    assert_eq!(r.reward, 10.0);
}

#[test]
fn every_collision_earns_the_collision_penalty() {
    let human = scene(dsrnn_reward(1), (0.0, -4.0), &[(0.0, -3.5)], Vec::new());
    let segment = Obstacle::from_vertices("test", &[[-1.0, -3.6], [1.0, -3.6]]).unwrap();
    let obstacle = scene(dsrnn_reward(0), (0.0, -4.0), &[], vec![segment]);
    // A clockwise square: walls bounding the area, the robot 0.2 m inside the bottom one.
    let room = [[-5.0, 5.0], [5.0, 5.0], [5.0, -4.4], [-5.0, -4.4]];
    let walls = Obstacle::from_vertices("test", &room).unwrap();
    assert!(walls.is_wall());
    let wall = scene(dsrnn_reward(0), (0.0, -4.0), &[], vec![walls]);
    let cases = [
        (human, UP, Event::Collision),
        (obstacle, UP, Event::CollisionObstacle),
        (wall, DOWN, Event::CollisionWall),
    ];
    for (mut env, action, event) in cases {
        let r = env.step(&action);
        assert_eq!(r.event, event);
        assert_eq!(r.train_reward, -20.0, "{event:?}");
        assert!(r.done);
    }
}

#[test]
fn a_timeout_earns_nothing() {
    let mut cfg = dsrnn_reward(0);
    // Timeout at the step whose time before it is ≥ 1.25 − 1 = 0.25 s: the second.
    cfg.time_limit = 1.25;
    let mut env = scene(cfg, (0.0, -4.0), &[], Vec::new());
    assert_eq!(env.step(&UP).train_reward, 0.5);
    let r = env.step(&UP);
    assert_eq!(r.event, Event::Timeout);
    assert_eq!(r.train_reward, 0.0);
}

#[test]
fn reset_restores_d_prev_to_the_initial_distance() {
    let mut env = CrowdEnv::new(dsrnn_reward(0));
    env.reset(Phase::Train, 0).unwrap();
    // CrowdNav's circle: robot at (0, −4), goal (0, 4).
    assert_eq!(env.potential_prev(), 8.0);
    for _ in 0..3 {
        env.step(&UP);
    }
    assert_eq!(env.potential_prev(), 7.25);
    env.reset(Phase::Train, 1).unwrap();
    assert_eq!(env.potential_prev(), 8.0);
    assert_eq!(env.step(&UP).train_reward, 0.5);
}

#[test]
fn a_peek_predicts_the_training_reward_of_the_step_and_keeps_d_prev() {
    let mut env = passing_a_human();
    env.step(&UP);
    env.step(&UP); // Danger: d_prev stays 7.75 while the robot is 7.5 m from the goal
    let peeked = env.peek(&UP);
    assert_eq!(peeked.result.train_reward, 1.0);
    // Sideways to (−0.25, −3.5), clear of the human: from 7.75 m to √(0.25² + 7.5²).
    let left = env.peek(&Action::XY { vx: -1.0, vy: 0.0 });
    assert_eq!(left.result.event, Event::Nothing);
    assert_eq!(
        left.result.train_reward,
        2.0 * (7.75 - (0.25f64 * 0.25 + 7.5 * 7.5).sqrt())
    );
    assert_eq!(env.potential_prev(), 7.75, "a peek leaves d_prev");
    assert_eq!(env.step(&UP).train_reward, peeked.result.train_reward);
}

#[test]
fn peeks_predict_every_training_reward_of_random_episodes_with_humans() {
    let mut env = CrowdEnv::new(dsrnn_reward(5));
    let mut policy = RandomPolicy::new(ActionSpace::Paper, 3);
    let (mut steps, mut dangers) = (0, 0);
    for case in 0..20 {
        env.reset(Phase::Train, case).unwrap();
        loop {
            let action = policy.act(&mut env);
            let other = policy.act(&mut env);
            env.peek(&other);
            let peeked = env.peek(&action);
            let r = env.step(&action);
            assert_eq!(peeked.result, r, "case {case}, step {steps}");
            steps += 1;
            dangers += matches!(r.event, Event::Danger { .. }) as usize;
            if r.done {
                break;
            }
        }
    }
    assert!(dangers > 0, "the episodes should include Danger steps");
    assert!(steps > 100);
}

#[test]
fn a_config_without_potential_writes_no_potential_key() {
    let default = EnvConfig::default();
    let text = toml::to_string(&default).unwrap();
    assert!(!text.contains("potential"), "{text}");
    let json = serde_json::to_string(&default).unwrap();
    assert!(!json.contains("potential"), "{json}");
    // Set, it is written and read back.
    let set = dsrnn_reward(5);
    let text = toml::to_string(&set).unwrap();
    assert!(text.contains("potential = 2.0"), "{text}");
    let back: EnvConfig = toml::from_str(&text).unwrap();
    assert_eq!(back, set);
    let old: EnvConfig = toml::from_str("[reward]\nshaping = true\n").unwrap();
    assert_eq!(old.reward.potential, None);
}

#[test]
fn validate_refuses_potential_with_shaping_naming_both_fields() {
    let mut cfg = dsrnn_reward(5);
    assert!(cfg.validate().is_ok());
    cfg.reward.shaping = true;
    let err = cfg.validate().unwrap_err().to_string();
    assert!(err.contains("env.reward.potential"), "{err}");
    assert!(err.contains("env.reward.shaping = false"), "{err}");
}

#[test]
fn validate_refuses_potential_with_the_papers_discomfort_scale_or_a_non_finite_k() {
    let mut cfg = dsrnn_reward(5);
    cfg.reward.discomfort_scale = herd_sim::DiscomfortScale::Paper;
    let err = cfg.validate().unwrap_err().to_string();
    assert!(err.contains("env.reward.discomfort_scale"), "{err}");
    let mut cfg = dsrnn_reward(5);
    cfg.reward.potential = Some(f64::NAN);
    let err = cfg.validate().unwrap_err().to_string();
    assert!(err.contains("env.reward.potential"), "{err}");
}

#[test]
fn the_vector_envs_reward_is_the_envs_training_reward() {
    let cfg = dsrnn_reward(5);
    let space = ActionSpace::Paper;
    let mut worlds = Worlds::new(
        &cfg,
        1,
        ObsLayout::Rows,
        Command::Discrete(space),
        Autoreset::Disabled,
    )
    .unwrap();
    let mut env = CrowdEnv::new(cfg);
    let actions = space.build(1.0);
    let mut obs = vec![0f32; worlds.obs_len().0];
    let mut free_steps = 0;
    for case in 0..5 {
        worlds.reset(0, Some((Phase::Val, case))).unwrap();
        env.reset(Phase::Val, case).unwrap();
        for t in 0.. {
            let k = (t * 7 + case as usize) % actions.len();
            worlds
                .step(
                    Commands::Discrete(&[k as i64]),
                    &mut ObsOut::Rows(&mut obs),
                    None,
                )
                .unwrap();
            let r = env.step(&actions[k]);
            assert_eq!(
                worlds.out().reward[0],
                r.train_reward,
                "case {case}, step {t}"
            );
            free_steps += (r.event == Event::Nothing && r.train_reward != 0.0) as usize;
            if r.done {
                break;
            }
        }
    }
    // Steps where the training reward is not the sparse one (0).
    assert!(free_steps > 0);
}
