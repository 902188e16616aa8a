//! Many worlds stepped as one: the core of the Python package's Gymnasium environments,
//! in Rust so that a step of N worlds is one call that needs no interpreter.
//!
//! A [`Worlds`] holds N [`CrowdEnv`]s with one configuration, the robot's command set
//! ([`Command`]: an index into an [`ActionSpace`], or a continuous `[−1, 1]²` command scaled to
//! v_pref), how observations are laid out ([`ObsLayout`]) and what happens when an episode ends
//! ([`Autoreset`]). World i seeded with s plays, from its k-th reset without a case given,
//! training case `mix(s, k) mod capacity` (seed 2000 + case, as `herd simulate --phase
//! train`), so a world's episodes depend only on its own seed: N worlds seeded `s + i` play
//! what N single worlds seeded `s + i` play.
//!
//! Continuous commands `a ∈ [−1, 1]²` (clipped to the box): holonomic `v = v_pref·a`, scaled
//! back onto the disc `‖a‖ ≤ 1` when more than 1 % longer (the robot's speed limit is v_pref;
//! the 1 % lets ORCA's own commands through unchanged: RVO2's f32 linear program overshoots
//! the maximum speed by up to ~0.2 %, and the ORCA robot driven through these commands must
//! drive exactly as in `herd simulate`); unicycle `v = v_pref·(a₀ + 1)/2` and turn `a₁·π/4`.
//!
//! Worlds whose crowd varies (`min_humans`, static humans) or whose robot senses part of it
//! (`[env.sensor]`) are observed padded to [`EnvConfig::max_humans`] humans: the joint
//! layout's human `k` is row `k` as the robot's sensor gives it
//! ([`CrowdEnv::observed_humans`]), zeros where the human is absent this episode or not
//! detected, with a mask ([`ObsOut::JointSensed`], [`Worlds::masked`]) saying which rows are
//! real, detected humans; SARL's rows are the observed humans' rows followed by rows of the
//! placeholder human the value networks score an empty world with (at rest, 10 m behind
//! the robot, away from its goal, radius 0.3 m: [`padding_human`]). CrowdNav's own worlds
//! have every human in every row and keep their observations' bytes.
//!
//! `seed → Worlds::reset → (Worlds::step(commands) → observations, rewards, ends)*`.

use crate::actions::ActionSpace;
use crate::config::EnvConfig;
use crate::env::{CrowdEnv, StepResult};
use crate::error::SimError;
use crate::kinematics::{Kinematics, MAX_TURN};
use crate::layout::{HumanSpawn, RobotSpawn};
use crate::metrics::EpisodeSummary;
use crate::observe::{ROW, rotate_into};
use crate::policy::mix;
use crate::reward::Event;
use crate::runner::{GAMMA, Recorder, StepInfo, SummaryObserver};
use crate::scenario::Phase;
use crate::sensing::{NEVER_SEEN, Unseen};
use crate::state::Action;
use crate::state::{FullState, ObservableState};

/// Values of the robot in the joint layout: `px, py, vx, vy, radius, gx, gy, v_pref, θ`.
pub const JOINT_ROBOT: usize = 9;
/// Values of each human in the joint layout: `px, py, vx, vy, radius`.
pub const JOINT_HUMAN: usize = 5;

/// How a world's observation is laid out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObsLayout {
    /// SARL's robot-centric rows (`observe::rotate`), `humans × 13` f32.
    Rows,
    /// The world-frame joint state, f64: the robot's full state ([`JOINT_ROBOT`]) and each
    /// human's observable state ([`JOINT_HUMAN`]), exactly as the world holds them.
    Joint,
}

/// What the robot is commanded with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Command {
    /// An index into the action set (built for each robot's v_pref).
    Discrete(ActionSpace),
    /// `[−1, 1]²`, scaled to v_pref (see the module doc).
    Continuous,
}

/// What a world does once its episode ended (Gymnasium's `AutoresetMode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Autoreset {
    /// The next step resets it and returns the first observation (reward 0, not ended);
    /// its command is ignored.
    NextStep,
    /// The ending step resets it at once: its observation is the new episode's first, the
    /// last one of the ended episode is kept apart (the `final_obs` argument of [`Worlds::step`]).
    SameStep,
    /// It stays ended until reset; stepping it is an error.
    Disabled,
}

impl std::str::FromStr for Autoreset {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "next_step" | "NextStep" => Ok(Autoreset::NextStep),
            "same_step" | "SameStep" => Ok(Autoreset::SameStep),
            "disabled" | "Disabled" => Ok(Autoreset::Disabled),
            _ => Err(format!(
                "unknown autoreset mode '{s}' (allowed: next_step, same_step, disabled)"
            )),
        }
    }
}

/// The event codes of [`StepOut::event`].
pub const EVENT_NAMES: [&str; 8] = [
    "Nothing",
    "Danger",
    "ReachGoal",
    "Collision",
    "Timeout",
    "Reset",
    "CollisionObstacle",
    "CollisionWall",
];

fn event_code(e: &Event) -> u8 {
    match e {
        Event::Nothing => 0,
        Event::Danger { .. } => 1,
        Event::ReachGoal => 2,
        Event::Collision => 3,
        Event::Timeout => 4,
        Event::CollisionObstacle => 6,
        Event::CollisionWall => 7,
    }
}

/// One world of a [`Worlds`].
#[derive(Clone, Debug)]
struct World {
    env: CrowdEnv,
    summary: SummaryObserver,
    recorder: Option<Recorder>,
    seed: u64,
    resets: u64,
    ended: bool,
    actions: Vec<Action>,
    actions_v_pref: f64,
}

/// Where observations are written: one world's after another (`humans` is
/// [`EnvConfig::max_humans`]).
pub enum ObsOut<'a> {
    /// [`ObsLayout::Rows`]: `humans × 13` values per world.
    Rows(&'a mut [f32]),
    /// [`ObsLayout::Joint`]: [`JOINT_ROBOT`] values and `humans ×` [`JOINT_HUMAN`] per world.
    Joint {
        robot: &'a mut [f64],
        humans: &'a mut [f64],
    },
    /// [`ObsOut::Joint`] and what worlds beyond CrowdNav's add: `humans` mask values per world
    /// (true: a real human the robot's sensor gives; empty where [`Worlds::masked`] is false)
    /// and the lidar's ranges (m, [`Worlds::lidar`]'s rays per world; empty without a lidar).
    JointSensed {
        robot: &'a mut [f64],
        humans: &'a mut [f64],
        mask: &'a mut [bool],
        lidar: &'a mut [f64],
    },
}

/// The commands of one step, one per world.
#[derive(Clone, Copy, Debug)]
pub enum Commands<'a> {
    /// Indices into the action set.
    Discrete(&'a [i64]),
    /// Two values per world.
    Continuous(&'a [f32]),
}

/// What the last [`Worlds::step`] gave, per world.
#[derive(Clone, Debug, Default)]
pub struct StepOut {
    /// The sparse reward; the training reward ([`StepResult::train_reward`]) when the world
    /// trains on another: shaped (`reward.shaping` on) or potential (`reward.potential` set).
    pub reward: Vec<f64>,
    /// ReachGoal or Collision.
    pub terminated: Vec<bool>,
    /// Timeout.
    pub truncated: Vec<bool>,
    /// Index into [`EVENT_NAMES`].
    pub event: Vec<u8>,
    /// [`StepResult::dmin`] (NaN on a NEXT_STEP reset step).
    pub dmin: Vec<f64>,
}

/// N crowd worlds with one configuration.
#[derive(Clone, Debug)]
pub struct Worlds {
    worlds: Vec<World>,
    layout: ObsLayout,
    command: Command,
    autoreset: Autoreset,
    out: StepOut,
    /// The summary of each world's episode that ended in the last step.
    ended: Vec<Option<EpisodeSummary>>,
    rows: Vec<f32>,
    bounds: Bounds,
    /// Actions of the discrete set (0 when continuous), counted once.
    n_actions: usize,
    /// Whether joint observations carry a humans mask (see [`Worlds::masked`]).
    masked: bool,
}

/// Finite bounds of every observed value (see [`Worlds::bounds`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Bounds {
    /// Per value of a row, or of the robot then one human in the joint layout.
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    /// The same as f32, rounded as numpy rounds a float64 bound into a float32 `Box`.
    pub lo32: Vec<f32>,
    pub hi32: Vec<f32>,
}

impl Worlds {
    /// `n` worlds of `cfg` (validated), seeded `seed + i`, not yet reset.
    pub fn new(
        cfg: &EnvConfig,
        n: usize,
        layout: ObsLayout,
        command: Command,
        autoreset: Autoreset,
    ) -> Result<Worlds, SimError> {
        cfg.validate()?;
        if let Command::Discrete(space) = command {
            space
                .check(cfg.kinematics, "action_space")
                .map_err(|m| SimError::invalid("action_space", space.as_str(), &m))?;
        }
        if n == 0 || n > 1 << 20 {
            return Err(SimError::invalid("num_envs", n, "1 to 1048576"));
        }
        if layout == ObsLayout::Rows && cfg.max_humans() == 0 {
            return Err(SimError::invalid(
                "humans",
                0,
                "≥ 1 with the rows observation (use obs=\"dict\" for a world without humans)",
            ));
        }
        let world = World {
            env: CrowdEnv::new(cfg.clone()),
            summary: SummaryObserver::new(GAMMA),
            recorder: None,
            seed: 0,
            resets: 0,
            ended: true,
            actions: Vec::new(),
            actions_v_pref: f64::NAN,
        };
        let out = StepOut {
            reward: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            event: vec![0; n],
            dmin: vec![f64::NAN; n],
        };
        Ok(Worlds {
            worlds: vec![world; n],
            layout,
            command,
            autoreset,
            out,
            ended: vec![None; n],
            rows: Vec::new(),
            bounds: bounds(cfg, layout),
            n_actions: match command {
                Command::Discrete(space) => space.build(1.0).len(),
                Command::Continuous => 0,
            },
            masked: !cfg.is_crowdnav_world(),
        })
    }

    pub fn len(&self) -> usize {
        self.worlds.len()
    }
    pub fn is_empty(&self) -> bool {
        self.worlds.is_empty()
    }
    pub fn config(&self) -> &EnvConfig {
        self.worlds[0].env.config()
    }
    pub fn layout(&self) -> ObsLayout {
        self.layout
    }
    pub fn command(&self) -> Command {
        self.command
    }
    pub fn autoreset(&self) -> Autoreset {
        self.autoreset
    }
    /// World `i` (for policies that read a world's observation or peek its next step).
    pub fn env(&self, i: usize) -> &CrowdEnv {
        &self.worlds[i].env
    }
    pub fn env_mut(&mut self, i: usize) -> &mut CrowdEnv {
        &mut self.worlds[i].env
    }
    /// What the last step gave.
    pub fn out(&self) -> &StepOut {
        &self.out
    }
    /// The summary of world `i`'s episode if it ended in the last step.
    pub fn ended_summary(&self, i: usize) -> Option<&EpisodeSummary> {
        self.ended[i].as_ref()
    }
    /// The summary so far of world `i`'s episode.
    pub fn summary(&self, i: usize) -> &EpisodeSummary {
        self.worlds[i].summary.summary()
    }
    /// Whether world `i`'s episode has ended (and not been reset since).
    pub fn is_ended(&self, i: usize) -> bool {
        self.worlds[i].ended
    }
    /// The record of world `i`'s episode so far, when recording is on.
    pub fn record(&self, i: usize) -> Option<&crate::EpisodeRecord> {
        self.worlds[i].recorder.as_ref().and_then(|r| r.record())
    }
    /// Keep a full record of every episode (for rendering).
    pub fn set_recording(&mut self, on: bool) {
        for w in &mut self.worlds {
            w.recorder = on.then(Recorder::new);
        }
    }
    /// Values per world's observation (rows), or the robot's and the humans' (joint), for
    /// [`EnvConfig::max_humans`] humans.
    pub fn obs_len(&self) -> (usize, usize) {
        let h = self.config().max_humans();
        match self.layout {
            ObsLayout::Rows => (h * ROW, 0),
            ObsLayout::Joint => (JOINT_ROBOT, h * JOINT_HUMAN),
        }
    }
    /// Finite bounds that every observed value lies within: positions within the start
    /// area (the scenario's extents: spawn rules, walls and obstacles; CrowdNav's circle or
    /// square in its worlds) grown by 1 m and the fastest agent's path over the time limit,
    /// speeds within the fastest v_pref (1 % over, for ORCA's f32 overshoot), radii within
    /// the largest (the padding human's included where rows may be padded).
    /// Rows: 13 per value of a row; joint: 9 of the robot, then 5 of a human.
    pub fn bounds(&self) -> &Bounds {
        &self.bounds
    }
    /// The number of actions of the discrete action set (0 when continuous).
    pub fn n_actions(&self) -> usize {
        self.n_actions
    }
    /// Whether joint observations carry a humans mask ([`ObsOut::JointSensed`]): in every
    /// world that is not CrowdNav's ([`EnvConfig::is_crowdnav_world`]), where rows may be
    /// absent or undetected humans. CrowdNav's worlds have a real human in every row.
    pub fn masked(&self) -> bool {
        self.masked
    }
    /// The robot's lidar: `(rays, range in m)`, `None` without one.
    pub fn lidar(&self) -> Option<(usize, f64)> {
        let l = self.config().sensor.lidar?;
        Some((l.rays as usize, l.range))
    }

    /// Training cases world `i` has begun since it was seeded (its next reset without a
    /// case plays `mix(seed, resets)`).
    pub fn resets(&self, i: usize) -> u64 {
        self.worlds[i].resets
    }

    /// Sets world `i`'s count of training cases begun (what a learner resuming its worlds
    /// restores before replaying the episode in progress).
    pub fn set_resets(&mut self, i: usize, resets: u64) {
        self.worlds[i].resets = resets;
    }

    /// Steps world `i` alone with world `j`'s entry of `commands` (so a one-world command
    /// has `j = 0`), writing its observation into slot `i` of `obs`: the arithmetic of
    /// [`Worlds::step`] for one world, which a learner resuming mid-episode replays.
    pub fn step_world(
        &mut self,
        i: usize,
        commands: Commands<'_>,
        j: usize,
        obs: &mut ObsOut<'_>,
    ) -> Result<(), SimError> {
        if self.worlds[i].ended {
            return Err(SimError::invalid(
                &format!("world {i}"),
                "an ended episode",
                "reset before stepping",
            ));
        }
        let a = self.action_of(i, commands, j)?;
        self.step_one(i, Some(a), obs, None)
    }

    /// Reseeds world `i` with `seed` (its next reset without a case plays its first case).
    pub fn seed(&mut self, i: usize, seed: u64) {
        self.worlds[i].seed = seed;
        self.worlds[i].resets = 0;
    }

    /// Resets world `i` to `case` of `phase`, or to its next training case.
    pub fn reset(&mut self, i: usize, case: Option<(Phase, u64)>) -> Result<(), SimError> {
        let w = &mut self.worlds[i];
        let (phase, case) = match case {
            Some((phase, case)) if case >= phase.capacity() => {
                return Err(SimError::invalid(
                    "case",
                    case,
                    &format!("below {} for the {phase} phase", phase.capacity()),
                ));
            }
            Some(pc) => pc,
            None => {
                let case = mix(w.seed, w.resets) % Phase::Train.capacity();
                w.resets += 1;
                (Phase::Train, case)
            }
        };
        w.env.reset(phase, case)?;
        w.summary.begin(&w.env);
        if let Some(r) = w.recorder.as_mut() {
            let space = match self.command {
                Command::Discrete(s) => Some(s),
                Command::Continuous => None,
            };
            r.begin(&w.env, "python", space);
        }
        w.ended = false;
        self.ended[i] = None;
        Ok(())
    }

    /// Writes world `i`'s observation into slot `i` of `out`.
    pub fn observe(&mut self, i: usize, out: &mut ObsOut<'_>) {
        let env = &self.worlds[i].env;
        let b = &self.bounds;
        let h = env.config().max_humans();
        let slot = |i: usize, per: usize| i * per..(i + 1) * per;
        match out {
            ObsOut::Rows(buf) => write_rows(env, b, &mut self.rows, &mut buf[slot(i, h * ROW)]),
            ObsOut::Joint { robot, humans } => {
                write_robot(env, b, &mut robot[slot(i, JOINT_ROBOT)]);
                write_humans(env, b, &mut humans[slot(i, h * JOINT_HUMAN)], None);
            }
            ObsOut::JointSensed {
                robot,
                humans,
                mask,
                lidar,
            } => {
                write_robot(env, b, &mut robot[slot(i, JOINT_ROBOT)]);
                let mask = (!mask.is_empty()).then(|| &mut mask[slot(i, h)]);
                write_humans(env, b, &mut humans[slot(i, h * JOINT_HUMAN)], mask);
                if let (Some(ranges), Some((n, range))) = (env.lidar(), self.lidar()) {
                    for (o, v) in lidar[slot(i, n)].iter_mut().zip(ranges) {
                        *o = v.clamp(0.0, range);
                    }
                }
            }
        }
    }

    /// The command of world `i` as an action, or why it is refused.
    fn action(&mut self, i: usize, commands: Commands<'_>) -> Result<Action, SimError> {
        self.action_of(i, commands, i)
    }

    /// Entry `j` of `commands` as world `i`'s action, or why it is refused.
    fn action_of(
        &mut self,
        i: usize,
        commands: Commands<'_>,
        j: usize,
    ) -> Result<Action, SimError> {
        let w = &mut self.worlds[i];
        let v_pref = w.env.robot().v_pref;
        match (self.command, commands) {
            (Command::Discrete(space), Commands::Discrete(a)) => {
                if w.actions_v_pref != v_pref {
                    w.actions = space.build(v_pref);
                    w.actions_v_pref = v_pref;
                }
                let k = a[j];
                if k < 0 || k as usize >= w.actions.len() {
                    return Err(SimError::invalid(
                        &format!("action[{i}]"),
                        k,
                        &format!(
                            "an integer in 0..{} (the {} action set)",
                            w.actions.len(),
                            space.as_str()
                        ),
                    ));
                }
                Ok(w.actions[k as usize])
            }
            (Command::Continuous, Commands::Continuous(a)) => {
                let (a0, a1) = (a[2 * j], a[2 * j + 1]);
                if !(a0.is_finite() && a1.is_finite()) {
                    return Err(SimError::invalid(
                        &format!("action[{i}]"),
                        format!("[{a0}, {a1}]"),
                        "finite numbers in [-1, 1]",
                    ));
                }
                Ok(continuous_action(w.env.config().kinematics, v_pref, a0, a1))
            }
            _ => Err(SimError::invalid(
                "action",
                "of the other kind",
                "indices for a discrete env, two floats per world for a continuous one",
            )),
        }
    }

    /// Steps every world with its command, writing observations into `obs` (and, with
    /// SAME_STEP, the last observation of each episode that ended into `final_obs`). All
    /// commands are checked before any world moves.
    pub fn step(
        &mut self,
        commands: Commands<'_>,
        obs: &mut ObsOut<'_>,
        mut final_obs: Option<&mut ObsOut<'_>>,
    ) -> Result<(), SimError> {
        let n = self.worlds.len();
        let mut actions = Vec::with_capacity(n);
        for i in 0..n {
            if self.worlds[i].ended {
                match self.autoreset {
                    Autoreset::NextStep => {
                        actions.push(None);
                        continue;
                    }
                    _ => {
                        return Err(SimError::invalid(
                            &format!("world {i}"),
                            "an ended episode",
                            "reset before stepping (reset(), or reset(options={\"reset_mask\": …}))",
                        ));
                    }
                }
            }
            actions.push(Some(self.action(i, commands)?));
        }
        for (i, a) in actions.into_iter().enumerate() {
            self.step_one(i, a, obs, final_obs.as_deref_mut())?;
        }
        Ok(())
    }

    fn step_one(
        &mut self,
        i: usize,
        action: Option<Action>,
        obs: &mut ObsOut<'_>,
        final_obs: Option<&mut ObsOut<'_>>,
    ) -> Result<(), SimError> {
        self.ended[i] = None;
        let Some(action) = action else {
            self.reset(i, None)?;
            self.set_out(i, 0.0, 5, f64::NAN, false, false);
            self.observe(i, obs);
            return Ok(());
        };
        let w = &mut self.worlds[i];
        let robot_before = *w.env.robot();
        let result: StepResult = w.env.step(&action);
        let info = StepInfo {
            action,
            result,
            robot_before,
            annotation: None,
        };
        w.summary.record(&w.env, &info);
        if let Some(r) = w.recorder.as_mut() {
            r.push(&w.env, &info);
        }
        let reward_cfg = &w.env.config().reward;
        let trains_apart = reward_cfg.shaping || reward_cfg.potential.is_some();
        let reward = if trains_apart {
            result.train_reward
        } else {
            result.reward
        };
        let truncated = result.event == Event::Timeout;
        let terminated = result.done && !truncated;
        self.set_out(
            i,
            reward,
            event_code(&result.event),
            result.dmin,
            terminated,
            truncated,
        );
        if result.done {
            self.worlds[i].ended = true;
            self.ended[i] = Some(self.worlds[i].summary.summary().clone());
            if self.autoreset == Autoreset::SameStep {
                if let Some(f) = final_obs {
                    self.observe(i, f);
                }
                let summary = self.ended[i].take();
                self.reset(i, None)?;
                self.ended[i] = summary;
            }
        }
        self.observe(i, obs);
        Ok(())
    }

    fn set_out(&mut self, i: usize, reward: f64, event: u8, dmin: f64, term: bool, trunc: bool) {
        let o = &mut self.out;
        o.reward[i] = reward;
        o.event[i] = event;
        o.dmin[i] = dmin;
        o.terminated[i] = term;
        o.truncated[i] = trunc;
    }
}

/// SARL's rows of the humans `env`'s robot observes, then [`padding_human`]'s rows up to
/// `slot`'s length, clamped to `b` (`rows`: scratch).
fn write_rows(env: &CrowdEnv, b: &Bounds, rows: &mut Vec<f32>, slot: &mut [f32]) {
    rows.clear();
    let r = env.robot();
    let goal = (r.gx, r.gy);
    let unicycle = env.config().kinematics.has_heading();
    rotate_into(r, goal, env.observed_humans(), unicycle, rows);
    if rows.len() < slot.len() {
        let pad = padding_human(r, goal);
        while rows.len() < slot.len() {
            rotate_into(r, goal, &[pad], unicycle, rows);
        }
    }
    for (o, v) in slot.chunks_exact_mut(ROW).zip(rows.chunks_exact(ROW)) {
        for c in 0..ROW {
            o[c] = v[c].clamp(b.lo32[c], b.hi32[c]);
        }
    }
}

/// `env`'s joint observation clamped to `b`, as [`Worlds::observe`] writes a world's slot:
/// the robot's 9 values, each observed human's 5 in its row (zeros elsewhere) and, when
/// given, the mask of real rows. For a policy that acts on one env with what a vector
/// env's learner saw.
pub fn write_joint(
    env: &CrowdEnv,
    b: &Bounds,
    robot: &mut [f64],
    humans: &mut [f64],
    mask: Option<&mut [bool]>,
) {
    write_robot(env, b, robot);
    write_humans(env, b, humans, mask);
}

/// The robot's joint values, clamped to `b`.
fn write_robot(env: &CrowdEnv, b: &Bounds, slot: &mut [f64]) {
    let r = env.robot();
    let vals = [
        r.px, r.py, r.vx, r.vy, r.radius, r.gx, r.gy, r.v_pref, r.theta,
    ];
    for (c, (o, v)) in slot.iter_mut().zip(vals).enumerate() {
        *o = v.clamp(b.lo[c], b.hi[c]);
    }
}

/// Human `k`'s joint values in row `k` as the robot's sensor gives them (clamped to `b`),
/// zeros for the rows of humans absent or not detected; `mask` says which rows are real.
fn write_humans(env: &CrowdEnv, b: &Bounds, slot: &mut [f64], mut mask: Option<&mut [bool]>) {
    slot.fill(0.0);
    if let Some(m) = mask.as_deref_mut() {
        m.fill(false);
    }
    let truth = env.human_observables().len();
    let seen = env.observed_humans();
    // The sensor gives every human (all seen, or their last seen states), or only the
    // detected ones, in human order.
    let detected = env.detected().filter(|_| seen.len() != truth);
    let mut next = seen.iter();
    for k in 0..truth {
        if detected.is_some_and(|d| !d[k]) {
            continue;
        }
        let Some(s) = next.next() else { break };
        let vals = [s.px, s.py, s.vx, s.vy, s.radius];
        let row = &mut slot[k * JOINT_HUMAN..(k + 1) * JOINT_HUMAN];
        for (c, (o, v)) in row.iter_mut().zip(vals).enumerate() {
            *o = v.clamp(b.lo[JOINT_ROBOT + c], b.hi[JOINT_ROBOT + c]);
        }
        if let Some(m) = mask.as_deref_mut() {
            m[k] = true;
        }
    }
}

/// Distance (m) of [`padding_human`] from the robot: learn's `PLACEHOLDER_DISTANCE`.
pub const PADDING_DISTANCE: f64 = 10.0;
/// Radius (m) of [`padding_human`], as learn's placeholder.
pub const PADDING_RADIUS: f64 = 0.3;

/// The human of SARL's padding rows: at rest, [`PADDING_DISTANCE`] behind `robot` (away from
/// `goal`; below it when the robot is at its goal), radius 0.3 m — the placeholder with which
/// the value networks score a world without humans (`herd_learn::encoder::placeholder`).
pub fn padding_human(robot: &FullState, goal: (f64, f64)) -> ObservableState {
    let (gx, gy) = (goal.0 - robot.px, goal.1 - robot.py);
    let d = crate::state::norm(gx, gy);
    let (ux, uy) = if d > 0.0 {
        (gx / d, gy / d)
    } else {
        (0.0, 1.0)
    };
    ObservableState {
        px: robot.px - PADDING_DISTANCE * ux,
        py: robot.py - PADDING_DISTANCE * uy,
        vx: 0.0,
        vy: 0.0,
        radius: PADDING_RADIUS,
    }
}

/// The longest holonomic command kept as it is (see the module doc).
pub const MAX_COMMAND: f64 = 1.01;

/// A continuous command `[a₀, a₁] ∈ [−1, 1]²` as an action (see the module doc). For the
/// robots of changes (DS-RNN's and CrowdNav++'s unicycles, the TurtleBot) it is
/// `Delta { dv, dr }` scaled to their limits ([`Kinematics::delta_limits`]): `dr = a₁·dr_max`,
/// `dv = a₀·dv_max` for `a₀ ≥ 0` and `−a₀·dv_min` below, so 0 is no change even where the
/// range is not symmetric (CrowdNav++'s `[−0.1, 0.087]`).
pub fn continuous_action(kinematics: Kinematics, v_pref: f64, a0: f32, a1: f32) -> Action {
    let a0 = a0.clamp(-1.0, 1.0) as f64;
    let a1 = a1.clamp(-1.0, 1.0) as f64;
    match kinematics {
        Kinematics::Holonomic => {
            let len = a0.hypot(a1);
            let scale = if len > MAX_COMMAND { 1.0 / len } else { 1.0 };
            Action::XY {
                vx: a0 * scale * v_pref,
                vy: a1 * scale * v_pref,
            }
        }
        Kinematics::Unicycle => Action::Rot {
            v: (a0 + 1.0) / 2.0 * v_pref,
            r: a1 * MAX_TURN,
        },
        Kinematics::DsrnnUnicycle | Kinematics::CrowdnavPpUnicycle | Kinematics::Turtlebot => {
            let Some(l) = kinematics.delta_limits() else {
                return Action::Delta { dv: 0.0, dr: 0.0 };
            };
            let dv = if a0 >= 0.0 { a0 * l.dv.1 } else { -a0 * l.dv.0 };
            Action::Delta { dv, dr: a1 * l.dr }
        }
    }
}

/// The bounds of [`Worlds::bounds`].
fn bounds(cfg: &EnvConfig, layout: ObsLayout) -> Bounds {
    let human_v = if cfg.randomize_attributes {
        1.5
    } else {
        cfg.human_v_pref
    };
    let v = cfg.robot_v_pref.max(human_v) * MAX_COMMAND;
    let mut r = if cfg.randomize_attributes {
        0.5f64
    } else {
        cfg.human_radius
    }
    .max(cfg.robot_radius);
    if !cfg.is_crowdnav_world() {
        // Rows of absent or undetected humans hold the padding human.
        r = r.max(PADDING_RADIUS);
    }
    let p = extent(cfg) + 1.0 + v * cfg.time_limit;
    let d = 2.0 * std::f64::consts::SQRT_2 * p;
    let turn = 4.0 * std::f64::consts::PI;
    let (lo, hi): (Vec<f64>, Vec<f64>) = match layout {
        // dg, v_pref, θ', r, vx, vy, px¹, py¹, vx¹, vy¹, r¹, d¹, r + r¹
        ObsLayout::Rows => [
            (0.0, d),
            (0.0, v),
            (-turn, turn),
            (0.0, r),
            (-v, v),
            (-v, v),
            (-d, d),
            (-d, d),
            (-v, v),
            (-v, v),
            (0.0, r),
            (0.0, d),
            (0.0, 2.0 * r),
        ]
        .into_iter()
        .unzip(),
        // px, py, vx, vy, r, gx, gy, v_pref, θ; then px, py, vx, vy, r
        ObsLayout::Joint => [
            (-p, p),
            (-p, p),
            (-v, v),
            (-v, v),
            (0.0, r),
            (-p, p),
            (-p, p),
            (0.0, v),
            (-turn, turn),
            (-p, p),
            (-p, p),
            (-v, v),
            (-v, v),
            (0.0, r),
        ]
        .into_iter()
        .unzip(),
    };
    let lo32 = lo.iter().map(|&x| x as f32).collect();
    let hi32 = hi.iter().map(|&x| x as f32).collect();
    Bounds { lo, hi, lo32, hi32 }
}

/// How far (m, per axis) from the origin anything of `cfg` starts, aims or is observed at
/// the start: CrowdNav's `circle_radius.max(square_width)` where a spawn rule is CrowdNav's
/// (all of it in CrowdNav's worlds, so their bounds keep their bytes), and beyond it the
/// scenario's own extents: a spawn circle's radius and noise, spawn rectangles, the robot's
/// square or fixed points, every wall, polygon and box (random boxes: their corners' range
/// and largest side), DS-RNN's never-seen humans ([`NEVER_SEEN`]) and 5σ of sensor noise.
fn extent(cfg: &EnvConfig) -> f64 {
    let s = &cfg.spawn;
    let mut e = cfg.layout_extent();
    if s.humans == HumanSpawn::Crowdnav || s.robot == RobotSpawn::Crowdnav {
        e = e.max(cfg.circle_radius.max(cfg.square_width));
    }
    if !cfg.sensor.is_default() {
        if cfg.sensor.unseen == Unseen::LastSeen {
            e = e.max(NEVER_SEEN.px.abs()).max(NEVER_SEEN.py.abs());
        }
        e += 5.0 * cfg.sensor.noise_std;
    }
    e
}
