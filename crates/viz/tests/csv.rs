//! Reading and writing train.csv / val.csv, and the errors of malformed files.

mod common;

use herd_sim::Outcome;
use herd_viz::{
    TRAIN_HEADER, VAL_HEADER, VizError, load_run, read_train_csv, read_val_csv, write_train_csv,
    write_val_csv,
};

#[test]
fn rows_round_trip_with_the_exact_headers() {
    let dir = common::scratch("csv_round_trip");
    let train = common::train_rows(50, 1);
    let val = common::val_rows(50, 10, 0);
    write_train_csv(&dir.join("train.csv"), &train).unwrap();
    write_val_csv(&dir.join("val.csv"), &val).unwrap();
    let text = std::fs::read_to_string(dir.join("train.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "episode,stage,stage_episode,humans,epsilon,outcome,steps,time,discounted_reward,loss"
    );
    assert_eq!(TRAIN_HEADER.join(","), text.lines().next().unwrap());
    // Episode 0 has no loss: an empty last field.
    assert!(lines.next().unwrap().ends_with(','));
    let vtext = std::fs::read_to_string(dir.join("val.csv")).unwrap();
    assert_eq!(
        vtext.lines().next().unwrap(),
        "episode,stage,stage_episode,success_rate,collision_rate,timeout_rate,nav_time,danger_per_episode,discounted_reward"
    );
    assert_eq!(VAL_HEADER.join(","), vtext.lines().next().unwrap());
    assert_eq!(read_train_csv(&dir.join("train.csv")).unwrap(), train);
    assert_eq!(read_val_csv(&dir.join("val.csv")).unwrap(), val);
    let run = load_run("r", &dir).unwrap();
    assert_eq!(run.train.len(), 50);
    assert_eq!(run.val[0].nav_time, None);
}

#[test]
fn hand_written_files_parse() {
    let dir = common::scratch("csv_hand");
    let path = dir.join("train.csv");
    std::fs::write(
        &path,
        "episode,stage,stage_episode,humans,epsilon,outcome,steps,time,discounted_reward,loss\n\
         0,1,0,1,0.5,ReachGoal,40,10.0,0.35,\n\
         1,1,1,1,0.5,Collision,12,3.0,-0.25,0.02\n\
         2,2,0,5,0.1,Timeout,97,24.25,0,1e-3\n",
    )
    .unwrap();
    let rows = read_train_csv(&path).unwrap();
    assert_eq!(rows.len(), 3);
    assert_eq!(rows[0].loss, None);
    assert_eq!(rows[1].outcome, Outcome::Collision);
    assert_eq!(rows[2].loss, Some(0.001));
    // Header only, and an empty file: no rows.
    std::fs::write(&path, format!("{}\n", TRAIN_HEADER.join(","))).unwrap();
    assert!(read_train_csv(&path).unwrap().is_empty());
    std::fs::write(&path, "").unwrap();
    assert!(read_train_csv(&path).unwrap().is_empty());
    let vpath = dir.join("val.csv");
    std::fs::write(
        &vpath,
        format!("{}\n100,1,100,0.5,0.1,0.4,,0.2,0.1\n", VAL_HEADER.join(",")),
    )
    .unwrap();
    let v = read_val_csv(&vpath).unwrap();
    assert_eq!(v[0].nav_time, None);
    assert_eq!(v[0].episode, 100);
}

fn csv_error(err: VizError) -> (std::path::PathBuf, u64, String) {
    let text = err.to_string();
    match err {
        VizError::Csv {
            path,
            line,
            message,
        } => {
            assert!(text.contains(&path.display().to_string()), "{text}");
            assert!(text.contains(&format!("line {line}")), "{text}");
            (path, line, message)
        }
        other => panic!("expected a CSV error, got {other:?}"),
    }
}

#[test]
fn a_wrong_header_is_an_error_on_line_1() {
    let dir = common::scratch("csv_bad_header");
    let path = dir.join("train.csv");
    std::fs::write(&path, "episode,stage,outcome\n0,1,ReachGoal\n").unwrap();
    let (p, line, msg) = csv_error(read_train_csv(&path).unwrap_err());
    assert_eq!(p, path);
    assert_eq!(line, 1);
    assert!(msg.contains("header"), "{msg}");
    // The val header in train.csv is wrong too.
    std::fs::write(&path, format!("{}\n", VAL_HEADER.join(","))).unwrap();
    assert_eq!(csv_error(read_train_csv(&path).unwrap_err()).1, 1);
}

#[test]
fn a_non_numeric_field_names_the_line_and_column() {
    let dir = common::scratch("csv_bad_field");
    let path = dir.join("train.csv");
    std::fs::write(
        &path,
        format!(
            "{}\n0,1,0,1,0.5,ReachGoal,40,10.0,0.35,\n1,1,1,1,0.5,Collision,12,abc,-0.25,0.02\n",
            TRAIN_HEADER.join(",")
        ),
    )
    .unwrap();
    let (_, line, msg) = csv_error(read_train_csv(&path).unwrap_err());
    assert_eq!(line, 3);
    assert!(msg.contains("time"), "{msg}");
    // An unknown outcome.
    std::fs::write(
        &path,
        format!(
            "{}\n0,1,0,1,0.5,Win,40,10.0,0.35,\n",
            TRAIN_HEADER.join(",")
        ),
    )
    .unwrap();
    let (_, line, msg) = csv_error(read_train_csv(&path).unwrap_err());
    assert_eq!(line, 2);
    assert!(msg.contains("outcome"), "{msg}");
}

#[test]
fn a_wrong_column_count_names_the_line() {
    let dir = common::scratch("csv_bad_count");
    let path = dir.join("val.csv");
    std::fs::write(
        &path,
        format!(
            "{}\n100,1,100,0.5,0.1,0.4,12.0,0.2,0.1\n200,1,200,0.5,0.1\n",
            VAL_HEADER.join(",")
        ),
    )
    .unwrap();
    let (p, line, msg) = csv_error(read_val_csv(&path).unwrap_err());
    assert_eq!(p, path);
    assert_eq!(line, 3);
    assert!(msg.contains("5 fields, expected 9"), "{msg}");
}

#[test]
fn a_missing_train_csv_is_an_io_error_naming_it() {
    let dir = common::scratch("csv_missing");
    let err = load_run("x", &dir).unwrap_err();
    assert!(matches!(err, VizError::Io { .. }), "{err:?}");
    assert!(err.to_string().contains("train.csv"), "{err}");
}

/// The error as anyhow's `{:#}` prints it (`herd`'s one error line): its message, then each
/// `source()`'s, joined by ": ".
fn chain(err: &dyn std::error::Error) -> String {
    let mut text = err.to_string();
    let mut source = err.source();
    while let Some(s) = source {
        text = format!("{text}: {s}");
        source = s.source();
    }
    text
}

#[test]
fn no_such_file_or_directory_is_not_printed_twice() {
    // `herd plot` printed "train.csv: No such file or directory (os error 2): No such file
    // or directory (os error 2)": the I/O error was both in the message and its source.
    let dir = common::scratch("csv_missing_once");
    let err = load_run("x", &dir).unwrap_err();
    let VizError::Io { err: io, .. } = &err else {
        panic!("{err:?}")
    };
    let text = chain(&err);
    assert_eq!(text.matches(&io.to_string()).count(), 1, "{text}");
    assert!(text.contains("train.csv"), "{text}");
}
