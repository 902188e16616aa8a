//! The episode loop: a policy in an environment, one case to its end, observed.
//!
//! [`play_episode`] is the only loop that steps a world under a policy: evaluation, the
//! trainer's rollouts and the recorders all run through it and differ only in what
//! [`EpisodeObserver`]s they pass. [`SummaryObserver`] accumulates the [`EpisodeSummary`]
//! (with `γ` = [`GAMMA`] unless told otherwise), [`Recorder`] the [`EpisodeRecord`]; the
//! learning crate's `Trace` is a third. An action with a NaN or ∞ ends the episode as a
//! Collision without moving the world: a policy bug must not poison it.

use crate::actions::ActionSpace;
use crate::env::{CrowdEnv, StepResult};
use crate::error::SimError;
use crate::metrics::{EpisodeSummary, IntrusionCounter};
use crate::policy::RobotPolicy;
use crate::record::{EpisodeRecord, Frame, StepAnnotation, StepRecord};
use crate::reward::{Event, Outcome};
use crate::scenario::Phase;
use crate::state::{Action, FullState, norm};

/// The discount factor γ of SPEC §5 and §8 (per second at 1 m/s: exponent `t·dt·v_pref`):
/// the lookahead's default and the metrics' discount.
pub const GAMMA: f64 = 0.9;

/// One step as the loop saw it.
#[derive(Clone, Debug)]
pub struct StepInfo {
    /// The policy's action (the world fits it to the robot's kinematics).
    pub action: Action,
    pub result: StepResult,
    /// The robot before the step.
    pub robot_before: FullState,
    /// The policy's annotation of the decision, when an observer asked for it.
    pub annotation: Option<StepAnnotation>,
}

/// Something that watches an episode.
pub trait EpisodeObserver {
    /// The first state, after the reset.
    fn start(&mut self, _env: &CrowdEnv, _policy: &dyn RobotPolicy) {}
    /// One step; `env` is the world after it.
    fn step(&mut self, _env: &CrowdEnv, _step: &StepInfo) {}
    /// Whether this observer reads annotations (they cost a copy per step).
    fn wants_annotation(&self) -> bool {
        false
    }
}

/// Plays case `case` of `phase` with `policy` until its end, telling every observer. Fails
/// only if the case's scene cannot be drawn.
pub fn play_episode(
    env: &mut CrowdEnv,
    policy: &mut dyn RobotPolicy,
    phase: Phase,
    case: u64,
    observers: &mut [&mut dyn EpisodeObserver],
) -> Result<Outcome, SimError> {
    env.reset(phase, case)?;
    policy.begin_episode(env.seed());
    for o in observers.iter_mut() {
        o.start(env, policy);
    }
    let annotate = observers.iter().any(|o| o.wants_annotation());
    loop {
        let action = policy.act(env);
        let robot_before = *env.robot();
        let result = if action.is_finite() {
            env.step(&action)
        } else {
            let penalty = env.config().reward.collision_penalty;
            StepResult {
                event: Event::Collision,
                reward: penalty,
                train_reward: penalty,
                done: true,
                dmin: f64::NAN,
            }
        };
        let info = StepInfo {
            action,
            result,
            robot_before,
            annotation: if annotate { policy.annotation() } else { None },
        };
        for o in observers.iter_mut() {
            o.step(env, &info);
        }
        if let Some(outcome) = result.event.outcome() {
            return Ok(outcome);
        }
    }
}

/// Accumulates an episode's [`EpisodeSummary`] (SPEC §8).
#[derive(Clone, Debug)]
pub struct SummaryObserver {
    /// Discount of the summary's reward.
    pub gamma: f64,
    summary: EpisodeSummary,
    dt: f64,
    v_pref: f64,
    /// The intrusion ratio's counter, in worlds with `intrusion_metric` (kept across
    /// episodes, so its ring is allocated once).
    intrusion: Option<IntrusionCounter>,
}

impl SummaryObserver {
    /// A summary discounting by `gamma` (use [`GAMMA`] for SPEC's metrics).
    pub fn new(gamma: f64) -> Self {
        SummaryObserver {
            gamma,
            summary: EpisodeSummary {
                case: 0,
                seed: 0,
                outcome: Outcome::Timeout,
                steps: 0,
                time: 0.0,
                discounted_reward: 0.0,
                danger_steps: 0,
                danger_dmin_sum: 0.0,
                path_length: 0.0,
                collider: None,
                obstacle_world: false,
                intrusion_steps: None,
            },
            dt: 0.0,
            v_pref: 0.0,
            intrusion: None,
        }
    }

    /// The summary so far (the whole episode's once it ended).
    pub fn summary(&self) -> &EpisodeSummary {
        &self.summary
    }
}

impl SummaryObserver {
    /// Starts a new summary at the first state of `env` (what [`EpisodeObserver::start`]
    /// does, for loops that step a world without a [`RobotPolicy`], like the Python envs').
    pub fn begin(&mut self, env: &CrowdEnv) {
        let counter = self.intrusion.take();
        *self = SummaryObserver::new(self.gamma);
        if let Some(metric) = env.config().intrusion_metric {
            let mut c = counter
                .filter(|c| c.metric() == metric)
                .unwrap_or_else(|| IntrusionCounter::new(metric));
            c.begin(env.robot(), env.humans(), env.detected());
            self.summary.intrusion_steps = Some(0);
            self.intrusion = Some(c);
        }
        self.summary.case = env.case();
        self.summary.seed = env.seed();
        self.dt = env.config().time_step;
        self.v_pref = env.robot().v_pref;
        self.summary.obstacle_world = !env.obstacles().is_empty();
    }

    /// Adds one step (`env` is the world after it).
    pub fn record(&mut self, env: &CrowdEnv, step: &StepInfo) {
        let s = &mut self.summary;
        let t = s.steps as f64;
        s.discounted_reward += self.gamma.powf(t * self.dt * self.v_pref) * step.result.reward;
        s.steps += 1;
        let (px, py) = (step.robot_before.px, step.robot_before.py);
        s.path_length += norm(env.robot().px - px, env.robot().py - py);
        if let Event::Danger { dmin } = step.result.event {
            s.danger_steps += 1;
            s.danger_dmin_sum += dmin;
        }
        if let Some(outcome) = step.result.event.outcome() {
            s.outcome = outcome;
            s.time = env.global_time();
            s.collider = step.result.event.collider().filter(|_| s.obstacle_world);
        }
        if let Some(c) = &mut self.intrusion {
            c.step(env.robot(), env.humans(), env.detected(), step.result.done);
            s.intrusion_steps = Some(c.count());
        }
    }
}

impl EpisodeObserver for SummaryObserver {
    fn start(&mut self, env: &CrowdEnv, _policy: &dyn RobotPolicy) {
        self.begin(env);
    }

    fn step(&mut self, env: &CrowdEnv, step: &StepInfo) {
        self.record(env, step);
    }
}

/// Records every frame and step of an episode ([`EpisodeRecord`]).
#[derive(Clone, Debug, Default)]
pub struct Recorder {
    record: Option<EpisodeRecord>,
}

impl Recorder {
    pub fn new() -> Self {
        Recorder::default()
    }

    /// The record of the last episode (complete once it ended).
    pub fn take(&mut self) -> Option<EpisodeRecord> {
        self.record.take()
    }
}

impl Recorder {
    /// Starts a record of the episode `env` has just been reset to, driven by the policy
    /// `policy` picking from `action_space` (what [`EpisodeObserver::start`] does, for loops
    /// without a [`RobotPolicy`]).
    pub fn begin(&mut self, env: &CrowdEnv, policy: &str, action_space: Option<ActionSpace>) {
        self.record = Some(EpisodeRecord {
            version: crate::record::RECORD_VERSION,
            policy: policy.to_string(),
            phase: env.phase(),
            case: env.case(),
            seed: env.seed(),
            env: env.config().clone(),
            action_space,
            robot_radius: env.robot().radius,
            robot_goal: [env.robot().gx, env.robot().gy],
            human_radii: env.humans().iter().map(|h| h.radius).collect(),
            human_goals: env.humans().iter().map(|h| [h.gx, h.gy]).collect(),
            obstacles: env
                .obstacles()
                .iter()
                .map(|o| o.vertices().to_vec())
                .collect(),
            frames: vec![Frame::of(env)],
            steps: Vec::new(),
            outcome: Outcome::Timeout,
        });
    }

    /// The record so far.
    pub fn record(&self) -> Option<&EpisodeRecord> {
        self.record.as_ref()
    }

    /// Adds one step (`env` is the world after it).
    pub fn push(&mut self, env: &CrowdEnv, step: &StepInfo) {
        let Some(rec) = self.record.as_mut() else {
            return;
        };
        rec.steps.push(StepRecord {
            action: step.action,
            reward: step.result.reward,
            event: step.result.event,
            annotation: step.annotation.clone(),
        });
        rec.frames.push(Frame::of(env));
        if let Some(outcome) = step.result.event.outcome() {
            rec.outcome = outcome;
        }
    }
}

impl EpisodeObserver for Recorder {
    fn start(&mut self, env: &CrowdEnv, policy: &dyn RobotPolicy) {
        self.begin(env, policy.name(), policy.action_space());
    }

    fn step(&mut self, env: &CrowdEnv, step: &StepInfo) {
        self.push(env, step);
    }

    fn wants_annotation(&self) -> bool {
        true
    }
}

/// Runs case `case` of `phase` to its end. Returns its summary (SPEC's γ), and its full
/// record when `record` is true; fails only if the case's scene cannot be drawn.
pub fn run_episode(
    env: &mut CrowdEnv,
    policy: &mut dyn RobotPolicy,
    phase: Phase,
    case: u64,
    record: bool,
) -> Result<(EpisodeSummary, Option<EpisodeRecord>), SimError> {
    let mut summary = SummaryObserver::new(GAMMA);
    let mut recorder = Recorder::new();
    if record {
        play_episode(env, policy, phase, case, &mut [&mut summary, &mut recorder])?;
    } else {
        play_episode(env, policy, phase, case, &mut [&mut summary])?;
    }
    Ok((summary.summary().clone(), recorder.take()))
}
