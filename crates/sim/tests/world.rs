//! Behaviour of the world beyond the CrowdNav references: edge cases, options and the
//! determinism contract.

use herd_sim::observe::{ROW, rotate, rotate_into};
use herd_sim::{
    Action, ActionSpace, CrowdEnv, EnvConfig, EpisodeRecord, Event, LinearPolicy, Outcome, Phase,
    RECORD_VERSION, RandomPolicy, RobotPolicy, ScenarioKind, run_episode,
};

struct Stop;
impl RobotPolicy for Stop {
    fn name(&self) -> &str {
        "stop"
    }
    fn act(&mut self, _env: &mut CrowdEnv) -> Action {
        Action::STOP
    }
}

#[test]
fn zero_humans_linear_robot_reaches_the_goal() {
    let cfg = EnvConfig {
        humans: 0,
        ..EnvConfig::default()
    };
    let mut env = CrowdEnv::new(cfg);
    let (s, _) = run_episode(&mut env, &mut LinearPolicy, Phase::Test, 0, false).unwrap();
    assert_eq!(s.outcome, Outcome::ReachGoal);
    // 8 m at 1 m/s with 0.25 m per step, done when within 0.3 m: 31 steps.
    assert_eq!(s.steps, 31);
    assert_eq!(s.danger_steps, 0);
}

#[test]
fn a_robot_that_never_moves_times_out_after_97_steps() {
    // CrowdNav declares Timeout when the time before the step is ≥ time_limit − 1 = 24 s.
    let cfg = EnvConfig {
        humans: 0,
        ..EnvConfig::default()
    };
    let mut env = CrowdEnv::new(cfg);
    let (s, _) = run_episode(&mut env, &mut Stop, Phase::Val, 3, false).unwrap();
    assert_eq!(s.outcome, Outcome::Timeout);
    assert_eq!(s.steps, 97);
    assert_eq!(s.time, 24.25);
}

#[test]
fn same_seed_gives_the_same_episode_bit_for_bit() {
    let run = || {
        let mut env = CrowdEnv::new(EnvConfig::default());
        let mut p = RandomPolicy::new(ActionSpace::Paper, 7);
        (0..20)
            .map(|c| {
                run_episode(&mut env, &mut p, Phase::Train, c, true)
                    .unwrap()
                    .1
                    .unwrap()
            })
            .collect::<Vec<_>>()
    };
    let (a, b) = (run(), run());
    assert_eq!(a, b);
    // And an episode does not depend on which episodes ran before it.
    let mut env = CrowdEnv::new(EnvConfig::default());
    let mut p = RandomPolicy::new(ActionSpace::Paper, 7);
    let alone = run_episode(&mut env, &mut p, Phase::Train, 13, true)
        .unwrap()
        .1
        .unwrap();
    assert_eq!(alone, a[13]);
}

#[test]
fn episode_records_round_trip_through_json() {
    let dir = std::env::temp_dir().join(format!("herd-record-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut env = CrowdEnv::new(EnvConfig::default());
    let (_, rec) = run_episode(&mut env, &mut LinearPolicy, Phase::Test, 5, true).unwrap();
    let rec = rec.unwrap();
    assert_eq!(rec.frames.len(), rec.steps.len() + 1);
    let path = dir.join("ep.json");
    rec.save(&path).unwrap();
    assert_eq!(EpisodeRecord::load(&path).unwrap(), rec);
    std::fs::write(&path, "{\"policy\": 1}").unwrap();
    let err = EpisodeRecord::load(&path).unwrap_err().to_string();
    assert!(
        err.contains("ep.json") && err.contains("not an episode record"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn records_carry_their_format_version_and_a_newer_one_is_refused() {
    let dir = std::env::temp_dir().join(format!("herd-record-v-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut env = CrowdEnv::new(EnvConfig::default());
    let (_, rec) = run_episode(&mut env, &mut LinearPolicy, Phase::Test, 2, true).unwrap();
    let rec = rec.unwrap();
    assert_eq!(rec.version, RECORD_VERSION);
    let path = dir.join("ep.json");
    rec.save(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.starts_with("{\"version\":1,"), "{}", &text[..40]);
    // A record from before versions reads as version 1, the same format.
    let old: serde_json::Value = {
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v.as_object_mut().unwrap().remove("version");
        v
    };
    std::fs::write(&path, old.to_string()).unwrap();
    assert_eq!(EpisodeRecord::load(&path).unwrap(), rec);
    // A newer format is named as such, not as whichever field it changed.
    let newer = text.replacen("{\"version\":1,", "{\"version\":2,\"frames\":7,", 1);
    std::fs::write(&path, newer).unwrap();
    let err = EpisodeRecord::load(&path).unwrap_err().to_string();
    assert!(
        err.contains("ep.json")
            && err.contains("version: record format 2")
            && err.contains("update herd"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn peek_predicts_step_without_changing_the_world() {
    let mut env = CrowdEnv::new(EnvConfig::default());
    env.reset(Phase::Test, 0).unwrap();
    let a = Action::XY { vx: 0.0, vy: 1.0 };
    let before = (*env.robot(), env.humans().to_vec());
    let peek = env.peek(&a);
    assert_eq!((*env.robot(), env.humans().to_vec()), before);
    let r = env.step(&a);
    assert_eq!(peek.result, r);
    assert_eq!(peek.robot, *env.robot());
    assert_eq!(peek.humans, env.human_observables());
}

#[test]
fn visible_robot_changes_what_humans_do() {
    let mut inv = CrowdEnv::new(EnvConfig::default());
    let mut vis = CrowdEnv::new(EnvConfig {
        robot_visible: true,
        ..EnvConfig::default()
    });
    inv.reset(Phase::Test, 0).unwrap();
    vis.reset(Phase::Test, 0).unwrap();
    let a = Action::XY { vx: 0.0, vy: 1.0 };
    for _ in 0..10 {
        inv.step(&a);
        vis.step(&a);
    }
    assert_ne!(inv.humans(), vis.humans());
}

#[test]
fn square_crossing_puts_start_and_goal_in_opposite_halves() {
    let cfg = EnvConfig {
        scenario: ScenarioKind::Square,
        humans: 8,
        ..EnvConfig::default()
    };
    let mut env = CrowdEnv::new(cfg);
    for case in 0..50 {
        env.reset(Phase::Test, case).unwrap();
        for h in env.humans() {
            assert!(h.px * h.gx <= 0.0, "{h:?}");
            assert!(h.px.abs() <= 5.0 && h.py.abs() <= 5.0 && h.gy.abs() <= 5.0);
        }
    }
}

#[test]
fn randomized_attributes_stay_in_their_ranges() {
    let cfg = EnvConfig {
        randomize_attributes: true,
        ..EnvConfig::default()
    };
    let mut env = CrowdEnv::new(cfg);
    for case in 0..50 {
        env.reset(Phase::Val, case).unwrap();
        for h in env.humans() {
            assert!((0.5..1.5).contains(&h.v_pref) && (0.3..0.5).contains(&h.radius));
        }
    }
}

#[test]
fn an_impossible_crowd_is_an_error_not_a_hang() {
    let cfg = EnvConfig {
        humans: 40,
        ..EnvConfig::default()
    };
    let mut env = CrowdEnv::new(cfg);
    let err = env.reset(Phase::Test, 0).unwrap_err().to_string();
    assert!(err.contains("env.humans"), "{err}");
}

#[test]
fn shaped_reward_is_used_for_training_only() {
    let mut cfg = EnvConfig {
        humans: 0,
        ..EnvConfig::default()
    };
    cfg.reward.shaping = true;
    let mut env = CrowdEnv::new(cfg);
    env.reset(Phase::Train, 0).unwrap();
    let r = env.step(&Action::XY { vx: 0.0, vy: 1.0 });
    assert_eq!(r.event, Event::Nothing);
    assert_eq!(r.reward, 0.0);
    // −α·‖p − g‖ after the step: 8 − 0.25 = 7.75 m.
    assert!((r.train_reward - (-0.002 * 7.75)).abs() < 1e-15);
}

#[test]
fn rotate_is_a_pure_function_of_state_and_goal() {
    let mut env = CrowdEnv::new(EnvConfig::default());
    env.reset(Phase::Test, 2).unwrap();
    let rows = rotate(env.robot(), env.human_observables(), false);
    assert_eq!(rows.len(), 5 * ROW);
    // First row: distance to goal 8, v_pref 1, θ' 0, radius 0.3, robot at rest.
    assert_eq!(&rows[..6], &[8.0, 1.0, 0.0, 0.3, 0.0, 0.0]);
    // Another goal changes the self state and the frame but not the distances to humans.
    let mut other = Vec::new();
    rotate_into(
        env.robot(),
        (3.0, -4.0),
        env.human_observables(),
        false,
        &mut other,
    );
    assert_eq!(other[0], 3.0);
    for i in 0..5 {
        assert_eq!(other[i * ROW + 11], rows[i * ROW + 11]);
    }
}

#[test]
fn unicycle_kinematics_turns_then_moves() {
    let cfg = EnvConfig {
        humans: 0,
        kinematics: herd_sim::Kinematics::Unicycle,
        ..EnvConfig::default()
    };
    let mut env = CrowdEnv::new(cfg);
    env.reset(Phase::Test, 0).unwrap();
    // Heading π/2 (towards the goal); turn by −π/4 and go 1 m/s: moves along the diagonal.
    let q = std::f64::consts::FRAC_PI_4;
    env.step(&Action::Rot { v: 1.0, r: -q });
    let r = env.robot();
    let d = 0.25 * q.cos();
    assert!(
        (r.px - d).abs() < 1e-12 && (r.py + 4.0 - d).abs() < 1e-12,
        "{r:?}"
    );
    assert!((r.theta - q).abs() < 1e-12);
    assert!((r.vx - q.cos()).abs() < 1e-12 && (r.vy - q.sin()).abs() < 1e-12);
}

/// A unicycle robot cannot turn faster than π/4 per step, whatever it is told: a random
/// walk over CrowdNav's unicycle actions, oversized turns and holonomic commands (which it
/// follows as well as it can) never changes its heading by more than π/4.
#[test]
fn a_unicycle_robots_heading_changes_by_at_most_a_quarter_turn_per_step() {
    use herd_sim::{ActionSpace, Kinematics, MAX_TURN};
    let cfg = EnvConfig {
        kinematics: Kinematics::Unicycle,
        ..EnvConfig::default()
    };
    let mut env = CrowdEnv::new(cfg);
    let actions = ActionSpace::CrowdnavUnicycle.build(1.0);
    assert_eq!(actions.len(), 81);
    let extra = [
        Action::Rot { v: 1.0, r: 3.0 },
        Action::Rot { v: 0.5, r: -2.0 },
        Action::XY { vx: -1.0, vy: 0.0 },
        Action::XY { vx: 0.0, vy: -1.0 },
    ];
    let mut steps = 0;
    for case in 0..20u64 {
        env.reset(Phase::Test, case).unwrap();
        for t in 0..60usize {
            let k = (t * 37 + case as usize * 11) % (actions.len() + extra.len());
            let a = actions
                .get(k)
                .copied()
                .unwrap_or_else(|| extra[k - actions.len()]);
            let before = env.robot().theta;
            let r = env.step(&a);
            let turn = herd_sim::kinematics::wrap_angle(env.robot().theta - before);
            assert!(
                turn.abs() <= MAX_TURN + 1e-12,
                "case {case} step {t}: {turn}"
            );
            steps += 1;
            if r.done {
                break;
            }
        }
    }
    assert!(steps > 200);
}

/// The lookahead peeks 81 times per decision; the peeks reuse the humans' ORCA actions of the
/// state when the robot is invisible. A world stepped with peeks in between must be the world
/// stepped without, bit for bit, whether the humans see the robot or not.
#[test]
fn peeking_between_steps_changes_nothing() {
    for visible in [false, true] {
        let cfg = EnvConfig {
            robot_visible: visible,
            ..EnvConfig::default()
        };
        let actions = herd_sim::ActionSpace::Crowdnav.build(1.0);
        let (mut plain, mut peeked) = (CrowdEnv::new(cfg.clone()), CrowdEnv::new(cfg));
        plain.reset(Phase::Test, 7).unwrap();
        peeked.reset(Phase::Test, 7).unwrap();
        for t in 0..40 {
            let a = actions[(t * 13) % actions.len()];
            let mut peeks = Vec::new();
            for b in &actions {
                peeks.push(peeked.peek(b));
            }
            // A peek of the action taken predicts the step exactly.
            let k = actions.iter().position(|b| *b == a).unwrap();
            let (rp, rq) = (plain.step(&a), peeked.step(&a));
            assert_eq!(rp, rq, "visible {visible} step {t}");
            assert_eq!(peeks[k].result, rq);
            assert_eq!(peeks[k].humans, peeked.human_observables());
            assert_eq!(plain.robot(), peeked.robot());
            assert_eq!(plain.humans(), peeked.humans());
            if rp.done {
                break;
            }
        }
    }
}
