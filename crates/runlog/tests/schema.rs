//! The schema's formats against the committed runs' bytes and against hand-worked rows.

use std::path::{Path, PathBuf};

use herd_runlog::{
    IlRow, PpoTimingRow, PpoValRow, Row, TimingRow, TrainRow, UpdateRow, ValRow, ppo, read, value,
    write,
};
use herd_sim::Outcome;

/// The committed run folders (those with a `train.csv`) under `results/`.
fn committed_runs() -> Vec<PathBuf> {
    committed_with("train.csv")
}

/// The committed run folders holding a file named `log` under `results/`.
fn committed_with(log: &str) -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../results");
    let mut runs = Vec::new();
    let mut stack = vec![root];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.file_name().is_some_and(|n| n == log) {
                runs.push(d.clone());
            }
        }
    }
    runs.sort();
    runs
}

/// Reads `dir`'s log of `R` and writes it again: the same bytes.
fn same_bytes<R: Row>(dir: &Path) {
    let path = dir.join(R::LOG.file);
    let text = std::fs::read_to_string(&path).unwrap();
    let rows: Vec<R> = read(&path).unwrap();
    let mut again = format!("{}\n", R::LOG.header);
    for r in &rows {
        again.push_str(&r.line());
        again.push('\n');
    }
    assert_eq!(again, text, "{}", path.display());
}

#[test]
fn the_committed_value_logs_are_the_bytes_the_schema_writes() {
    let runs = committed_runs();
    assert!(runs.len() >= 10, "found only {} committed runs", runs.len());
    for dir in &runs {
        same_bytes::<TrainRow>(dir);
        same_bytes::<ValRow>(dir);
        if dir.join("il.csv").exists() {
            same_bytes::<IlRow>(dir);
        }
        if dir.join("timing.csv").exists() {
            same_bytes::<TimingRow>(dir);
        }
    }
}

#[test]
fn the_committed_ppo_logs_are_the_bytes_the_schema_writes() {
    let runs = committed_with(ppo::UPDATES.file);
    assert!(!runs.is_empty(), "no committed PPO run under results/");
    for dir in &runs {
        same_bytes::<UpdateRow>(dir);
        same_bytes::<PpoValRow>(dir);
        same_bytes::<PpoTimingRow>(dir);
    }
}

#[test]
fn rows_are_written_with_display_and_empty_for_none() {
    let t = TrainRow {
        episode: 3,
        stage: 2,
        stage_episode: 1,
        humans: 5,
        epsilon: 1e-7,
        outcome: Outcome::Timeout,
        steps: 100,
        time: 25.0,
        discounted_reward: -0.1,
        loss: None,
    };
    assert_eq!(t.line(), "3,2,1,5,0.0000001,Timeout,100,25,-0.1,");
    let t = TimingRow {
        episode: 0,
        act_seconds: 0.5,
        train_seconds: 1.0 / 3.0,
    };
    assert_eq!(t.line(), "0,0.500000,0.333333");
    let il = IlRow {
        stage: 1,
        epoch: 4,
        loss: 0.25,
    };
    assert_eq!(il.line(), "1,4,0.25");
    // An f32 is written as an f32 (widened to f64 it would be 0.0003000000142492354).
    let u = UpdateRow {
        update: 1,
        steps: 4096,
        lr: 3e-4,
        episodes: 0,
        mean_return: f64::NAN,
        success_rate: f64::NAN,
        policy_loss: 0.1,
        value_loss: 0.2,
        entropy: 1.5,
        approx_kl: 0.01,
        clip_fraction: 0.0,
        grad_norm: 0.5,
    };
    assert_eq!(u.line(), "1,4096,0.0003,0,NaN,NaN,0.1,0.2,1.5,0.01,0,0.5");
    let t = PpoTimingRow {
        update: 2,
        seconds: 1.25,
        steps_per_s: 1234.56,
    };
    assert_eq!(t.line(), "2,1.250000,1234.6");
}

#[test]
fn every_row_type_round_trips_through_its_log() {
    let dir = std::env::temp_dir().join(format!("herd-runlog-{}", std::process::id()));
    let v = PpoValRow {
        update: 10,
        steps: 20480,
        success_rate: 0.5,
        collision_rate: 0.25,
        timeout_rate: 0.25,
        nav_time: None,
        danger_per_episode: 0.1,
        discounted_reward: 0.3,
    };
    let path = dir.join(ppo::VAL.file);
    write(&path, std::slice::from_ref(&v)).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert_eq!(
        text,
        format!("{}\n10,20480,0.5,0.25,0.25,,0.1,0.3\n", ppo::VAL.header)
    );
    assert_eq!(read::<PpoValRow>(&path).unwrap(), vec![v]);
    // A PPO val.csv is not a value run's: the header says which, and the error names it.
    let err = read::<ValRow>(&path).unwrap_err().to_string();
    assert!(err.contains("val.csv, line 1: header is `update,"), "{err}");
    let u = UpdateRow {
        update: 0,
        steps: 1,
        lr: 1e-3,
        episodes: 2,
        mean_return: f64::NAN,
        success_rate: 1.0,
        policy_loss: -0.5,
        value_loss: 2.0,
        entropy: 0.7,
        approx_kl: 1e-5,
        clip_fraction: 0.125,
        grad_norm: 3.0,
    };
    let path = dir.join(ppo::UPDATES.file);
    write(&path, std::slice::from_ref(&u)).unwrap();
    let back = read::<UpdateRow>(&path).unwrap();
    assert_eq!(back[0].line(), u.line());
    assert!(back[0].mean_return.is_nan());
}

#[test]
fn each_header_is_its_columns_joined() {
    for log in value::ALL.iter().chain(&ppo::ALL) {
        assert_eq!(log.header, log.columns.join(","), "{}", log.file);
    }
    assert_eq!(TrainRow::LOG, value::TRAIN);
    assert_eq!(PpoValRow::LOG.columns[0], "update");
}

#[test]
fn an_io_error_is_not_printed_twice() {
    let missing =
        std::env::temp_dir().join(format!("herd-runlog-missing-{}.csv", std::process::id()));
    let err = herd_runlog::read::<TrainRow>(&missing).unwrap_err();
    // The cause is in the message, so it must not also be the source that `{:#}` appends.
    assert!(std::error::Error::source(&err).is_none());
    let text = err.to_string();
    assert!(
        text.contains("herd-runlog-missing") && text.matches("os error").count() == 1,
        "{text}"
    );
}
