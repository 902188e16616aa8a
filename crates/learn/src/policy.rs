//! `SarlPolicy`: the value-based robot policy with one-step lookahead (paper eq. 5).
//!
//! For each candidate action a: the robot's next state by its kinematics; each human's next
//! state by the constant-velocity model (`p + v·dt`, same v) or, with `query_env`, by the
//! true simulator step; the reward R(J_t, a) on those predicted states (end-point distances,
//! SPEC §3 constants, no timeout); then `value(a) = R + γ^{dt·v_pref}·V(J_{t+dt})`. All
//! candidates go through the network in one batched forward pass; the first maximum wins.
//! At the goal the robot stops. In training, with probability ε the action is uniform over
//! the action set (stop included).
//!
//! A world with no humans is scored with one placeholder human at rest 10 m behind the robot
//! (away from the goal, radius 0.3): SARL needs at least one row per sample, and a distant
//! human is the in-distribution way of saying "nobody near".

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use herd_nn::{Sarl, Workspace};
use herd_sim::observe::rotate_into;
use herd_sim::policy::mix;
use herd_sim::reward::Event;
use herd_sim::state::norm;
use herd_sim::{Action, CrowdEnv, FullState, ObservableState, RobotPolicy, StepAnnotation};

use crate::config::{Lookahead, PolicyConfig};

/// Distance (m) of the placeholder human used when the world has no humans.
pub const PLACEHOLDER_DISTANCE: f64 = 10.0;

/// The robot-centric rows of a joint state for `goal`, appended to `out`; returns the number
/// of rows (at least 1: see the module doc for the no-human placeholder).
pub fn joint_rows(
    robot: &FullState,
    goal: (f64, f64),
    humans: &[ObservableState],
    unicycle: bool,
    out: &mut Vec<f32>,
) -> usize {
    if humans.is_empty() {
        let gx = goal.0 - robot.px;
        let gy = goal.1 - robot.py;
        let d = norm(gx, gy);
        let (ux, uy) = if d > 0.0 {
            (gx / d, gy / d)
        } else {
            (0.0, 1.0)
        };
        let placeholder = [ObservableState {
            px: robot.px - PLACEHOLDER_DISTANCE * ux,
            py: robot.py - PLACEHOLDER_DISTANCE * uy,
            vx: 0.0,
            vy: 0.0,
            radius: 0.3,
        }];
        rotate_into(robot, goal, &placeholder, unicycle, out);
        1
    } else {
        rotate_into(robot, goal, humans, unicycle, out);
        humans.len()
    }
}

/// The robot's state after `action` for one step of `dt` (holonomic: `p + a·dt`, `v = a`;
/// unicycle: turn, then move).
pub fn propagate_robot(robot: &FullState, action: &Action, dt: f64) -> FullState {
    let mut next = *robot;
    match *action {
        Action::XY { vx, vy } => {
            next.px = robot.px + vx * dt;
            next.py = robot.py + vy * dt;
            next.vx = vx;
            next.vy = vy;
        }
        Action::Rot { v, r } => {
            let theta = robot.theta + r;
            next.px = robot.px + theta.cos() * v * dt;
            next.py = robot.py + theta.sin() * v * dt;
            next.theta = theta.rem_euclid(std::f64::consts::TAU);
            next.vx = v * next.theta.cos();
            next.vy = v * next.theta.sin();
        }
    }
    next
}

/// The SARL robot.
pub struct SarlPolicy {
    /// The value network.
    pub model: Sarl,
    cfg: PolicyConfig,
    seed: u64,
    /// Probability of a random action (0 in evaluation).
    pub epsilon: f64,
    /// Whether to keep the attention weights and action values of each decision.
    pub annotate: bool,
    rng: ChaCha8Rng,
    ws: Workspace,
    actions: Vec<Action>,
    actions_v_pref: f64,
    input: Vec<f32>,
    values: Vec<f32>,
    attention: Vec<f32>,
    rewards: Vec<f64>,
    terminal: Vec<bool>,
    predicted: Vec<ObservableState>,
    last: Option<StepAnnotation>,
    /// Whether the last action was a random (exploration) one.
    pub last_was_random: bool,
}

impl SarlPolicy {
    /// A policy around `model`; `seed` seeds the exploration draws (mixed with each episode's
    /// seed, so an episode's draws do not depend on what ran before it).
    pub fn new(model: Sarl, cfg: PolicyConfig, seed: u64) -> Self {
        SarlPolicy {
            model,
            cfg,
            seed,
            epsilon: 0.0,
            annotate: false,
            rng: ChaCha8Rng::seed_from_u64(seed),
            ws: Workspace::new(),
            actions: Vec::new(),
            actions_v_pref: f64::NAN,
            input: Vec::new(),
            values: Vec::new(),
            attention: Vec::new(),
            rewards: Vec::new(),
            terminal: Vec::new(),
            predicted: Vec::new(),
            last: None,
            last_was_random: false,
        }
    }

    pub fn config(&self) -> &PolicyConfig {
        &self.cfg
    }

    /// Reseeds the exploration stream directly (the trainer's per-episode streams).
    pub fn reseed(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
    }

    /// `γ^{dt·v_pref}`: the discount of one step.
    pub fn gamma_bar(&self, dt: f64, v_pref: f64) -> f64 {
        self.cfg.gamma.powf(dt * v_pref)
    }

    /// The action set for this robot (rebuilt only when v_pref changes).
    pub fn actions(&mut self, v_pref: f64) -> &[Action] {
        if self.actions_v_pref != v_pref {
            self.actions = self.cfg.action_space.build(v_pref);
            self.actions_v_pref = v_pref;
        }
        &self.actions
    }

    /// Values of every candidate action in the current state of `env` (reward + discounted
    /// value), into `self.values`; returns the index of the first maximum.
    pub fn score(&mut self, env: &mut CrowdEnv) -> usize {
        let robot = *env.robot();
        let dt = env.config().time_step;
        let unicycle = env.config().kinematics == herd_sim::Kinematics::Unicycle;
        let reward_cfg = env.config().reward.clone();
        let gamma_bar = self.gamma_bar(dt, robot.v_pref);
        self.actions(robot.v_pref);
        let n_actions = self.actions.len();
        self.input.clear();
        self.rewards.clear();
        self.terminal.clear();
        let mut rows = 0;
        for k in 0..n_actions {
            let a = self.actions[k];
            let next = propagate_robot(&robot, &a, dt);
            let (reward, terminal) = match self.cfg.lookahead {
                Lookahead::Cvm => {
                    // The humans' prediction does not depend on the action: made once.
                    if k == 0 {
                        self.predicted.clear();
                        self.predicted
                            .extend(env.human_observables().iter().map(|h| ObservableState {
                                px: h.px + h.vx * dt,
                                py: h.py + h.vy * dt,
                                ..*h
                            }));
                    }
                    let event = predicted_event(&next, &self.predicted, &reward_cfg);
                    let goal_distance = norm(next.px - next.gx, next.py - next.gy);
                    (
                        reward_cfg.training(&event, dt, goal_distance),
                        event.is_terminal(),
                    )
                }
                Lookahead::QueryEnv => {
                    let peek = env.peek(&a);
                    self.predicted.clear();
                    self.predicted.extend_from_slice(&peek.humans);
                    (peek.result.train_reward, peek.result.done)
                }
            };
            rows = joint_rows(
                &next,
                (next.gx, next.gy),
                &self.predicted,
                unicycle,
                &mut self.input,
            );
            self.rewards.push(reward);
            self.terminal.push(terminal);
        }
        self.values.resize(n_actions, 0.0);
        if self.annotate {
            self.attention.resize(n_actions * rows, 0.0);
            self.model.forward_with_attention(
                &self.input,
                n_actions,
                rows,
                &mut self.ws,
                &mut self.values,
                &mut self.attention,
            );
        } else {
            self.model
                .forward(&self.input, n_actions, rows, &mut self.ws, &mut self.values);
        }
        let mut best = 0;
        let mut best_value = f64::NEG_INFINITY;
        for k in 0..n_actions {
            let v = if self.cfg.mask_terminal && self.terminal[k] {
                0.0
            } else {
                self.values[k] as f64
            };
            let value = self.rewards[k] + gamma_bar * v;
            self.values[k] = value as f32;
            if value > best_value {
                best_value = value;
                best = k;
            }
        }
        if self.annotate {
            let n_humans = env.human_observables().len();
            self.last = Some(StepAnnotation {
                attention: self.attention[best * rows..best * rows + n_humans.min(rows)].to_vec(),
                action_values: self.values.clone(),
            });
        }
        best
    }
}

/// The event of a predicted step: collision, goal or danger from end-point distances
/// (CrowdNav's `compute_reward` in its value-based policies).
fn predicted_event(
    next: &FullState,
    humans: &[ObservableState],
    reward: &herd_sim::RewardConfig,
) -> Event {
    let mut dmin = f64::INFINITY;
    for h in humans {
        let d = norm(next.px - h.px, next.py - h.py) - next.radius - h.radius;
        if d < 0.0 {
            return Event::Collision;
        }
        if d < dmin {
            dmin = d;
        }
    }
    if norm(next.px - next.gx, next.py - next.gy) < next.radius {
        Event::ReachGoal
    } else if dmin < reward.discomfort_dist {
        Event::Danger { dmin }
    } else {
        Event::Nothing
    }
}

impl RobotPolicy for SarlPolicy {
    fn name(&self) -> &str {
        "sarl"
    }

    fn begin_episode(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(mix(self.seed, seed));
    }

    fn act(&mut self, env: &mut CrowdEnv) -> Action {
        let robot = *env.robot();
        self.last = None;
        self.last_was_random = false;
        if robot.goal_distance() < robot.radius {
            return Action::STOP;
        }
        if self.epsilon > 0.0 && self.rng.random::<f64>() < self.epsilon {
            let n = self.actions(robot.v_pref).len();
            let k = self.rng.random_range(0..n);
            self.last_was_random = true;
            return self.actions[k];
        }
        let best = self.score(env);
        self.actions[best]
    }

    fn annotation(&self) -> Option<StepAnnotation> {
        self.last.clone()
    }
}
