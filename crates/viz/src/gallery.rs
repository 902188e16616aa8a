//! Evaluation sinks that draw: a gallery of the failed episodes and the animation of one
//! case, fed by `herd_sim::evaluate` like any other [`EpisodeSink`].

use std::path::{Path, PathBuf};

use herd_sim::{EpisodeRecord, EpisodeSink, EpisodeSummary, Outcome, SimError};

use crate::{RenderOptions, TrajectoryOptions, VizError, plot_trajectories, render_gif};

fn sim_error(e: VizError) -> SimError {
    let path = match &e {
        VizError::Io { path, .. }
        | VizError::Csv { path, .. }
        | VizError::Draw { path, .. }
        | VizError::Gif { path, .. }
        | VizError::Input { path, .. }
        | VizError::Run { path, .. } => path.clone(),
    };
    SimError::File {
        path,
        message: e.to_string(),
    }
}

/// One failed episode into `dir`: `<phase>_<case>_<outcome>.json`, its trajectory figure
/// (`.png`, `.svg`) and its animation (`.gif`, drawn with `gif`).
pub fn gallery_entry(rec: &EpisodeRecord, dir: &Path, gif: &RenderOptions) -> Result<(), VizError> {
    let stem = dir.join(format!(
        "{}_{:04}_{}",
        rec.phase,
        rec.case,
        rec.outcome.as_str().to_lowercase()
    ));
    rec.save(&stem.with_extension("json"))
        .map_err(|e| VizError::Input {
            path: stem.with_extension("json"),
            message: e.to_string(),
        })?;
    let title = format!("{} on {} case {}", rec.policy, rec.phase, rec.case);
    plot_trajectories(
        &[(title, rec.clone())],
        &stem,
        &TrajectoryOptions::default(),
    )?;
    render_gif(rec, &stem.with_extension("gif"), gif)?;
    Ok(())
}

/// Every Collision and Timeout episode into a gallery folder ([`gallery_entry`]).
pub struct FailureGallery {
    pub dir: PathBuf,
    /// How the GIFs are drawn.
    pub gif: RenderOptions,
}

impl EpisodeSink for FailureGallery {
    fn wants_record(&self, _case: u64) -> bool {
        true
    }
    fn episode(&mut self, s: &EpisodeSummary, rec: Option<&EpisodeRecord>) -> Result<(), SimError> {
        match rec {
            Some(rec) if s.outcome != Outcome::ReachGoal => {
                gallery_entry(rec, &self.dir, &self.gif).map_err(sim_error)
            }
            _ => Ok(()),
        }
    }
}

/// The animation of one case, as `<phase>_<case>.gif` in `dir`.
pub struct RenderCase {
    pub case: u64,
    pub dir: PathBuf,
    /// How the GIF is drawn.
    pub gif: RenderOptions,
    /// The GIF written, once the case ran.
    pub written: Option<PathBuf>,
}

impl EpisodeSink for RenderCase {
    fn wants_record(&self, case: u64) -> bool {
        case == self.case
    }
    fn episode(&mut self, s: &EpisodeSummary, rec: Option<&EpisodeRecord>) -> Result<(), SimError> {
        let Some(rec) = rec.filter(|_| s.case == self.case) else {
            return Ok(());
        };
        let path = self.dir.join(format!("{}_{:04}.gif", rec.phase, rec.case));
        render_gif(rec, &path, &self.gif).map_err(sim_error)?;
        self.written = Some(path);
        Ok(())
    }
}
