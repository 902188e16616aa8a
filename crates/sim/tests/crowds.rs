//! Crowds larger than the paper's: every crowd that fits is placed in every case, and one that
//! cannot fit is refused when the world is configured.

use herd_sim::scenario::generate;
use herd_sim::{EnvConfig, LinearPolicy, Phase, ScenarioKind, evaluate};

fn crowd(humans: usize) -> EnvConfig {
    EnvConfig {
        humans,
        ..EnvConfig::default()
    }
}

/// The bug: with at most 100,000 draws per human, test case 66 of 20 humans in the 4 m circle
/// (and one training case in about 500) stopped a run with "found no free spot".
#[test]
fn twenty_humans_in_the_default_circle_run_all_500_test_cases() {
    let cfg = crowd(20);
    cfg.validate().unwrap();
    let m = evaluate(&cfg, &mut LinearPolicy, Phase::Test, 0..500, &mut []).unwrap();
    assert_eq!(m.episodes, 500);
    let rates = m.success_rate + m.collision_rate + m.timeout_rate;
    assert!((rates - 1.0).abs() < 1e-12, "{rates}");
}

/// Training case 891 of 20 humans leaves human 19 no spot after the first 19 (CrowdNav hangs
/// there): the placement starts again and succeeds.
#[test]
fn a_scene_whose_last_human_finds_no_spot_is_placed_again() {
    let cfg = crowd(20);
    for case in [885, 891, 900] {
        let scene = generate(&cfg, Phase::Train.seed(case)).unwrap();
        assert_eq!(scene.humans.len(), 20);
        let agents: Vec<_> = std::iter::once(&scene.robot).chain(&scene.humans).collect();
        for (i, a) in agents.iter().enumerate().skip(1) {
            for b in &agents[..i] {
                let d = |x: f64, y: f64| x.hypot(y);
                assert!(d(a.px - b.px, a.py - b.py) >= 0.8 && d(a.px - b.gx, a.py - b.gy) >= 0.8);
            }
        }
    }
}

#[test]
fn a_crowd_that_cannot_fit_is_refused_naming_the_largest_that_does() {
    let e = crowd(40).validate().unwrap_err().to_string();
    assert!(
        e.contains("env.humans = 40") && e.contains("at most 25"),
        "{e}"
    );
    assert!(e.contains("env.circle_radius"), "{e}");
    crowd(25).validate().unwrap();
    let square = EnvConfig {
        scenario: ScenarioKind::Square,
        ..crowd(40)
    };
    square.validate().unwrap();
}
