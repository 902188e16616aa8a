//! Human motion models (`herd_sim::humans`): the CrowdNav family's social force on
//! hand-worked cases, worlds of social-force humans and mixtures, and the config field.

use herd_sim::social_force::social_force_velocity;
use herd_sim::{
    Action, ActionSpace, CrowdEnv, EnvConfig, FullState, HumanModel, HumanModels, LinearPolicy,
    ObservableState, Phase, RandomPolicy, Scene, run_episode,
};

fn human(px: f64, py: f64, vx: f64, vy: f64, gx: f64, gy: f64) -> FullState {
    FullState {
        px,
        py,
        vx,
        vy,
        radius: 0.3,
        gx,
        gy,
        v_pref: 1.0,
        theta: 0.0,
        omega: 0.0,
    }
}

fn at(px: f64, py: f64) -> ObservableState {
    ObservableState {
        px,
        py,
        vx: 0.0,
        vy: 0.0,
        radius: 0.3,
    }
}

fn close(a: (f64, f64), b: (f64, f64)) {
    let ok = (a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).abs() < 1e-12;
    assert!(ok, "{a:?} != {b:?}");
}

fn with_model(model: HumanModels) -> EnvConfig {
    EnvConfig {
        human_model: model,
        ..EnvConfig::default()
    }
}

fn social_force() -> EnvConfig {
    with_model(HumanModels::One(HumanModel::SocialForce))
}

#[test]
fn a_lone_human_at_rest_accelerates_toward_its_goal() {
    // e = (3, 4)/5, driving = KI·(v_pref·e − 0) = (0.6, 0.8), v' = 0.25·driving.
    let v = social_force_velocity(&human(0.0, 0.0, 0.0, 0.0, 3.0, 4.0), [].iter(), 0.25);
    close(v, (0.15, 0.2));
}

#[test]
fn a_lone_human_moving_sideways_is_turned_toward_its_goal() {
    // v = (1, 0), e = (0, 1): driving = (−1, 1), v' = (1 − 0.25, 0.25).
    let v = social_force_velocity(&human(0.0, 0.0, 1.0, 0.0, 0.0, 10.0), [].iter(), 0.25);
    close(v, (0.75, 0.25));
}

#[test]
fn a_neighbour_one_metre_away_pushes_with_a_exp_of_the_gap() {
    // d = 1, r_i + r_j = 0.6: repulsion = 2·e^(0.6 − 1)·(0 − 1)/1 along x; driving (0, 1).
    let others = [at(1.0, 0.0)];
    let v = social_force_velocity(&human(0.0, 0.0, 0.0, 0.0, 0.0, 10.0), others.iter(), 0.25);
    close(v, (-2.0 * (-0.4f64).exp() * 0.25, 0.25));
    // Two neighbours mirrored about the human cancel along x exactly.
    let others = [at(1.0, 0.0), at(-1.0, 0.0)];
    let v = social_force_velocity(&human(0.0, 0.0, 0.0, 0.0, 0.0, 10.0), others.iter(), 0.25);
    close(v, (0.0, 0.25));
}

#[test]
fn a_velocity_longer_than_v_pref_is_scaled_to_v_pref() {
    // driving (1, 0); neighbour 0.5 below: repulsion (0, 2·e^0.1); Δt = 0.5:
    // v' = (0.5, e^0.1), longer than 1, so v'/‖v'‖.
    let others = [at(0.0, -0.5)];
    let v = social_force_velocity(&human(0.0, 0.0, 0.0, 0.0, 10.0, 0.0), others.iter(), 0.5);
    let (x, y) = (0.5, 0.1f64.exp());
    let n = (x * x + y * y).sqrt();
    close(v, (x / n, y / n));
    assert!((v.0.hypot(v.1) - 1.0).abs() < 1e-12);
}

#[test]
fn a_human_exactly_at_its_goal_brakes_instead_of_dividing_by_zero() {
    // CrowdNav's e = 0/0 is NaN; herd's desired velocity is 0: driving = −v.
    let v = social_force_velocity(&human(1.0, 1.0, 0.4, -0.2, 1.0, 1.0), [].iter(), 0.25);
    close(v, (0.3, -0.15));
}

#[test]
fn two_agents_at_one_spot_add_no_repulsion_and_no_nan() {
    let others = [at(0.0, 0.0)];
    let v = social_force_velocity(&human(0.0, 0.0, 0.0, 0.0, 3.0, 4.0), others.iter(), 0.25);
    close(v, (0.15, 0.2));
}

/// One human at the origin heading up, the robot at rest 1 m to its right.
fn robot_beside_a_human(visible: bool) -> CrowdEnv {
    let cfg = EnvConfig {
        humans: 1,
        robot_visible: visible,
        ..social_force()
    };
    let mut env = CrowdEnv::new(cfg);
    let robot = human(1.0, 0.0, 0.0, 0.0, 1.0, -10.0);
    env.set_scene(Scene {
        robot,
        humans: vec![human(0.0, 0.0, 0.0, 0.0, 0.0, 10.0)],
        ..Scene::default()
    });
    env
}

#[test]
fn a_visible_robot_repels_and_an_invisible_one_does_not() {
    let push = -2.0 * (-0.4f64).exp() * 0.25;
    for (visible, vx) in [(true, push), (false, 0.0)] {
        let mut env = robot_beside_a_human(visible);
        env.step(&Action::STOP);
        let h = env.humans()[0];
        close((h.vx, h.vy), (vx, 0.25));
        close((h.px, h.py), (vx * 0.25, 0.0625));
    }
}

#[test]
fn the_peek_of_social_force_humans_is_the_step_that_follows() {
    for visible in [false, true] {
        let mut env = CrowdEnv::new(EnvConfig {
            robot_visible: visible,
            ..social_force()
        });
        env.reset(Phase::Test, 3).unwrap();
        for k in 0..30 {
            let a = Action::XY {
                vx: (k as f64 * 0.3).cos() * 0.8,
                vy: 0.5,
            };
            let peek = env.peek(&a);
            let result = env.step(&a);
            assert_eq!(peek.result, result);
            assert_eq!(peek.humans, env.human_observables());
            if result.done {
                break;
            }
        }
    }
}

/// The episodes' records as JSON, without the world's config they carry.
fn records(cfg: &EnvConfig, cases: std::ops::Range<u64>) -> String {
    let mut env = CrowdEnv::new(cfg.clone());
    let mut p = RandomPolicy::new(ActionSpace::Paper, 3);
    let recs: Vec<_> = cases
        .map(|c| {
            let rec = run_episode(&mut env, &mut p, Phase::Test, c, true)
                .unwrap()
                .1;
            let mut v = serde_json::to_value(rec).unwrap();
            v.as_object_mut().unwrap().remove("env");
            v
        })
        .collect();
    serde_json::to_string(&recs).unwrap()
}

#[test]
fn a_world_of_social_force_humans_is_finite_and_deterministic() {
    let cfg = social_force();
    cfg.validate().unwrap();
    let a = records(&cfg, 0..20);
    assert!(a == records(&cfg, 0..20), "not deterministic");
    // JSON writes NaN and ∞ as null: none may appear.
    assert!(!a.contains("null"), "a non-finite number in the records");
    // The humans really are driven by the social force, not by ORCA.
    assert!(a != records(&EnvConfig::default(), 0..20));
    let mut env = CrowdEnv::new(cfg);
    let (s, _) = run_episode(&mut env, &mut LinearPolicy, Phase::Test, 0, false).unwrap();
    assert!(s.steps > 0);
    assert!(
        env.humans()
            .iter()
            .all(|h| h.px.is_finite() && h.py.is_finite())
    );
}

#[test]
fn a_mixture_of_one_model_is_that_model() {
    let mix = |m: HumanModel| with_model(HumanModels::Mix([(m, 1.0)].into_iter().collect()));
    let orca = records(&EnvConfig::default(), 0..10);
    assert!(records(&mix(HumanModel::Orca), 0..10) == orca);
    let social = records(&social_force(), 0..10);
    assert!(records(&mix(HumanModel::SocialForce), 0..10) == social);
    assert!(orca != social);
}

fn half_and_half() -> EnvConfig {
    let mut cfg = with_model(HumanModels::Mix(
        [(HumanModel::Orca, 0.5), (HumanModel::SocialForce, 0.5)]
            .into_iter()
            .collect(),
    ));
    cfg.humans = 5;
    cfg
}

#[test]
fn a_mixture_draws_models_per_human_reproducibly_in_the_asked_proportions() {
    let cfg = half_and_half();
    cfg.validate().unwrap();
    let (mut a, mut b) = (CrowdEnv::new(cfg.clone()), CrowdEnv::new(cfg));
    let (mut social, mut all, mut mixed_episodes) = (0, 0, 0);
    for case in 0..200 {
        a.reset(Phase::Test, case).unwrap();
        b.reset(Phase::Test, case).unwrap();
        let models = a.human_models().to_vec();
        assert_eq!(models, b.human_models(), "case {case}");
        assert_eq!(models.len(), 5);
        social += models
            .iter()
            .filter(|&&m| m == HumanModel::SocialForce)
            .count();
        all += models.len();
        mixed_episodes += usize::from(
            models.contains(&HumanModel::Orca) && models.contains(&HumanModel::SocialForce),
        );
    }
    // 1000 draws of p = 0.5: the standard deviation of the fraction is 0.016.
    let fraction = social as f64 / all as f64;
    assert!((fraction - 0.5).abs() < 0.05, "{fraction}");
    assert!(mixed_episodes > 100);
    // Another seed, another draw.
    a.reset(Phase::Test, 0).unwrap();
    let first = a.human_models().to_vec();
    let differs = (1..20).any(|c| {
        a.reset(Phase::Test, c).unwrap();
        a.human_models() != first
    });
    assert!(differs);
}

#[test]
fn a_mixture_places_the_humans_exactly_as_orca_worlds_do() {
    // The draws come from a stream of their own: the scenario's MT19937 is untouched.
    let (mut mixed, mut orca) = (
        CrowdEnv::new(half_and_half()),
        CrowdEnv::new(EnvConfig::default()),
    );
    for case in 0..50 {
        mixed.reset(Phase::Test, case).unwrap();
        orca.reset(Phase::Test, case).unwrap();
        assert_eq!(mixed.humans(), orca.humans());
        assert_eq!(mixed.robot(), orca.robot());
    }
}

#[test]
fn the_default_model_is_not_written_and_old_configs_load_as_orca() {
    let json = serde_json::to_string(&EnvConfig::default()).unwrap();
    assert!(!json.contains("human_model"), "{json}");
    let old: EnvConfig = serde_json::from_str(r#"{"humans": 5}"#).unwrap();
    assert_eq!(old.human_model, HumanModels::One(HumanModel::Orca));
    let sf = serde_json::to_string(&social_force()).unwrap();
    assert!(sf.contains(r#""human_model":"social_force""#), "{sf}");
    let back: EnvConfig = serde_json::from_str(&sf).unwrap();
    assert_eq!(back, social_force());
    let mix = serde_json::to_string(&half_and_half()).unwrap();
    assert!(
        mix.contains(r#""human_model":{"orca":0.5,"social_force":0.5}"#),
        "{mix}"
    );
    assert_eq!(
        serde_json::from_str::<EnvConfig>(&mix).unwrap(),
        half_and_half()
    );
}

fn error_of(json: &str) -> String {
    match serde_json::from_str::<EnvConfig>(json) {
        Err(e) => e.to_string(),
        Ok(cfg) => cfg.validate().expect_err(json).to_string(),
    }
}

#[test]
fn bad_human_models_are_refused_naming_the_field_and_the_fix() {
    let e = error_of(r#"{"human_model": "helbing"}"#);
    assert!(e.contains("orca, social_force, extended_sfm"), "{e}");
    let e = error_of(r#"{"human_model": {"orca": 0.5, "social_force": 0.4}}"#);
    assert!(
        e.contains("env.human_model") && e.contains("summing to 1"),
        "{e}"
    );
    let e = error_of(r#"{"human_model": {"orca": 1.5, "social_force": -0.5}}"#);
    assert!(
        e.contains("env.human_model.social_force") && e.contains("≥ 0"),
        "{e}"
    );
    let e = error_of(r#"{"human_model": {}}"#);
    assert!(
        e.contains("env.human_model") && e.contains("orca = 0.5"),
        "{e}"
    );
    let e = error_of(r#"{"human_model": {"orca": 0.5, "helbing": 0.5}}"#);
    assert!(e.contains("unknown human model 'helbing'"), "{e}");
    // The old spelling of a mixture is not a field.
    let e = error_of(r#"{"human_models": {"orca": 1.0}}"#);
    assert!(e.contains("unknown field"), "{e}");
}

/// One human at the origin heading up, the robot at rest 1 m to its right.
fn extended_sfm_beside_the_robot(visible: bool) -> CrowdEnv {
    let mut env = robot_beside_a_human(visible);
    let cfg = EnvConfig {
        human_model: HumanModels::One(HumanModel::ExtendedSfm),
        ..env.config().clone()
    };
    cfg.validate().unwrap();
    let scene = Scene {
        robot: *env.robot(),
        humans: env.humans().to_vec(),
        ..Scene::default()
    };
    env = CrowdEnv::new(cfg);
    env.set_scene(scene);
    env
}

#[test]
fn extended_sfm_humans_at_rest_start_moving_at_up_to_1_3_v_pref() {
    // PySocialForce's v_max would be 1.3 × the initial speed, 0: the human would never
    // move. The world's is 1.3·v_pref, so the desired force is (e·1.3 − 0)/0.5 and
    // v' = 0.25·2.6·e = (0, 0.65), below 1.3.
    let mut env = extended_sfm_beside_the_robot(false);
    env.step(&Action::STOP);
    let h = env.humans()[0];
    close((h.vx, h.vy), (0.0, 0.65));
    // Each step halves the gap to 1.3 (Δt/τ = 0.5): 1.3 − 0.65·0.5³ after four.
    for _ in 0..3 {
        env.step(&Action::STOP);
    }
    let h = env.humans()[0];
    close((h.vx, h.vy), (0.0, 1.3 - 0.65 / 8.0));
}

#[test]
fn an_extended_sfm_human_counts_a_visible_robot_as_one_more_agent() {
    use herd_sim::extended_sfm::{Agent, Params, velocity};
    let agent = |p: [f64; 2], g: [f64; 2]| Agent {
        pos: p,
        vel: [0.0, 0.0],
        goal: g,
        tau: 0.5,
        max_speed: 1.3,
    };
    let both = [
        agent([0.0, 0.0], [0.0, 10.0]),
        agent([1.0, 0.0], [1.0, -10.0]),
    ];
    let p = Params::default();
    let with_robot = velocity(0, &both, &[], &[], &p, 0.25);
    let alone = velocity(0, &both[..1], &[], &[], &p, 0.25);
    assert!(with_robot != alone);
    for (visible, want) in [(true, with_robot), (false, alone)] {
        let mut env = extended_sfm_beside_the_robot(visible);
        env.step(&Action::STOP);
        let h = env.humans()[0];
        assert_eq!([h.vx, h.vy], want, "visible {visible}");
    }
}

#[test]
fn a_world_of_extended_sfm_humans_is_finite_deterministic_and_peeks_exactly() {
    let cfg = with_model(HumanModels::One(HumanModel::ExtendedSfm));
    cfg.validate().unwrap();
    let a = records(&cfg, 0..20);
    assert!(a == records(&cfg, 0..20), "not deterministic");
    assert!(!a.contains("null"), "a non-finite number in the records");
    assert!(a != records(&EnvConfig::default(), 0..20));
    assert!(a != records(&social_force(), 0..20));
    for visible in [false, true] {
        let mut env = CrowdEnv::new(EnvConfig {
            robot_visible: visible,
            ..cfg.clone()
        });
        env.reset(Phase::Test, 5).unwrap();
        for k in 0..30 {
            let a = Action::XY {
                vx: 0.4,
                vy: (k as f64 * 0.7).sin(),
            };
            let peek = env.peek(&a);
            let result = env.step(&a);
            assert_eq!(peek.result, result);
            assert_eq!(peek.humans, env.human_observables());
            assert!(env.humans().iter().all(|h| h.vx.hypot(h.vy) <= 1.3 + 1e-12));
        }
    }
}

#[test]
fn a_mixture_of_all_three_models_runs() {
    let cfg = with_model(HumanModels::Mix(
        [
            (HumanModel::Orca, 0.4),
            (HumanModel::SocialForce, 0.3),
            (HumanModel::ExtendedSfm, 0.3),
        ]
        .into_iter()
        .collect(),
    ));
    cfg.validate().unwrap();
    let a = records(&cfg, 0..10);
    assert!(!a.contains("null"));
    let mut env = CrowdEnv::new(cfg);
    let seen: std::collections::BTreeSet<_> = (0..50)
        .flat_map(|c| {
            env.reset(Phase::Test, c).unwrap();
            env.human_models().to_vec()
        })
        .collect();
    assert_eq!(seen.len(), 3);
}

#[test]
fn extended_sfm_humans_refuse_a_time_step_of_twice_their_relaxation_time() {
    let e = error_of(r#"{"human_model": "extended_sfm", "time_step": 1.0}"#);
    assert!(e.contains("env.time_step") && e.contains("below 1"), "{e}");
    let e = error_of(r#"{"human_model": {"orca": 0.5, "extended_sfm": 0.5}, "time_step": 1.5}"#);
    assert!(e.contains("env.time_step"), "{e}");
    // ORCA and social-force humans take it.
    let ok: EnvConfig =
        serde_json::from_str(r#"{"human_model": "social_force", "time_step": 1.0}"#).unwrap();
    ok.validate().unwrap();
}

#[test]
fn the_command_line_spelling_gives_a_model_or_a_mixture() {
    let one = |s: &str| s.parse::<HumanModels>();
    assert_eq!(
        one("social_force"),
        Ok(HumanModels::One(HumanModel::SocialForce))
    );
    assert_eq!(
        one("social-force"),
        Ok(HumanModels::One(HumanModel::SocialForce))
    );
    assert_eq!(
        one("orca=0.25, social_force=0.75"),
        Ok(half_and_half_with(0.25))
    );
    assert!(
        one("helbing")
            .unwrap_err()
            .contains("allowed: orca, social_force")
    );
    assert!(one("orca=a").unwrap_err().contains("not a number"));
    assert!(one("orca=0.5,orca=0.5").unwrap_err().contains("twice"));
    assert!(
        one("orca=0.5,social_force")
            .unwrap_err()
            .contains("MODEL=PROBABILITY")
    );
}

fn half_and_half_with(orca: f64) -> HumanModels {
    HumanModels::Mix(
        [
            (HumanModel::Orca, orca),
            (HumanModel::SocialForce, 1.0 - orca),
        ]
        .into_iter()
        .collect(),
    )
}
