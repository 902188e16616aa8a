//! Evaluation over cases: one policy on a range of cases of a phase, SPEC §8's metrics, and
//! whatever each episode should leave behind ([`EpisodeSink`]s: per-episode JSON lines,
//! record files, and in other crates failure galleries and animations).
//!
//! The trainer's validation and test, `herd simulate`, `herd test` and the Python bindings
//! all evaluate through [`evaluate`], so they report the same numbers for the same policy.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::config::EnvConfig;
use crate::env::CrowdEnv;
use crate::error::SimError;
use crate::metrics::{EpisodeSummary, Metrics};
use crate::policy::RobotPolicy;
use crate::record::EpisodeRecord;
use crate::runner::run_episode;
use crate::scenario::Phase;

/// Where one evaluated episode goes.
pub trait EpisodeSink {
    /// Whether the episode of `case` must be recorded for this sink.
    fn wants_record(&self, _case: u64) -> bool {
        false
    }
    /// One finished episode (with its record when some sink asked for it).
    fn episode(
        &mut self,
        summary: &EpisodeSummary,
        record: Option<&EpisodeRecord>,
    ) -> Result<(), SimError>;
}

/// Runs `policy` greedily over `cases` of `phase` in a world of `env_cfg`, feeding every
/// sink, and aggregates the metrics.
pub fn evaluate(
    env_cfg: &EnvConfig,
    policy: &mut dyn RobotPolicy,
    phase: Phase,
    cases: std::ops::Range<u64>,
    sinks: &mut [&mut dyn EpisodeSink],
) -> Result<Metrics, SimError> {
    let mut env = CrowdEnv::new(env_cfg.clone());
    let mut summaries = Vec::with_capacity((cases.end.saturating_sub(cases.start)) as usize);
    for case in cases {
        let record = sinks.iter().any(|s| s.wants_record(case));
        let (summary, rec) = run_episode(&mut env, policy, phase, case, record)?;
        for s in sinks.iter_mut() {
            s.episode(&summary, rec.as_ref())?;
        }
        summaries.push(summary);
    }
    Ok(Metrics::from_episodes(&summaries))
}

/// One line of `--per-episode`.
#[derive(Serialize)]
struct EpisodeLine<'a> {
    case: u64,
    seed: u64,
    outcome: &'a str,
    steps: u64,
    time: f64,
    danger_steps: u64,
    discounted_reward: f64,
}

/// One JSON line per episode (`case`, `seed`, `outcome`, `steps`, `time`, `danger_steps`,
/// `discounted_reward`) into a file: what a per-case comparison or a bootstrap over the test
/// cases needs.
pub struct PerEpisodeLines {
    path: PathBuf,
    out: std::io::BufWriter<std::fs::File>,
}

impl PerEpisodeLines {
    /// Creates (truncates) `path`.
    pub fn create(path: &Path) -> Result<Self, SimError> {
        let file = std::fs::File::create(path).map_err(|err| SimError::Io {
            path: path.to_path_buf(),
            err,
        })?;
        Ok(PerEpisodeLines {
            path: path.to_path_buf(),
            out: std::io::BufWriter::new(file),
        })
    }
}

impl EpisodeSink for PerEpisodeLines {
    fn episode(&mut self, s: &EpisodeSummary, _: Option<&EpisodeRecord>) -> Result<(), SimError> {
        let line = EpisodeLine {
            case: s.case,
            seed: s.seed,
            outcome: s.outcome.as_str(),
            steps: s.steps,
            time: s.time,
            danger_steps: s.danger_steps,
            discounted_reward: s.discounted_reward,
        };
        let text = serde_json::to_string(&line).expect("a line always serialises");
        writeln!(self.out, "{text}")
            .and_then(|_| self.out.flush())
            .map_err(|err| SimError::Io {
                path: self.path.clone(),
                err,
            })
    }
}

/// Every episode's record as `<phase>_<case>.json` in a folder.
pub struct RecordDir {
    pub dir: PathBuf,
}

impl EpisodeSink for RecordDir {
    fn wants_record(&self, _case: u64) -> bool {
        true
    }
    fn episode(&mut self, _: &EpisodeSummary, rec: Option<&EpisodeRecord>) -> Result<(), SimError> {
        match rec {
            Some(rec) => rec.save(&self.dir.join(format!("{}_{:04}.json", rec.phase, rec.case))),
            None => Ok(()),
        }
    }
}
