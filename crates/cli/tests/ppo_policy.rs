//! A PPO run folder used as a trained robot, as a value run's is (issue 20): `herd test
//! --model` reproduces the run's test.json, `herd simulate --policy learned` plays it
//! (records and a GIF included), `herd generalise` tables it, and the mistakes — a
//! `policy.*` set, a world with more humans than the network observes, a corrupt or
//! another run's model, `load_run` asked for a value network — are errors naming the
//! file and the fix.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn tmp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("herd-ppo-policy-{}-{name}", std::process::id()))
}

fn herd(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_herd"))
        .current_dir(env!("CARGO_MANIFEST_DIR").to_string() + "/../..")
        .args(args)
        .output()
        .unwrap()
}

fn ok(o: &Output) -> String {
    assert!(
        o.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The one-line error of a command that must fail (exit 2, no panic).
fn err(o: &Output) -> String {
    let e = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(!e.contains("panicked"), "{e}");
    e
}

/// A tiny PPO run of `config` with `sets`, trained once per test binary into `name`.
fn run(name: &str, config: &str, sets: &[&str]) -> PathBuf {
    let out = tmp(name);
    let _ = std::fs::remove_dir_all(&out);
    let o = out.display().to_string();
    let mut args = vec!["train", config, "--progress-every", "1000", "--out", &o];
    for s in sets {
        args.extend(["--set", s]);
    }
    ok(&herd(&args));
    out
}

fn mlp_run() -> &'static Path {
    static RUN: OnceLock<PathBuf> = OnceLock::new();
    RUN.get_or_init(|| {
        let sets = [
            "train.total_steps=8192",
            "train.n_steps=128",
            "train.val_every=2",
            "train.val_episodes=4",
            "train.test_episodes=30",
        ];
        run("mlp", "configs/ppo/paper.toml", &sets)
    })
}

fn dsrnn_run() -> &'static Path {
    static RUN: OnceLock<PathBuf> = OnceLock::new();
    RUN.get_or_init(|| {
        let sets = [
            "train.total_steps=720",
            "train.val_every=2",
            "train.val_episodes=2",
            "train.test_episodes=6",
            "train.net.edge_hidden=32",
            "train.net.head_hidden=32",
            "train.net.node_hidden=16",
        ];
        run("dsrnn", "configs/ppo/dsrnn.toml", &sets)
    })
}

fn without_wall_times(v: &serde_json::Value) -> serde_json::Value {
    let mut m = v.as_object().unwrap().clone();
    m.retain(|k, _| !k.contains("wall"));
    serde_json::Value::Object(m)
}

/// `herd test --model DIR --json` on the run's test cases equals its test.json.
fn test_reproduces_test_json(dir: &Path) {
    let json = |b: &[u8]| serde_json::from_slice::<serde_json::Value>(b).unwrap();
    let want = json(&std::fs::read(dir.join("test.json")).unwrap());
    let n = want["episodes"].to_string();
    let d = dir.display().to_string();
    let got = json(ok(&herd(&["test", "--model", &d, "--episodes", &n, "--json"])).as_bytes());
    assert_eq!(without_wall_times(&got), without_wall_times(&want));
}

#[test]
fn herd_test_on_a_ppo_run_reproduces_its_test_json() {
    test_reproduces_test_json(mlp_run());
}

#[test]
fn herd_test_on_a_dsrnn_run_reproduces_its_test_json_with_its_recurrent_state() {
    test_reproduces_test_json(dsrnn_run());
}

#[test]
fn simulate_learned_plays_a_ppo_run_with_records_and_a_gif() {
    let d = mlp_run().display().to_string();
    let (rec, failures) = (tmp("records"), tmp("failures"));
    let (r, f) = (rec.display().to_string(), failures.display().to_string());
    let args = [
        "simulate",
        "--policy",
        "learned",
        "--model",
        &d,
        "--episodes",
        "2",
        "--json",
        "--record",
        &r,
        "--render",
        "0",
        "--failures",
        &f,
    ];
    let out = ok(&herd(&args));
    let m: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(m["episodes"], 2);
    // The same episodes as `herd test` on test cases 0 and 1.
    let t = ok(&herd(&["test", "--model", &d, "--episodes", "2", "--json"]));
    let t: serde_json::Value = serde_json::from_str(&t).unwrap();
    assert_eq!(without_wall_times(&m), without_wall_times(&t));
    let ext = |dir: &Path, e: &str| {
        std::fs::read_dir(dir)
            .unwrap()
            .filter(|f| {
                f.as_ref()
                    .unwrap()
                    .path()
                    .extension()
                    .is_some_and(|x| x == e)
            })
            .count()
    };
    assert_eq!(ext(&rec, "json"), 2, "one record per episode");
    assert_eq!(ext(&rec, "gif"), 1, "the GIF of case 0");
    let failed = 2 - (m["success_rate"].as_f64().unwrap() * 2.0).round() as usize;
    assert_eq!(ext(&failures, "gif"), failed, "a GIF per failure");
}

#[test]
fn generalise_tables_a_ppo_run_with_a_dash_where_it_has_too_few_human_slots() {
    let d = mlp_run().display().to_string();
    let out = tmp("generalise");
    let o = out.display().to_string();
    let md = ok(&herd(&["generalise", &d, "--episodes", "2", "--out", &o]));
    let row = md.lines().find(|l| l.contains("-mlp |")).expect(&md);
    let cells: Vec<&str> = row.split('|').map(str::trim).collect();
    assert_eq!(cells[3], "—", "the 10-human world: {row}");
    assert!(cells[2].contains(" / "), "as trained: {row}");
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("generalisation.json")).unwrap()).unwrap();
    assert!(json[1]["worlds"][1][1].is_null(), "{json}");
    assert!(
        json[1]["worlds"][0][1]["success_rate"].is_number(),
        "{json}"
    );
}

#[test]
fn a_ppo_run_refuses_policy_sets_and_worlds_with_more_humans() {
    let d = mlp_run().display().to_string();
    let e = err(&herd(&["test", "--model", &d, "--set", "policy.gamma=0.9"]));
    assert!(
        e.contains("policy.gamma") && e.contains("PPO run has no [policy]"),
        "{e}"
    );
    let e = err(&herd(&["test", "--model", &d, "--set", "env.humans=6"]));
    assert!(
        e.contains("5 human slots") && e.contains("env.humans"),
        "{e}"
    );
    let e = err(&herd(&["test", "--model", &d, "--humans", "10"]));
    assert!(
        e.contains("5 human slots") && e.contains("10 humans"),
        "{e}"
    );
    let args = [
        "simulate", "--policy", "learned", "--model", &d, "--humans", "8",
    ];
    assert!(err(&herd(&args)).contains("5 human slots"));
    // Fewer humans fit (the empty slots are zeros, as in training's absent humans) and
    // env.* sets still change the world it is tested in.
    ok(&herd(&[
        "test",
        "--model",
        &d,
        "--humans",
        "3",
        "--episodes",
        "2",
    ]));
    let args = ["test", "--model", &d, "--episodes", "2", "--json"];
    let base = ok(&herd(&args));
    let sets = [&args[..], &["--set", "env.robot_visible=true"]].concat();
    assert_ne!(base, ok(&herd(&sets)), "the set changes the world");
}

/// A copy of the MLP run folder named `name`, whose model `edit` changes.
fn broken_copy(name: &str, edit: impl FnOnce(&Path)) -> String {
    let dir = tmp(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for f in [
        "config.toml",
        "model.safetensors",
        "model.safetensors.sha256",
    ] {
        std::fs::copy(mlp_run().join(f), dir.join(f)).unwrap();
    }
    edit(&dir);
    dir.display().to_string()
}

#[test]
fn a_corrupt_or_foreign_ppo_model_is_an_error_naming_the_file() {
    // A changed byte: the digest says so.
    let d = broken_copy("corrupt", |d| {
        let p = d.join("model.safetensors");
        let mut b = std::fs::read(&p).unwrap();
        let k = b.len() - 3;
        b[k] ^= 0x40;
        std::fs::write(&p, b).unwrap();
    });
    let e = err(&herd(&["test", "--model", &d]));
    assert!(e.contains("model.safetensors"), "{e}");
    // Another network's file (DS-RNN's) without a digest: the tensors do not fit.
    let d = broken_copy("foreign", |d| {
        std::fs::copy(
            dsrnn_run().join("model.safetensors"),
            d.join("model.safetensors"),
        )
        .unwrap();
        std::fs::remove_file(d.join("model.safetensors.sha256")).unwrap();
    });
    let e = err(&herd(&["test", "--model", &d]));
    assert!(e.contains("model.safetensors"), "{e}");
    // Truncated.
    let d = broken_copy("truncated", |d| {
        let p = d.join("model.safetensors");
        let b = std::fs::read(&p).unwrap();
        std::fs::write(&p, &b[..b.len() / 2]).unwrap();
        std::fs::remove_file(d.join("model.safetensors.sha256")).unwrap();
    });
    let e = err(&herd(&["test", "--model", &d]));
    assert!(e.contains("model.safetensors"), "{e}");
}

#[test]
fn load_run_refuses_a_ppo_run_folder_naming_load_policy() {
    let e = herd_learn::load_run(mlp_run()).err().unwrap().to_string();
    assert!(
        e.contains("a PPO run") && e.contains("use load_policy"),
        "{e}"
    );
    let (run, policy) = herd_learn::load_policy(mlp_run()).unwrap();
    assert_eq!(run.train.algorithm(), "ppo");
    assert_eq!(policy.algorithm(), "ppo");
    assert!(policy.as_value().is_none());
}
