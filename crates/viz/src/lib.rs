//! `herd-viz`: the figures of the paper reproduction.
//!
//! - **Learning curves** (the paper's Figures 2–4): [`plot_learning_curves`] reads each
//!   run folder's `train.csv` and `val.csv` ([`TrainRow`], [`ValRow`]; [`read_train_csv`],
//!   [`read_val_csv`], and [`write_train_csv`], [`write_val_csv`] for the trainer) and draws
//!   success rate, collision rate, navigation time and discounted reward against training
//!   episodes in one 2×2 figure, training curves smoothed by [`smooth_training`] and
//!   validations ([`validation_curves`]) as markers, with [`CurveOptions`];
//!   [`plot_seed_curves`] draws groups of runs (a recipe's seeds) as their mean and the band
//!   from the lowest to the highest ([`bands`]; [`group_by_seed`] forms the groups).
//!   PPO run folders ([`RunKind::Ppo`], told apart by [`run_kind`]; [`load_ppo_run`] reads
//!   their `updates.csv` and `val.csv`, [`UpdateRow`], [`PpoValRow`]) draw the same figure
//!   against environment steps: the training success rate over
//!   [`CurveOptions::update_window`] updates ([`smooth_updates`]; the log has no other
//!   training quantity of the figure, so the other panels are validation only) and
//!   validations as markers ([`ppo_validation_curves`]). One figure draws one kind of run.
//! - **Trajectories** (the paper's Figure 5): [`plot_trajectories`] draws one x–y panel per
//!   [`herd_sim::EpisodeRecord`], the agents as circles of their true radius every
//!   [`TrajectoryOptions::every`] seconds labelled with the time, their paths and the
//!   robot's goal.
//! - **Animations**: [`render_gif`] writes an annotated GIF of one record (one frame per
//!   record frame; attention weights and action values when the record has
//!   [`herd_sim::StepAnnotation`]s), with [`RenderOptions`], returning a [`RenderSummary`];
//!   [`render_frame_png`] writes one of its frames as a PNG.
//!
//! - **Worlds beyond the crowd**: a record's obstacles are drawn in both (solid polygons
//!   grey with a darker outline, walls bounding an area as thick outlines, segments as thick
//!   lines; the automatic view takes them in); an animation also draws the robot's field of
//!   view as a light wedge (when its angle or range is limited), the humans it does not
//!   detect as faded rings and, with [`RenderOptions::lidar_rays`], its lidar rays. A record
//!   without obstacles, lidar or a sensor draws exactly as before.
//!
//! - **Galleries**: [`FailureGallery`] and [`RenderCase`] are `herd_sim::EpisodeSink`s: the
//!   record, trajectory figure and GIF of every failed episode, and the GIF of one case, of
//!   an evaluation.
//!
//! The curve and trajectory figures are written twice, as `<stem>.png` and `<stem>.svg`.
//! Every failure is a [`VizError`] naming the file concerned (and, for CSV files, the line).
//! Text uses an embedded DejaVu Sans, so figures look the same on every machine.

#![forbid(unsafe_code)]

mod anim;
pub mod bands;
mod curves;
pub mod data;
mod error;
mod gallery;
mod gifenc;
mod style;
mod trajectory;
mod world;

pub use anim::{RenderOptions, RenderSummary, render_frame_png, render_frame_rgb, render_gif};
pub use curves::{
    CurveOptions, Curves, plot_learning_curves, plot_seed_curves, ppo_validation_curves,
    smooth_training, smooth_updates, validation_curves,
};
pub use data::{
    PpoLogs, PpoValRow, RunKind, RunLogs, TRAIN_HEADER, TrainRow, UpdateRow, VAL_HEADER, ValRow,
    group_by_seed, label_runs, load_ppo_run, load_run, read_train_csv, read_val_csv, run_kind,
    write_train_csv, write_val_csv,
};
pub use error::VizError;
pub use gallery::{FailureGallery, RenderCase, gallery_entry};
pub use trajectory::{TrajectoryOptions, plot_trajectories};
