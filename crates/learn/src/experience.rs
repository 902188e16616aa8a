//! What one training episode leaves behind, and the rules by which it enters memory
//! (SPEC §7): `Trace` (world-frame states of every step), hindsight relabelling, and
//! Monte-Carlo returns.
//!
//! A trace of T steps holds the joint states `J_0 … J_T` (world frame, so they can be turned
//! into robot-centric rows for any goal), the T training rewards and events. Transition t is
//! `(J_t, r_t, J_{t+1}, done = t == T−1)`. The humans of each state are those the robot
//! observed then (`CrowdEnv::observed_humans`, what the policy decided from), so their
//! number may change from step to step in a world with a sensor or a varying crowd; the
//! encoder pads them ([`crate::encoder::Padded`]).
//!
//! HER ('final' strategy): a Timeout episode gets the goal `g' =` the robot's final position;
//! every state is recomputed with g'; the first step whose end position is within r of g'
//! gets reward +1 (the success reward) and ends the episode (later steps are dropped); other
//! rewards are unchanged. Relabels where the robot ends within r of its start are skipped
//! (nothing was reached), as are, by default, Timeouts that end "causing discomfort to
//! humans" (the paper's text): some human within d_c of the robot, boundary to boundary, in
//! the final state. (The Timeout step's own event hides its dmin, as Timeout has priority.)
//!
//! HER ('future' strategy, `train.her_strategy = "future"`): k goals per Timeout episode,
//! each the position `p_j` the robot reached at a uniformly drawn step `j ∈ 1..=T`; each
//! gives a relabelled episode as above, cut at the first arrival within r of `p_j`, the
//! discomfort test made in state j. Every transition of such an episode has a goal from its
//! own future, as in Andrychowicz et al.'s 'future'.
//!
//! Monte-Carlo return (for imitation learning): `G_t = Σ_{t' ≥ t} γ̄^{t'−t} r_{t'}` with
//! `γ̄ = γ^{dt·v_pref}`.

use herd_sim::reward::{Event, Outcome};
use herd_sim::state::norm;
use herd_sim::{CrowdEnv, EpisodeObserver, FullState, ObservableState, RobotPolicy, StepInfo};

/// The world-frame history of one episode.
#[derive(Clone, Debug, Default)]
pub struct Trace {
    /// Robot state at each time 0..=T.
    pub robots: Vec<FullState>,
    /// The observed humans at each time 0..=T, flattened: time t's are
    /// `humans[starts[t]..starts[t + 1]]`.
    pub humans: Vec<ObservableState>,
    /// Where each time's humans begin in `humans`, and one past the last time's end (T + 2
    /// entries once a state is recorded).
    pub starts: Vec<usize>,
    /// Training reward of each step (shaped if shaping is on).
    pub rewards: Vec<f64>,
    /// Sparse reward of each step (for the metrics).
    pub sparse_rewards: Vec<f64>,
    pub events: Vec<Event>,
    /// The goal the states are computed for.
    pub goal: (f64, f64),
}

impl Trace {
    /// An empty trace starting from the current state of `env`.
    pub fn start(env: &CrowdEnv) -> Trace {
        let mut t = Trace {
            goal: (env.robot().gx, env.robot().gy),
            ..Trace::default()
        };
        t.record_state(env);
        t
    }

    /// Appends the current state of `env` (after a step): the robot and the humans it
    /// observes.
    pub fn record_state(&mut self, env: &CrowdEnv) {
        self.push_state(env.robot(), env.observed_humans());
    }

    /// Appends a state: the robot and the humans observed.
    pub fn push_state(&mut self, robot: &FullState, humans: &[ObservableState]) {
        if self.starts.is_empty() {
            self.starts.push(self.humans.len());
        }
        self.robots.push(*robot);
        self.humans.extend_from_slice(humans);
        self.starts.push(self.humans.len());
    }

    /// Number of steps T.
    pub fn steps(&self) -> usize {
        self.rewards.len()
    }

    /// The humans at time `t`.
    pub fn humans_at(&self, t: usize) -> &[ObservableState] {
        &self.humans[self.starts[t]..self.starts[t + 1]]
    }

    /// The outcome (the last event), if the episode ended.
    pub fn outcome(&self) -> Option<Outcome> {
        self.events.last().and_then(|e| e.outcome())
    }

    /// Discounted Monte-Carlo returns of the training rewards, one per step.
    pub fn mc_returns(&self, gamma_bar: f64) -> Vec<f64> {
        let mut g = vec![0.0; self.rewards.len()];
        let mut acc = 0.0;
        for t in (0..self.rewards.len()).rev() {
            acc = self.rewards[t] + gamma_bar * acc;
            g[t] = acc;
        }
        g
    }

    /// The hindsight relabel of a Timeout episode, or `None` when it is not one, when the
    /// robot ended within r of its start, or when `skip_danger_within` is `Some(d_c)` and the
    /// final state has a human within d_c. `success_reward` is the reward the reached step
    /// gets.
    pub fn relabel(&self, skip_danger_within: Option<f64>, success_reward: f64) -> Option<Trace> {
        self.relabel_at(self.steps(), skip_danger_within, success_reward)
    }

    /// [`Trace::relabel`] with the goal the robot's position at step `j` (`1..=T`) instead of
    /// the final one (HER's 'future' strategy); the discomfort test is made in state j.
    pub fn relabel_at(
        &self,
        j: usize,
        skip_danger_within: Option<f64>,
        success_reward: f64,
    ) -> Option<Trace> {
        if self.outcome() != Some(Outcome::Timeout) || j == 0 || j > self.steps() {
            return None;
        }
        if let Some(d_c) = skip_danger_within {
            let r = &self.robots[j];
            let uncomfortable = self
                .humans_at(j)
                .iter()
                .any(|h| norm(h.px - r.px, h.py - r.py) - h.radius - r.radius < d_c);
            if uncomfortable {
                return None;
            }
        }
        let first = self.robots[0];
        let reached = self.robots[j];
        if norm(reached.px - first.px, reached.py - first.py) < first.radius {
            return None;
        }
        let goal = (reached.px, reached.py);
        // The first step whose end position is within r of g'.
        let k = (0..j).find(|&t| {
            let p = &self.robots[t + 1];
            norm(p.px - goal.0, p.py - goal.1) < p.radius
        })?;
        let mut out = Trace {
            robots: self.robots[..k + 2].to_vec(),
            humans: self.humans[..self.starts[k + 2]].to_vec(),
            starts: self.starts[..k + 3].to_vec(),
            rewards: self.rewards[..k + 1].to_vec(),
            sparse_rewards: self.sparse_rewards[..k + 1].to_vec(),
            events: self.events[..k + 1].to_vec(),
            goal,
        };
        for r in &mut out.robots {
            r.gx = goal.0;
            r.gy = goal.1;
        }
        out.rewards[k] = success_reward;
        out.sparse_rewards[k] = success_reward;
        out.events[k] = Event::ReachGoal;
        Some(out)
    }
}

/// A trace watches the episode loop: it starts at the reset and records every step.
impl EpisodeObserver for Trace {
    fn start(&mut self, env: &CrowdEnv, _policy: &dyn RobotPolicy) {
        *self = Trace::start(env);
    }

    fn step(&mut self, env: &CrowdEnv, step: &StepInfo) {
        self.rewards.push(step.result.train_reward);
        self.sparse_rewards.push(step.result.reward);
        self.events.push(step.result.event);
        self.record_state(env);
    }
}
