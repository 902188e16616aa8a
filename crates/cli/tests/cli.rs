//! The `herd` binary end to end: outputs, and one clear error line (exit 2) for bad input.

use std::path::PathBuf;
use std::process::{Command, Output};

fn herd(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_herd"))
        .args(args)
        .output()
        .unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("herd-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

const GOOD_AGENT: &str = r#"{"position":[0,0],"velocity":[0,0],"pref_velocity":[1,0],"radius":0.3,"max_speed":1,"neighbor_dist":10,"max_neighbors":10,"time_horizon":5,"time_horizon_obst":5}"#;

fn scene(agent: &str, extra: &str) -> String {
    format!(r#"{{"cases":[{{"name":"x","time_step":0.25,"agents":[{agent}],"steps":2{extra}}}]}}"#)
}

/// Runs `herd orca` on `text` and returns (status, stderr).
fn orca_error(name: &str, text: &str) -> (i32, String) {
    let path = tmp(name);
    std::fs::write(&path, text).unwrap();
    let out = herd(&["orca", path.to_str().unwrap()]);
    (
        out.status.code().unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

fn assert_one_line_error(name: &str, text: &str, needles: &[&str]) {
    let (code, err) = orca_error(name, text);
    assert_eq!(code, 2, "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.contains(name), "no file name: {err}");
    for n in needles {
        assert!(err.contains(n), "no '{n}' in: {err}");
    }
}

#[test]
fn orca_reproduces_the_reference_vectors_file() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../orca/tests/fixtures/vectors.json"
    );
    let out = herd(&["orca", path]);
    assert!(out.status.success());
    let got: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let want: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let cases = want["cases"].as_array().unwrap();
    assert_eq!(got["cases"].as_array().unwrap().len(), cases.len());
    for (g, w) in got["cases"].as_array().unwrap().iter().zip(cases) {
        assert_eq!(g["name"], w["name"]);
        for (step, agents) in w["expected"]["f32"].as_object().unwrap() {
            assert_eq!(&g["steps"][step], agents, "{} step {step}", w["name"]);
        }
    }
    for (g, w) in got["linear_programs"]
        .as_array()
        .unwrap()
        .iter()
        .zip(want["linear_programs"].as_array().unwrap())
    {
        assert_eq!(g["lp2"], w["expected"]["f32"]["lp2"]);
    }
}

#[test]
fn orca_rejects_a_malformed_file() {
    assert_one_line_error("malformed.json", "{\"cases\": [", &["EOF"]);
}

#[test]
fn orca_rejects_nan() {
    let text = scene(&GOOD_AGENT.replace("\"radius\":0.3", "\"radius\":NaN"), "");
    assert_one_line_error("nan.json", &text, &["cases[0].agents[0].radius", "finite"]);
}

#[test]
fn orca_rejects_infinity() {
    let text = scene(&GOOD_AGENT.replace("[1,0]", "[1e999,0]"), "");
    assert_one_line_error("inf.json", &text, &["cases[0].agents[0].pref_velocity"]);
}

#[test]
fn orca_rejects_a_negative_radius() {
    let text = scene(&GOOD_AGENT.replace("\"radius\":0.3", "\"radius\":-0.3"), "");
    assert_one_line_error(
        "negradius.json",
        &text,
        &["cases[0].agents[0].radius", "≥ 0"],
    );
}

#[test]
fn orca_rejects_a_negative_time_step() {
    let text = scene(GOOD_AGENT, "").replace("\"time_step\":0.25", "\"time_step\":-0.25");
    assert_one_line_error("negdt.json", &text, &["cases[0].time_step", "> 0"]);
}

#[test]
fn orca_rejects_an_unknown_field() {
    let text = scene(GOOD_AGENT, ",\"colour\":\"red\"");
    assert_one_line_error("unknown.json", &text, &["cases[0].colour", "unknown field"]);
}

#[test]
fn orca_rejects_a_missing_file() {
    let out = herd(&["orca", "/nonexistent/scene.json"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("/nonexistent/scene.json"), "{err}");
}

#[test]
fn simulate_json_reports_crowdnavs_orca_numbers() {
    let out = herd(&["simulate", "--policy", "orca", "--phase", "test", "--json"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "success_rate",
        "collision_rate",
        "timeout_rate",
        "nav_time",
        "danger_per_episode",
        "danger_step_fraction",
        "min_danger_distance",
        "discounted_reward",
        "path_length",
        "episodes",
        "steps",
        "wall_seconds",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["episodes"], 500);
    assert_eq!(v["success_rate"], 0.426);
    assert_eq!(v["timeout_rate"], 0.006);
}

#[test]
fn simulate_per_episode_and_records() {
    let per = tmp("per.jsonl");
    let rec = tmp("records");
    let out = herd(&[
        "simulate",
        "--policy",
        "random",
        "--phase",
        "val",
        "--episodes",
        "4",
        "--first-case",
        "10",
        "--per-episode",
        per.to_str().unwrap(),
        "--record",
        rec.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&per).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 4);
    assert_eq!(lines[0]["case"], 10);
    assert_eq!(lines[0]["seed"], 10);
    let first = herd_sim::EpisodeRecord::load(&rec.join("val_0010.json")).unwrap();
    assert_eq!(
        first.steps.len() as u64,
        lines[0]["steps"].as_u64().unwrap()
    );
    let danger = first
        .steps
        .iter()
        .filter(|s| matches!(s.event, herd_sim::Event::Danger { .. }))
        .count();
    assert_eq!(lines[0]["danger_steps"].as_u64(), Some(danger as u64));
    assert!(lines[0]["discounted_reward"].is_f64());
}

#[test]
fn simulate_rejects_cases_beyond_capacity() {
    let out = herd(&["simulate", "--first-case", "999", "--episodes", "2"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("--first-case") && err.contains("999"), "{err}");
}

#[test]
fn unknown_options_exit_with_status_2() {
    let out = herd(&["simulate", "--polcy", "orca"]);
    assert_eq!(out.status.code(), Some(2));
}

const TINY: &[&str] = &[
    "--set",
    "train.episodes=16",
    "--set",
    "train.init_episodes=20",
    "--set",
    "train.batches_per_episode=10",
    "--set",
    "train.val_every=8",
    "--set",
    "train.val_episodes=5",
    "--set",
    "train.test_episodes=20",
    "--set",
    "train.checkpoint_every=2",
    "--set",
    "train.memory_capacity=2000",
];

fn train_cmd(config: &str, out: &std::path::Path, extra: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_herd"));
    let config = format!("{}/../../configs/{config}", env!("CARGO_MANIFEST_DIR"));
    c.args(["train", &config, "--out", out.to_str().unwrap()]);
    c.args(TINY).args(extra);
    c
}

#[test]
fn train_then_test_and_simulate_a_sarl_model() {
    let out = tmp("run-her-cl");
    let _ = std::fs::remove_dir_all(&out);
    let o = train_cmd("rl-her-cl.toml", &out, &[]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // stderr is a pipe: every validation is a line of its own (even with the default
    // --progress-every of 30 s).
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("val stage 2 episode 16: success"), "{err}");
    for f in [
        "config.toml",
        "train.csv",
        "val.csv",
        "model.safetensors",
        "test.json",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    // Two stages of 16 episodes each, logged with their stage.
    let log = std::fs::read_to_string(out.join("train.csv")).unwrap();
    assert_eq!(log.lines().count(), 1 + 32);
    assert!(log.lines().nth(1).unwrap().starts_with("0,1,0,1,"));
    assert!(log.lines().last().unwrap().starts_with("31,2,15,5,"));
    let o = herd(&[
        "test",
        "--model",
        out.to_str().unwrap(),
        "--episodes",
        "20",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("test.json")).unwrap()).unwrap();
    assert_eq!(v["success_rate"], t["success_rate"]);
    assert_eq!(v["steps"], t["steps"]);
    assert!(v.get("wall_seconds").is_some());
    // --set changes the run's world or lookahead for the test only, as the world options do.
    let test_json = |extra: &[&str]| {
        let mut a = vec!["test", "--model", out.to_str().unwrap(), "--episodes", "20"];
        a.extend_from_slice(extra);
        a.push("--json");
        let o = herd(&a);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let mut v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        v.as_object_mut().unwrap().remove("wall_seconds");
        v
    };
    let two = test_json(&["--set", "env.humans=2"]);
    assert_eq!(two, test_json(&["--humans", "2"]));
    let short = test_json(&["--set", "env.time_limit=10"]);
    assert!(
        short["steps"].as_u64() < v["steps"].as_u64(),
        "{short} vs {v}"
    );
    let o = herd(&[
        "test",
        "--model",
        out.to_str().unwrap(),
        "--set",
        "train.episodes=1",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("train.episodes") && err.contains("env.* or policy.*"),
        "{err}"
    );
    let rec = tmp("sarl-records");
    let o = herd(&[
        "simulate",
        "--policy",
        "sarl",
        "--model",
        out.to_str().unwrap(),
        "--episodes",
        "2",
        "--record",
        rec.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = herd_sim::EpisodeRecord::load(&rec.join("test_0000.json")).unwrap();
    let ann = r.steps[0]
        .annotation
        .as_ref()
        .expect("SARL records carry annotations");
    assert_eq!(ann.action_values.len(), 9);
    assert_eq!(ann.attention.len(), 5);
    // Training again into the same folder without --resume is refused.
    let o = train_cmd("rl-her-cl.toml", &out, &[]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--resume"));
}

#[test]
fn a_killed_training_run_resumes_to_the_same_model() {
    let whole = tmp("run-whole");
    let parts = tmp("run-parts");
    for d in [&whole, &parts] {
        let _ = std::fs::remove_dir_all(d);
    }
    let extra = ["--set", "train.episodes=30"];
    let o = train_cmd("rl-il-demo.toml", &whole, &extra)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // Kill -9 once a few checkpoints exist, wherever the run happens to be.
    let mut child = train_cmd("rl-il-demo.toml", &parts, &extra)
        .spawn()
        .unwrap();
    let log = parts.join("train.csv");
    let t0 = std::time::Instant::now();
    loop {
        let rows = std::fs::read_to_string(&log).map_or(0, |s| s.lines().count());
        if rows > 8 || t0.elapsed().as_secs() > 120 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let o = train_cmd("rl-il-demo.toml", &parts, &extra)
        .arg("--resume")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["model.safetensors", "train.csv", "val.csv", "il.csv"] {
        assert_eq!(
            std::fs::read(whole.join(f)).unwrap(),
            std::fs::read(parts.join(f)).unwrap(),
            "{f} differs after kill and resume"
        );
    }
}

#[test]
fn train_rejects_a_bad_config_with_one_line() {
    let cfg = tmp("bad.toml");
    std::fs::write(&cfg, "[train]\nepisodes = \"many\"\n").unwrap();
    let out = tmp("bad-run");
    let o = herd(&[
        "train",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8(o.stderr).unwrap();
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(
        err.contains("bad.toml") && err.contains("train.episodes"),
        "{err}"
    );
    let o = herd(&["test", "--model", "/nonexistent/run"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("config.toml"));
}

/// Frames and size of a GIF file.
fn gif_info(path: &std::path::Path) -> (usize, u16, u16) {
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::Indexed);
    let mut d = opts.read_info(std::fs::File::open(path).unwrap()).unwrap();
    let (w, h) = (d.width(), d.height());
    let mut n = 0;
    while d.read_next_frame().unwrap().is_some() {
        n += 1;
    }
    (n, w, h)
}

/// Width and height from a PNG header.
fn png_size(path: &std::path::Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[1..4], b"PNG");
    let be = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    (be(16), be(20))
}

#[test]
fn failures_gallery_render_and_plot() {
    let gallery = tmp("gallery");
    let _ = std::fs::remove_dir_all(&gallery);
    let o = herd(&[
        "simulate",
        "--policy",
        "linear",
        "--episodes",
        "6",
        "--failures",
        gallery.to_str().unwrap(),
        "--render",
        "4",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The linear robot collides on test case 0 (it ignores the humans).
    let rec_path = gallery.join("test_0000_collision.json");
    let rec = herd_sim::EpisodeRecord::load(&rec_path).unwrap();
    assert!(gallery.join("test_0000_collision.png").exists());
    assert!(gallery.join("test_0000_collision.svg").exists());
    let (frames, w, h) = gif_info(&gallery.join("test_0000_collision.gif"));
    assert_eq!(frames, rec.frames.len());
    assert_eq!((w, h), (640, 640));
    assert!(gallery.join("test_0004.gif").exists());
    // herd render: one GIF frame per record frame.
    let out = tmp("render.gif");
    let o = herd(&[
        "render",
        rec_path.to_str().unwrap(),
        "--gif",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(gif_info(&out).0, rec.frames.len());
    // herd plot on a trained run, with its trajectory on a test case.
    let run = tmp("plot-run");
    let _ = std::fs::remove_dir_all(&run);
    let o = train_cmd("rl.toml", &run, &[]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stem = tmp("curves");
    let o = herd(&[
        "plot",
        run.to_str().unwrap(),
        "--out",
        stem.to_str().unwrap(),
        "--case",
        "1",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(png_size(&stem.with_extension("png")), (1600, 1000));
    let svg = std::fs::read_to_string(stem.with_extension("svg")).unwrap();
    assert!(svg.contains("training episode") && svg.contains("plot-run"));
    let case = PathBuf::from(format!("{}-case1.png", stem.display()));
    assert!(png_size(&case).0 > 0);
    // A corrupt record is a clear error.
    std::fs::write(&rec_path, "{").unwrap();
    let o = herd(&[
        "render",
        rec_path.to_str().unwrap(),
        "--gif",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("test_0000_collision.json"));
}

#[test]
fn reproduce_runs_end_to_end_and_resumes_by_skipping_finished_runs() {
    let out = tmp("table1");
    let _ = std::fs::remove_dir_all(&out);
    let args = |extra: &[&str]| {
        let mut v = vec![
            "reproduce",
            "--seeds",
            "2",
            "--episodes",
            "3",
            "--out",
            out.to_str().unwrap(),
            "--only",
            "rl,rl-il-demo",
            "--set",
            "train.init_episodes=8",
            "--set",
            "train.batches_per_episode=4",
            "--set",
            "train.il_epochs=1",
            "--set",
            "train.val_episodes=3",
            "--set",
            "train.test_episodes=6",
        ];
        v.extend_from_slice(extra);
        v.into_iter().map(String::from).collect::<Vec<_>>()
    };
    let run = |a: Vec<String>| {
        Command::new(env!("CARGO_BIN_EXE_herd"))
            .args(a)
            .output()
            .unwrap()
    };
    let o = run(args(&[]));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(out.join("table1.md")).unwrap();
    assert!(
        md.contains("| not use | RL |") && md.contains("| use | RL+IL |"),
        "{md}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("table1.json")).unwrap()).unwrap();
    assert_eq!(json.as_array().unwrap().len(), 2);
    assert_eq!(json[0]["seeds"], 2);
    assert!(out.join("figures/curves-with-demo.png").exists());
    assert!(out.join("figures/curves-without-demo.png").exists());
    assert!(out.join("figures/trajectories-case0.png").exists());
    // Two seeds of each recipe: their mean and band, beside seed 0's curves.
    let svg = std::fs::read_to_string(out.join("figures/curves-with-demo-over-seeds.svg")).unwrap();
    assert!(svg.contains("rl-il-demo (2 seeds)"), "{svg:.300}");
    assert!(
        out.join("figures/curves-without-demo-over-seeds.png")
            .exists()
    );
    // Run again: every run is skipped, nothing retrained.
    let before = std::fs::read(out.join("rl-seed0/model.safetensors")).unwrap();
    let o = run(args(&[]));
    assert!(o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.matches("finished, skipped").count(), 4, "{err}");
    assert_eq!(
        before,
        std::fs::read(out.join("rl-seed0/model.safetensors")).unwrap()
    );
    // Finished runs of another protocol are refused, not tabled as this one's.
    let mut other = args(&[]);
    let e = other.iter().position(|a| a == "--episodes").unwrap();
    other[e + 1] = "4".into();
    let o = run(other);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("config.toml") && err.contains("another configuration"),
        "{err}"
    );
    // A half-written test.json is an error naming it, never mixed into the table.
    std::fs::write(out.join("rl-seed1/test.json"), "{\"success_rate\": 1").unwrap();
    let o = run(args(&[]));
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("rl-seed1/test.json") && err.contains("corrupt"),
        "{err}"
    );
    // An interrupted run (config but no test.json) is resumed, then the table is complete.
    std::fs::remove_file(out.join("rl-seed1/test.json")).unwrap();
    let o = run(args(&[]));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("rl-seed1: resuming"));
    // --seed K trains only seed K of each recipe (one cell each); the table then covers
    // seeds 0..=K.
    let o = run(args(&["--seed", "2"]));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.matches(": starting").count(), 2, "{err}");
    assert!(err.contains("rl-seed2: starting") && err.contains("rl-il-demo-seed2: starting"));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("table1.json")).unwrap()).unwrap();
    assert_eq!(json[0]["seeds"], 3);
}

#[test]
fn the_trainer_writes_the_csv_headers_the_plotter_reads() {
    // The learners, the plotter and the Python package meet at these files: every header
    // is the one schema's (herd_runlog), and what a training run writes is that schema.
    use herd_runlog::value;
    assert_eq!(herd_learn::trainer::TRAIN_HEADER, value::TRAIN.header);
    assert_eq!(herd_learn::trainer::VAL_HEADER, value::VAL.header);
    assert_eq!(herd_learn::trainer::IL_HEADER, value::IL.header);
    assert_eq!(herd_learn::trainer::TIMING_HEADER, value::TIMING.header);
    assert_eq!(herd_viz::TRAIN_HEADER, value::TRAIN.columns);
    assert_eq!(herd_viz::VAL_HEADER, value::VAL.columns);
    assert_eq!(
        herd_learn::ppo::UPDATES_HEADER,
        herd_runlog::ppo::UPDATES.header
    );
    assert_eq!(herd_learn::ppo::VAL_HEADER, herd_runlog::ppo::VAL.header);
    assert_eq!(
        herd_learn::ppo::TIMING_HEADER,
        herd_runlog::ppo::TIMING.header
    );
    // A committed run's logs, as written, begin with the schema's headers.
    let run = std::path::PathBuf::from(repo("results/beyond/rl-her-future-gated-seed0"));
    for log in value::ALL {
        let text = std::fs::read_to_string(run.join(log.file)).unwrap();
        assert_eq!(text.lines().next(), Some(log.header), "{}", log.file);
    }
}

#[test]
fn reproduce_builds_the_crowdnav_comparison_with_orca_computed() {
    let out = tmp("crowdnav");
    let _ = std::fs::remove_dir_all(&out);
    let o = herd(&[
        "reproduce",
        "--table",
        "crowdnav",
        "--seeds",
        "1",
        "--episodes",
        "2",
        "--out",
        out.to_str().unwrap(),
        "--only",
        "cadrl,lstm-rl,om-sarl",
        "--set",
        "train.init_episodes=4",
        "--set",
        "train.batches_per_episode=2",
        "--set",
        "train.il_epochs=1",
        "--set",
        "train.val_episodes=2",
        "--set",
        "train.test_episodes=20",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(out.join("crowdnav.md")).unwrap();
    for row in ["| ORCA |", "| CADRL |", "| LSTM-RL |", "| OM-SARL |"] {
        assert!(md.contains(row), "{row} missing:\n{md}");
    }
    assert!(md.contains("0.43 / 0.57 / 10.86 / —"), "{md}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("crowdnav.json")).unwrap()).unwrap();
    let rows = json.as_array().unwrap();
    assert_eq!(rows.len(), 4);
    assert_eq!(rows[0]["recipe"], "orca");
    assert_eq!(rows[0]["test_episodes"], 20);
    // Each learner's run folder holds its own network kind.
    for (name, kind) in [
        ("cadrl", "cadrl"),
        ("lstm-rl", "lstm_rl"),
        ("om-sarl", "om_sarl"),
    ] {
        let cfg = std::fs::read_to_string(out.join(format!("{name}-seed0/config.toml"))).unwrap();
        assert!(cfg.contains(&format!("kind = \"{kind}\"")), "{cfg}");
    }
    assert!(out.join("figures/curves.png").exists());
    assert!(out.join("figures/trajectories-case0.png").exists());
    let o = herd(&["reproduce", "--table", "crowdnav", "--only", "resnet"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("resnet") && err.contains("om-sarl"), "{err}");
}

#[test]
fn a_unicycle_robot_is_recorded_with_its_heading_and_action_set() {
    let dir = tmp("unicycle");
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.to_str().unwrap();
    let o = herd(&[
        "simulate",
        "--policy",
        "random",
        "--actions",
        "crowdnav-unicycle",
        "--kinematics",
        "unicycle",
        "--episodes",
        "2",
        "--record",
        d,
        "--render",
        "1",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("test_0001.json")).unwrap())
            .unwrap();
    assert_eq!(rec["action_space"], "crowdnav_unicycle");
    assert_eq!(rec["env"]["kinematics"], "unicycle");
    let thetas: Vec<f64> = rec["frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["robot_theta"].as_f64().unwrap())
        .collect();
    assert!((thetas[0] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    assert!(
        thetas.windows(2).any(|w| w[0] != w[1]),
        "the heading never changed"
    );
    assert!(
        rec["steps"][0]["action"]["Rot"].is_object(),
        "{}",
        rec["steps"][0]
    );
    assert!(dir.join("test_0001.gif").exists());
    // The unicycle action set on a holonomic robot is refused, naming the fix.
    let o = herd(&[
        "simulate",
        "--policy",
        "random",
        "--actions",
        "crowdnav-unicycle",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("crowdnav_unicycle") && err.contains("--kinematics"),
        "{err}"
    );
}

/// A learning rate of 1000 makes the loss NaN at once. herd used to train on with a NaN in
/// every row of train.csv and end with a useless model; now the run stops with exit 2 and the
/// cause, keeps its last good checkpoint, and resumes with a smaller rate.
#[test]
fn a_diverging_run_stops_with_exit_2_and_resumes_with_a_smaller_learning_rate() {
    let out = tmp("diverge");
    let _ = std::fs::remove_dir_all(&out);
    let train = |lr: &str, resume: bool| {
        let mut a: Vec<String> = [
            "train",
            "configs/rl-demo.toml",
            "--set",
            "train.episodes=8",
            "--set",
            "train.init_episodes=6",
            "--set",
            "train.il_epochs=1",
            "--set",
            "train.val_episodes=2",
            "--set",
            "train.test_episodes=3",
            "--set",
            "train.checkpoint_every=4",
            "--out",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        a.push(out.to_str().unwrap().to_string());
        a.extend(["--set".into(), format!("train.rl_learning_rate={lr}")]);
        if resume {
            a.push("--resume".into());
        }
        Command::new(env!("CARGO_BIN_EXE_herd"))
            .current_dir(env!("CARGO_MANIFEST_DIR").to_string() + "/../..")
            .args(a)
            .output()
            .unwrap()
    };
    let o = train("1000", false);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("training diverged")
            && err.contains("the RL loss is NaN in stage 1, episode 0")
            && err.contains("train.rl_learning_rate = 1000"),
        "{err}"
    );
    let csv = std::fs::read_to_string(out.join("train.csv")).unwrap();
    assert!(!csv.contains("NaN"), "{csv}");
    assert!(out.join("checkpoint/latest.json").exists());
    let o = train("0.001", true);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("test.json").exists());
    let cfg = std::fs::read_to_string(out.join("config.toml")).unwrap();
    assert!(cfg.contains("rl_learning_rate = 0.001"), "{cfg}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn generalise_tests_models_and_orca_in_the_changed_worlds() {
    let out = tmp("generalise");
    let root = env!("CARGO_MANIFEST_DIR").to_string() + "/../..";
    let model = format!("{root}/results/table1/rl-her-cl-seed0");
    let o = herd(&[
        "generalise",
        &model,
        "--episodes",
        "20",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("generalisation.json")).unwrap())
            .unwrap();
    assert_eq!(rows.as_array().unwrap().len(), 2);
    let worlds: Vec<&str> = rows[1]["worlds"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w[0].as_str().unwrap())
        .collect();
    assert_eq!(
        worlds,
        [
            "as trained",
            "10 humans",
            "square crossing",
            "randomized humans",
            "visible robot",
            "social-force humans",
            "extended-SFM humans"
        ]
    );
    // ORCA in the training world is `herd simulate --policy orca`; the 10-human world is
    // `--humans 10`, the social-force and extended-SFM worlds `--human-model …`.
    for (k, extra) in [
        (0, vec![]),
        (1, vec!["--humans", "10"]),
        (5, vec!["--human-model", "social_force"]),
        (6, vec!["--human-model", "extended_sfm"]),
    ] {
        let mut a = vec!["simulate", "--policy", "orca", "--episodes", "20", "--json"];
        a.extend(extra);
        let sim: serde_json::Value = serde_json::from_slice(&herd(&a).stdout).unwrap();
        let m = &rows[0]["worlds"][k][1];
        assert_eq!(m["success_rate"], sim["success_rate"], "world {k}");
        assert_eq!(m["collision_rate"], sim["collision_rate"], "world {k}");
    }
    // The model in its training world is `herd test`.
    let t: serde_json::Value = serde_json::from_slice(
        &herd(&["test", "--model", &model, "--episodes", "20", "--json"]).stdout,
    )
    .unwrap();
    assert_eq!(rows[1]["worlds"][0][1]["success_rate"], t["success_rate"]);
    assert_eq!(
        rows[1]["worlds"][0][1]["discounted_reward"],
        t["discounted_reward"]
    );
    // Among social-force humans it is `herd test --human-model social_force`, and the
    // humans' model changes what the robot meets.
    let sf: serde_json::Value = serde_json::from_slice(
        &herd(&[
            "test",
            "--model",
            &model,
            "--episodes",
            "20",
            "--json",
            "--human-model",
            "social_force",
        ])
        .stdout,
    )
    .unwrap();
    assert_eq!(
        rows[1]["worlds"][5][1]["discounted_reward"],
        sf["discounted_reward"]
    );
    assert_ne!(sf["discounted_reward"], t["discounted_reward"]);
    let _ = std::fs::remove_dir_all(&out);
}

fn repo(path: &str) -> String {
    format!("{}/../../{path}", env!("CARGO_MANIFEST_DIR"))
}

/// `results/beyond/beyond.md` was first written by a Python script; `herd summarise` took its
/// place and must give the committed tables byte for byte (and `gated-1235.md`) (means and Student-t intervals
/// from `herd_learn::reproduce::stat`, episodes with thousands separators).
#[test]
fn summarise_reproduces_the_committed_beyond_table() {
    let runs: Vec<String> = (0..3)
        .map(|k| repo(&format!("results/beyond/rl-her-future-gated-seed{k}")))
        .collect();
    let mut args = vec!["summarise"];
    args.extend(runs.iter().map(String::as_str));
    let out = herd(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let want = std::fs::read_to_string(repo("results/beyond/beyond.md")).unwrap();
    assert_eq!(String::from_utf8(out.stdout).unwrap(), want);

    let file = tmp("beyond.md");
    args.extend(["--out", file.to_str().unwrap()]);
    assert!(herd(&args).status.success());
    assert_eq!(std::fs::read_to_string(&file).unwrap(), want);

    let gated: Vec<String> = (0..3)
        .map(|k| repo(&format!("results/beyond/rl-her-gated-1235-seed{k}")))
        .collect();
    let mut args = vec!["summarise"];
    args.extend(gated.iter().map(String::as_str));
    let want = std::fs::read_to_string(repo("results/beyond/gated-1235.md")).unwrap();
    assert_eq!(String::from_utf8(herd(&args).stdout).unwrap(), want);

    let one = herd(&["summarise", &runs[1]]);
    let text = String::from_utf8(one.stdout).unwrap();
    assert_eq!(text.lines().count(), 3, "one run has no mean row:\n{text}");
    assert!(
        text.contains("| rl-her-future-gated-seed1 | 0.998 | 0.002 |"),
        "{text}"
    );
}

#[test]
fn summarise_refuses_unfinished_and_corrupt_runs_with_one_line() {
    let unfinished = tmp("unfinished-run");
    std::fs::create_dir_all(&unfinished).unwrap();
    let corrupt = tmp("corrupt-run");
    std::fs::create_dir_all(&corrupt).unwrap();
    std::fs::write(corrupt.join("test.json"), "{\"success_rate\":").unwrap();
    for (dir, needle) in [
        (&unfinished, "no test.json"),
        (&corrupt, "corrupt test.json"),
    ] {
        let out = herd(&["summarise", dir.to_str().unwrap()]);
        let err = String::from_utf8(out.stderr).unwrap();
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(
            err.contains(dir.to_str().unwrap()) && err.contains(needle),
            "{err}"
        );
    }
}

/// Copies folder `from` into a fresh `to`.
fn copy_dir(from: &std::path::Path, to: &std::path::Path) {
    let _ = std::fs::remove_dir_all(to);
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        let dest = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &dest);
        } else {
            std::fs::copy(e.path(), dest).unwrap();
        }
    }
}

/// Flips the lowest bit of the first value of a safetensors file (a weight a little off).
fn flip_bit(path: &std::path::Path) {
    let mut bytes = std::fs::read(path).unwrap();
    let at = 8 + u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    bytes[at] ^= 1;
    std::fs::write(path, bytes).unwrap();
}

fn stderr_of(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Starts `cmd` (a training run), sends it SIGINT once `log` holds more than 8 RL episodes,
/// and returns what it printed and its exit status.
fn interrupt_after_8_episodes(mut cmd: Command, log: &std::path::Path) -> Output {
    let child = cmd.stderr(std::process::Stdio::piped()).spawn().unwrap();
    let t0 = std::time::Instant::now();
    while std::fs::read_to_string(log).map_or(0, |s| s.lines().count()) <= 8 {
        assert!(
            t0.elapsed().as_secs() < 120,
            "no RL episodes after 2 minutes"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    child.wait_with_output().unwrap()
}

/// Ctrl-C used to kill `herd train` and lose every episode since the last checkpoint; now it
/// writes a checkpoint at the episode it stopped at, exits with 130 and says how to resume,
/// and `--resume` ends with the bytes of a run that never stopped. From the stopped folder,
/// a resume with rows missing in train.csv, or with a flipped bit in the checkpoint, is
/// refused with exit 2 naming the file; so is testing a finished model with a flipped bit.
#[test]
fn ctrl_c_writes_a_checkpoint_at_the_episode_it_stopped_and_resume_ends_the_same() {
    let (whole, parts) = (tmp("int-whole"), tmp("int-parts"));
    for d in [&whole, &parts] {
        let _ = std::fs::remove_dir_all(d);
    }
    let extra = ["--set", "train.episodes=30"];
    let o = train_cmd("rl-il-demo.toml", &whole, &extra)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr_of(&o));
    let log = parts.join("train.csv");
    let o = interrupt_after_8_episodes(train_cmd("rl-il-demo.toml", &parts, &extra), &log);
    let err = stderr_of(&o);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(
        err.contains("stopped after") && err.contains("--resume"),
        "{err}"
    );
    // The checkpoint is at the last episode logged, not an older one.
    let rows = std::fs::read_to_string(&log).unwrap().lines().count() as u64 - 1;
    let pointer: serde_json::Value =
        serde_json::from_slice(&std::fs::read(parts.join("checkpoint/latest.json")).unwrap())
            .unwrap();
    assert_eq!(pointer["state"]["global_episode"], rows, "{pointer}");
    assert!((8..30).contains(&rows), "{rows}");
    // Rows missing before the checkpoint: refused, nothing resumed.
    let missing = tmp("int-missing");
    copy_dir(&parts, &missing);
    let text = std::fs::read_to_string(missing.join("train.csv")).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines.remove(2);
    std::fs::write(missing.join("train.csv"), lines.join("\n") + "\n").unwrap();
    let o = train_cmd("rl-il-demo.toml", &missing, &extra)
        .arg("--resume")
        .output()
        .unwrap();
    let err = stderr_of(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("train.csv: line 3:") && err.contains("Restore the file"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");
    // A flipped bit in the checkpoint: refused, naming the file.
    let flipped = tmp("int-flipped");
    copy_dir(&parts, &flipped);
    let name = pointer["name"].as_str().unwrap();
    let model = flipped
        .join("checkpoint")
        .join(name)
        .join("model.safetensors");
    flip_bit(&model);
    let o = train_cmd("rl-il-demo.toml", &flipped, &extra)
        .arg("--resume")
        .output()
        .unwrap();
    let err = stderr_of(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!("{}: SHA-256", model.display())),
        "{err}"
    );
    let o = train_cmd("rl-il-demo.toml", &parts, &extra)
        .arg("--resume")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr_of(&o));
    for f in ["model.safetensors", "train.csv", "val.csv", "il.csv"] {
        assert_eq!(
            std::fs::read(whole.join(f)).unwrap(),
            std::fs::read(parts.join(f)).unwrap(),
            "{f} differs after Ctrl-C and resume"
        );
    }
    // A finished model with a flipped bit is refused by `herd test`.
    flip_bit(&parts.join("model.safetensors"));
    let o = herd(&[
        "test",
        "--model",
        parts.to_str().unwrap(),
        "--episodes",
        "2",
    ]);
    let err = stderr_of(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("model.safetensors: SHA-256"), "{err}");
    for d in [whole, parts, missing, flipped] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// `--resume` of a folder that was never trained used to create it (and checkpoint/lock in
/// it) before refusing; now it is refused with exit 2 and nothing is created.
#[test]
fn resume_of_a_folder_never_trained_creates_nothing() {
    let out = tmp("never-trained");
    let _ = std::fs::remove_dir_all(&out);
    let o = train_cmd("rl.toml", &out, &["--resume"]).output().unwrap();
    let err = stderr_of(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("no run to resume"), "{err}");
    assert!(!out.exists());
    // An empty folder stays empty.
    std::fs::create_dir_all(&out).unwrap();
    let o = train_cmd("rl.toml", &out, &["--resume"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(std::fs::read_dir(&out).unwrap().count(), 0);
    let _ = std::fs::remove_dir_all(&out);
}

/// With stderr not a terminal (nohup, CI, Ray) training used to print nothing until the end;
/// now it prints plain progress lines (stage, episode, ε, recent success) at least every
/// `--progress-every` seconds, and every validation.
#[test]
fn training_prints_progress_lines_when_stderr_is_not_a_terminal() {
    let out = tmp("progress-lines");
    let _ = std::fs::remove_dir_all(&out);
    let o = train_cmd("rl-her-cl.toml", &out, &["--progress-every", "0"])
        .output()
        .unwrap();
    let err = stderr_of(&o);
    assert!(o.status.success(), "{err}");
    let episodes: Vec<&str> = err.lines().filter(|l| l.contains(" episode ")).collect();
    assert!(
        err.contains("train: stage 1 episode 1/16 ε 0.500 success(100) ")
            && err.contains("train: stage 2 episode 16/16 ε ")
            && err.contains("(32/32 in all)"),
        "{err}"
    );
    for v in [
        "val stage 1 episode 0:",
        "val stage 1 episode 16:",
        "val stage 2 episode 8:",
    ] {
        assert!(err.contains(v), "{v} missing: {err}");
    }
    assert!(episodes.len() >= 32, "{err}");
    let _ = std::fs::remove_dir_all(&out);
}

/// `herd reproduce` trains through the same trainer as `herd train`: Ctrl-C stops the run in
/// progress with a checkpoint at its last logged episode (exit 130, no table written), off a
/// terminal it prints progress lines, and the same command then resumes and writes the table.
#[test]
fn ctrl_c_stops_reproduce_with_a_checkpoint_and_the_same_command_resumes() {
    let out = tmp("int-reproduce");
    let _ = std::fs::remove_dir_all(&out);
    let mut args = vec![
        "reproduce",
        "--seeds",
        "1",
        "--only",
        "rl-il-demo",
        "--out",
        out.to_str().unwrap(),
        "--progress-every",
        "0",
    ];
    args.extend_from_slice(TINY);
    args.extend_from_slice(&["--set", "train.episodes=30"]);
    let cmd = || {
        let mut c = Command::new(env!("CARGO_BIN_EXE_herd"));
        c.args(&args);
        c
    };
    let log = out.join("rl-il-demo-seed0/train.csv");
    let o = interrupt_after_8_episodes(cmd(), &log);
    let err = stderr_of(&o);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(
        err.contains("stopped after") && err.contains("resumes it"),
        "{err}"
    );
    assert!(
        err.contains("train: stage 1 episode"),
        "no progress lines: {err}"
    );
    assert!(!out.join("table1.md").exists());
    let rows = std::fs::read_to_string(&log).unwrap().lines().count() as u64 - 1;
    let pointer: serde_json::Value = serde_json::from_slice(
        &std::fs::read(out.join("rl-il-demo-seed0/checkpoint/latest.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(pointer["state"]["global_episode"], rows, "{pointer}");
    assert!((8..30).contains(&rows), "{rows}");
    let o = cmd().output().unwrap();
    let err = stderr_of(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("resuming"), "{err}");
    assert!(out.join("table1.md").exists());
    let rows = std::fs::read_to_string(&log).unwrap().lines().count();
    assert_eq!(rows, 31);
}
