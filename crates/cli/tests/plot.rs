//! `herd plot` on PPO run folders (issue 20): the figure against environment steps, and one
//! clear error line (exit 2) for value and PPO runs together, a folder of neither kind and
//! an unreadable log.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn herd(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_herd"))
        .args(args)
        .output()
        .unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("herd-cli-plot-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// A committed run folder of results/.
fn committed(run: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../results")
        .join(run)
        .display()
        .to_string()
}

/// `herd plot ARGS` must fail with exit 2 and one error line holding every needle.
fn one_line_error(args: &[&str], needles: &[&str]) -> String {
    let o = herd(args);
    let err = String::from_utf8(o.stderr).unwrap();
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "no {n:?} in: {err}");
    }
    err
}

#[test]
fn plot_draws_a_ppo_run_against_environment_steps() {
    let stem = tmp("ppo-curves");
    let run = committed("ppo/paper-seed0");
    let o = herd(&[
        "plot",
        &run,
        "--out",
        stem.to_str().unwrap(),
        "--window",
        "20",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let (png, svg) = (stem.with_extension("png"), stem.with_extension("svg"));
    assert!(err.contains(&format!("wrote {}", png.display())), "{err}");
    assert!(std::fs::metadata(&png).unwrap().len() > 0);
    let svg = std::fs::read_to_string(svg).unwrap();
    for needle in [
        "environment steps (all worlds)",
        "paper-seed0 (val)",
        "last 20 updates",
    ] {
        assert!(svg.contains(needle), "the SVG lacks {needle:?}");
    }
}

#[test]
fn plot_refuses_value_and_ppo_runs_in_one_figure() {
    let stem = tmp("mixed");
    let (ppo, value) = (
        committed("ppo/paper-seed0"),
        committed("crowdnav/sarl-seed0"),
    );
    let out = stem.to_str().unwrap();
    for over_seeds in [false, true] {
        let mut args = vec!["plot", &ppo, &value, "--out", out];
        if over_seeds {
            args.push("--over-seeds");
        }
        one_line_error(&args, &[&ppo, &value, "plot them separately"]);
    }
    assert!(!stem.with_extension("png").exists());
}

#[test]
fn plot_names_a_folder_that_is_no_run() {
    let empty = tmp("empty-folder");
    std::fs::create_dir_all(&empty).unwrap();
    let dir = empty.to_str().unwrap();
    let out = tmp("none");
    one_line_error(
        &["plot", dir, "--out", out.to_str().unwrap()],
        &[dir, "not a run folder", "train.csv", "updates.csv"],
    );
}

#[test]
fn plot_prints_an_io_error_once() {
    // Was "…/train.csv: No such file or directory (os error 2): No such file or directory
    // (os error 2)": the I/O error both in the message and as its source.
    let run = tmp("unreadable-run");
    std::fs::create_dir_all(run.join("train.csv")).unwrap();
    let io = std::fs::read(run.join("train.csv"))
        .unwrap_err()
        .to_string();
    let out = tmp("unreadable");
    let err = one_line_error(
        &[
            "plot",
            run.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &["train.csv", &io],
    );
    assert_eq!(err.matches(&io).count(), 1, "{err}");
}
