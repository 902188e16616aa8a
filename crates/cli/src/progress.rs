//! Progress: a bar on a terminal; plain lines when stderr is not one (nohup, CI, Ray, a pipe),
//! so that a long run is never silent for long.

use std::time::{Duration, Instant};

use herd_learn::Progress;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Whether stderr is a terminal (bars) or not (lines).
pub fn on_terminal() -> bool {
    std::io::IsTerminal::is_terminal(&std::io::stderr())
}

/// `--progress-every`, shared by the commands that train.
#[derive(clap::Args, Debug)]
pub struct ProgressArgs {
    /// When stderr is not a terminal (nohup, CI, a pipe): a progress line at least every
    /// SECONDS (at the next event; 0: every event), and one per validation.
    #[arg(long, value_name = "SECONDS", default_value_t = 30.0)]
    pub progress_every: f64,
}

impl ProgressArgs {
    /// The plain lines to print when stderr is not a terminal; `None` on a terminal (a bar).
    pub fn lines(&self) -> anyhow::Result<Option<Lines>> {
        let every = Duration::try_from_secs_f64(self.progress_every).map_err(|_| {
            anyhow::anyhow!(
                "--progress-every {}: a number of seconds ≥ 0",
                self.progress_every
            )
        })?;
        Ok((!on_terminal()).then(|| Lines::new(every)))
    }
}

/// A bar of `len` steps with a message, hidden when stderr is not a terminal.
pub fn bar(len: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
    pb.set_style(
        ProgressStyle::with_template(
            "{prefix} [{elapsed_precise}] {wide_bar} {pos}/{len} {per_sec} ETA {eta} {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb.set_prefix(what.to_string());
    if !on_terminal() {
        pb.set_draw_target(ProgressDrawTarget::hidden());
    }
    pb
}

/// A validation's line (on a terminal above the bar, elsewhere on its own).
pub fn line(p: &Progress) -> String {
    match p {
        Progress::Validation {
            stage,
            stage_episode,
            metrics,
        } => format!(
            "val stage {} episode {stage_episode}: success {:.2} collision {:.2} time {}",
            stage + 1,
            metrics.success_rate,
            metrics.collision_rate,
            metrics
                .nav_time
                .map_or("—".to_string(), |t| format!("{t:.2} s"))
        ),
        Progress::Init { stage, done, total } => {
            format!("train: stage {} memory {done}/{total}", stage + 1)
        }
        Progress::Imitation { stage, epoch, loss } => {
            format!(
                "train: stage {} IL epoch {} loss {loss:.5}",
                stage + 1,
                epoch + 1
            )
        }
        Progress::Episode {
            stage,
            stage_episode,
            episodes,
            epsilon,
            recent_success,
            ..
        } => format!(
            "train: stage {} episode {}/{episodes} ε {epsilon:.3} success(100) {recent_success:.2}",
            stage + 1,
            stage_episode + 1
        ),
        Progress::UpdateValidation { update, metrics } => format!(
            "val update {update}: success {:.2} collision {:.2} time {}",
            metrics.success_rate,
            metrics.collision_rate,
            metrics
                .nav_time
                .map_or("—".to_string(), |t| format!("{t:.2} s"))
        ),
        Progress::Update {
            update,
            updates,
            steps,
            episodes,
            success_rate,
            mean_return,
        } => format!(
            "train: update {}/{updates} steps {steps} episodes {episodes} success {success_rate:.2} return {mean_return:.3}",
            update + 1
        ),
        Progress::Testing => "train: testing".to_string(),
    }
}

/// Plain progress lines for a log: every validation and the final test, and the latest
/// event at least every `every` (when one comes; `every` = 0: every event).
pub struct Lines {
    every: Duration,
    last: Option<Instant>,
}

impl Lines {
    pub fn new(every: Duration) -> Lines {
        Lines { every, last: None }
    }

    /// Prints [`Lines::line`] to stderr when one is due.
    pub fn print(&mut self, p: &Progress, total: Option<u64>) {
        if let Some(line) = self.line(p, total) {
            eprintln!("{line}");
        }
    }

    /// The line to print for `p`, if one is due; `total`: RL episodes of the whole run, where
    /// known.
    pub fn line(&mut self, p: &Progress, total: Option<u64>) -> Option<String> {
        let always = matches!(
            p,
            Progress::Validation { .. } | Progress::UpdateValidation { .. } | Progress::Testing
        );
        let due = self.last.is_none_or(|t| t.elapsed() >= self.every);
        if !(always || due) {
            return None;
        }
        self.last = Some(Instant::now());
        Some(match p {
            Progress::Episode { done, .. } | Progress::Update { update: done, .. } => match total {
                Some(total) => format!("{} ({done}/{total} in all)", line(p)),
                None => format!("{} ({done} in all)", line(p)),
            },
            _ => line(p),
        })
    }
}
