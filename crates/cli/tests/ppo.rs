//! PPO run folders through the binary: a run killed with SIGKILL and resumed gives the
//! same bytes as one that never stopped (the MLP, and DS-RNN's recurrent network, whose
//! state crosses updates); a diverging run stops with exit 2 and resumes with a smaller
//! learning rate; configuration mistakes are one line naming the field.

use std::path::{Path, PathBuf};
use std::process::Command;

fn tmp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("herd-ppo-cli-{}-{name}", std::process::id()))
}

fn herd() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_herd"));
    c.current_dir(env!("CARGO_MANIFEST_DIR").to_string() + "/../..");
    c
}

fn train(config: &str, out: &Path, sets: &[&str]) -> Command {
    let mut c = herd();
    c.args(["train", config, "--progress-every", "1000", "--out"]);
    c.arg(out);
    for s in sets {
        c.args(["--set", s]);
    }
    c
}

/// Trains `config` whole, then again killed once `updates.csv` has `rows` rows and a
/// checkpoint exists, resumes it, and compares every deterministic file.
fn killed_and_resumed_equals_whole(name: &str, config: &str, sets: &[&str], rows: usize) {
    let whole = tmp(&format!("{name}-whole"));
    let parts = tmp(&format!("{name}-parts"));
    for d in [&whole, &parts] {
        let _ = std::fs::remove_dir_all(d);
    }
    let o = train(config, &whole, sets).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut child = train(config, &parts, sets).spawn().unwrap();
    let (log, pointer) = (
        parts.join("updates.csv"),
        parts.join("checkpoint/latest.json"),
    );
    let t0 = std::time::Instant::now();
    loop {
        let n = std::fs::read_to_string(&log).map_or(0, |s| s.lines().count());
        if (n > rows && pointer.exists()) || t0.elapsed().as_secs() > 300 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        !parts.join("test.json").exists(),
        "killed too late to test a resume"
    );
    let o = train(config, &parts, sets)
        .arg("--resume")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["model.safetensors", "updates.csv", "val.csv", "config.toml"] {
        assert_eq!(
            std::fs::read(whole.join(f)).unwrap(),
            std::fs::read(parts.join(f)).unwrap(),
            "{name}: {f} differs after kill and resume"
        );
    }
    let test = |d: &Path| {
        let t: serde_json::Value =
            serde_json::from_slice(&std::fs::read(d.join("test.json")).unwrap()).unwrap();
        (t["success_rate"].clone(), t["discounted_reward"].clone())
    };
    assert_eq!(test(&whole), test(&parts));
}

#[test]
fn a_killed_mlp_ppo_run_resumes_to_the_same_bytes() {
    let sets = [
        "train.total_steps=49152",
        "train.n_steps=128",
        "train.checkpoint_every=2",
        "train.val_every=8",
        "train.val_episodes=10",
        "train.test_episodes=20",
    ];
    killed_and_resumed_equals_whole("mlp", "configs/ppo/paper.toml", &sets, 9);
}

#[test]
fn a_killed_dsrnn_ppo_run_resumes_to_the_same_bytes_with_its_recurrent_state() {
    let sets = [
        "train.total_steps=4320",
        "train.checkpoint_every=3",
        "train.val_every=6",
        "train.val_episodes=4",
        "train.test_episodes=6",
        "train.net.edge_hidden=32",
        "train.net.head_hidden=32",
        "train.net.node_hidden=16",
    ];
    killed_and_resumed_equals_whole("dsrnn", "configs/ppo/dsrnn.toml", &sets, 5);
}

#[test]
fn a_diverging_ppo_run_stops_with_exit_2_and_resumes_with_a_smaller_learning_rate() {
    let out = tmp("diverge");
    let _ = std::fs::remove_dir_all(&out);
    let sets = |lr: &'static str| {
        [
            "train.total_steps=16384",
            "train.n_steps=64",
            "train.checkpoint_every=2",
            "train.val_episodes=4",
            "train.test_episodes=4",
            lr,
        ]
    };
    let o = train("configs/ppo/paper.toml", &out, &sets("train.lr=1e30"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("training diverged")
            && err.contains("train.lr = 1000000000000000000000000000000"),
        "{err}"
    );
    let log = std::fs::read_to_string(out.join("updates.csv")).unwrap();
    assert!(!log.contains("NaN") && !log.contains("inf"), "{log}");
    let o = train("configs/ppo/paper.toml", &out, &sets("train.lr=3e-4"))
        .arg("--resume")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cfg = std::fs::read_to_string(out.join("config.toml")).unwrap();
    assert!(cfg.contains("lr = 0.0003"), "{cfg}");
}

#[test]
fn ppo_config_mistakes_are_one_line_naming_the_field() {
    let cases: [(&str, &str); 4] = [
        (
            "[train]\nalgorithm = \"ppo\"\nepisodes = 10\n",
            "unknown field `episodes`",
        ),
        ("[train]\nalgorithm = \"a2c\"\n", "algorithm = \"a2c\""),
        (
            "[model]\nkind = \"sarl\"\n[train]\nalgorithm = \"ppo\"\n",
            "[model]: a PPO run",
        ),
        (
            "[train]\nalgorithm = \"ppo\"\nminibatches = 7\n",
            "train.minibatches = 7",
        ),
    ];
    for (k, (text, want)) in cases.iter().enumerate() {
        let cfg = tmp(&format!("bad-{k}.toml"));
        std::fs::write(&cfg, text).unwrap();
        let out = tmp(&format!("bad-run-{k}"));
        let o = herd()
            .args(["train", cfg.to_str().unwrap(), "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{text}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(want), "{text}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
}
