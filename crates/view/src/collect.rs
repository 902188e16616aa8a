//! From the paths a user names to a [`Page`]: what each path is, and what of it the page
//! shows.
//!
//! - a file: one episode record;
//! - a folder with a `config.toml`: a run folder; its learning curves, and with a case its
//!   policy played on that test case (annotated: action values and attention, or a PPO
//!   policy's distribution and value);
//! - any other folder: every `*.json` in it, in name order, as episode records (what
//!   `herd simulate --record DIR` and `--failures DIR` write).
//!
//! A record that cannot be read does not stop the page: its entry carries the error, which
//! the page shows where the episode would be.

use std::path::{Path, PathBuf};

use herd_sim::{Action, CrowdEnv, EpisodeRecord, Phase, RobotPolicy, run_episode};

use crate::ViewError;
use crate::logs::RunCurves;
use crate::page::{EpisodeEntry, Page};

/// The page of `paths`; `case`, the test case a run folder's policy plays (none: its curves
/// only).
pub fn collect(paths: &[PathBuf], case: Option<u64>) -> Result<Page, ViewError> {
    let labels = labels(paths);
    let title = labels.join(" · ");
    let mut page = Page::new(format!("herd view: {title}"));
    for (path, label) in paths.iter().zip(labels) {
        if path.is_file() {
            page.episodes.push(record_entry(path, &label));
        } else if path.join("config.toml").is_file() {
            page.runs.push(RunCurves::read(path, label.clone())?);
            if let Some(k) = case {
                page.episodes.push(play_case(path, &label, k)?);
            }
        } else if path.is_dir() {
            let files = records_in(path)?;
            page.episodes
                .extend(files.iter().map(|f| record_entry(f, &label)));
        } else {
            return Err(ViewError::Path {
                path: path.clone(),
                message: "no such file or folder: name an episode record (.json), a folder \
                          of records, or a run folder"
                    .into(),
            });
        }
    }
    Ok(page)
}

/// The name a path goes by on the page: its last component (a file without `.json`).
pub fn label_of(path: &Path) -> String {
    let name = path.file_name().unwrap_or(path.as_os_str());
    let name = name.to_string_lossy();
    name.strip_suffix(".json").unwrap_or(&name).to_string()
}

/// Each path's label, the whole path where two would share a name.
fn labels(paths: &[PathBuf]) -> Vec<String> {
    let short: Vec<String> = paths.iter().map(|p| label_of(p)).collect();
    paths
        .iter()
        .zip(&short)
        .map(|(p, s)| {
            if short.iter().filter(|o| *o == s).count() > 1 {
                p.display().to_string()
            } else {
                s.clone()
            }
        })
        .collect()
}

fn records_in(dir: &Path) -> Result<Vec<PathBuf>, ViewError> {
    let io = |err| ViewError::Io {
        path: dir.to_path_buf(),
        err,
    };
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(io)? {
        let path = entry.map_err(io)?.path();
        if path.is_file() && path.extension().is_some_and(|e| e == "json") {
            files.push(path);
        }
    }
    files.sort();
    if files.is_empty() {
        return Err(ViewError::Path {
            path: dir.to_path_buf(),
            message: "no episode records (*.json) here: write some with `herd simulate \
                      --record DIR` or `--failures DIR`, or name a run folder (with its \
                      config.toml)"
                .into(),
        });
    }
    Ok(files)
}

/// The record at `path` as the page carries it: its JSON as written, or why it is not one.
fn record_entry(path: &Path, source: &str) -> EpisodeEntry {
    let mut entry = EpisodeEntry {
        source: source.to_string(),
        file: path.display().to_string(),
        record: None,
        error: None,
        candidates: Vec::new(),
        turn: false,
    };
    let checked = std::fs::read_to_string(path)
        .map_err(|e| format!("{}: {e}", path.display()))
        .and_then(|text| {
            let rec = EpisodeRecord::parse(&text, path).map_err(|e| e.to_string())?;
            // The text is a record, so it is JSON: the page carries it as written.
            let json = serde_json::from_str(&text).map_err(|e| e.to_string())?;
            Ok((rec, json))
        });
    match checked {
        Ok((rec, json)) => {
            (entry.candidates, entry.turn) = candidates(&rec);
            entry.record = Some(json);
        }
        Err(e) => entry.error = Some(e),
    }
    entry
}

/// The velocities of the record's action set at heading 0, and whether they turn with it.
fn candidates(rec: &EpisodeRecord) -> (Vec<[f64; 2]>, bool) {
    let Some(space) = rec.action_space else {
        return (Vec::new(), false);
    };
    let actions = space.build(rec.env.robot_v_pref);
    let turn = actions.iter().any(|a| !matches!(a, Action::XY { .. }));
    let velocities = actions
        .iter()
        .map(|a| {
            let (vx, vy) = a.velocity(0.0);
            [vx, vy]
        })
        .collect();
    (velocities, turn)
}

/// Test case `case` played by the run folder's policy, annotated.
fn play_case(dir: &Path, source: &str, case: u64) -> Result<EpisodeEntry, ViewError> {
    let run_err = |err| ViewError::Run {
        path: dir.to_path_buf(),
        err,
    };
    let (run, mut policy) = herd_learn::load_policy(dir).map_err(run_err)?;
    policy.set_annotate(true);
    let mut env = CrowdEnv::new(run.env.clone());
    let played = run_episode(
        &mut env,
        &mut policy as &mut dyn RobotPolicy,
        Phase::Test,
        case,
        true,
    );
    let (_, rec) = played.map_err(|e| ViewError::Path {
        path: dir.to_path_buf(),
        message: format!("playing test case {case}: {e}"),
    })?;
    let rec = rec.expect("run_episode records when asked to");
    let (candidates, turn) = candidates(&rec);
    Ok(EpisodeEntry {
        source: source.to_string(),
        file: format!("{} (test case {case})", dir.display()),
        record: Some(serde_json::to_value(&rec).expect("a record is numbers and strings")),
        error: None,
        candidates,
        turn,
    })
}
