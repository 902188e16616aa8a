//! `herd view` end to end: the page it writes, its errors, and `--serve`.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn herd() -> Command {
    Command::new(env!("CARGO_BIN_EXE_herd"))
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("herd-cli-view-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

const RECORDS: &str = "crates/py/tests/fixtures/records_orca";

#[test]
fn view_writes_one_page_with_every_record_inside() {
    let dir = scratch("page");
    let out = dir.join("v.html");
    let done = herd()
        .args(["view", root().join(RECORDS).to_str().unwrap(), "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
    let html = std::fs::read_to_string(&out).unwrap();
    // Self-contained: no script, style or image from elsewhere.
    for outside in ["src=\"http", "href=\"http", "src=\"//", "@import"] {
        assert!(!html.contains(outside), "{outside}");
    }
    for case in 0..4 {
        assert!(
            html.contains(&format!("test_000{case}.json")),
            "case {case}"
        );
    }
    assert!(!dir.join("v.html.tmp").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn view_of_a_path_that_is_not_there_is_one_error_line() {
    let done = herd()
        .args(["view", "/nonexistent/records"])
        .output()
        .unwrap();
    let err = String::from_utf8(done.stderr).unwrap();
    assert_eq!(done.status.code(), Some(2), "{err}");
    assert!(
        err.contains("/nonexistent/records") && err.contains("no such file or folder"),
        "{err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
}

#[test]
fn a_run_without_its_model_is_one_line_naming_the_folder_once() {
    let dir = scratch("unfinished");
    let run = dir.join("run");
    std::fs::create_dir_all(&run).unwrap();
    let src = root().join("results/ppo/paper-seed0");
    for f in ["config.toml", "updates.csv", "val.csv"] {
        std::fs::copy(src.join(f), run.join(f)).unwrap();
    }
    let done = herd()
        .args(["view", run.to_str().unwrap(), "--case", "0", "--out"])
        .arg(dir.join("v.html"))
        .output()
        .unwrap();
    let err = String::from_utf8(done.stderr).unwrap();
    assert_eq!(done.status.code(), Some(2), "{err}");
    assert_eq!(err.matches(run.to_str().unwrap()).count(), 1, "{err}");
    assert!(err.contains("model.safetensors"), "{err}");
    // Without a case its curves are enough: a run still training has no model yet.
    let curves = herd()
        .args(["view", run.to_str().unwrap(), "--out"])
        .arg(dir.join("v.html"))
        .output()
        .unwrap();
    assert!(curves.status.success());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Kills the server when the test ends, however it ends.
struct Server(Child);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn get(port: u16) -> Option<String> {
    let mut s = TcpStream::connect(("127.0.0.1", port)).ok()?;
    s.write_all(b"GET / HTTP/1.1\r\nHost: localhost\r\n\r\n")
        .ok()?;
    let mut reply = String::new();
    s.read_to_string(&mut reply).ok()?;
    Some(reply)
}

#[test]
fn serve_answers_with_the_page_made_afresh() {
    let dir = scratch("serve");
    let record = dir.join("test_0000.json");
    std::fs::copy(root().join(RECORDS).join("test_0000.json"), &record).unwrap();
    let port = 20_000 + (std::process::id() % 20_000) as u16;
    let child = herd()
        .args([
            "view",
            record.to_str().unwrap(),
            "--serve",
            "--port",
            &port.to_string(),
        ])
        .arg("--out")
        .arg(dir.join("v.html"))
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let _server = Server(child);
    let start = Instant::now();
    let reply = loop {
        if let Some(r) = get(port) {
            break r;
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "no answer on port {port}"
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    let (head, body) = reply.split_once("\r\n\r\n").unwrap();
    assert!(head.starts_with("HTTP/1.1 200 OK"), "{head}");
    assert_eq!(body, std::fs::read_to_string(dir.join("v.html")).unwrap());
    // Made afresh at each request: a record that changed is the new one.
    let text = std::fs::read_to_string(&record).unwrap();
    std::fs::write(
        &record,
        text.replace("\"policy\":\"orca\"", "\"policy\":\"orca-again\""),
    )
    .unwrap();
    let again = get(port).unwrap();
    assert!(again.contains("orca-again") && !body.contains("orca-again"));
    std::fs::remove_dir_all(&dir).unwrap();
}
