//! `herd scenarios` and `--scenario`: every built-in from the command line, scenario files,
//! and one clear error line (exit 2) for a bad one.

use std::process::{Command, Output};

fn herd(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_herd"))
        .args(args)
        .output()
        .unwrap()
}

fn json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout.clone()).unwrap();
    serde_json::from_str(text.trim().lines().last().unwrap()).unwrap()
}

#[test]
fn herd_scenarios_lists_every_builtin_on_one_line() {
    let out = herd(&["scenarios"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let names: Vec<&str> = text
        .lines()
        .map(|l| l.split_whitespace().next().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "circle_crossing",
            "square_crossing",
            "dsrnn",
            "crowdnav_pp",
            "height",
            "hallway",
            "doorway",
            "lounge"
        ]
    );
}

#[test]
fn every_builtin_scenario_runs_under_herd_simulate() {
    for name in [
        "dsrnn",
        "crowdnav_pp",
        "height",
        "hallway",
        "doorway",
        "lounge",
    ] {
        for policy in ["orca", "linear"] {
            let m = json(&herd(&[
                "simulate",
                "--scenario",
                name,
                "--policy",
                policy,
                "--episodes",
                "4",
                "--json",
            ]));
            assert_eq!(m["episodes"], 4, "{name}");
            let obstacles = ["height", "hallway", "doorway", "lounge"].contains(&name);
            assert_eq!(
                m.get("collision_obstacle_rate").is_some(),
                obstacles,
                "{name}: {m}"
            );
        }
    }
}

#[test]
fn circle_crossing_by_name_gives_the_default_worlds_numbers() {
    let plain = json(&herd(&[
        "simulate",
        "--policy",
        "orca",
        "--episodes",
        "20",
        "--json",
    ]));
    let named = json(&herd(&[
        "simulate",
        "--scenario",
        "circle_crossing",
        "--policy",
        "orca",
        "--episodes",
        "20",
        "--json",
    ]));
    for key in [
        "success_rate",
        "collision_rate",
        "nav_time",
        "discounted_reward",
        "steps",
    ] {
        assert_eq!(plain[key], named[key], "{key}");
    }
}

#[test]
fn a_printed_scenario_is_a_scenario_file_of_the_same_world() {
    let out = herd(&["scenarios", "doorway"]);
    assert!(out.status.success());
    let path = std::env::temp_dir().join(format!("herd-doorway-{}.toml", std::process::id()));
    std::fs::write(&path, &out.stdout).unwrap();
    let run = |s: &str| {
        json(&herd(&[
            "simulate",
            "--scenario",
            s,
            "--policy",
            "orca",
            "--episodes",
            "6",
            "--json",
        ]))
    };
    let (by_name, by_file) = (run("doorway"), run(path.to_str().unwrap()));
    for key in [
        "success_rate",
        "collision_rate",
        "steps",
        "discounted_reward",
    ] {
        assert_eq!(by_name[key], by_file[key], "{key}");
    }
}

#[test]
fn a_bad_scenario_file_is_one_error_line_naming_the_file_and_field() {
    let path = std::env::temp_dir().join(format!("herd-bad-{}.toml", std::process::id()));
    std::fs::write(
        &path,
        "name = \"bad\"\ndescription = \"x\"\n[env.obstacles]\nboxes = [[0, 0, 1, 1]]\n[env.spawn.robot]\nrule = \"fixed\"\nstart = [0.5, 0.5]\ngoal = [4.0, 0.0]\n",
    )
    .unwrap();
    for scenario in [path.to_str().unwrap(), "atrium"] {
        let out = herd(&["simulate", "--scenario", scenario, "--episodes", "2"]);
        let err = String::from_utf8(out.stderr).unwrap();
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    let out = herd(&[
        "simulate",
        "--scenario",
        path.to_str().unwrap(),
        "--episodes",
        "2",
    ]);
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains("herd-bad") && err.contains("env.spawn.robot"),
        "{err}"
    );
}
