//! Helpers shared by the integration tests: hand-built records, CSV rows, scratch folders.
#![allow(dead_code)]

use std::path::PathBuf;

use herd_sim::{
    Action, EnvConfig, EpisodeRecord, Event, Frame, Outcome, Phase, StepAnnotation, StepRecord,
};
use herd_viz::{TrainRow, ValRow};

/// A fresh, empty scratch folder under cargo's test tmp dir.
pub fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join("herd-viz")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A hand-made circle-crossing episode: the robot goes straight from (0, −4) to (0, 4) at
/// 1 m/s, `humans` humans cross the circle of radius 4 to their antipodes.
pub fn crossing_record(humans: usize, steps: usize, annotate: bool) -> EpisodeRecord {
    let env = EnvConfig {
        humans,
        ..EnvConfig::default()
    };
    let dt = env.time_step;
    let starts: Vec<[f64; 2]> = (0..humans)
        .map(|i| {
            let a = 0.5 + i as f64 * std::f64::consts::TAU / humans.max(1) as f64;
            [4.0 * a.cos(), 4.0 * a.sin()]
        })
        .collect();
    let frames: Vec<Frame> = (0..=steps)
        .map(|k| {
            let t = k as f64 * dt;
            let s = (t / 8.0).min(1.0);
            Frame {
                t,
                robot: [0.0, -4.0 + 8.0 * s, 0.0, 1.0],
                robot_theta: std::f64::consts::FRAC_PI_2,
                humans: starts
                    .iter()
                    .map(|p| [p[0] * (1.0 - 2.0 * s), p[1] * (1.0 - 2.0 * s), 0.0, 0.0])
                    .collect(),
                lidar: None,
                detected: None,
            }
        })
        .collect();
    let step_list: Vec<StepRecord> = (0..steps)
        .map(|k| StepRecord {
            action: Action::XY { vx: 0.0, vy: 1.0 },
            reward: 0.0,
            event: if k + 1 == steps {
                Event::ReachGoal
            } else if k % 7 == 3 {
                Event::Danger { dmin: 0.12 }
            } else {
                Event::Nothing
            },
            annotation: annotate.then(|| {
                let raw: Vec<f32> = (0..humans).map(|i| 1.0 + ((i + k) % 3) as f32).collect();
                let sum: f32 = raw.iter().sum();
                StepAnnotation {
                    attention: raw.iter().map(|x| x / sum).collect(),
                    action_values: (0..9)
                        .map(|j| (j as f32 + k as f32 * 0.3).sin() * 0.4)
                        .collect(),
                    ..StepAnnotation::default()
                }
            }),
        })
        .collect();
    EpisodeRecord {
        version: herd_sim::RECORD_VERSION,
        policy: "hand".into(),
        phase: Phase::Test,
        case: 0,
        seed: 1000,
        env,
        action_space: annotate.then_some(herd_sim::ActionSpace::Paper),
        robot_radius: 0.3,
        robot_goal: [0.0, 4.0],
        human_radii: vec![0.3; humans],
        human_goals: starts.iter().map(|p| [-p[0], -p[1]]).collect(),
        obstacles: Vec::new(),
        frames,
        steps: step_list,
        outcome: Outcome::ReachGoal,
    }
}

/// `n` training rows of a run that learns: success grows, collisions fall; stage 2 from
/// episode `n / 2`.
pub fn train_rows(n: u64, seed: u64) -> Vec<TrainRow> {
    (0..n)
        .map(|e| {
            let p = e as f64 / n.max(1) as f64;
            let h = (e.wrapping_mul(2654435761).wrapping_add(seed * 97)) % 1000;
            let u = h as f64 / 1000.0;
            let outcome = if u < 0.2 + 0.75 * p {
                Outcome::ReachGoal
            } else if u < 0.6 + 0.2 * p {
                Outcome::Collision
            } else {
                Outcome::Timeout
            };
            let time = match outcome {
                Outcome::ReachGoal => 16.0 - 5.0 * p + u,
                Outcome::Collision => 4.0 + u,
                Outcome::Timeout => 24.0,
            };
            let stage = if e < n / 2 { 1 } else { 2 };
            TrainRow {
                episode: e,
                stage,
                stage_episode: if stage == 1 { e } else { e - n / 2 },
                humans: if stage == 1 { 1 } else { 5 },
                epsilon: (0.5 - p).max(0.1),
                outcome,
                steps: (time / 0.25) as u64,
                time,
                discounted_reward: match outcome {
                    Outcome::ReachGoal => 0.9f64.powf(time),
                    Outcome::Collision => -0.25,
                    Outcome::Timeout => 0.0,
                },
                loss: (e % 5 != 0).then_some(0.01 + 0.05 * (1.0 - p)),
            }
        })
        .collect()
}

pub fn val_rows(n_train: u64, every: u64, seed: u64) -> Vec<ValRow> {
    let q = 0.8 + 0.1 * (seed % 3) as f64;
    (1..=n_train / every)
        .map(|i| {
            let e = i * every;
            let p = e as f64 / n_train as f64;
            ValRow {
                episode: e,
                stage: if e <= n_train / 2 { 1 } else { 2 },
                stage_episode: e % (n_train / 2).max(1),
                success_rate: (0.1 + 0.9 * q * p).min(1.0),
                collision_rate: (0.6 * (1.0 - p)).max(0.0),
                timeout_rate: 0.3 * (1.0 - p),
                nav_time: if i == 1 {
                    None
                } else {
                    Some(15.0 - 4.0 * q * p)
                },
                danger_per_episode: 0.5,
                discounted_reward: 0.1 + 0.25 * q * p,
            }
        })
        .collect()
}

/// An axis-aligned box [x0, x1] × [y0, y1] (m) as a counter-clockwise (solid) obstacle; its
/// vertices reversed make walls around the box.
pub fn box_obstacle(x0: f64, y0: f64, x1: f64, y1: f64) -> Vec<[f64; 2]> {
    vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
}

/// `rec` with every frame's lidar reading `range` (m) on each of `rays` rays.
pub fn with_lidar(mut rec: EpisodeRecord, rays: usize, range: f64) -> EpisodeRecord {
    rec.env.sensor.lidar = Some(herd_sim::sensing::Rays {
        rays: rays as u32,
        range,
    });
    for f in &mut rec.frames {
        f.lidar = Some(vec![range; rays]);
    }
    rec
}
