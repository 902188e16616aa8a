//! Learning curves of PPO runs (issue 20): against environment steps, the training success
//! rate smoothed over updates, validations as markers; seeds as a mean and band; value and
//! PPO runs never in one figure; a folder of neither kind named.

mod common;

use std::path::{Path, PathBuf};

use herd_viz::{
    CurveOptions, PpoValRow, RunKind, UpdateRow, VizError, group_by_seed, label_runs, load_ppo_run,
    plot_learning_curves, plot_seed_curves, ppo_validation_curves, run_kind, smooth_updates,
    write_train_csv, write_val_csv,
};

/// The committed PPO run (488 updates, 11 validations).
fn paper_run() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../results/ppo/paper-seed0")
}

fn update(update: u64, episodes: u64, success_rate: f64) -> UpdateRow {
    UpdateRow {
        update,
        steps: (update + 1) * 4096,
        lr: 3e-4,
        episodes,
        mean_return: -1.5,
        success_rate,
        policy_loss: 0.0,
        value_loss: 0.0,
        entropy: 2.0,
        approx_kl: 0.0,
        clip_fraction: 0.0,
        grad_norm: 0.1,
    }
}

/// A synthetic PPO run folder: `n` updates whose success rate grows by `seed`'s pace, a
/// validation every 10 updates.
fn write_ppo_run(dir: &Path, n: u64, seed: u64) {
    std::fs::create_dir_all(dir).unwrap();
    let rows: Vec<UpdateRow> = (0..n)
        .map(|u| update(u, 40, ((u + seed) as f64 / n as f64).min(1.0)))
        .collect();
    herd_runlog::write(&dir.join("updates.csv"), &rows).unwrap();
    let val: Vec<PpoValRow> = (0..=n / 10)
        .map(|k| PpoValRow {
            update: k * 10,
            steps: k * 10 * 4096,
            success_rate: 0.5 + 0.1 * seed as f64,
            collision_rate: 0.2,
            timeout_rate: 0.3 - 0.1 * seed as f64,
            nav_time: Some(12.0),
            danger_per_episode: 0.5,
            discounted_reward: 0.1,
        })
        .collect();
    herd_runlog::write(&dir.join("val.csv"), &val).unwrap();
}

#[test]
fn a_ppo_run_is_drawn_against_environment_steps() {
    let dir = common::scratch("ppo_paper");
    assert_eq!(run_kind(&paper_run()).unwrap(), RunKind::Ppo);
    let runs = label_runs(&[paper_run()]);
    let out = plot_learning_curves(&runs, &dir.join("pp"), &CurveOptions::default()).unwrap();
    assert_eq!(out, vec![dir.join("pp.png"), dir.join("pp.svg")]);
    let img = image::open(&out[0]).unwrap();
    assert_eq!((img.width(), img.height()), (1600, 1000));
    let svg = std::fs::read_to_string(&out[1]).unwrap();
    for needle in [
        "environment steps (all worlds)",
        "paper-seed0 (val)",
        "last 10 updates",
        "validation only",
        "discounted reward",
        "1.5M",
    ] {
        assert!(svg.contains(needle), "the SVG lacks {needle:?}");
    }
    assert!(!svg.contains("training episode"), "not episodes: steps");
    assert!(!svg.contains("moving average over 200 episodes"));
}

#[test]
fn ppo_curves_have_a_point_per_update_and_per_validation() {
    let logs = load_ppo_run("paper", &paper_run()).unwrap();
    assert_eq!((logs.updates.len(), logs.val.len()), (488, 11));
    // Window 10: none before a quarter window (2 updates), so all but the first update.
    let train = smooth_updates(&logs.updates, 10);
    assert_eq!(train.success.len(), 487);
    assert_eq!(train.success[0].0, logs.updates[1].steps as f64);
    assert_eq!(train.success.last().unwrap().0, 1_998_848.0);
    assert!(train.collision.is_empty() && train.nav_time.is_empty() && train.reward.is_empty());
    let val = ppo_validation_curves(&logs.val);
    assert_eq!(val.success.len(), 11);
    assert_eq!(val.collision.len(), 11);
    assert_eq!(val.reward.len(), 11);
    // The validation before any update has no success, so no navigation time.
    assert_eq!(val.nav_time.len(), 10);
    assert_eq!(val.success[1], (204_800.0, 0.44));
}

#[test]
fn the_training_success_rate_weights_updates_by_their_episodes() {
    let rows = vec![
        update(0, 0, f64::NAN),
        update(1, 2, 0.5),
        update(2, 0, f64::NAN),
        update(3, 4, 1.0),
        update(4, 1, 0.0),
    ];
    let c = smooth_updates(&rows, 2);
    // The first window ended no episode: no point. Then (1 of 2), (1 of 2), (4 of 4),
    // (4 of 5), at each update's steps.
    assert_eq!(
        c.success,
        vec![
            (8192.0, 0.5),
            (12288.0, 0.5),
            (16384.0, 1.0),
            (20480.0, 0.8)
        ]
    );
}

#[test]
fn ppo_seeds_plot_as_their_mean_and_band() {
    let dir = common::scratch("ppo_seeds");
    let dirs: Vec<PathBuf> = (0..3)
        .map(|k| {
            let d = dir.join(format!("ppo-seed{k}"));
            write_ppo_run(&d, 60, k);
            d
        })
        .collect();
    let groups = group_by_seed(&label_runs(&dirs));
    assert_eq!(groups, vec![("ppo".to_string(), dirs.clone())]);
    let out = plot_seed_curves(&groups, &dir.join("seeds"), &CurveOptions::default()).unwrap();
    let svg = std::fs::read_to_string(&out[1]).unwrap();
    for needle in [
        "ppo (3 seeds)",
        "environment steps",
        "shaded from the lowest",
    ] {
        assert!(svg.contains(needle), "the SVG lacks {needle:?}");
    }
    // The band is one polygon: the grid is no finer than the runs' updates.
    assert_eq!(svg.matches("<polygon").count(), 1, "one unbroken band");
}

#[test]
fn value_and_ppo_runs_in_one_figure_are_refused_naming_both() {
    let dir = common::scratch("ppo_mixed");
    let value = dir.join("value-run");
    std::fs::create_dir_all(&value).unwrap();
    write_train_csv(&value.join("train.csv"), &common::train_rows(300, 1)).unwrap();
    write_val_csv(&value.join("val.csv"), &common::val_rows(300, 100, 1)).unwrap();
    let ppo = dir.join("ppo-run");
    write_ppo_run(&ppo, 30, 0);
    let runs = label_runs(&[value.clone(), ppo.clone()]);
    let err =
        plot_learning_curves(&runs, &dir.join("mixed"), &CurveOptions::default()).unwrap_err();
    assert!(matches!(err, VizError::Input { .. }), "{err:?}");
    let text = err.to_string();
    for needle in [
        value.display().to_string(),
        ppo.display().to_string(),
        "value runs".into(),
        "PPO runs".into(),
        "plot them separately".into(),
    ] {
        assert!(text.contains(&needle), "no {needle:?} in {text}");
    }
    assert_eq!(text.lines().count(), 1, "{text}");
    assert!(!dir.join("mixed.png").exists() && !dir.join("mixed.svg").exists());
    // Over seeds too.
    let err = plot_seed_curves(
        &[("all".into(), vec![value, ppo])],
        &dir.join("mixed"),
        &CurveOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(err, VizError::Input { .. }), "{err:?}");
}

#[test]
fn a_folder_of_neither_kind_is_an_error_naming_it() {
    let dir = common::scratch("ppo_neither");
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let missing = dir.join("missing");
    for (folder, why) in [(&empty, "not a run folder"), (&missing, "no such folder")] {
        let runs = label_runs(std::slice::from_ref(folder));
        let err =
            plot_learning_curves(&runs, &dir.join("fig"), &CurveOptions::default()).unwrap_err();
        assert!(
            matches!(&err, VizError::Run { path, .. } if path == folder),
            "{err:?}"
        );
        let text = err.to_string();
        for needle in [
            why,
            "train.csv",
            "updates.csv",
            &folder.display().to_string(),
        ] {
            assert!(text.contains(needle), "no {needle:?} in {text}");
        }
    }
    assert!(!dir.join("fig.png").exists());
}
