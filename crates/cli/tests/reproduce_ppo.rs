//! `herd reproduce --table ppo` on copies of the committed finished runs of
//! `results/ppo/` (PPO in the paper's world, SARL in DS-RNN's world): they are found,
//! checked against their recipe's configuration, skipped and tabled with their own
//! `test.json` numbers; nothing trains. `--episodes` with a PPO recipe is one error line.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn herd(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_herd"))
        .args(args)
        .output()
        .unwrap()
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A fresh folder holding copies of the committed `results/ppo/NAME-seed0` folders.
fn copy_of_committed(name: &str, runs: &[&str]) -> PathBuf {
    let out =
        std::env::temp_dir().join(format!("herd-reproduce-ppo-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    for run in runs {
        let from = repo().join("results/ppo").join(run);
        let to = out.join(run);
        std::fs::create_dir_all(&to).unwrap();
        for f in std::fs::read_dir(&from).unwrap() {
            let f = f.unwrap();
            if f.file_type().unwrap().is_file() {
                std::fs::copy(f.path(), to.join(f.file_name())).unwrap();
            }
        }
    }
    out
}

fn test_json(run: &str) -> serde_json::Value {
    let p = repo().join("results/ppo").join(run).join("test.json");
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn reproduce_ppo_tables_the_committed_finished_runs_without_training() {
    let out = copy_of_committed("table", &["paper-seed0", "sarl-dsrnn-seed0"]);
    let before = std::fs::read(out.join("paper-seed0/test.json")).unwrap();
    let o = herd(&[
        "reproduce",
        "--table",
        "ppo",
        "--seed",
        "0",
        "--only",
        "paper,sarl-dsrnn",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert_eq!(err.matches("finished, skipped").count(), 2, "{err}");
    assert!(
        !err.contains("starting") && !err.contains("resuming"),
        "{err}"
    );
    assert_eq!(
        std::fs::read(out.join("paper-seed0/test.json")).unwrap(),
        before
    );

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("ppo.json")).unwrap()).unwrap();
    let rows = json.as_array().unwrap();
    assert_eq!(rows.len(), 2, "{json:#}");
    for (row, (recipe, run)) in rows
        .iter()
        .zip([("paper", "paper-seed0"), ("sarl-dsrnn", "sarl-dsrnn-seed0")])
    {
        let t = test_json(run);
        assert_eq!(row["recipe"], recipe);
        assert_eq!(row["seeds"], 1);
        assert_eq!(row["test_episodes"], t["episodes"]);
        for (col, field) in [
            ("success", "success_rate"),
            ("collision", "collision_rate"),
            ("timeout", "timeout_rate"),
            ("time", "nav_time"),
            ("reward", "discounted_reward"),
            ("danger", "danger_per_episode"),
        ] {
            assert_eq!(row[col]["mean"], t[field], "{recipe} {col}");
            assert_eq!(row[col]["n"], 1, "{recipe} {col}");
        }
        // Neither world measures CrowdNav++'s intrusion; neither has a published row.
        assert!(t.get("intrusion_ratio").is_none());
        assert_eq!(row["intrusion"]["mean"], serde_json::Value::Null);
        assert_eq!(row["intrusion"]["n"], 0);
        assert_eq!(row["paper"], serde_json::Value::Null);
    }

    let md = std::fs::read_to_string(out.join("ppo.md")).unwrap();
    let line = |method: &str| -> String {
        md.lines()
            .find(|l| l.starts_with(&format!("| {method} |")))
            .unwrap_or_else(|| panic!("no row {method}:\n{md}"))
            .to_string()
    };
    let paper = line("PPO, MLP (the paper's world)");
    assert!(
        paper.contains("| 0.764 | 0.186 | 0.050 | 12.98 | — | 0.1755 | 0.61 | — | 1 |"),
        "{paper}"
    );
    let sarl = line("SARL, RL+IL (value learner; DS-RNN's world)");
    assert!(
        sarl.contains("| 0.994 | 0.006 | 0.000 | 9.79 | — | 0.3742 | 0.45 | — | 1 |"),
        "{sarl}"
    );
    assert!(md.contains("figures/curves-sarl-dsrnn"), "{md}");
    // The PPO run's curves against env steps, the value run's apart (one figure cannot
    // hold both x axes), the trajectories of test case 0.
    for f in ["curves", "curves-sarl-dsrnn", "trajectories-case0"] {
        assert!(out.join(format!("figures/{f}.png")).exists(), "{f}");
    }
    assert!(!out.join("figures/curves-over-seeds.png").exists());
    let _ = std::fs::remove_dir_all(&out);
}

/// `--episodes` is the value learner's RL episodes per stage; PPO's budget is env steps.
/// With a PPO recipe selected it is refused before anything runs, in one line naming the
/// option, the recipe and the fix.
#[test]
fn reproduce_ppo_refuses_episodes_for_a_ppo_recipe_in_one_line() {
    let out = copy_of_committed("episodes", &[]);
    let o = herd(&[
        "reproduce",
        "--table",
        "ppo",
        "--episodes",
        "300",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(
        err.contains("--episodes") && err.contains("`paper`") && err.contains("total_steps"),
        "{err}"
    );
    assert!(!out.join("paper-seed0").exists());
}

/// A committed folder tabled under other settings is refused (naming its config.toml)
/// before anything trains, not mixed in.
#[test]
fn reproduce_ppo_refuses_a_finished_run_made_with_another_configuration() {
    let out = copy_of_committed("other", &["paper-seed0"]);
    let o = herd(&[
        "reproduce",
        "--table",
        "ppo",
        "--seed",
        "0",
        "--only",
        "paper",
        "--set",
        "train.lr=1e-4",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("paper-seed0/config.toml") && err.contains("another configuration"),
        "{err}"
    );
    assert!(!out.join("ppo.md").exists());
    let _ = std::fs::remove_dir_all(&out);
}
