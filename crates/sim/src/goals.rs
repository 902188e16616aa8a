//! How humans' goals change during an episode (`[env.goals]`, WORLDS.md §5), after everyone
//! has moved (the successors' step order: observe, then change goals):
//! - **random**: at every step that reaches a multiple of `random_every` seconds (counted
//!   in steps, k·dt, so the clock's rounding cannot skip one; or, with
//!   `exact_time_quirk`, only when `t % every == 0` holds exactly in floats, which with
//!   dt = 0.1 it never does), each moving human draws a new goal with probability
//!   `random_p`;
//! - **at the goal** (within its radius of it): `stay` (CrowdNav), `new_goal` (DS-RNN),
//!   or `replace` (CrowdNav++: a new human spawned in its place, start and goal);
//! - **unstick** (HEIGHT): every 10 steps, a human whose mean speed over its last ≤ 20
//!   steps is below 0.1 m/s gets a new goal.
//!
//! A new goal is drawn by the spawn rule; for CrowdNav's circle, on the circle of
//! `circle_radius` with its noise. Draws come from a ChaCha8 stream seeded by
//! `mix(seed, GOAL_STREAM)`; a new goal or human is redrawn (up to 1,000 times, then the
//! goal stays) while it is too close to another agent, as at the start.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::config::{EnvConfig, ScenarioKind};
use crate::layout::{AtGoal, HumanSpawn};
use crate::policy::mix;
use crate::state::{FullState, norm};

/// Salt of the goal changes' stream.
pub const GOAL_STREAM: u64 = 0x676f_616c_735f_5f5f;
/// Steps between unstick checks and the speeds averaged (HEIGHT).
pub const UNSTICK_EVERY: u64 = 10;
pub const UNSTICK_WINDOW: usize = 20;
/// Mean speed (m/s) below which a human counts as stuck.
pub const UNSTICK_SPEED: f64 = 0.1;
/// Tries at a goal clear of the other agents before the old one is kept.
const GOAL_DRAWS: u32 = 1_000;

/// The goal changes' state within an episode.
#[derive(Clone, Debug)]
pub struct GoalChanges {
    on: bool,
    rng: ChaCha8Rng,
    steps: u64,
    /// Each human's recent speeds (a ring of `UNSTICK_WINDOW`).
    speeds: Vec<[f64; UNSTICK_WINDOW]>,
}

impl Default for GoalChanges {
    fn default() -> Self {
        GoalChanges {
            on: false,
            rng: ChaCha8Rng::seed_from_u64(0),
            steps: 0,
            speeds: Vec::new(),
        }
    }
}

impl GoalChanges {
    /// Whether goals never change (CrowdNav).
    pub fn is_off(&self) -> bool {
        !self.on
    }

    /// A new episode of seed `seed` with `humans` humans.
    pub fn reset(&mut self, cfg: &EnvConfig, seed: u64, humans: usize) {
        self.on = !cfg.goals.is_default();
        if !self.on {
            return;
        }
        self.rng = ChaCha8Rng::seed_from_u64(mix(seed, GOAL_STREAM));
        self.steps = 0;
        self.speeds.clear();
        self.speeds.resize(humans, [f64::NAN; UNSTICK_WINDOW]);
    }

    /// The changes after a step that ended at time `t` (s); `humans` are the moving ones,
    /// `actions` their velocities of the step; a replacement keeps clear of `robot` too.
    pub fn apply(
        &mut self,
        cfg: &EnvConfig,
        t: f64,
        humans: &mut [FullState],
        actions: &[(f64, f64)],
        robot: &FullState,
    ) {
        let g = &cfg.goals;
        self.steps += 1;
        let slot = (self.steps as usize - 1) % UNSTICK_WINDOW;
        for (i, &(vx, vy)) in actions.iter().enumerate().take(humans.len()) {
            self.speeds[i][slot] = norm(vx, vy);
        }
        let random_now = g.random_every.is_some_and(|every| {
            if g.exact_time_quirk {
                t % every == 0.0
            } else {
                // By the step count, which does not drift as the summed clock does.
                let per = every / cfg.time_step;
                let k = self.steps as f64;
                (k / per + 1e-9).floor() > ((k - 1.0) / per + 1e-9).floor()
            }
        });
        let unstick_now = g.unstick && self.steps.is_multiple_of(UNSTICK_EVERY);
        for i in 0..humans.len() {
            let h = humans[i];
            let arrived = norm(h.gx - h.px, h.gy - h.py) < h.radius;
            let random = random_now && self.rng.random::<f64>() < g.random_p;
            let stuck = unstick_now && self.mean_speed(i) < UNSTICK_SPEED;
            if arrived && g.at_goal == AtGoal::Replace {
                if let Some((p, goal)) = self.draw(cfg, humans, i, Some(robot)) {
                    let hu = &mut humans[i];
                    (hu.px, hu.py, hu.vx, hu.vy) = (p[0], p[1], 0.0, 0.0);
                    (hu.gx, hu.gy) = (goal[0], goal[1]);
                }
            } else if (random || stuck || (arrived && g.at_goal == AtGoal::NewGoal))
                && let Some((_, goal)) = self.draw(cfg, humans, i, None)
            {
                (humans[i].gx, humans[i].gy) = (goal[0], goal[1]);
            }
        }
    }

    fn mean_speed(&self, i: usize) -> f64 {
        let seen: Vec<f64> = self.speeds[i]
            .iter()
            .copied()
            .filter(|v| !v.is_nan())
            .collect();
        seen.iter().sum::<f64>() / seen.len().max(1) as f64
    }

    /// A goal for human `i` by the spawn rule, clear of the others' goals; with `fresh`
    /// (a replacement, given the robot) a start too, clear of every agent's position.
    fn draw(
        &mut self,
        cfg: &EnvConfig,
        humans: &[FullState],
        i: usize,
        fresh: Option<&FullState>,
    ) -> Option<([f64; 2], [f64; 2])> {
        let me = humans[i];
        let gap = cfg.reward.discomfort_dist;
        (0..GOAL_DRAWS).find_map(|_| {
            let (start, goal) = self.by_rule(cfg, &me);
            let p = if fresh.is_some() {
                start
            } else {
                [me.px, me.py]
            };
            let apart = |o: &FullState, pos: bool| {
                let min = me.radius + o.radius + gap;
                norm(goal[0] - o.gx, goal[1] - o.gy) >= min
                    && (!pos || norm(p[0] - o.px, p[1] - o.py) >= min)
            };
            let clear = humans
                .iter()
                .enumerate()
                .all(|(j, o)| j == i || apart(o, fresh.is_some()))
                && fresh.is_none_or(|r| apart(r, true));
            clear.then_some((p, goal))
        })
    }

    fn by_rule(&mut self, cfg: &EnvConfig, me: &FullState) -> ([f64; 2], [f64; 2]) {
        let rng = &mut self.rng;
        let on_circle = |rng: &mut ChaCha8Rng, radius: f64, noise: f64, offset: f64| {
            let a = rng.random::<f64>() * std::f64::consts::TAU;
            let nx = (rng.random::<f64>() - offset) * noise;
            let ny = (rng.random::<f64>() - offset) * noise;
            let p = [radius * a.cos() + nx, radius * a.sin() + ny];
            (p, [-p[0], -p[1]])
        };
        match &cfg.spawn.humans {
            HumanSpawn::Crowdnav => match cfg.scenario {
                ScenarioKind::Circle => on_circle(rng, cfg.circle_radius, me.v_pref, 0.5),
                ScenarioKind::Square => {
                    let w = cfg.square_width;
                    let side = |rng: &mut ChaCha8Rng| {
                        [
                            (rng.random::<f64>() - 0.5) * w,
                            (rng.random::<f64>() - 0.5) * w,
                        ]
                    };
                    (side(rng), side(rng))
                }
            },
            HumanSpawn::Circle {
                radius,
                noise,
                positive_noise,
                ..
            } => on_circle(
                rng,
                *radius,
                *noise,
                if *positive_noise { 0.0 } else { 0.5 },
            ),
            HumanSpawn::Regions { starts, goals, .. } => {
                let k = rng.random_range(0..starts.len());
                let pick = |rng: &mut ChaCha8Rng, r: &[f64; 4]| {
                    [
                        r[0] + rng.random::<f64>() * (r[2] - r[0]),
                        r[1] + rng.random::<f64>() * (r[3] - r[1]),
                    ]
                };
                (pick(rng, &starts[k]), pick(rng, &goals[k]))
            }
        }
    }
}
