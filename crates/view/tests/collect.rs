//! `herd_view::collect`: what each kind of path puts on the page.

use std::path::{Path, PathBuf};

use herd_view::{Column, collect, render};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("herd-view-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

const ORCA: &str = "crates/py/tests/fixtures/records_orca";

#[test]
fn a_folder_gives_every_record_and_the_error_of_each_it_cannot_read() {
    let dir = scratch("folder");
    let good = root().join(ORCA).join("test_0003.json");
    std::fs::copy(&good, dir.join("a.json")).unwrap();
    std::fs::write(dir.join("b.json"), "{ not json").unwrap();
    std::fs::write(dir.join("notes.txt"), "ignored").unwrap();
    let page = collect(std::slice::from_ref(&dir), None).unwrap();
    assert_eq!(page.episodes.len(), 2);
    let (a, b) = (&page.episodes[0], &page.episodes[1]);
    assert!(a.error.is_none() && a.record.as_ref().unwrap()["case"] == 3);
    // ORCA has no action set, so no fan.
    assert!(a.candidates.is_empty());
    let err = b.error.as_deref().unwrap();
    assert!(
        b.record.is_none() && err.contains("b.json") && err.contains("not an episode record"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn paths_that_are_nothing_to_view_are_errors_naming_them() {
    let dir = scratch("empty");
    let err = collect(std::slice::from_ref(&dir), None)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains(&dir.display().to_string()) && err.contains("no episode records"),
        "{err}"
    );
    let missing = dir.join("nope.json");
    let err = collect(&[missing], None).unwrap_err().to_string();
    assert!(
        err.contains("nope.json") && err.contains("no such file or folder"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_value_run_gives_its_curves_and_plays_a_case_annotated() {
    let run = root().join("results/table1/rl-her-cl-seed0");
    let page = collect(std::slice::from_ref(&run), Some(4)).unwrap();
    let curves = &page.runs[0];
    assert_eq!(
        (curves.label.as_str(), curves.algorithm),
        ("rl-her-cl-seed0", "value")
    );
    let files: Vec<&str> = curves.logs.iter().map(|l| l.file.as_str()).collect();
    assert_eq!(files, ["train.csv", "val.csv"]);
    let lines = std::fs::read_to_string(run.join("train.csv"))
        .unwrap()
        .lines()
        .count();
    assert_eq!(curves.logs[0].rows, lines - 1);
    assert!(matches!(&curves.logs[0].columns[5], Column::Words { name, .. } if name == "outcome"));
    let rec = page.episodes[0].record.as_ref().unwrap();
    assert_eq!(
        (rec["phase"].as_str(), rec["case"].as_u64()),
        (Some("test"), Some(4))
    );
    let ann = &rec["steps"][0]["annotation"];
    assert_eq!(ann["action_values"].as_array().unwrap().len(), 9);
    assert_eq!(ann["attention"].as_array().unwrap().len(), 5);
    // Without a case, the curves alone.
    assert!(collect(&[run], None).unwrap().episodes.is_empty());
}

#[test]
fn a_ppo_run_plays_a_case_with_its_distribution_and_value() {
    let run = root().join("results/ppo/paper-seed0");
    let page = collect(std::slice::from_ref(&run), Some(0)).unwrap();
    assert_eq!(page.runs[0].algorithm, "ppo");
    assert_eq!(page.runs[0].logs[0].file, "updates.csv");
    let steps = page.episodes[0].record.as_ref().unwrap()["steps"]
        .as_array()
        .unwrap()
        .clone();
    for s in &steps {
        let probs: Vec<f64> = s["annotation"]["probs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| p.as_f64().unwrap())
            .collect();
        assert_eq!(probs.len(), 9);
        assert!((probs.iter().sum::<f64>() - 1.0).abs() < 1e-5);
        assert!(s["annotation"]["value"].as_f64().unwrap().is_finite());
    }
    let html = render(&page);
    assert!(html.starts_with("<!doctype html>") && html.contains("window.herdView"));
    assert!(!html.contains("{{DATA}}") && !html.contains("/*{{JS}}*/"));
}

#[test]
fn two_paths_of_the_same_name_are_told_apart_by_their_whole_paths() {
    let orca = root().join(ORCA);
    let a = orca.join("test_0000.json");
    let dir = scratch("same-name");
    let b = dir.join("test_0000.json");
    std::fs::copy(&a, &b).unwrap();
    let page = collect(&[a.clone(), b.clone()], None).unwrap();
    let sources: Vec<&str> = page.episodes.iter().map(|e| e.source.as_str()).collect();
    assert_eq!(sources, [a.display().to_string(), b.display().to_string()]);
    std::fs::remove_dir_all(&dir).unwrap();
}
