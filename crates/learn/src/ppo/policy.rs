//! A PPO policy as a [`RobotPolicy`] of one world: what `herd test`, `herd simulate`,
//! records, GIFs and validation run.
//!
//! Each step it observes the env as a vector env's learner did ([`write_joint`] with the
//! bounds of the world's [`Worlds`], then the network's feature function), runs the
//! network on a batch of one with the recurrent state it carries through the episode
//! (zeroed at [`RobotPolicy::begin_episode`]), and takes the head's mode: the argmax of a
//! categorical head, the mean of a Gaussian (the world clips it to `[−1, 1]²`, as in
//! training). With [`PpoRobot::set_annotate`] each decision also keeps its distribution and
//! value ([`herd_sim::StepAnnotation`]) for records and the viewer.

use std::borrow::BorrowMut;

use herd_sim::batch::{Bounds, continuous_action, write_joint};
use herd_sim::{
    Action, ActionSpace, Autoreset, CrowdEnv, EnvConfig, ObsLayout, RobotPolicy, StepAnnotation,
    Worlds,
};

use super::config::PpoConfig;
use super::envs::{FeatureFn, Joint};
use super::loss::Actions;
use super::train::PpoPolicy;
use crate::error::LearnError;

/// A PPO policy acting on one [`CrowdEnv`] (owning its [`PpoPolicy`], or borrowing it).
pub struct PpoRobot<P: BorrowMut<PpoPolicy>> {
    policy: P,
    name: String,
    space: Option<ActionSpace>,
    features: FeatureFn,
    bounds: Bounds,
    robot: Vec<f64>,
    humans: Vec<f64>,
    mask: Vec<bool>,
    /// The lidar's ranges, clamped as the vector env clamps them.
    lidar: Vec<f64>,
    /// `(rays, range)` of the world's lidar.
    lidar_range: Option<(usize, f64)>,
    obs: Vec<f32>,
    state: Vec<f32>,
    fresh: bool,
    /// Whether [`RobotPolicy::act`] keeps each decision's annotation (off: no copies).
    annotate: bool,
    last: Option<StepAnnotation>,
}

impl<P: BorrowMut<PpoPolicy>> PpoRobot<P> {
    /// `policy` (trained with `cfg`) in worlds of `env`.
    pub fn new(policy: P, cfg: &PpoConfig, env: &EnvConfig) -> Result<PpoRobot<P>, LearnError> {
        let auto = Autoreset::NextStep;
        let worlds = Worlds::new(env, 1, ObsLayout::Joint, cfg.command(), auto)?;
        let h = env.max_humans();
        let (dim, features) = cfg.net.features(h);
        let sd = policy.borrow().net.state_dim();
        Ok(PpoRobot {
            policy,
            name: format!("ppo-{}", cfg.net.kind()),
            space: cfg.action_space,
            features,
            bounds: worlds.bounds().clone(),
            robot: vec![0.0; 9],
            humans: vec![0.0; h * 5],
            mask: if worlds.masked() {
                vec![false; h]
            } else {
                Vec::new()
            },
            lidar: vec![0.0; worlds.lidar().map_or(0, |(n, _)| n)],
            lidar_range: worlds.lidar(),
            obs: vec![0.0; dim],
            state: vec![0.0; sd],
            fresh: true,
            annotate: false,
            last: None,
        })
    }

    /// The policy.
    pub fn policy(&mut self) -> &mut PpoPolicy {
        self.policy.borrow_mut()
    }

    /// Human slots of the observation (the training world's `max_humans`): a world with
    /// more humans cannot be observed.
    pub fn humans(&self) -> usize {
        self.humans.len() / herd_sim::batch::JOINT_HUMAN
    }

    /// Values of one world's recurrent state (0 for a feed-forward network).
    pub fn state_dim(&self) -> usize {
        self.state.len()
    }

    /// The head's mode (an action index, or a `[−1, 1]²` command) for `env`, with the
    /// recurrent state `state` ([`PpoRobot::state_dim`] values) that the network starts
    /// afresh when `start`: how [`RobotPolicy::act`] decides, for a caller keeping one
    /// state per world of many (the Python vector env).
    pub fn decide(&mut self, env: &CrowdEnv, state: &mut [f32], start: bool) -> Actions {
        self.observe(env);
        let humans = env.humans().len().min(self.humans());
        let p = self.policy.borrow_mut();
        let out = p.net.forward(&self.obs, 1, 1, state, &[start]);
        if self.annotate {
            let mut a = p.head.annotation(&out.head, out.value[0]);
            a.attention = p.net.attention().iter().take(humans).copied().collect();
            self.last = Some(a);
        }
        p.head.mode(&out.head, 1)
    }

    /// Whether decisions keep their distribution and value ([`RobotPolicy::annotation`]).
    pub fn set_annotate(&mut self, on: bool) {
        self.annotate = on;
        self.last = None;
    }

    fn observe(&mut self, env: &CrowdEnv) {
        let masked = !self.mask.is_empty();
        let mask = masked.then_some(&mut self.mask[..]);
        write_joint(env, &self.bounds, &mut self.robot, &mut self.humans, mask);
        if let (Some(ranges), Some((_, range))) = (env.lidar(), self.lidar_range) {
            for (o, &v) in self.lidar.iter_mut().zip(ranges) {
                *o = v.clamp(0.0, range);
            }
        }
        let joint = Joint {
            robot: &self.robot,
            humans: &self.humans,
            mask: masked.then_some(&self.mask[..]),
            lidar: &self.lidar,
        };
        (self.features)(&joint, &mut self.obs);
    }
}

impl<P: BorrowMut<PpoPolicy>> RobotPolicy for PpoRobot<P> {
    fn name(&self) -> &str {
        &self.name
    }
    fn begin_episode(&mut self, _seed: u64) {
        self.fresh = true;
    }
    fn act(&mut self, env: &mut CrowdEnv) -> Action {
        let start = std::mem::replace(&mut self.fresh, false);
        let mut state = std::mem::take(&mut self.state);
        let actions = self.decide(env, &mut state, start);
        self.state = state;
        let v_pref = env.robot().v_pref;
        match actions {
            Actions::Discrete(k) => {
                let space = self.space.expect("a categorical head has an action set");
                space.build(v_pref)[k[0]]
            }
            Actions::Continuous(a) => {
                continuous_action(env.config().kinematics, v_pref, a[0], a[1])
            }
        }
    }
    fn annotation(&self) -> Option<StepAnnotation> {
        self.last.clone()
    }
    fn action_space(&self) -> Option<ActionSpace> {
        self.space
    }
}
