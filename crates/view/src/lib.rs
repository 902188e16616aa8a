//! `herd-view`: the episode viewer, one self-contained HTML page (`herd view`,
//! `herd.viz.view`).
//!
//! - [`collect`] turns the paths a user names into a [`Page`]: an episode record
//!   ([`EpisodeEntry`]), a folder of records (`herd simulate --record` or `--failures`), or a
//!   run folder, whose learning curves ([`RunCurves`], every column of its logs as written)
//!   it takes and, with a case, whose policy it plays on that test case, annotated.
//! - [`render`] writes the page: `assets/viewer.html` with `viewer.css`, `viewer.js` and the
//!   page's data (JSON) inlined, so the file opens from disk in any browser, with no network
//!   and no server.
//!
//! ```text
//! paths ─collect→ Page { episodes, runs } ─render→ one .html (template + css + js + data)
//! ```
//!
//! The viewer's code is plain JavaScript (`assets/viewer.js`, no build step, no library).
//! It groups episodes by their case, so that the same case of several sources plays side by
//! side in step; it validates every record it draws (the record format's `version`, the
//! fields it reads) and shows what it cannot read as a message on the page. It exposes
//! `window.herdView` (seek, play, the state it draws), which the browser tests drive.

#![forbid(unsafe_code)]

mod collect;
mod logs;
mod page;

use std::path::PathBuf;

pub use collect::{collect, label_of};
pub use logs::{Column, LogTable, RunCurves, read_log};
pub use page::{EpisodeEntry, PAGE_FORMAT, Page, render};

/// What can go wrong building a page. Every variant names the path concerned.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// A path could not be read. (The cause is in the message and is not also a
    /// `source()`, so that `{:#}` prints it once.)
    #[error("{}: {err}", path.display())]
    Io { path: PathBuf, err: std::io::Error },
    /// A path is none of what the viewer plays, or its contents are not what its kind needs.
    #[error("{}: {message}", path.display())]
    Path { path: PathBuf, message: String },
    /// Playing a case with a run folder's policy failed (`err` names the folder already).
    #[error("{err}")]
    Run {
        path: PathBuf,
        err: herd_learn::LearnError,
    },
}
