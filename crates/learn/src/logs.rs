//! The run folder's logs (`train.csv`, `val.csv`, `il.csv`, `timing.csv`): appended row by
//! row, synced to disk with every checkpoint, and on resume checked against the checkpoint
//! and cut back to it. TensorBoard's event file (`herd_runlog::tensorboard`) is rewritten
//! from the repaired logs and then appended to with every row (`Logs::episode`, …).
//!
//! What a checkpoint at stage s, stage episode m, with G RL episodes done in all stages,
//! proves about the logs:
//! - `train.csv` and `timing.csv` hold exactly the rows of episodes 0..G: a consecutive
//!   `episode` column, `train.csv`'s stage episodes counting from 0 in each stage and ending
//!   at m − 1 of stage s;
//! - `val.csv` one row per validation of those episodes: stage episodes 0, val_every, 2·val_every,
//!   … below each stage's length, then the stage's end (below m in stage s);
//! - `il.csv` all `il_epochs` epochs, or none (an empty memory), of each stage up to s.
//!
//! Rows at or after the checkpoint's position, and a half-written line among them (a kill
//! while a row was being written), are cut off: the resumed run writes them again. A row
//! missing or malformed before that position cannot be rebuilt from the checkpoint: it is an
//! error naming the file, the line and the fix, never a log that `herd plot` refuses later.

use std::io::Write;
use std::path::Path;

use herd_runlog::tensorboard::Events;
use herd_runlog::{IlRow, Log, Row, RunlogError, TimingRow, TrainRow, ValRow, value};

use crate::checkpoint::CheckpointState;
use crate::config::TrainConfig;
use crate::error::{LearnError, write_atomic};

/// Headers of the run folder's CSV files: the schema's ([`herd_runlog::value`]).
pub const TRAIN_HEADER: &str = herd_runlog::value::TRAIN.header;
pub const VAL_HEADER: &str = herd_runlog::value::VAL.header;
pub const IL_HEADER: &str = herd_runlog::value::IL.header;
pub const TIMING_HEADER: &str = herd_runlog::value::TIMING.header;

/// The four logs, open for appending, and the event file once they are repaired.
pub(crate) struct Logs {
    dir: std::path::PathBuf,
    pub train: std::io::BufWriter<std::fs::File>,
    pub val: std::io::BufWriter<std::fs::File>,
    pub il: std::io::BufWriter<std::fs::File>,
    pub timing: std::io::BufWriter<std::fs::File>,
    /// TensorBoard's events: `None` until the logs are repaired ([`Logs::repaired`]).
    events: Option<Events>,
}

/// A schema error as the learner's (the file named in both).
pub(crate) fn runlog_error(e: RunlogError) -> LearnError {
    match e {
        RunlogError::Io { path, err } => LearnError::io(&path, err),
        RunlogError::Csv {
            path,
            line,
            message,
        } => LearnError::run(&path, format!("line {line}: {message}")),
    }
}

fn open_append(path: &Path, header: &str) -> Result<std::io::BufWriter<std::fs::File>, LearnError> {
    let exists = path.exists();
    let f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| LearnError::io(path, e))?;
    let mut w = std::io::BufWriter::new(f);
    if !exists {
        writeln!(w, "{header}").map_err(|e| LearnError::io(path, e))?;
    }
    Ok(w)
}

impl Logs {
    pub fn open(dir: &Path) -> Result<Logs, LearnError> {
        let open = |log: Log| open_append(&dir.join(log.file), log.header);
        Ok(Logs {
            dir: dir.to_path_buf(),
            train: open(value::TRAIN)?,
            val: open(value::VAL)?,
            il: open(value::IL)?,
            timing: open(value::TIMING)?,
            events: None,
        })
    }

    /// The logs of `dir` once [`repair`]ed, open for appending, with the event file
    /// rewritten from them.
    pub fn repaired(dir: &Path) -> Result<Logs, LearnError> {
        let mut logs = Logs::open(dir)?;
        logs.events = Some(Events::value(dir).map_err(runlog_error)?);
        Ok(logs)
    }

    fn events(&mut self) -> Result<&mut Events, LearnError> {
        let dir = &self.dir;
        self.events
            .as_mut()
            .ok_or_else(|| LearnError::run(dir, "the logs were not repaired before a row"))
    }

    /// One RL episode's rows of `train.csv` and `timing.csv`, and its event.
    pub fn episode(&mut self, train: &TrainRow, timing: &TimingRow) -> Result<(), LearnError> {
        writeln!(self.train, "{}", train.line()).map_err(|e| LearnError::io(&self.dir, e))?;
        writeln!(self.timing, "{}", timing.line()).map_err(|e| LearnError::io(&self.dir, e))?;
        self.events()?
            .episode(train, Some(timing))
            .map_err(runlog_error)
    }

    /// One imitation epoch's row of `il.csv`, and its event.
    pub fn imitation(&mut self, row: &IlRow) -> Result<(), LearnError> {
        writeln!(self.il, "{}", row.line()).map_err(|e| LearnError::io(&self.dir, e))?;
        self.events()?.imitation(row).map_err(runlog_error)
    }

    /// One validation's row of `val.csv` and its event, both flushed.
    pub fn validation(&mut self, row: &ValRow) -> Result<(), LearnError> {
        writeln!(self.val, "{}", row.line())
            .and_then(|_| self.val.flush())
            .map_err(|e| LearnError::io(&self.dir, e))?;
        let events = self.events()?;
        events
            .validation(row)
            .and_then(|_| events.flush())
            .map_err(runlog_error)
    }

    fn all(&mut self) -> [(&str, &mut std::io::BufWriter<std::fs::File>); 4] {
        [
            (value::TRAIN.file, &mut self.train),
            (value::VAL.file, &mut self.val),
            (value::IL.file, &mut self.il),
            (value::TIMING.file, &mut self.timing),
        ]
    }

    pub fn flush(&mut self, dir: &Path) -> Result<(), LearnError> {
        for (name, w) in self.all() {
            w.flush().map_err(|e| LearnError::io(&dir.join(name), e))?;
        }
        match &mut self.events {
            Some(e) => e.flush().map_err(runlog_error),
            None => Ok(()),
        }
    }

    /// Flushes and syncs every log to disk, so that a checkpoint never outlives the rows it
    /// stands for (a power cut keeps both or the older checkpoint).
    pub fn sync(&mut self, dir: &Path) -> Result<(), LearnError> {
        for (name, w) in self.all() {
            w.flush()
                .and_then(|_| w.get_ref().sync_data())
                .map_err(|e| LearnError::io(&dir.join(name), e))?;
        }
        match &mut self.events {
            Some(e) => e.sync().map_err(runlog_error),
            None => Ok(()),
        }
    }
}

/// One log file (the schema's) and the numeric columns that place a row in the schedule.
struct Spec {
    log: Log,
    keys: &'static [(usize, &'static str)],
}

const TRAIN: Spec = Spec {
    log: value::TRAIN,
    keys: &[(0, "episode"), (1, "stage"), (2, "stage_episode")],
};
const VAL: Spec = Spec {
    log: value::VAL,
    keys: &[(0, "episode"), (1, "stage"), (2, "stage_episode")],
};
const IL: Spec = Spec {
    log: value::IL,
    keys: &[(0, "stage"), (1, "epoch")],
};
const TIMING: Spec = Spec {
    log: value::TIMING,
    keys: &[(0, "episode")],
};

/// The rows of a log before a checkpoint, read in order up to the first row at or after it
/// (or the first malformed line, which ends what the log can prove).
struct Scan {
    /// The key columns of each kept row (row k is on line k + 2).
    rows: Vec<Vec<u64>>,
    /// The file's text up to the end of the last kept row (header included).
    kept: String,
    /// The malformed line that ended the scan, with what is wrong with it.
    bad: Option<(usize, String)>,
}

/// What is wrong with a line of `spec`'s log, or its key columns.
fn parse_row(spec: &Spec, line: &str) -> Result<Vec<u64>, String> {
    let Some(body) = line.strip_suffix('\n') else {
        return Err(format!("`{line}` is half-written (no end of line)"));
    };
    let fields: Vec<&str> = body.split(',').collect();
    let columns = spec.log.columns.len();
    if fields.len() != columns {
        return Err(format!(
            "`{body}` has {} columns, not the header's {columns}",
            fields.len()
        ));
    }
    spec.keys
        .iter()
        .map(|&(i, name)| {
            fields[i]
                .parse()
                .map_err(|_| format!("column `{name}` of `{body}` is not a whole number"))
        })
        .collect()
}

fn scan(dir: &Path, spec: &Spec, after: impl Fn(&[u64]) -> bool) -> Result<Scan, LearnError> {
    let path = dir.join(spec.log.file);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
        Err(e) => return Err(LearnError::io(&path, e)),
    };
    let mut lines = text.split_inclusive('\n');
    let mut kept = format!("{}\n", spec.log.header);
    let mut scan = Scan {
        rows: Vec::new(),
        kept: String::new(),
        bad: None,
    };
    match lines.next() {
        None => {}
        Some(h) if h == kept => {}
        // A header cut short: the run was killed as it started, before any row.
        Some(h) if !h.ends_with('\n') && spec.log.header.starts_with(h) => {}
        Some(h) => {
            return Err(LearnError::run(
                &path,
                format!(
                    "line 1: unexpected header `{}` (expected `{}`): not a herd run log; \
                     restore the file or train into a new --out folder",
                    h.trim_end(),
                    spec.log.header
                ),
            ));
        }
    }
    for (i, line) in lines.enumerate() {
        match parse_row(spec, line) {
            Ok(keys) if after(&keys) => break,
            Ok(keys) => {
                scan.rows.push(keys);
                kept.push_str(line);
            }
            Err(m) => {
                scan.bad = Some((i + 2, m));
                break;
            }
        }
    }
    scan.kept = kept;
    Ok(scan)
}

/// The error of a log whose rows before the checkpoint are not what it proves.
fn refuse(dir: &Path, spec: &Spec, at: &CheckpointState, line: usize, problem: &str) -> LearnError {
    LearnError::run(
        &dir.join(spec.log.file),
        format!(
            "line {line}: {problem}, but the checkpoint (stage {}, episode {}; {} RL episodes \
             done) proves every row before it; this log cannot be repaired from the \
             checkpoint. Restore the file from a backup, or train into a new --out folder (or \
             delete {} and resume to start the run over)",
            at.stage + 1,
            at.stage_episode,
            at.global_episode,
            dir.join("checkpoint").display()
        ),
    )
}

/// The first row of `scan` that differs from `expected` (or where the log ends short), as an
/// error; `show` describes an expected row.
fn compare(
    dir: &Path,
    spec: &Spec,
    at: &CheckpointState,
    scan: &Scan,
    expected: &[Vec<u64>],
    show: impl Fn(&[u64]) -> String,
) -> Result<(), LearnError> {
    for (k, want) in expected.iter().enumerate() {
        let line = k + 2;
        match scan.rows.get(k) {
            Some(got) if got == want => {}
            Some(got) => {
                let problem = format!("the row of {} where {} belongs", show(got), show(want));
                return Err(refuse(dir, spec, at, line, &problem));
            }
            None => {
                let problem = match &scan.bad {
                    Some((_, m)) => format!("{m} where the row of {} belongs", show(want)),
                    None => format!("the row of {} is missing", show(want)),
                };
                return Err(refuse(dir, spec, at, line, &problem));
            }
        }
    }
    if let Some(extra) = scan.rows.get(expected.len()) {
        let problem = format!("an extra row of {} before the checkpoint", show(extra));
        return Err(refuse(dir, spec, at, expected.len() + 2, &problem));
    }
    Ok(())
}

/// Checks every log against the checkpoint at `at` and cuts each back to it (`None`: a fresh
/// start, no rows survive). Rows after the checkpoint, a half-written line among them
/// included, are dropped; anything else that differs from what the checkpoint proves is an
/// error naming the file and the line.
pub(crate) fn repair(
    dir: &Path,
    at: Option<&CheckpointState>,
    t: &TrainConfig,
) -> Result<(), LearnError> {
    // Logs number stages from 1, checkpoints from 0; IL (phase 0) comes before RL (phase 1).
    let after = |stage: u64, phase: u64, ep: u64| match at {
        None => true,
        Some(c) => (stage, phase, ep) >= (c.stage as u64 + 1, 1, c.stage_episode),
    };
    let global = at.map_or(0, |c| c.global_episode);
    let train = scan(dir, &TRAIN, |k| after(k[1], 1, k[2]))?;
    let val = scan(dir, &VAL, |k| after(k[1], 1, k[2]))?;
    let il = scan(dir, &IL, |k| after(k[0], 0, k[1]))?;
    let timing = scan(dir, &TIMING, |k| k[0] >= global)?;
    if let Some(c) = at {
        let expected = expected_train(&train, c, t)
            .map_err(|(line, problem)| refuse(dir, &TRAIN, c, line, &problem))?;
        compare(dir, &TRAIN, c, &train, &expected, |r| {
            format!("episode {} (stage {}, episode {})", r[0], r[1], r[2])
        })?;
        if expected.len() as u64 != global {
            let problem = format!("the log ends after {} RL episodes", expected.len());
            return Err(refuse(dir, &TRAIN, c, expected.len() + 2, &problem));
        }
        let expected = expected_val(&train.rows, c, t);
        compare(dir, &VAL, c, &val, &expected, |r| {
            format!("the validation at stage {}, episode {}", r[1], r[2])
        })?;
        let expected = expected_il(&il, c, t);
        compare(dir, &IL, c, &il, &expected, |r| {
            format!("stage {}, epoch {}", r[0], r[1])
        })?;
        let expected: Vec<Vec<u64>> = (0..global).map(|e| vec![e]).collect();
        compare(dir, &TIMING, c, &timing, &expected, |r| {
            format!("episode {}", r[0])
        })?;
    }
    for (spec, s) in [(&TRAIN, train), (&VAL, val), (&IL, il), (&TIMING, timing)] {
        let path = dir.join(spec.log.file);
        if path.exists() {
            write_atomic(&path, s.kept.as_bytes())?;
        }
    }
    Ok(())
}

/// The rows of `train.csv` a checkpoint proves: episodes 0..G, each stage's stage episodes
/// counting from 0 (a stage may have ended early at its success gate), the last one m − 1 of
/// the checkpoint's stage. Built from the log's own stage boundaries, which are checked.
fn expected_train(
    scan: &Scan,
    c: &CheckpointState,
    t: &TrainConfig,
) -> Result<Vec<Vec<u64>>, (usize, String)> {
    let stage = c.stage as u64 + 1;
    // RL episodes of each finished stage, as the log has them.
    let mut lengths = vec![0u64; c.stage + 1];
    for (k, r) in scan.rows.iter().enumerate() {
        if r[1] == 0 || r[1] > stage {
            return Err((k + 2, format!("stage {} is not a stage of this run", r[1])));
        }
        lengths[r[1] as usize - 1] += 1;
    }
    lengths[c.stage] = c.stage_episode;
    let mut expected = Vec::new();
    for (s, &n) in lengths.iter().enumerate() {
        for e in 0..n.min(t.episodes) {
            expected.push(vec![expected.len() as u64, s as u64 + 1, e]);
        }
    }
    Ok(expected)
}

/// The rows of `val.csv` a checkpoint proves, from the (checked) rows of `train.csv`.
fn expected_val(train: &[Vec<u64>], c: &CheckpointState, t: &TrainConfig) -> Vec<Vec<u64>> {
    let mut expected = Vec::new();
    let mut offset = 0;
    for s in 0..=c.stage {
        let n = train.iter().filter(|r| r[1] == s as u64 + 1).count() as u64;
        let finished = s < c.stage;
        let below = if finished { n } else { c.stage_episode };
        let every = t.val_every.max(1);
        for e in (0..below).step_by(every as usize) {
            expected.push(vec![offset + e, s as u64 + 1, e]);
        }
        if finished {
            expected.push(vec![offset + n, s as u64 + 1, n]);
        }
        offset += n;
    }
    expected
}

/// The rows of `il.csv` a checkpoint proves: per stage up to its own, epochs 0..il_epochs,
/// or none when the stage's memory was empty (as the log has it).
fn expected_il(scan: &Scan, c: &CheckpointState, t: &TrainConfig) -> Vec<Vec<u64>> {
    let mut expected = Vec::new();
    for s in 1..=c.stage as u64 + 1 {
        if t.il_epochs > 0 && scan.rows.iter().any(|r| r[0] == s) {
            expected.extend((0..t.il_epochs).map(|e| vec![s, e]));
        }
    }
    expected
}

#[cfg(test)]
mod tests {
    use super::{IL, Spec, TIMING, TRAIN, VAL};

    #[test]
    fn the_repair_keys_name_the_schema_columns_at_their_index() {
        let specs: [&Spec; 4] = [&TRAIN, &VAL, &IL, &TIMING];
        for spec in specs {
            for &(i, name) in spec.keys {
                assert_eq!(spec.log.columns[i], name, "{}", spec.log.file);
            }
        }
    }
}
