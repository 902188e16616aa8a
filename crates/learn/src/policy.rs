//! `LookaheadPolicy`: the value-based robot policy with one-step lookahead (paper eq. 5), for
//! any value network and encoder, acting on an [`Observation`].
//!
//! For each candidate action a: the [`WorldModel`] predicts the robot's next state (by its
//! kinematics, [`herd_sim::Kinematics::propagate`]), the humans' next states and the reward
//! R(J_t, a) — [`ConstantVelocity`] (`p + v·dt`, same v; the reward on those predicted
//! states from end-point distances, SPEC §3 constants, no timeout; in worlds with obstacles
//! also the robot's disc meeting an edge, from the observation's obstacles) or [`TrueStep`] (the true
//! simulator's step, CrowdNav's `query_env`); then `value(a) = R + γ^{dt·v_pref}·V(J_{t+dt})`.
//! All candidates go through the network in one batched forward pass; the first maximum
//! wins. At the goal the robot stops.
//!
//! Exploration is not the policy's: [`EpsilonGreedy`] wraps it for one training episode with
//! the ε it is given.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use herd_nn::{ValueNet, Workspace};
use herd_sim::policy::mix;
use herd_sim::reward::Event;
use herd_sim::sensing::Obstacle;
use herd_sim::state::norm;
use herd_sim::{
    Action, ActionSpace, CrowdEnv, FullState, ObservableState, Observation, RewardConfig,
    RobotPolicy, StepAnnotation,
};

use crate::config::{Lookahead, LookaheadReward, PolicyConfig};
use crate::encoder::Encoder;
use crate::error::LearnError;

/// What a world model says one action leads to.
#[derive(Clone, Debug, Default)]
pub struct Prediction {
    /// The robot after the action.
    pub robot: FullState,
    /// The humans after the action.
    pub humans: Vec<ObservableState>,
    /// The (training) reward of the step.
    pub reward: f64,
    /// Whether the step ends the episode.
    pub terminal: bool,
}

/// Predicts the next joint state and reward of an action, for the lookahead.
pub trait WorldModel {
    /// What `action` leads to from `obs`, into `out`.
    fn predict(&mut self, obs: &Observation, action: &Action, out: &mut Prediction);
}

/// The constant-velocity model: every human keeps its velocity; the reward comes from the
/// end-point distances (CrowdNav's `compute_reward` in its value-based policies).
#[derive(Clone, Debug)]
pub struct ConstantVelocity {
    pub reward: RewardConfig,
}

impl WorldModel for ConstantVelocity {
    fn predict(&mut self, obs: &Observation, action: &Action, out: &mut Prediction) {
        let dt = obs.time_step;
        let next = obs.kinematics.propagate(&obs.robot, action, dt);
        out.humans.clear();
        out.humans
            .extend(obs.humans.iter().map(|h| ObservableState {
                px: h.px + h.vx * dt,
                py: h.py + h.vy * dt,
                ..*h
            }));
        let event = predicted_event(&next, &out.humans, &obs.obstacles, &self.reward);
        let goal_distance = norm(next.px - next.gx, next.py - next.gy);
        out.reward = self.reward.training(&event, dt, goal_distance);
        out.terminal = event.is_terminal();
        out.robot = next;
    }
}

/// The true simulator's next step, without advancing it (CrowdNav's `query_env`). `obs`
/// must be `env`'s own observation. The predicted humans are those `obs` holds: with a
/// sensor, the true next states of the humans detected now and, with `unseen =
/// "last_seen"`, the others' observed states moved on at their velocity (the truth of an
/// unseen human is not the robot's to know), so candidates have the observation's humans,
/// as the trace the trainer learns from does.
pub struct TrueStep<'a> {
    pub env: &'a mut CrowdEnv,
    /// Score with the sparse reward even where the world trains with the shaped one
    /// ([`crate::config::LookaheadReward::Sparse`]).
    pub sparse: bool,
}

impl WorldModel for TrueStep<'_> {
    fn predict(&mut self, obs: &Observation, action: &Action, out: &mut Prediction) {
        let peek = self.env.peek(action);
        out.robot = obs.kinematics.propagate(&obs.robot, action, obs.time_step);
        out.humans.clear();
        observed_next(obs, &peek.humans, self.env.detected(), &mut out.humans);
        out.reward = if self.sparse {
            peek.result.reward
        } else {
            peek.result.train_reward
        };
        out.terminal = peek.result.done;
    }
}

/// The humans of `obs` after a step whose true humans are `next`, into `out`: all of `next`
/// when the robot sees everyone (`detected` is `None`); else the detected ones, and where
/// `obs` holds every human (last seen) the undetected ones' observed states moved on by
/// `v·Δt`.
fn observed_next(
    obs: &Observation,
    next: &[ObservableState],
    detected: Option<&[bool]>,
    out: &mut Vec<ObservableState>,
) {
    let Some(mask) = detected else {
        out.extend_from_slice(next);
        return;
    };
    let pairs = next.iter().zip(mask);
    if obs.humans.len() == mask.len() {
        let dt = obs.time_step;
        out.extend(pairs.zip(&obs.humans).map(|((n, &seen), o)| {
            if seen {
                *n
            } else {
                ObservableState {
                    px: o.px + o.vx * dt,
                    py: o.py + o.vy * dt,
                    ..*o
                }
            }
        }));
    } else {
        out.extend(pairs.filter(|&(_, &seen)| seen).map(|(n, _)| *n));
    }
}

/// The event of a predicted step: collision (with a human, then a wall or an obstacle),
/// goal or danger from end-point distances.
fn predicted_event(
    next: &FullState,
    humans: &[ObservableState],
    obstacles: &[Obstacle],
    reward: &RewardConfig,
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
    if let Some(event) = obstacle_hit(next, obstacles) {
        return event;
    }
    if norm(next.px - next.gx, next.py - next.gy) < next.radius {
        Event::ReachGoal
    } else if dmin < reward.discomfort_dist {
        Event::Danger { dmin }
    } else {
        Event::Nothing
    }
}

/// `CollisionWall` / `CollisionObstacle` when the robot's disc at `next` meets an edge
/// (walls, clockwise polygons, first), as the world's own test does at a step's end.
fn obstacle_hit(next: &FullState, obstacles: &[Obstacle]) -> Option<Event> {
    let p = (next.px, next.py);
    let mut hit = None;
    for o in obstacles {
        let near = o.edges().any(|(a, b)| {
            herd_sim::env::point_to_segment_dist(a[0], a[1], b[0], b[1], p.0, p.1) < next.radius
        });
        if near && o.is_wall() {
            return Some(Event::CollisionWall);
        }
        if near {
            hit = Some(Event::CollisionObstacle);
        }
    }
    hit
}

/// The learned robot: a value network, its encoder, the action set and the lookahead.
pub struct LookaheadPolicy {
    name: String,
    net: Box<dyn ValueNet>,
    encoder: Box<dyn Encoder>,
    cfg: PolicyConfig,
    /// Whether to keep the attention weights and action values of each decision.
    pub annotate: bool,
    ws: Workspace,
    actions: Vec<Action>,
    actions_v_pref: f64,
    obs: Option<Observation>,
    prediction: Prediction,
    robots: Vec<FullState>,
    humans: Vec<ObservableState>,
    input: Vec<f32>,
    values: Vec<f32>,
    attention: Vec<f32>,
    rewards: Vec<f64>,
    terminal: Vec<bool>,
    last: Option<StepAnnotation>,
}

impl LookaheadPolicy {
    /// A policy around `net`, whose rows `encoder` writes.
    pub fn new(net: Box<dyn ValueNet>, encoder: Box<dyn Encoder>, cfg: PolicyConfig) -> Self {
        LookaheadPolicy {
            name: net.kind().to_string(),
            net,
            encoder,
            cfg,
            annotate: false,
            ws: Workspace::new(),
            actions: Vec::new(),
            actions_v_pref: f64::NAN,
            obs: None,
            prediction: Prediction::default(),
            robots: Vec::new(),
            humans: Vec::new(),
            input: Vec::new(),
            values: Vec::new(),
            attention: Vec::new(),
            rewards: Vec::new(),
            terminal: Vec::new(),
            last: None,
        }
    }

    /// The same policy under another name (for tables and records; the default is the
    /// network's kind).
    pub fn named(mut self, name: &str) -> Self {
        self.name = name.to_string();
        self
    }

    pub fn config(&self) -> &PolicyConfig {
        &self.cfg
    }
    /// The value network.
    pub fn net(&self) -> &dyn ValueNet {
        self.net.as_ref()
    }
    pub fn net_mut(&mut self) -> &mut dyn ValueNet {
        self.net.as_mut()
    }
    /// Replaces the value network (e.g. by a checkpoint's).
    pub fn set_net(&mut self, net: Box<dyn ValueNet>) {
        self.net = net;
    }
    /// The joint-state encoder.
    pub fn encoder(&self) -> &dyn Encoder {
        self.encoder.as_ref()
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

    /// Values (reward + discounted value) of every candidate action from `obs`, into
    /// [`LookaheadPolicy::action_values`]; returns the index of the first maximum.
    pub fn score(&mut self, obs: &Observation, world: &mut dyn WorldModel) -> usize {
        let gamma_bar = self.gamma_bar(obs.time_step, obs.robot.v_pref);
        self.actions(obs.robot.v_pref);
        let n_actions = self.actions.len();
        self.robots.clear();
        self.humans.clear();
        self.rewards.clear();
        self.terminal.clear();
        for a in &self.actions {
            world.predict(obs, a, &mut self.prediction);
            let p = &self.prediction;
            self.robots.push(p.robot);
            self.humans.extend_from_slice(&p.humans);
            self.rewards.push(p.reward);
            self.terminal.push(p.terminal);
        }
        self.input.clear();
        let rows = self
            .encoder
            .encode_candidates(obs, &self.robots, &self.humans, &mut self.input);
        self.values.resize(n_actions, 0.0);
        let attended = self.annotate && {
            self.attention.resize(n_actions * rows, 0.0);
            self.net.forward_with_attention(
                &self.input,
                n_actions,
                rows,
                &mut self.ws,
                &mut self.values,
                &mut self.attention,
            )
        };
        if !self.annotate {
            self.net
                .forward(&self.input, n_actions, rows, &mut self.ws, &mut self.values);
        }
        let best = self.pick(gamma_bar);
        if self.annotate {
            let n = obs.humans.len().min(rows);
            let attention = if attended {
                self.attention[best * rows..best * rows + n].to_vec()
            } else {
                Vec::new()
            };
            self.last = Some(StepAnnotation {
                attention,
                action_values: self.values.clone(),
                ..StepAnnotation::default()
            });
        }
        best
    }

    /// Turns the network's values into lookahead values in place; the first maximum.
    fn pick(&mut self, gamma_bar: f64) -> usize {
        let mut best = 0;
        let mut best_value = f64::NEG_INFINITY;
        for k in 0..self.values.len() {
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
        best
    }

    /// The lookahead values of the last [`LookaheadPolicy::score`], in action-set order.
    pub fn action_values(&self) -> &[f32] {
        &self.values
    }

    /// [`LookaheadPolicy::decide`] for an observation from any world (a Python env, another
    /// simulator), refused unless every number is finite and the robot's kinematics are
    /// those of the policy's action set.
    pub fn act_on(
        &mut self,
        obs: &Observation,
        world: &mut dyn WorldModel,
    ) -> Result<Action, LearnError> {
        let best = self.choose_on(obs, world)?;
        Ok(self.actions(obs.robot.v_pref)[best])
    }

    /// [`LookaheadPolicy::act_on`] as an index into the action set.
    pub fn choose_on(
        &mut self,
        obs: &Observation,
        world: &mut dyn WorldModel,
    ) -> Result<usize, LearnError> {
        if !obs.is_finite() {
            return Err(LearnError::Observation(
                "a state or the time step is NaN or infinite; pass finite numbers".into(),
            ));
        }
        if !(obs.time_step > 0.0 && obs.robot.v_pref > 0.0 && obs.robot.radius > 0.0) {
            return Err(LearnError::Observation(
                "time_step, robot.v_pref and robot.radius must be > 0".into(),
            ));
        }
        self.cfg
            .action_space
            .check(obs.kinematics, "the policy's action set")
            .map_err(LearnError::Observation)?;
        Ok(self.choose(obs, world))
    }

    /// The greedy action for `obs`, predicting with `world` (stop at the goal).
    pub fn decide(&mut self, obs: &Observation, world: &mut dyn WorldModel) -> Action {
        let best = self.choose(obs, world);
        self.actions(obs.robot.v_pref)[best]
    }

    /// [`LookaheadPolicy::decide`] as an index into the action set (0, the stop action that
    /// begins every set, at the goal).
    pub fn choose(&mut self, obs: &Observation, world: &mut dyn WorldModel) -> usize {
        self.last = None;
        if obs.robot.goal_distance() < obs.robot.radius {
            return 0;
        }
        self.score(obs, world)
    }
}

impl RobotPolicy for LookaheadPolicy {
    fn name(&self) -> &str {
        &self.name
    }

    fn act(&mut self, env: &mut CrowdEnv) -> Action {
        let mut obs = self.obs.take().unwrap_or_else(|| env.observation());
        env.observe_into(&mut obs);
        let action = match self.cfg.lookahead {
            Lookahead::Cvm => {
                let mut world = ConstantVelocity {
                    reward: self.cfg.lookahead_rewards(&env.config().reward),
                };
                self.decide(&obs, &mut world)
            }
            Lookahead::QueryEnv => {
                let sparse = self.cfg.lookahead_reward == LookaheadReward::Sparse;
                self.decide(&obs, &mut TrueStep { env, sparse })
            }
        };
        self.obs = Some(obs);
        action
    }

    fn annotation(&self) -> Option<StepAnnotation> {
        self.last.clone()
    }

    fn action_space(&self) -> Option<ActionSpace> {
        Some(self.cfg.action_space)
    }
}

/// A lookahead policy exploring with probability ε: a uniformly random action from the
/// action set (stop included), else the greedy one. Each episode's draws come from
/// `ChaCha8(mix(seed, episode seed))`, so they do not depend on what ran before.
pub struct EpsilonGreedy<'a> {
    policy: &'a mut LookaheadPolicy,
    epsilon: f64,
    seed: u64,
    rng: ChaCha8Rng,
    random: bool,
}

impl<'a> EpsilonGreedy<'a> {
    pub fn new(policy: &'a mut LookaheadPolicy, epsilon: f64, seed: u64) -> Self {
        EpsilonGreedy {
            policy,
            epsilon,
            seed,
            rng: ChaCha8Rng::seed_from_u64(seed),
            random: false,
        }
    }
}

impl RobotPolicy for EpsilonGreedy<'_> {
    fn name(&self) -> &str {
        self.policy.name()
    }

    fn begin_episode(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(mix(self.seed, seed));
        self.policy.begin_episode(seed);
    }

    fn act(&mut self, env: &mut CrowdEnv) -> Action {
        let robot = *env.robot();
        self.random = false;
        if robot.goal_distance() < robot.radius {
            return self.policy.cfg.action_space.stop();
        }
        if self.epsilon > 0.0 && self.rng.random::<f64>() < self.epsilon {
            let n = self.policy.actions(robot.v_pref).len();
            let k = self.rng.random_range(0..n);
            self.random = true;
            return self.policy.actions[k];
        }
        self.policy.act(env)
    }

    fn annotation(&self) -> Option<StepAnnotation> {
        if self.random {
            None
        } else {
            self.policy.annotation()
        }
    }

    fn action_space(&self) -> Option<ActionSpace> {
        self.policy.action_space()
    }
}
