//! Running episodes: a policy in an environment, over the cases of a phase.

use crate::env::CrowdEnv;
use crate::error::SimError;
use crate::metrics::EpisodeSummary;
use crate::policy::RobotPolicy;
use crate::record::{EpisodeRecord, Frame, Kin, StepRecord};
use crate::reward::{Event, Outcome};
use crate::scenario::Phase;
use crate::state::{FullState, norm};

/// The discount factor γ of SPEC §5 and §8 (per second at 1 m/s: exponent `t·dt·v_pref`).
pub const GAMMA: f64 = 0.9;

fn kin(s: &FullState) -> Kin {
    [s.px, s.py, s.vx, s.vy]
}

fn frame(env: &CrowdEnv) -> Frame {
    Frame {
        t: env.global_time(),
        robot: kin(env.robot()),
        humans: env.humans().iter().map(kin).collect(),
    }
}

/// Runs case `case` of `phase` to its end. Returns its summary, and its full record when
/// `record` is true; fails only if the case's scene cannot be drawn. An action with a NaN or ∞ ends the episode as a Collision: a policy bug
/// must not poison the world.
pub fn run_episode(
    env: &mut CrowdEnv,
    policy: &mut dyn RobotPolicy,
    phase: Phase,
    case: u64,
    record: bool,
) -> Result<(EpisodeSummary, Option<EpisodeRecord>), SimError> {
    env.reset(phase, case)?;
    policy.begin_episode(env.seed());
    let dt = env.config().time_step;
    let v_pref = env.robot().v_pref;
    let mut frames = Vec::new();
    let mut steps = Vec::new();
    if record {
        frames.push(frame(env));
    }
    let mut summary = EpisodeSummary {
        case,
        seed: env.seed(),
        outcome: Outcome::Timeout,
        steps: 0,
        time: 0.0,
        discounted_reward: 0.0,
        danger_steps: 0,
        danger_dmin_sum: 0.0,
        path_length: 0.0,
    };
    loop {
        let action = policy.act(env);
        let (px, py) = (env.robot().px, env.robot().py);
        let result = if action.is_finite() {
            env.step(&action)
        } else {
            crate::env::StepResult {
                event: Event::Collision,
                reward: env.config().reward.collision_penalty,
                train_reward: env.config().reward.collision_penalty,
                done: true,
            }
        };
        let t = summary.steps as f64;
        summary.discounted_reward += GAMMA.powf(t * dt * v_pref) * result.reward;
        summary.steps += 1;
        summary.path_length += norm(env.robot().px - px, env.robot().py - py);
        if let Event::Danger { dmin } = result.event {
            summary.danger_steps += 1;
            summary.danger_dmin_sum += dmin;
        }
        if record {
            steps.push(StepRecord {
                action,
                reward: result.reward,
                event: result.event,
                annotation: policy.annotation(),
            });
            frames.push(frame(env));
        }
        if let Some(outcome) = result.event.outcome() {
            summary.outcome = outcome;
            break;
        }
    }
    summary.time = env.global_time();
    let rec = record.then(|| EpisodeRecord {
        policy: policy.name().to_string(),
        phase,
        case,
        seed: env.seed(),
        env: env.config().clone(),
        robot_radius: env.robot().radius,
        robot_goal: [env.robot().gx, env.robot().gy],
        human_radii: env.humans().iter().map(|h| h.radius).collect(),
        human_goals: env.humans().iter().map(|h| [h.gx, h.gy]).collect(),
        frames,
        steps,
        outcome: summary.outcome,
    });
    Ok((summary, rec))
}
