//! Trajectory figures.

mod common;

use herd_sim::{CrowdEnv, EnvConfig, LinearPolicy, Phase, run_episode};
use herd_viz::{TrajectoryOptions, VizError, plot_trajectories};

#[test]
fn two_policies_side_by_side() {
    let dir = common::scratch("traj_two");
    let mut env = CrowdEnv::new(EnvConfig::default());
    let (summary, rec) = run_episode(&mut env, &mut LinearPolicy, Phase::Test, 0, true).unwrap();
    let linear = rec.unwrap();
    assert_eq!(linear.frames.len() as u64, summary.steps + 1);
    let hand = common::crossing_record(5, 36, false);
    let panels = vec![
        ("(a) linear".to_string(), linear),
        ("(b) hand-made".to_string(), hand),
    ];
    let out = plot_trajectories(&panels, &dir.join("traj"), &TrajectoryOptions::default()).unwrap();
    let img = image::open(&out[0]).unwrap();
    assert_eq!((img.width(), img.height()), (1600, 46 + 800 + 60));
    let svg = std::fs::read_to_string(&out[1]).unwrap();
    for needle in [
        "x (m)",
        "y (m)",
        "Robot (gold",
        "Human 5",
        "Robot goal",
        "(b) hand-made (ReachGoal, t = 9.00 s)",
    ] {
        assert!(svg.contains(needle), "the SVG lacks {needle:?}");
    }
    // Time labels (hand-made record, every 1 s): "7" s is drawn; every agent stands still
    // from 8 s to 9 s, so only "9" is written there.
    assert!(svg.contains("\n7\n"), "no time label 7");
    assert!(svg.contains("\n9\n"), "no time label 9");
    assert!(!svg.contains("\n8\n"), "a label under another");
}

#[test]
fn zero_humans_one_frame_and_huge_coordinates() {
    let dir = common::scratch("traj_edge");
    let none = common::crossing_record(0, 20, false);
    let mut one = common::crossing_record(3, 0, false);
    assert_eq!(one.frames.len(), 1);
    one.outcome = herd_sim::Outcome::Timeout;
    let mut huge = common::crossing_record(2, 10, false);
    huge.frames[5].humans[0] = [1e12, -1e12, 0.0, 0.0];
    huge.frames[6].robot = [-3e9, 5.0, 0.0, 0.0];
    let panels = vec![
        ("no humans".to_string(), none),
        ("one frame".to_string(), one),
        ("huge".to_string(), huge),
    ];
    let opts = TrajectoryOptions {
        every: 0.5,
        panel_size: 500,
        title: Some("Edge cases".into()),
        ..TrajectoryOptions::default()
    };
    let out = plot_trajectories(&panels, &dir.join("edge"), &opts).unwrap();
    let img = image::open(&out[0]).unwrap();
    assert_eq!((img.width(), img.height()), (1500, 44 + 46 + 500 + 60));
    // The view is capped (20 m) rather than stretched to 1e12 m.
    let svg = std::fs::read_to_string(&out[1]).unwrap();
    assert!(svg.contains("Edge cases"));
    assert!(svg.contains("\n-20\n"), "axis not capped at 20 m");
    assert!(!svg.contains("e12"), "no tick at 1e12");
}

#[test]
fn bad_inputs_are_errors() {
    let dir = common::scratch("traj_bad");
    let err = plot_trajectories(&[], &dir.join("x"), &TrajectoryOptions::default()).unwrap_err();
    assert!(matches!(err, VizError::Input { .. }));
    let mut rec = common::crossing_record(1, 3, false);
    rec.frames.clear();
    let err = plot_trajectories(
        &[("empty".into(), rec)],
        &dir.join("x"),
        &TrajectoryOptions::default(),
    )
    .unwrap_err();
    assert!(err.to_string().contains("no frames"), "{err}");
    let rec = common::crossing_record(1, 3, false);
    let opts = TrajectoryOptions {
        every: 0.0,
        ..TrajectoryOptions::default()
    };
    assert!(plot_trajectories(&[("a".into(), rec)], &dir.join("x"), &opts).is_err());
}
