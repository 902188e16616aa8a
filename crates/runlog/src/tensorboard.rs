//! TensorBoard's view of a run folder's logs: `events.out.tfevents.herd` ([`FILE`]), an
//! event file that `tensorboard --logdir runs/` reads, with one scalar per numeric column of
//! each log, so a column is named once (here by the schema's [`crate::Log::columns`]).
//!
//! **The scalars** (tag `prefix/column`; x axis, the event's step, as the CSV has it):
//! - value runs: `train/…` per row of `train.csv` at its `episode` (`stage`, `humans`,
//!   `epsilon`, `steps`, `time`, `discounted_reward`, `loss` when the episode trained, and
//!   the outcome as three 0/1 scalars `train/success`, `train/collision`,
//!   `train/timeout`), with `time/act_seconds` and `time/train_seconds` of `timing.csv` in
//!   the same event; `val/…` per row of `val.csv` at its `episode` (`stage`, the rates,
//!   `nav_time` when some episode succeeded, `danger_per_episode`, `discounted_reward`);
//!   `il/stage` and `il/loss` per row of `il.csv` at the row's index in the file (the
//!   imitation epochs of all stages counted from 0);
//! - PPO runs: `ppo/…` per row of `updates.csv` at its `update` (every column but
//!   `update`; `mean_return` and `success_rate` are NaN where no episode ended, as in the
//!   CSV), with `time/seconds` and `time/steps_per_s` of `timing.csv`; `val/…` per row of
//!   `val.csv` at its `update` (`steps`, the rates, `nav_time`, `danger_per_episode`,
//!   `discounted_reward`).
//!
//! Every value is the CSV's number as an f32 (TensorBoard's `simple_value`): the wall
//! clock's columns as rounded in the file (6 digits; steps per second 1).
//!
//! **The file is derived from the CSVs.** On every (re)start, once the learner has cut its
//! logs back to the checkpoint, the file is rewritten atomically from them
//! ([`Events::value`], [`Events::ppo`]); then the learner appends an event with every row
//! it writes ([`Events::episode`], …) and flushes and syncs it when it flushes and syncs the
//! CSVs. So after a resume, even one after a SIGKILL that left half an event, each step is
//! in the file once and the file holds what the CSVs hold; and the events of a rebuild are
//! the bytes the live appends wrote (the same order: a validation before the episode or
//! update of its step, a stage's imitation epochs before its episodes).
//!
//! **wall_time** (s since the Unix epoch) is the start of the run plus the run's seconds of
//! work up to the row, summed from `timing.csv` (value: acting and training of the episodes
//! up to and including the row's; PPO: the updates' seconds; a validation's is that of the
//! episodes or updates before it). TensorBoard's *relative* axis is thus the learner's own
//! time, without validations or pauses between sittings, the same on a rebuild. The start is
//! the first event's wall_time in the file being rewritten, or the clock when there is none,
//! so a resume keeps it. Only the wall_time depends on the clock; with the same CSVs and the
//! same start the file has the same bytes.
//!
//! **The format**: TFRecord framing (the length as u64 LE, the masked CRC32C of those 8
//! bytes, the data, the masked CRC32C of the data) around `tensorflow.Event` protobufs
//! written by hand: `wall_time` (double, field 1), `step` (int64, field 2), `file_version`
//! (`"brain.Event:2"`, field 3, in the first event only, at step 0) and `summary` (field 5:
//! `Summary { repeated Value value = 1 }`, `Value { string tag = 1; float simple_value = 2
//! }`). [`read`] reads such a file back.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::{
    IlRow, Log, PpoTimingRow, PpoValRow, RunlogError, TimingRow, TrainRow, UpdateRow, ValRow,
};
use herd_sim::Outcome;

/// The event file's name in the run folder (fixed, so a rerun writes the same file).
pub const FILE: &str = "events.out.tfevents.herd";

/// The `file_version` of the first event.
pub const FILE_VERSION: &str = "brain.Event:2";

/// A log row's scalars: its tags' prefix and `(name, value)` pairs, each name a column of
/// the row's log (or, for `train.csv`'s outcome, `success`, `collision`, `timeout`).
pub trait Scalars {
    /// The log whose columns name the scalars.
    const LOG: Log;
    /// The tags' prefix (`train`, `val`, `il`, `time`, `ppo`).
    const PREFIX: &'static str;
    /// The row's scalars, absent values (an empty cell) left out.
    fn scalars(&self) -> Vec<(&'static str, f32)>;
}

impl Scalars for TrainRow {
    const LOG: Log = crate::value::TRAIN;
    const PREFIX: &'static str = "train";
    fn scalars(&self) -> Vec<(&'static str, f32)> {
        let is = |o: Outcome| f32::from(u8::from(self.outcome == o));
        let mut v = vec![
            ("stage", self.stage as f32),
            ("humans", self.humans as f32),
            ("epsilon", self.epsilon as f32),
            ("success", is(Outcome::ReachGoal)),
            ("collision", is(Outcome::Collision)),
            ("timeout", is(Outcome::Timeout)),
            ("steps", self.steps as f32),
            ("time", self.time as f32),
            ("discounted_reward", self.discounted_reward as f32),
        ];
        v.extend(self.loss.map(|l| ("loss", l as f32)));
        v
    }
}

/// The six metric scalars both validation logs end with.
macro_rules! val_scalars {
    ($r:expr, $($key:ident),*) => {{
        let mut v = vec![
            $((stringify!($key), $r.$key as f32),)*
            ("success_rate", $r.success_rate as f32),
            ("collision_rate", $r.collision_rate as f32),
            ("timeout_rate", $r.timeout_rate as f32),
        ];
        v.extend($r.nav_time.map(|t| ("nav_time", t as f32)));
        v.push(("danger_per_episode", $r.danger_per_episode as f32));
        v.push(("discounted_reward", $r.discounted_reward as f32));
        v
    }};
}

impl Scalars for ValRow {
    const LOG: Log = crate::value::VAL;
    const PREFIX: &'static str = "val";
    fn scalars(&self) -> Vec<(&'static str, f32)> {
        val_scalars!(self, stage)
    }
}

impl Scalars for IlRow {
    const LOG: Log = crate::value::IL;
    const PREFIX: &'static str = "il";
    fn scalars(&self) -> Vec<(&'static str, f32)> {
        vec![("stage", self.stage as f32), ("loss", self.loss as f32)]
    }
}

/// `x` as the CSV holds it when written with `digits` fixed digits (the wall clock's
/// columns, [`TimingRow`] and [`PpoTimingRow`]): so an event appended with a row has the
/// number a rebuild reads back from the file.
fn as_logged(x: f64, digits: usize) -> f64 {
    format!("{x:.digits$}").parse().unwrap_or(x)
}

impl TimingRow {
    /// `act_seconds` and `train_seconds` as `timing.csv` holds them (6 digits).
    fn logged(&self) -> (f64, f64) {
        (
            as_logged(self.act_seconds, 6),
            as_logged(self.train_seconds, 6),
        )
    }
}

impl Scalars for TimingRow {
    const LOG: Log = crate::value::TIMING;
    const PREFIX: &'static str = "time";
    fn scalars(&self) -> Vec<(&'static str, f32)> {
        let (act, train) = self.logged();
        vec![("act_seconds", act as f32), ("train_seconds", train as f32)]
    }
}

impl Scalars for UpdateRow {
    const LOG: Log = crate::ppo::UPDATES;
    const PREFIX: &'static str = "ppo";
    fn scalars(&self) -> Vec<(&'static str, f32)> {
        vec![
            ("steps", self.steps as f32),
            ("lr", self.lr),
            ("episodes", self.episodes as f32),
            ("mean_return", self.mean_return as f32),
            ("success_rate", self.success_rate as f32),
            ("policy_loss", self.policy_loss),
            ("value_loss", self.value_loss),
            ("entropy", self.entropy),
            ("approx_kl", self.approx_kl),
            ("clip_fraction", self.clip_fraction),
            ("grad_norm", self.grad_norm),
        ]
    }
}

impl Scalars for PpoValRow {
    const LOG: Log = crate::ppo::VAL;
    const PREFIX: &'static str = "val";
    fn scalars(&self) -> Vec<(&'static str, f32)> {
        val_scalars!(self, steps)
    }
}

impl Scalars for PpoTimingRow {
    const LOG: Log = crate::ppo::TIMING;
    const PREFIX: &'static str = "time";
    fn scalars(&self) -> Vec<(&'static str, f32)> {
        vec![
            ("seconds", as_logged(self.seconds, 6) as f32),
            ("steps_per_s", as_logged(self.steps_per_s, 1) as f32),
        ]
    }
}

/// A row's scalars as `(tag, value)`.
fn tagged<R: Scalars>(row: &R) -> impl Iterator<Item = (String, f32)> {
    let scalars = row.scalars();
    scalars
        .into_iter()
        .map(|(name, v)| (format!("{}/{name}", R::PREFIX), v))
}

/// A run folder's event file, open for appending. The learner calls the method of each
/// row it logs, after writing the row to its CSV.
pub struct Events {
    path: PathBuf,
    out: std::io::BufWriter<std::fs::File>,
    /// The run's start (s since the Unix epoch): the wall_time of the first event.
    start: f64,
    /// The run's seconds of work so far (the sum of `timing.csv`'s rows written).
    elapsed: f64,
    /// Rows of `il.csv` written (the step of the next imitation epoch).
    il_rows: i64,
}

impl Events {
    /// Rewrites `dir`'s event file from the value run logs there (`train.csv`, `val.csv`,
    /// `il.csv`, `timing.csv`; a missing one has no rows) and opens it for appending.
    pub fn value(dir: &Path) -> Result<Events, RunlogError> {
        let train: Vec<TrainRow> = rows(dir)?;
        let timing: BTreeMap<u64, TimingRow> = rows(dir)?
            .into_iter()
            .map(|t: TimingRow| (t.episode, t))
            .collect();
        // (stage, phase, index, kind): imitation (phase 0) before RL, and at one stage
        // episode the validation (kind 0) before the episode (kind 1), as they are logged.
        enum Item {
            Il(IlRow),
            Val(ValRow),
            Train(TrainRow),
        }
        let mut items: Vec<((u32, u8, u64, u8), Item)> = Vec::new();
        for r in rows::<IlRow>(dir)? {
            items.push(((r.stage, 0, r.epoch, 0), Item::Il(r)));
        }
        for r in rows::<ValRow>(dir)? {
            items.push(((r.stage, 1, r.stage_episode, 0), Item::Val(r)));
        }
        for r in train {
            items.push(((r.stage, 1, r.stage_episode, 1), Item::Train(r)));
        }
        items.sort_by_key(|(k, _)| *k);
        let mut events = Events::rewrite(dir)?;
        for (_, item) in items {
            match item {
                Item::Il(r) => events.imitation(&r)?,
                Item::Val(r) => events.validation(&r)?,
                Item::Train(r) => {
                    let t = timing.get(&r.episode);
                    events.episode(&r, t)?
                }
            }
        }
        events.flush()?;
        Ok(events)
    }

    /// Rewrites `dir`'s event file from the PPO run logs there (`updates.csv`, `val.csv`,
    /// `timing.csv`) and opens it for appending.
    pub fn ppo(dir: &Path) -> Result<Events, RunlogError> {
        let timing: BTreeMap<u64, PpoTimingRow> = rows(dir)?
            .into_iter()
            .map(|t: PpoTimingRow| (t.update, t))
            .collect();
        // At one update the validation (0) before the update (1), as they are logged.
        enum Item {
            Val(PpoValRow),
            Update(UpdateRow),
        }
        let mut items: Vec<((u64, u8), Item)> = Vec::new();
        for r in rows::<PpoValRow>(dir)? {
            items.push(((r.update, 0), Item::Val(r)));
        }
        for r in rows::<UpdateRow>(dir)? {
            items.push(((r.update, 1), Item::Update(r)));
        }
        items.sort_by_key(|(k, _)| *k);
        let mut events = Events::rewrite(dir)?;
        for (_, item) in items {
            match item {
                Item::Val(v) => events.ppo_validation(&v)?,
                Item::Update(u) => {
                    let t = timing.get(&u.update);
                    events.update(&u, t)?
                }
            }
        }
        events.flush()?;
        Ok(events)
    }

    /// A new event file in `dir` holding only the first event (the file version), put in
    /// place of the old one atomically and opened for appending; the start is the old
    /// file's, or now.
    fn rewrite(dir: &Path) -> Result<Events, RunlogError> {
        let path = dir.join(FILE);
        let start = read(&path)
            .ok()
            .and_then(|e| e.first().map(|e| e.wall_time))
            .filter(|t| t.is_finite() && *t > 0.0)
            .unwrap_or_else(now);
        let io = |p: &Path| {
            let p = p.to_path_buf();
            move |err| RunlogError::Io { path: p, err }
        };
        // Not named `*tfevents*`, so that TensorBoard never reads a leftover one.
        let tmp = dir.join(".events.herd.tmp");
        let first = Event {
            wall_time: start,
            step: 0,
            file_version: Some(FILE_VERSION.to_string()),
            values: Vec::new(),
        };
        let mut f = std::fs::File::create(&tmp).map_err(io(&tmp))?;
        f.write_all(&record(&first.encode()))
            .and_then(|_| f.sync_all())
            .map_err(io(&tmp))?;
        drop(f);
        std::fs::rename(&tmp, &path).map_err(io(&path))?;
        let f = std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(io(&path))?;
        Ok(Events {
            path,
            out: std::io::BufWriter::new(f),
            start,
            elapsed: 0.0,
            il_rows: 0,
        })
    }

    /// The event of one value-run RL episode: its `train.csv` row and its `timing.csv` row
    /// (`None`: a log without it; the run's time then stands still).
    pub fn episode(&mut self, r: &TrainRow, t: Option<&TimingRow>) -> Result<(), RunlogError> {
        let mut values: Vec<_> = tagged(r).collect();
        if let Some(t) = t {
            let (act, train) = t.logged();
            self.elapsed += act + train;
            values.extend(tagged(t));
        }
        self.write(r.episode as i64, values)
    }

    /// The event of one value-run validation (a row of `val.csv`).
    pub fn validation(&mut self, r: &ValRow) -> Result<(), RunlogError> {
        self.write(r.episode as i64, tagged(r).collect())
    }

    /// The event of one imitation epoch (a row of `il.csv`), at the row's index in the file.
    pub fn imitation(&mut self, r: &IlRow) -> Result<(), RunlogError> {
        self.il_rows += 1;
        self.write(self.il_rows - 1, tagged(r).collect())
    }

    /// The event of one PPO update: its `updates.csv` and `timing.csv` rows.
    pub fn update(&mut self, r: &UpdateRow, t: Option<&PpoTimingRow>) -> Result<(), RunlogError> {
        let mut values: Vec<_> = tagged(r).collect();
        if let Some(t) = t {
            self.elapsed += as_logged(t.seconds, 6);
            values.extend(tagged(t));
        }
        self.write(r.update as i64, values)
    }

    /// The event of one PPO validation (a row of its `val.csv`).
    pub fn ppo_validation(&mut self, r: &PpoValRow) -> Result<(), RunlogError> {
        self.write(r.update as i64, tagged(r).collect())
    }

    fn write(&mut self, step: i64, values: Vec<(String, f32)>) -> Result<(), RunlogError> {
        let e = Event {
            wall_time: self.start + self.elapsed,
            step,
            file_version: None,
            values,
        };
        let bytes = record(&e.encode());
        self.out.write_all(&bytes).map_err(|s| self.io(s))
    }

    /// Writes the buffered events to the file.
    pub fn flush(&mut self) -> Result<(), RunlogError> {
        self.out.flush().map_err(|s| self.io(s))
    }

    /// Writes the buffered events and syncs the file to disk (with a checkpoint).
    pub fn sync(&mut self) -> Result<(), RunlogError> {
        self.out
            .flush()
            .and_then(|_| self.out.get_ref().sync_data())
            .map_err(|s| self.io(s))
    }

    fn io(&self, err: std::io::Error) -> RunlogError {
        RunlogError::Io {
            path: self.path.clone(),
            err,
        }
    }
}

/// The rows of `R`'s log in `dir`; none when the file is missing.
fn rows<R: crate::Row>(dir: &Path) -> Result<Vec<R>, RunlogError> {
    let path = dir.join(R::LOG.file);
    if !path.exists() {
        return Ok(Vec::new());
    }
    crate::read(&path)
}

fn now() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// One `tensorflow.Event` with scalar values (the fields herd writes).
#[derive(Clone, Debug, PartialEq)]
pub struct Event {
    /// Seconds since the Unix epoch.
    pub wall_time: f64,
    /// The x axis: the row's episode or update.
    pub step: i64,
    /// `"brain.Event:2"` in the first event of a file, else absent.
    pub file_version: Option<String>,
    /// `(tag, simple_value)` of the event's summary, in order.
    pub values: Vec<(String, f32)>,
}

impl Event {
    /// The event's protobuf bytes (as protobuf writes them: a field at its default, 0 or
    /// absent, left out).
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::new();
        if self.wall_time.to_bits() != 0 {
            out.push(0x09); // field 1, 64-bit
            out.extend_from_slice(&self.wall_time.to_le_bytes());
        }
        if self.step != 0 {
            out.push(0x10); // field 2, varint
            varint(&mut out, self.step as u64);
        }
        if let Some(v) = &self.file_version {
            bytes_field(&mut out, 0x1a, v.as_bytes()); // field 3
        }
        if !self.values.is_empty() {
            let mut summary = Vec::new();
            for (tag, v) in &self.values {
                let mut value = Vec::new();
                bytes_field(&mut value, 0x0a, tag.as_bytes()); // Value.tag, field 1
                value.push(0x15); // Value.simple_value, field 2, 32-bit
                value.extend_from_slice(&v.to_le_bytes());
                bytes_field(&mut summary, 0x0a, &value); // Summary.value, field 1
            }
            bytes_field(&mut out, 0x2a, &summary); // field 5
        }
        out
    }

    /// The event of protobuf `bytes`: the fields above (others skipped), or what is wrong.
    pub fn decode(bytes: &[u8]) -> Result<Event, String> {
        let mut e = Event {
            wall_time: 0.0,
            step: 0,
            file_version: None,
            values: Vec::new(),
        };
        for (field, v) in fields(bytes)? {
            match (field, v) {
                (1, Wire::Fixed64(x)) => e.wall_time = f64::from_bits(x),
                (2, Wire::Varint(x)) => e.step = x as i64,
                (3, Wire::Bytes(b)) => e.file_version = Some(utf8(b)?),
                (5, Wire::Bytes(b)) => {
                    for (f, v) in fields(b)? {
                        if let (1, Wire::Bytes(value)) = (f, v) {
                            e.values.push(decode_value(value)?);
                        }
                    }
                }
                _ => {}
            }
        }
        Ok(e)
    }
}

fn decode_value(bytes: &[u8]) -> Result<(String, f32), String> {
    let (mut tag, mut value) = (String::new(), 0.0);
    for (f, v) in fields(bytes)? {
        match (f, v) {
            (1, Wire::Bytes(b)) => tag = utf8(b)?,
            (2, Wire::Fixed32(x)) => value = f32::from_bits(x),
            _ => {}
        }
    }
    Ok((tag, value))
}

fn utf8(b: &[u8]) -> Result<String, String> {
    String::from_utf8(b.to_vec()).map_err(|_| "a string that is not UTF-8".to_string())
}

fn varint(out: &mut Vec<u8>, mut x: u64) {
    while x >= 0x80 {
        out.push((x as u8) | 0x80);
        x >>= 7;
    }
    out.push(x as u8);
}

fn bytes_field(out: &mut Vec<u8>, key: u8, bytes: &[u8]) {
    out.push(key);
    varint(out, bytes.len() as u64);
    out.extend_from_slice(bytes);
}

/// A protobuf field's value by wire type.
enum Wire<'a> {
    Varint(u64),
    Fixed64(u64),
    Bytes(&'a [u8]),
    Fixed32(u32),
}

/// The `(field number, value)` pairs of a protobuf message.
fn fields(mut b: &[u8]) -> Result<Vec<(u64, Wire<'_>)>, String> {
    fn read_varint(b: &mut &[u8]) -> Result<u64, String> {
        let mut x = 0u64;
        for shift in (0..64).step_by(7) {
            let (&byte, rest) = b.split_first().ok_or("a varint cut short")?;
            *b = rest;
            x |= u64::from(byte & 0x7f) << shift;
            if byte < 0x80 {
                return Ok(x);
            }
        }
        Err("a varint longer than 10 bytes".to_string())
    }
    fn take<'a>(b: &mut &'a [u8], n: usize) -> Result<&'a [u8], String> {
        if b.len() < n {
            return Err("a field cut short".to_string());
        }
        let (head, rest) = b.split_at(n);
        *b = rest;
        Ok(head)
    }
    let mut out = Vec::new();
    while !b.is_empty() {
        let key = read_varint(&mut b)?;
        let v = match key & 7 {
            0 => Wire::Varint(read_varint(&mut b)?),
            1 => Wire::Fixed64(u64::from_le_bytes(take(&mut b, 8)?.try_into().unwrap())),
            2 => {
                let n = read_varint(&mut b)? as usize;
                Wire::Bytes(take(&mut b, n)?)
            }
            5 => Wire::Fixed32(u32::from_le_bytes(take(&mut b, 4)?.try_into().unwrap())),
            t => return Err(format!("wire type {t} (not written by herd)")),
        };
        out.push((key >> 3, v));
    }
    Ok(out)
}

/// The CRC32C (Castagnoli, reflected polynomial 0x82F63B78) table, one entry per byte.
const CRC_TABLE: [u32; 256] = {
    let mut table = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 {
                (c >> 1) ^ 0x82F6_3B78
            } else {
                c >> 1
            };
            k += 1;
        }
        table[i] = c;
        i += 1;
    }
    table
};

/// The CRC32C of `bytes` (as iSCSI and TFRecord use it).
pub fn crc32c(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c = CRC_TABLE[((c ^ u32::from(b)) & 0xff) as usize] ^ (c >> 8);
    }
    !c
}

/// TFRecord's masked CRC: the CRC32C rotated right by 15 bits plus 0xa282ead8.
pub fn masked_crc(bytes: &[u8]) -> u32 {
    let c = crc32c(bytes);
    c.rotate_right(15).wrapping_add(0xa282_ead8)
}

/// `data` framed as one TFRecord.
pub fn record(data: &[u8]) -> Vec<u8> {
    let len = (data.len() as u64).to_le_bytes();
    let mut out = Vec::with_capacity(data.len() + 16);
    out.extend_from_slice(&len);
    out.extend_from_slice(&masked_crc(&len).to_le_bytes());
    out.extend_from_slice(data);
    out.extend_from_slice(&masked_crc(data).to_le_bytes());
    out
}

/// The records of TFRecord `bytes`, each CRC checked; a last record cut short (a kill
/// while it was written) ends them.
pub fn records(mut bytes: &[u8]) -> Result<Vec<&[u8]>, String> {
    let mut out = Vec::new();
    while bytes.len() >= 12 {
        let (len, rest) = bytes.split_at(8);
        let crc = u32::from_le_bytes(rest[..4].try_into().unwrap());
        if crc != masked_crc(len) {
            return Err(format!(
                "record {}: the length's CRC does not match",
                out.len()
            ));
        }
        let n = u64::from_le_bytes(len.try_into().unwrap()) as usize;
        let rest = &rest[4..];
        if rest.len() < n.saturating_add(4) {
            break;
        }
        let (data, rest) = rest.split_at(n);
        let crc = u32::from_le_bytes(rest[..4].try_into().unwrap());
        if crc != masked_crc(data) {
            return Err(format!(
                "record {}: the data's CRC does not match",
                out.len()
            ));
        }
        out.push(data);
        bytes = &rest[4..];
    }
    Ok(out)
}

/// The events of the event file at `path` (a last record cut short left out); a record
/// that is not one (a CRC that does not match, a malformed protobuf) is an error of kind
/// `InvalidData` naming the record.
pub fn read(path: &Path) -> Result<Vec<Event>, RunlogError> {
    let io = |err| RunlogError::Io {
        path: path.to_path_buf(),
        err,
    };
    let bad = |m: String| io(std::io::Error::new(std::io::ErrorKind::InvalidData, m));
    let bytes = std::fs::read(path).map_err(io)?;
    let records = records(&bytes).map_err(bad)?;
    records
        .iter()
        .enumerate()
        .map(|(k, r)| Event::decode(r).map_err(|m| bad(format!("record {k}: {m}"))))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bytes from hex.
    fn hex(s: &str) -> Vec<u8> {
        (0..s.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
            .collect()
    }

    #[test]
    fn crc32c_gives_the_castagnoli_check_values() {
        // The check value of CRC-32C, and iSCSI's (RFC 3720) vectors of 32 bytes.
        assert_eq!(crc32c(b"123456789"), 0xE306_9283);
        assert_eq!(crc32c(&[0u8; 32]), 0x8A91_36AA);
        assert_eq!(crc32c(&[0xffu8; 32]), 0x62A8_AB43);
        assert_eq!(crc32c(b""), 0);
    }

    #[test]
    fn the_masked_crc_is_tfrecords() {
        // Values of tensorboard's own `masked_crc32c` (tensorflow_stub).
        assert_eq!(masked_crc(b"123456789"), 0xC78A_B0E5);
        assert_eq!(masked_crc(b""), 0xA282_EAD8);
        assert_eq!(masked_crc(&[0u8; 8]), 0x0798_0329);
    }

    #[test]
    fn an_event_and_its_record_have_the_bytes_of_tensorboards_protobuf_and_record_writer() {
        // Event(wall_time=1.5, step=3, summary=Summary(value=[Value(tag='train/loss',
        // simple_value=0.25)])), serialised by protobuf and framed by tensorboard's
        // RecordWriter.
        let e = Event {
            wall_time: 1.5,
            step: 3,
            file_version: None,
            values: vec![("train/loss".to_string(), 0.25)],
        };
        let proto = "09000000000000f83f10032a130a110a0a747261696e2f6c6f7373150000803e";
        assert_eq!(e.encode(), hex(proto));
        let framed = format!("200000000000000029eda950{proto}43301b92");
        assert_eq!(record(&e.encode()), hex(&framed));
        let first = Event {
            wall_time: 1.5,
            step: 0,
            file_version: Some(FILE_VERSION.to_string()),
            values: Vec::new(),
        };
        let proto = "09000000000000f83f1a0d627261696e2e4576656e743a32";
        assert_eq!(first.encode(), hex(proto));
        // Two values, a step above 127 (a two-byte varint) and a NaN.
        let e = Event {
            wall_time: 2.0,
            step: 300,
            file_version: None,
            values: vec![("a".to_string(), -1.0), ("b".to_string(), f32::NAN)],
        };
        let proto = "09000000000000004010ac022a140a080a016115000080bf0a080a0162150000c07f";
        assert_eq!(e.encode(), hex(proto));
    }

    #[test]
    fn records_read_back_what_was_written_and_stop_at_a_record_cut_short() {
        let events: Vec<Event> = (0..5)
            .map(|k| Event {
                wall_time: 1.7e9 + k as f64,
                step: k * 1000,
                file_version: (k == 0).then(|| FILE_VERSION.to_string()),
                values: vec![(format!("t/{k}"), k as f32 / 3.0), ("u".into(), -0.0)],
            })
            .collect();
        let bytes: Vec<u8> = events.iter().flat_map(|e| record(&e.encode())).collect();
        let back: Vec<Event> = records(&bytes)
            .unwrap()
            .iter()
            .map(|r| Event::decode(r).unwrap())
            .collect();
        assert_eq!(back, events);
        // Cut inside the last record: the others remain.
        let cut = &bytes[..bytes.len() - 3];
        assert_eq!(records(cut).unwrap().len(), 4);
        // A flipped bit in a record's data is caught by its CRC.
        let mut bad = bytes.clone();
        bad[20] ^= 1;
        let e = records(&bad).unwrap_err();
        assert!(e.contains("record 0") && e.contains("CRC"), "{e}");
    }

    /// Every scalar is named by a column of its log (the outcome's three excepted).
    #[test]
    fn every_scalar_is_named_by_a_column_of_its_log() {
        fn check<R: Scalars>(r: &R, extra: &[&str]) {
            for (name, _) in r.scalars() {
                assert!(
                    R::LOG.columns.contains(&name) || extra.contains(&name),
                    "{}: {name}",
                    R::LOG.file
                );
            }
        }
        let m = herd_sim::Metrics::from_episodes(&[]);
        let mut val = ValRow::new(1, 1, 1, &m);
        let mut ppo_val = PpoValRow::new(1, 1, &m);
        (val.nav_time, ppo_val.nav_time) = (Some(9.0), Some(9.0));
        let train = TrainRow {
            episode: 1,
            stage: 1,
            stage_episode: 1,
            humans: 5,
            epsilon: 0.5,
            outcome: Outcome::Timeout,
            steps: 3,
            time: 0.75,
            discounted_reward: 0.1,
            loss: Some(0.01),
        };
        check(&train, &["success", "collision", "timeout"]);
        assert_eq!(train.scalars().len(), 10);
        check(&val, &[]);
        assert_eq!(val.scalars().len(), crate::value::VAL.columns.len() - 2);
        check(&ppo_val, &[]);
        assert_eq!(ppo_val.scalars().len(), crate::ppo::VAL.columns.len() - 1);
        check(
            &IlRow {
                stage: 1,
                epoch: 0,
                loss: 1.0,
            },
            &[],
        );
        check(
            &TimingRow {
                episode: 0,
                act_seconds: 1.0,
                train_seconds: 2.0,
            },
            &[],
        );
        check(
            &PpoTimingRow {
                update: 0,
                seconds: 1.0,
                steps_per_s: 2.0,
            },
            &[],
        );
        let u = UpdateRow {
            update: 0,
            steps: 1,
            lr: 1e-3,
            episodes: 1,
            mean_return: 1.0,
            success_rate: 1.0,
            policy_loss: 0.0,
            value_loss: 0.0,
            entropy: 0.0,
            approx_kl: 0.0,
            clip_fraction: 0.0,
            grad_norm: 0.0,
        };
        check(&u, &[]);
        // Every column but the step's.
        assert_eq!(u.scalars().len(), crate::ppo::UPDATES.columns.len() - 1);
    }
}
