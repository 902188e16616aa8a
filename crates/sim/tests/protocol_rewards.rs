//! The DS-RNN / CrowdNav++ / HEIGHT training rewards' terms beyond the potential
//! (`[env.reward]` `potential_clip`, `heading_change_penalty`, `spin_penalty`,
//! `backward_penalty`, `step_cost`, `prediction_penalty`; PROTOCOLS.md "Rewards") and
//! CrowdNav++'s intrusion ratio (`[env] intrusion_metric`): each worked by hand, the branches
//! they add to, the refusals, peeks and the bytes of configs and metrics without them.

use herd_sim::runner::StepInfo;
use herd_sim::{
    Action, ActionSpace, CrowdEnv, EnvConfig, Event, FullState, IntrusionCounter, IntrusionMetric,
    Kinematics, Metrics, MotionPenalty, ObservableState, Phase, PredictionPenalty, RandomPolicy,
    RobotPolicy, Scene, SummaryObserver,
};

/// The protocols' potential reward (k = 2, DS-RNN's constants) in CrowdNav's world.
fn potential(humans: usize, kinematics: Kinematics) -> EnvConfig {
    let mut cfg = EnvConfig {
        humans,
        kinematics,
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

fn agent(px: f64, py: f64, gx: f64, gy: f64, theta: f64) -> FullState {
    FullState {
        px,
        py,
        vx: 0.0,
        vy: 0.0,
        radius: 0.3,
        gx,
        gy,
        v_pref: 1.0,
        theta,
        omega: 0.0,
    }
}

/// The robot at (0, −4) facing its goal (0, 4), with `moving` humans `(x, y, gx, gy)` then
/// `statics` static ones.
fn scene(cfg: EnvConfig, moving: &[(f64, f64, f64, f64)], statics: &[(f64, f64)]) -> CrowdEnv {
    let mut env = CrowdEnv::new(cfg);
    let mut humans: Vec<FullState> = moving
        .iter()
        .map(|&(x, y, gx, gy)| agent(x, y, gx, gy, 0.0))
        .collect();
    humans.extend(statics.iter().map(|&(x, y)| agent(x, y, x, y, 0.0)));
    env.set_scene(Scene {
        robot: agent(0.0, -4.0, 0.0, 4.0, std::f64::consts::FRAC_PI_2),
        humans,
        static_humans: statics.len(),
        obstacles: Vec::new(),
    });
    env
}

const UP: Action = Action::XY { vx: 0.0, vy: 1.0 };
const DOWN: Action = Action::XY { vx: 0.0, vy: -1.0 };

fn penalty(factor: f64, clip: Option<f64>) -> Option<MotionPenalty> {
    Some(MotionPenalty { factor, clip })
}

#[test]
fn potential_clip_clamps_the_potential_term_only() {
    let mut cfg = potential(1, Kinematics::Holonomic);
    cfg.reward.potential_clip = Some(0.1);
    // 2·0.25 = 0.5 unclipped; the static human makes the second step a Danger step.
    let mut env = scene(cfg, &[], &[(0.845, -3.625)]);
    assert_eq!(env.step(&UP).train_reward, 0.1);
    let danger = env.step(&UP);
    let Event::Danger { dmin } = danger.event else {
        panic!("expected Danger, got {:?}", danger.event);
    };
    assert_eq!(
        danger.train_reward,
        (dmin - 0.25) * 10.0 * 0.25,
        "not clipped"
    );
    // d_prev stayed 7.75 through the Danger step: 2·(7.75 − 7.25) = 1, clipped.
    assert_eq!(env.step(&UP).train_reward, 0.1);
    assert_eq!(env.step(&DOWN).train_reward, -0.1);
}

#[test]
fn dsrnns_heading_change_penalty_is_minus_two_turn_squared_on_every_branch() {
    let mut cfg = potential(0, Kinematics::DsrnnUnicycle);
    cfg.reward.heading_change_penalty = penalty(2.0, None);
    let mut env = scene(cfg.clone(), &[], &[]);
    let turn = Action::Delta { dv: 0.1, dr: 0.1 };
    let r = env.step(&turn);
    assert_eq!(r.event, Event::Nothing);
    let d = (env.robot().px.powi(2) + (env.robot().py - 4.0).powi(2)).sqrt();
    // 2·(8 − d) − 2·0.1²
    assert_eq!(r.train_reward, 2.0 * (8.0 - d) + (0.0 - 2.0 * (0.1 * 0.1)));
    // A turn beyond DS-RNN's ±0.1 is clipped first: −2·0.1², not −2·0.5².
    let mut env = scene(cfg.clone(), &[], &[]);
    let r = env.step(&Action::Delta { dv: 0.0, dr: 0.5 });
    // Standing still (speed 0): no potential term.
    assert_eq!(r.train_reward, 0.0 - 2.0 * (0.1 * 0.1));
    // On the Timeout branch too (its 0 plus the penalty: the source adds it after the
    // branches).
    cfg.time_limit = 1.0;
    let mut env = scene(cfg, &[], &[]);
    let r = env.step(&turn);
    assert_eq!(r.event, Event::Timeout);
    assert_eq!(r.train_reward, 0.0 + (0.0 - 2.0 * (0.1 * 0.1)));
    assert!((r.train_reward + 0.02).abs() < 1e-15);
}

#[test]
fn the_backward_penalty_costs_two_per_metre_per_second_backwards() {
    let mut cfg = potential(0, Kinematics::DsrnnUnicycle);
    cfg.reward.backward_penalty = penalty(2.0, None);
    let mut env = scene(cfg, &[], &[]);
    // Speed −0.1 with no turn: DS-RNN's quirk keeps the robot in place (turn < 1e-4), so the
    // potential term is 0 and the penalty is −2·0.1.
    let r = env.step(&Action::Delta { dv: -0.1, dr: 0.0 });
    assert_eq!(r.train_reward, -0.2);
    // Back to speed 0, then forward: no penalty.
    assert_eq!(
        env.step(&Action::Delta { dv: 0.1, dr: 0.0 }).train_reward,
        0.0
    );
    assert_eq!(
        env.step(&Action::Delta { dv: 0.1, dr: 0.0 }).train_reward,
        0.0
    );
}

#[test]
fn crowdnav_pps_motion_penalties_add_up() {
    let mut cfg = potential(0, Kinematics::CrowdnavPpUnicycle);
    cfg.reward.heading_change_penalty = penalty(4.5, None);
    cfg.reward.backward_penalty = penalty(2.0, None);
    let mut env = scene(cfg, &[], &[]);
    // CrowdNav++'s limits: Δv ∈ [−0.1, 0.087], Δθ ∈ ±0.06; standing still (|Δθ| ≥ 1e-4,
    // but speed −0.1 on an arc: the robot moves back).
    let r = env.step(&Action::Delta { dv: -0.5, dr: -0.5 });
    let d = (env.robot().px.powi(2) + (env.robot().py - 4.0).powi(2)).sqrt();
    assert!(d > 8.0, "the robot went backwards, away from the goal: {d}");
    let expected = 2.0 * (8.0 - d) + ((0.0 - 4.5 * (0.06 * 0.06)) - 2.0 * 0.1);
    assert_eq!(r.train_reward, expected);
}

#[test]
fn heights_terms_spin_backwards_and_the_step_cost_clip_and_add() {
    let mut cfg = potential(0, Kinematics::Turtlebot);
    cfg.reward.success_reward = 20.0;
    cfg.reward.potential_clip = Some(0.1);
    cfg.reward.spin_penalty = penalty(0.05, Some(0.05));
    cfg.reward.backward_penalty = penalty(0.1, Some(0.05));
    cfg.reward.step_cost = Some(0.025);
    let mut env = scene(cfg, &[], &[]);
    // v = −0.05 m/s, ω = 0.1 rad/s: −0.05·0.1² − 0.1·0.05 − 0.025, and the potential term
    // (a little away from the goal) within the clip.
    let r = env.step(&Action::Delta { dv: -0.05, dr: 0.1 });
    let d = (env.robot().px.powi(2) + (env.robot().py - 4.0).powi(2)).sqrt();
    let pot = 2.0 * (8.0 - d);
    assert!(pot < 0.0 && pot > -0.1, "{pot}");
    let spin = -0.05 * (0.1f64 * 0.1);
    let back = -0.1 * 0.05;
    assert_eq!(r.train_reward, pot + (((0.0 + spin) + back) - 0.025));
    // The clips: a penalty beyond its clip is cut to it.
    let spin = MotionPenalty {
        factor: 0.05,
        clip: Some(0.05),
    };
    assert_eq!(spin.of(4.0), -0.05);
    assert_eq!(spin.of(0.25), -0.0125);
    let back = MotionPenalty {
        factor: 0.1,
        clip: Some(0.05),
    };
    assert_eq!(back.of(0.5), -0.05);
    assert_eq!(back.of(0.2), -0.020000000000000004);
}

fn human(px: f64, py: f64, vx: f64, vy: f64) -> ObservableState {
    ObservableState {
        px,
        py,
        vx,
        vy,
        radius: 0.3,
    }
}

const CROWDNAV_PP: PredictionPenalty = PredictionPenalty {
    steps: 5,
    radius: 0.6,
    base: 20.0,
};

#[test]
fn the_prediction_penalty_is_minus_twenty_over_two_to_the_k_plus_one_at_the_first_k() {
    // A human 0.25 m further along x per step toward the robot at the origin; at step k it is
    // at x0 − 0.25·k, within 0.6 m from k = ⌈(x0 − 0.6)/0.25⌉ + … (worked below).
    let expect = [
        (0.8, -5.0),    // k = 1: 0.55
        (1.05, -2.5),   // k = 2: 0.55
        (1.3, -1.25),   // k = 3
        (1.55, -0.625), // k = 4
        (1.8, -0.3125), // k = 5
        (2.05, 0.0),    // k = 5: 0.8, never within 0.6
    ];
    for (x0, p) in expect {
        let h = [human(x0, 0.0, -1.0, 0.0)];
        assert_eq!(CROWDNAV_PP.of([0.0, 0.0], &h, None, 0.25), p, "x0 {x0}");
    }
    // The smallest over humans: the nearer prediction wins; an undetected human counts not.
    let two = [human(1.8, 0.0, -1.0, 0.0), human(0.0, 1.05, 0.0, -1.0)];
    assert_eq!(CROWDNAV_PP.of([0.0, 0.0], &two, None, 0.25), -2.5);
    assert_eq!(
        CROWDNAV_PP.of([0.0, 0.0], &two, Some(&[true, false]), 0.25),
        -0.3125
    );
    // Exactly 0.6 m is not within (CrowdNav++'s `<`).
    let edge = [human(0.6, 0.0, 0.0, 0.0)];
    assert_eq!(CROWDNAV_PP.of([0.0, 0.0], &edge, None, 0.25), 0.0);
}

#[test]
fn the_prediction_penalty_adds_to_a_free_step_for_detected_humans_only() {
    let mut cfg = potential(1, Kinematics::Holonomic);
    cfg.reward.prediction_penalty = Some(CROWDNAV_PP);
    // A lone ORCA human walking left at 1 m/s along the robot's row after its step: at 1.75 m
    // after it, at 1.75 − 0.25·k after k more steps, within 0.6 m at k = 5 only.
    let walker = [(2.0, -3.75, -6.0, -3.75)];
    let mut env = scene(cfg.clone(), &walker, &[]);
    let r = env.step(&UP);
    assert_eq!(r.event, Event::Nothing);
    let h = env.humans()[0];
    assert!(
        (h.px - 1.75).abs() < 1e-6 && (h.vx + 1.0).abs() < 1e-6,
        "{h:?}"
    );
    assert_eq!(r.train_reward, 0.5 - 0.3125);
    assert_eq!(r.reward, 0.0, "the sparse reward is unchanged");
    // A 1 m sensor range (between edges: 1.75 − 0.6 > 1) does not detect it.
    cfg.sensor.range = Some(1.0);
    let mut env = scene(cfg.clone(), &walker, &[]);
    assert_eq!(env.step(&UP).train_reward, 0.5);
    // On a collision's branch too: a static human 0.55 m ahead of the robot's step.
    cfg.sensor.range = None;
    let mut env = scene(cfg, &[], &[(0.0, -3.2)]);
    let r = env.step(&UP);
    assert_eq!(r.event, Event::Collision);
    assert_eq!(r.train_reward, -20.0 - 5.0);
}

/// CrowdNav++'s training reward in its world, with its unicycle.
fn crowdnav_pp_training() -> EnvConfig {
    let mut cfg = herd_sim::scenarios::env_config("crowdnav_pp", &toml::Table::new()).unwrap();
    cfg.kinematics = Kinematics::CrowdnavPpUnicycle;
    let r = &mut cfg.reward;
    r.success_reward = 10.0;
    r.collision_penalty = -20.0;
    r.discomfort_dist = 0.25;
    r.discomfort_penalty_factor = 10.0;
    r.potential = Some(3.0);
    r.heading_change_penalty = penalty(4.5, None);
    r.backward_penalty = penalty(2.0, None);
    r.prediction_penalty = Some(CROWDNAV_PP);
    cfg.validate().unwrap();
    cfg
}

#[test]
fn peeks_predict_every_training_reward_with_every_term() {
    let cfg = crowdnav_pp_training();
    let bare = EnvConfig {
        reward: herd_sim::RewardConfig {
            prediction_penalty: None,
            ..cfg.reward.clone()
        },
        ..cfg.clone()
    };
    let mut env = CrowdEnv::new(cfg);
    let mut without = CrowdEnv::new(bare);
    let mut policy = RandomPolicy::new(ActionSpace::Paper, 5);
    let (mut steps, mut penalised) = (0, 0);
    for case in 0..10 {
        env.reset(Phase::Train, case).unwrap();
        without.reset(Phase::Train, case).unwrap();
        loop {
            let action = policy.act(&mut env);
            let other = policy.act(&mut env);
            env.peek(&other);
            let peeked = env.peek(&action);
            let r = env.step(&action);
            assert_eq!(peeked.result, r, "case {case}, step {steps}");
            let w = without.step(&action);
            assert_eq!(w.event, r.event);
            penalised += (w.train_reward != r.train_reward) as usize;
            steps += 1;
            if r.done {
                break;
            }
        }
    }
    assert!(steps > 100, "{steps}");
    assert!(penalised > 0, "some step should have a prediction penalty");
}

/// A change to a reward configuration.
type SetReward = fn(&mut herd_sim::RewardConfig);
/// A change to a world's configuration.
type SetEnv = fn(&mut EnvConfig);

#[test]
fn every_term_needs_the_potential_and_says_so() {
    let mut cfg = potential(5, Kinematics::DsrnnUnicycle);
    cfg.reward.potential = None;
    let fields: [(&str, SetReward); 6] = [
        ("potential_clip", |r| r.potential_clip = Some(0.1)),
        ("heading_change_penalty", |r| {
            r.heading_change_penalty = penalty(2.0, None)
        }),
        ("spin_penalty", |r| {
            r.spin_penalty = penalty(0.05, Some(0.05))
        }),
        ("backward_penalty", |r| {
            r.backward_penalty = penalty(2.0, None)
        }),
        ("step_cost", |r| r.step_cost = Some(0.025)),
        ("prediction_penalty", |r| {
            r.prediction_penalty = Some(CROWDNAV_PP)
        }),
    ];
    for (name, set) in fields {
        let mut c = cfg.clone();
        set(&mut c.reward);
        let err = c.validate().unwrap_err().to_string();
        assert!(err.contains(&format!("env.reward.{name}")), "{err}");
        assert!(err.contains("set env.reward.potential"), "{err}");
        c.reward.potential = Some(2.0);
        c.validate().unwrap();
    }
}

#[test]
fn bad_terms_are_refused_naming_the_field_and_the_fix() {
    let base = potential(5, Kinematics::Turtlebot);
    let cases: [(SetEnv, &str, &str); 10] = [
        (
            |c| {
                c.kinematics = Kinematics::Holonomic;
                c.reward.heading_change_penalty = penalty(2.0, None);
            },
            "env.reward.heading_change_penalty",
            "set env.kinematics",
        ),
        (
            |c| {
                c.kinematics = Kinematics::Holonomic;
                c.reward.backward_penalty = penalty(2.0, None);
            },
            "env.reward.backward_penalty",
            "set env.kinematics",
        ),
        (
            |c| c.reward.spin_penalty = penalty(-1.0, None),
            "env.reward.spin_penalty.factor",
            "≥ 0",
        ),
        (
            |c| c.reward.spin_penalty = penalty(1.0, Some(0.0)),
            "env.reward.spin_penalty.clip",
            "leave clip out",
        ),
        (
            |c| c.reward.potential_clip = Some(f64::NAN),
            "env.reward.potential_clip",
            "> 0",
        ),
        (
            |c| c.reward.step_cost = Some(-0.025),
            "env.reward.step_cost",
            "≥ 0",
        ),
        (
            |c| {
                c.reward.prediction_penalty = Some(PredictionPenalty {
                    steps: 0,
                    ..CROWDNAV_PP
                })
            },
            "env.reward.prediction_penalty.steps",
            "1 to 16",
        ),
        (
            |c| {
                c.reward.prediction_penalty = Some(PredictionPenalty {
                    radius: -0.6,
                    ..CROWDNAV_PP
                })
            },
            "env.reward.prediction_penalty.radius",
            "> 0",
        ),
        (
            |c| {
                c.intrusion_metric = Some(IntrusionMetric {
                    steps: 17,
                    radius: 0.6,
                })
            },
            "env.intrusion_metric.steps",
            "1 to 16",
        ),
        (
            |c| {
                c.intrusion_metric = Some(IntrusionMetric {
                    steps: 5,
                    radius: f64::INFINITY,
                })
            },
            "env.intrusion_metric.radius",
            "> 0",
        ),
    ];
    for (set, field, fix) in cases {
        let mut c = base.clone();
        set(&mut c);
        let err = c.validate().unwrap_err().to_string();
        assert!(err.contains(field), "{field}: {err}");
        assert!(err.contains(fix), "{field}: {err}");
    }
    // Unknown keys in the tables are errors too.
    let text = "[reward]\npotential = 2.0\nspin_penalty = { factor = 1.0, clp = 0.1 }\n";
    assert!(toml::from_str::<EnvConfig>(text).is_err());
}

#[test]
fn configs_and_metrics_without_the_terms_write_none_of_them() {
    let keys = [
        "potential_clip",
        "heading_change_penalty",
        "spin_penalty",
        "backward_penalty",
        "step_cost",
        "prediction_penalty",
        "intrusion",
    ];
    let plain = toml::to_string(&potential(5, Kinematics::DsrnnUnicycle)).unwrap();
    for k in keys {
        assert!(!plain.contains(k), "{k} in {plain}");
    }
    // Set, they are written and read back.
    let set = crowdnav_pp_training();
    let text = toml::to_string(&set).unwrap();
    assert!(text.contains("prediction_penalty"), "{text}");
    assert!(text.contains("intrusion_metric"), "{text}");
    assert_eq!(toml::from_str::<EnvConfig>(&text).unwrap(), set);
    // Metrics of a world without the switch: no intrusion key.
    let mut env = CrowdEnv::new(EnvConfig::default());
    let mut policy = RandomPolicy::new(ActionSpace::Paper, 1);
    let (summary, _) =
        herd_sim::runner::run_episode(&mut env, &mut policy, Phase::Test, 0, false).unwrap();
    assert_eq!(summary.intrusion_steps, None);
    let m = Metrics::from_episodes(&[summary]);
    assert_eq!(m.intrusion_ratio, None);
    let json = serde_json::to_string(&m).unwrap();
    assert!(!json.contains("intrusion"), "{json}");
}

fn at(px: f64, py: f64) -> FullState {
    agent(px, py, px, py, 0.0)
}

#[test]
fn the_intrusion_counter_looks_five_states_ahead_at_detected_humans() {
    let metric = IntrusionMetric {
        steps: 5,
        radius: 0.6,
    };
    let robot = at(0.0, 0.0);
    // A human walking toward the robot 0.5 m per state from x = 5: within 0.6 m from state 9
    // (x = 0.5). State f intrudes when one of f+1..f+5 is ≥ 9: f ≥ 4. Ten steps (states
    // 0..10); the tenth step is terminal, so its state (9) cannot intrude: 4..=8, five.
    let run = |hidden: &[usize]| {
        let mut c = IntrusionCounter::new(metric);
        let mask = |f: usize| [!hidden.contains(&f)];
        c.begin(&robot, &[at(5.0, 0.0)], Some(&mask(0)));
        for g in 1..=10 {
            let h = [at(5.0 - 0.5 * g as f64, 0.0)];
            c.step(&robot, &h, Some(&mask(g)), g == 10);
        }
        c.count()
    };
    assert_eq!(run(&[]), 5);
    // Undetected in states 4 and 5: those two do not intrude.
    assert_eq!(run(&[4, 5]), 3);
    // Undetected where it is close (9, 10) but seen before: the earlier states still count.
    assert_eq!(run(&[9, 10]), 5);
    // The counter is reused across episodes.
    let mut c = IntrusionCounter::new(metric);
    for _ in 0..2 {
        c.begin(&robot, &[at(0.5, 0.0)], None);
        c.step(&robot, &[at(0.5, 0.0)], None, false);
        c.step(&robot, &[at(0.5, 0.0)], None, true);
        assert_eq!(c.count(), 1, "state 0 intrudes, state 1's step is terminal");
    }
}

#[test]
fn the_intrusion_ratio_of_walking_past_a_static_human() {
    // Small discs (0.1 m) so that 0.6 m between centres is no collision.
    let mut cfg = EnvConfig {
        humans: 1,
        robot_radius: 0.1,
        human_radius: 0.1,
        ..EnvConfig::default()
    };
    cfg.intrusion_metric = Some(IntrusionMetric {
        steps: 5,
        radius: 0.6,
    });
    let mut env = CrowdEnv::new(cfg.clone());
    let small = |mut a: FullState| {
        a.radius = 0.1;
        a
    };
    // Static human at (0.5, −2): the robot at (0, −4 + 0.25·f) is within 0.6 m of it for
    // |−2 − y| < √(0.36 − 0.25) ≈ 0.332: f = 7, 8, 9. It reaches (0, 4) at step 32.
    env.set_scene(Scene {
        robot: small(agent(0.0, -4.0, 0.0, 4.0, 0.0)),
        humans: vec![small(at(0.5, -2.0))],
        static_humans: 1,
        obstacles: Vec::new(),
    });
    let mut obs = SummaryObserver::new(herd_sim::GAMMA);
    obs.begin(&env);
    loop {
        let robot_before = *env.robot();
        let result = env.step(&UP);
        let info = StepInfo {
            action: UP,
            result,
            robot_before,
            annotation: None,
        };
        obs.record(&env, &info);
        if result.done {
            assert_eq!(result.event, Event::ReachGoal);
            break;
        }
    }
    let s = obs.summary().clone();
    assert_eq!(s.steps, 32);
    assert_eq!(s.intrusion_steps, Some(3));
    // Averaged over episodes: this one and one with no intrusion.
    let none = herd_sim::EpisodeSummary {
        intrusion_steps: Some(0),
        steps: 10,
        ..s.clone()
    };
    let m = Metrics::from_episodes(&[s.clone(), none]);
    assert_eq!(m.intrusion_ratio, Some((3.0 / 32.0 + 0.0) / 2.0));
    let json = serde_json::to_string(&m).unwrap();
    assert!(json.contains("\"intrusion_ratio\""), "{json}");
    assert!(
        serde_json::to_string(&s)
            .unwrap()
            .contains("\"intrusion_steps\":3")
    );
}

#[test]
fn crowdnav_pps_scenario_has_the_intrusion_metric_and_its_runs_report_it() {
    let cfg = herd_sim::scenarios::env_config("crowdnav_pp", &toml::Table::new()).unwrap();
    assert_eq!(
        cfg.intrusion_metric,
        Some(IntrusionMetric {
            steps: 5,
            radius: 0.6
        })
    );
    let mut env = CrowdEnv::new(cfg);
    let mut policy = herd_sim::OrcaPolicy::new(0.0);
    let mut eps = Vec::new();
    for case in 0..3 {
        let (s, _) =
            herd_sim::runner::run_episode(&mut env, &mut policy, Phase::Test, case, false).unwrap();
        let n = s.intrusion_steps.expect("counted in crowdnav_pp");
        assert!(n < s.steps);
        eps.push(s);
    }
    let ratio = Metrics::from_episodes(&eps).intrusion_ratio.unwrap();
    assert!((0.0..1.0).contains(&ratio), "{ratio}");
}
