//! Learning-curve figures.

mod common;

use std::path::PathBuf;

use herd_viz::{
    CurveOptions, TRAIN_HEADER, VizError, group_by_seed, label_runs, plot_learning_curves,
    plot_seed_curves, write_train_csv, write_val_csv,
};

fn png_size(path: &std::path::Path) -> (u32, u32) {
    let img = image::open(path).unwrap();
    (img.width(), img.height())
}

#[test]
fn two_runs_with_validation() {
    let dir = common::scratch("curves_two_runs");
    let a = dir.join("RL+RS");
    let b = dir.join("RL+HER+CL");
    for (d, seed) in [(&a, 1), (&b, 2)] {
        std::fs::create_dir_all(d).unwrap();
        write_train_csv(&d.join("train.csv"), &common::train_rows(3000, seed)).unwrap();
        write_val_csv(&d.join("val.csv"), &common::val_rows(3000, 250, seed)).unwrap();
    }
    let runs = label_runs(&[a.clone(), b.clone()]);
    assert_eq!(runs[0].0, "RL+RS");
    let out = plot_learning_curves(&runs, &dir.join("curves"), &CurveOptions::default()).unwrap();
    assert_eq!(out, vec![dir.join("curves.png"), dir.join("curves.svg")]);
    assert_eq!(png_size(&out[0]), (1600, 1000));
    let svg = std::fs::read_to_string(&out[1]).unwrap();
    for needle in [
        "training episode",
        "success rate",
        "collision rate",
        "navigation time (s)",
        "discounted reward",
        "RL+RS",
        "RL+HER+CL (val)",
        "moving average over 200 episodes",
    ] {
        assert!(svg.contains(needle), "the SVG lacks {needle:?}");
    }
}

#[test]
fn an_empty_run_and_a_missing_val_csv_still_plot() {
    let dir = common::scratch("curves_empty");
    let empty = dir.join("empty");
    let short = dir.join("short");
    std::fs::create_dir_all(&empty).unwrap();
    std::fs::create_dir_all(&short).unwrap();
    std::fs::write(
        empty.join("train.csv"),
        format!("{}\n", TRAIN_HEADER.join(",")),
    )
    .unwrap();
    write_train_csv(&short.join("train.csv"), &common::train_rows(30, 3)).unwrap();
    let opts = CurveOptions {
        width: 1200,
        height: 800,
        title: Some("Short runs".into()),
        ..CurveOptions::default()
    };
    let runs = vec![
        ("empty".to_string(), empty.clone()),
        ("short".to_string(), short.clone()),
    ];
    let out = plot_learning_curves(&runs, &dir.join("fig.v1"), &opts).unwrap();
    assert_eq!(out[0], dir.join("fig.v1.png"));
    assert_eq!(png_size(&out[0]), (1200, 800));
    let svg = std::fs::read_to_string(&out[1]).unwrap();
    assert!(svg.contains("Short runs"));
    assert!(
        !svg.contains("(val)"),
        "no validation series without val.csv"
    );
    // Only the empty run.
    let out = plot_learning_curves(&runs[..1], &dir.join("only_empty"), &opts).unwrap();
    assert_eq!(png_size(&out[0]), (1200, 800));
}

#[test]
fn a_malformed_file_fails_the_figure_naming_file_and_line() {
    let dir = common::scratch("curves_malformed");
    let run = dir.join("bad");
    std::fs::create_dir_all(&run).unwrap();
    write_train_csv(&run.join("train.csv"), &common::train_rows(10, 1)).unwrap();
    std::fs::write(
        run.join("val.csv"),
        "episode,stage,stage_episode,success_rate,collision_rate,timeout_rate,nav_time,danger_per_episode,discounted_reward\n\
         100,1,100,0.5,0.1,0.4,,0.2,0.1\n\
         200,1,200,half,0.1,0.4,,0.2,0.1\n",
    )
    .unwrap();
    let err = plot_learning_curves(
        &[("bad".into(), run.clone())],
        &dir.join("fig"),
        &CurveOptions::default(),
    )
    .unwrap_err();
    let text = err.to_string();
    assert!(matches!(err, VizError::Csv { line: 3, .. }), "{err:?}");
    assert!(
        text.contains("val.csv") && text.contains("line 3") && text.contains("success_rate"),
        "{text}"
    );
    assert!(!dir.join("fig.png").exists());
    // No runs at all.
    let err = plot_learning_curves(&[], &dir.join("fig"), &CurveOptions::default()).unwrap_err();
    assert!(matches!(err, VizError::Input { .. }));
    let _: Vec<PathBuf> = Vec::new();
}

#[test]
fn seeds_of_a_recipe_plot_as_their_mean_and_band() {
    let dir = common::scratch("curves_seeds");
    let mut dirs = Vec::new();
    for (name, seed) in [
        ("rl-her-cl-seed0", 1),
        ("rl-her-cl-seed1", 2),
        ("rl-her-cl-seed2", 3),
        ("rl-rs-seed0", 4),
    ] {
        let d = dir.join(name);
        std::fs::create_dir_all(&d).unwrap();
        write_train_csv(&d.join("train.csv"), &common::train_rows(3000, seed)).unwrap();
        write_val_csv(&d.join("val.csv"), &common::val_rows(3000, 250, seed)).unwrap();
        dirs.push(d);
    }
    let groups = group_by_seed(&label_runs(&dirs));
    assert_eq!(groups.len(), 2);
    assert_eq!(groups[0], ("rl-her-cl".to_string(), dirs[..3].to_vec()));
    assert_eq!(groups[1], ("rl-rs".to_string(), dirs[3..].to_vec()));
    let out = plot_seed_curves(&groups, &dir.join("seeds"), &CurveOptions::default()).unwrap();
    let svg = std::fs::read_to_string(&out[1]).unwrap();
    for needle in [
        "rl-her-cl (3 seeds)",
        "rl-rs (val)",
        "shaded from the lowest to the highest",
    ] {
        assert!(svg.contains(needle), "the SVG lacks {needle:?}");
    }
    assert!(
        !svg.contains("rl-rs (1 seeds)"),
        "a lone run is drawn as itself"
    );
    assert!(svg.contains("<polygon"), "the group's band is drawn");
    // The same runs overlaid one by one have no band.
    let out = plot_learning_curves(
        &label_runs(&dirs),
        &dir.join("runs"),
        &CurveOptions::default(),
    )
    .unwrap();
    let svg = std::fs::read_to_string(&out[1]).unwrap();
    assert!(!svg.contains("<polygon") && !svg.contains("seeds)"));
    // A group without runs is an error, not an empty figure.
    let err = plot_seed_curves(
        &[("none".into(), vec![])],
        &dir.join("none"),
        &CurveOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(err, VizError::Input { .. }), "{err:?}");
}

#[test]
fn only_a_trailing_seed_number_groups_runs() {
    let runs = label_runs(&[
        PathBuf::from("out/rl-seed1"),
        PathBuf::from("out/rl-seedless"),
        PathBuf::from("out/rl-seed"),
        PathBuf::from("x/rl-seed12"),
    ]);
    let g = group_by_seed(&runs);
    let names: Vec<(&str, usize)> = g.iter().map(|(l, d)| (l.as_str(), d.len())).collect();
    assert_eq!(names, vec![("rl", 2), ("rl-seedless", 1), ("rl-seed", 1)]);
}
