//! herd-sim against CrowdNav's own outputs (`fixtures/`, see its README).

use herd_sim::crowd_orca::{OrcaScratch, orca_velocity};
use herd_sim::observe::rotate_into;
use herd_sim::{
    Action, CrowdEnv, EnvConfig, Event, FullState, Metrics, ObservableState, OrcaPolicy, Outcome,
    Phase, RobotPolicy, run_episode,
};
use serde_json::Value;

fn load(name: &str) -> Value {
    let path = format!("{}/tests/fixtures/{name}", env!("CARGO_MANIFEST_DIR"));
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

/// CrowdNav's FullState order: px, py, vx, vy, radius, gx, gy, v_pref, theta.
fn full_state(s: &[f64]) -> FullState {
    FullState {
        px: s[0],
        py: s[1],
        vx: s[2],
        vy: s[3],
        radius: s[4],
        gx: s[5],
        gy: s[6],
        v_pref: s[7],
        theta: s[8],
        omega: 0.0,
    }
}

fn outcome(s: &str) -> Outcome {
    match s {
        "ReachGoal" => Outcome::ReachGoal,
        "Collision" => Outcome::Collision,
        "Timeout" => Outcome::Timeout,
        _ => panic!("unknown outcome {s}"),
    }
}

#[test]
fn the_500_test_scenarios_are_crowdnavs_bit_for_bit() {
    let d = load("test_cases.json");
    let cases = d["test_cases"].as_array().unwrap();
    assert_eq!(cases.len(), 500);
    let mut env = CrowdEnv::new(EnvConfig::default());
    for (k, case) in cases.iter().enumerate() {
        env.reset(Phase::Test, k as u64).unwrap();
        assert_eq!(env.seed(), case["seed"].as_u64().unwrap());
        let humans = case["humans"].as_array().unwrap();
        assert_eq!(env.humans().len(), humans.len());
        for (h, want) in env.humans().iter().zip(humans) {
            let got = [h.px, h.py, h.gx, h.gy];
            for i in 0..4 {
                assert_eq!(got[i].to_bits(), f(&want[i]).to_bits(), "case {k}: {got:?}");
            }
        }
    }
}

#[test]
fn orca_predict_matches_crowdnav_on_every_vector() {
    let d = load("orca_policy_vectors.json");
    let preds = d["predict"].as_array().unwrap();
    assert_eq!(preds.len(), 8);
    let mut scratch = OrcaScratch::default();
    for p in preds {
        let s: Vec<f64> = p["self_state"].as_array().unwrap().iter().map(f).collect();
        let me = full_state(&s);
        let humans: Vec<ObservableState> = p["humans"]
            .as_array()
            .unwrap()
            .iter()
            .map(|h| ObservableState {
                px: f(&h[0]),
                py: f(&h[1]),
                vx: f(&h[2]),
                vy: f(&h[3]),
                radius: f(&h[4]),
            })
            .collect();
        let (vx, vy) = orca_velocity(
            &me,
            humans.iter(),
            f(&p["safety_space"]),
            f(&p["time_step"]),
            &Default::default(),
            &mut scratch,
        );
        let name = p["name"].as_str().unwrap();
        assert_eq!(vx, f(&p["action"][0]), "{name}");
        assert_eq!(vy, f(&p["action"][1]), "{name}");
    }
}

/// Compares one `[px, py, vx, vy]` exactly.
fn same_kin(got: [f64; 4], want: &Value, what: &str) {
    for i in 0..4 {
        assert_eq!(got[i], f(&want[i]), "{what}: {got:?} vs {want}");
    }
}

#[test]
fn the_four_orca_episodes_match_crowdnav_step_by_step() {
    let d = load("orca_policy_vectors.json");
    let episodes = d["episodes"].as_array().unwrap();
    assert_eq!(episodes.len(), 4);
    for ep in episodes {
        let case = ep["test_case"].as_u64().unwrap();
        let visible = ep["robot_visible"].as_bool().unwrap();
        let ss = f(&ep["safety_space"]);
        let tag = format!("case {case} visible {visible} safety {ss}");
        let cfg = EnvConfig {
            robot_visible: visible,
            ..EnvConfig::default()
        };
        let mut env = CrowdEnv::new(cfg);
        env.reset(Phase::Test, case).unwrap();
        let mut policy = OrcaPolicy::new(ss);
        let rec = &ep["record"];
        let mut rewards = Vec::new();
        let mut step = 0u64;
        loop {
            let action = policy.act(&mut env);
            let r = env.step(&action);
            step += 1;
            let want = &rec[step.to_string()];
            let Action::XY { vx, vy } = action else {
                panic!()
            };
            assert_eq!(
                [vx, vy],
                [f(&want["robot_action"][0]), f(&want["robot_action"][1])]
            );
            let rb = env.robot();
            same_kin(
                [rb.px, rb.py, rb.vx, rb.vy],
                &want["robot"],
                &format!("{tag} step {step} robot"),
            );
            for (i, h) in env.humans().iter().enumerate() {
                same_kin(
                    [h.px, h.py, h.vx, h.vy],
                    &want["humans"][i],
                    &format!("{tag} step {step} human {i}"),
                );
            }
            if r.reward != 0.0 {
                rewards.push((step, r.reward));
            }
            if r.done {
                assert_eq!(
                    r.event.outcome().unwrap(),
                    outcome(ep["outcome"].as_str().unwrap())
                );
                break;
            }
        }
        assert_eq!(step, ep["steps"].as_u64().unwrap(), "{tag}");
        assert_eq!(env.global_time(), f(&ep["global_time"]), "{tag}");
        let want: Vec<(u64, f64)> = ep["nonzero_rewards"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| (x[0].as_u64().unwrap(), f(&x[1])))
            .collect();
        assert_eq!(rewards.len(), want.len(), "{tag}");
        for ((s, r), (ws, wr)) in rewards.iter().zip(&want) {
            assert_eq!(s, ws, "{tag}");
            assert!((r - wr).abs() < 1e-12, "{tag} step {s}: reward {r} vs {wr}");
        }
    }
}

#[test]
fn the_three_trajectories_match_crowdnav_step_by_step() {
    let d = load("test_cases.json");
    let trajs = d["trajectories"].as_array().unwrap();
    assert_eq!(trajs.len(), 3);
    let mut env = CrowdEnv::new(EnvConfig::default());
    for (case, traj) in trajs.iter().enumerate() {
        env.reset(Phase::Test, case as u64).unwrap();
        let mut policy = OrcaPolicy::new(0.0);
        for (k, st) in traj.as_array().unwrap().iter().enumerate() {
            let tag = format!("case {case} step {k}");
            assert_eq!(env.global_time(), f(&st["t"]), "{tag}");
            let rb = env.robot();
            same_kin([rb.px, rb.py, rb.vx, rb.vy], &st["robot"], &tag);
            for (i, h) in env.humans().iter().enumerate() {
                same_kin([h.px, h.py, h.vx, h.vy], &st["humans"][i], &tag);
            }
            let action = policy.act(&mut env);
            let Action::XY { vx, vy } = action else {
                panic!()
            };
            assert_eq!(
                [vx, vy],
                [f(&st["action"][0]), f(&st["action"][1])],
                "{tag}"
            );
            let r = env.step(&action);
            assert!((r.reward - f(&st["reward"])).abs() < 1e-12, "{tag}");
            let info = match r.event {
                Event::Nothing => "",
                Event::Danger { .. } => "Too close",
                Event::Collision => "Collision",
                Event::ReachGoal => "Reaching goal",
                Event::Timeout => "Timeout",
                Event::CollisionObstacle | Event::CollisionWall => {
                    panic!("{tag}: CrowdNav's world has no obstacles")
                }
            };
            assert_eq!(info, st["info"].as_str().unwrap(), "{tag}");
        }
    }
}

#[test]
fn rotate_matches_crowdnavs_f32_rows() {
    let d = load("test_cases.json");
    let ex = &d["rotate_examples"];
    let inputs = ex["input"].as_array().unwrap();
    let outputs = ex["output"].as_array().unwrap();
    assert_eq!(inputs.len(), 4);
    for (inp, out) in inputs.iter().zip(outputs) {
        let s: Vec<f64> = inp.as_array().unwrap().iter().map(f).collect();
        let robot = full_state(&s);
        let human = ObservableState {
            px: s[9],
            py: s[10],
            vx: s[11],
            vy: s[12],
            radius: s[13],
        };
        let mut row = Vec::new();
        rotate_into(&robot, (robot.gx, robot.gy), &[human], false, &mut row);
        for (i, (g, w)) in row.iter().zip(out.as_array().unwrap()).enumerate() {
            let w = f(w) as f32;
            // torch's f32 atan2/sin/cos may differ from libm's by an ulp or two.
            assert!(
                (g - w).abs() <= 2e-6 * w.abs().max(1.0),
                "value {i}: {g} vs {w} ({row:?})"
            );
        }
    }
}

#[test]
fn orca_robot_outcomes_on_test_cases_0_to_99_match_crowdnav_exactly() {
    let d = load("test_cases.json");
    let want = d["orca_robot_outcomes_first_100"].as_array().unwrap();
    assert_eq!(want.len(), 100);
    let mut env = CrowdEnv::new(EnvConfig::default());
    let mut policy = OrcaPolicy::new(0.0);
    for (k, w) in want.iter().enumerate() {
        let (s, _) = run_episode(&mut env, &mut policy, Phase::Test, k as u64, false).unwrap();
        assert_eq!(s.seed, w["seed"].as_u64().unwrap());
        assert_eq!(
            s.outcome,
            outcome(w["outcome"].as_str().unwrap()),
            "case {k}"
        );
        assert_eq!(s.steps, w["steps"].as_u64().unwrap(), "case {k}");
        assert_eq!(s.time, f(&w["global_time"]), "case {k}");
    }
}

#[test]
fn orca_robot_on_all_500_test_cases_gives_crowdnavs_totals() {
    let mut env = CrowdEnv::new(EnvConfig::default());
    let mut policy = OrcaPolicy::new(0.0);
    let eps: Vec<_> = (0..500)
        .map(|k| {
            run_episode(&mut env, &mut policy, Phase::Test, k, false)
                .unwrap()
                .0
        })
        .collect();
    let count = |o| eps.iter().filter(|e| e.outcome == o).count();
    assert_eq!(count(Outcome::ReachGoal), 213);
    assert_eq!(count(Outcome::Collision), 284);
    assert_eq!(count(Outcome::Timeout), 3);
    let m = Metrics::from_episodes(&eps);
    assert_eq!(m.episodes, 500);
    assert!((m.success_rate - 0.426).abs() < 1e-12);
    let t = m.nav_time.unwrap();
    assert!((t - 10.86).abs() < 0.005, "mean success time {t}");
}
