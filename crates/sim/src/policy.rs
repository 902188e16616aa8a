//! The robot's policy seam, and the policies that need no learning.
//!
//! [`RobotPolicy`] is what the simulator calls once per step; the learned SARL policy of the
//! learning crate implements it too. [`OrcaPolicy`] is CrowdNav's ORCA robot (it sees every
//! human, whatever the robot's visibility), [`LinearPolicy`] heads straight for the goal at
//! v_pref, and [`RandomPolicy`] picks uniformly from an action set with its own seeded RNG.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::actions::ActionSpace;
use crate::crowd_orca::{OrcaScratch, orca_velocity};
use crate::env::CrowdEnv;
use crate::record::StepAnnotation;
use crate::state::Action;

/// A robot policy.
pub trait RobotPolicy {
    /// A short name for tables and records.
    fn name(&self) -> &str;
    /// Called at the start of each episode with its seed (for per-episode randomness, so
    /// that results do not depend on the order episodes run in).
    fn begin_episode(&mut self, _seed: u64) {}
    /// The action for the current state of `env`. `env` is mutable only so that a policy may
    /// [`CrowdEnv::peek`] (which restores the world); the policy must not otherwise change it.
    fn act(&mut self, env: &mut CrowdEnv) -> Action;
    /// What the policy can say about its last decision (attention weights, action values),
    /// for records and renderings.
    fn annotation(&self) -> Option<StepAnnotation> {
        None
    }
    /// The discrete action set the policy picks from, if it has one (for records, so that
    /// annotations' action values can be drawn against their actions).
    fn action_space(&self) -> Option<ActionSpace> {
        None
    }
}

/// CrowdNav's ORCA robot.
#[derive(Clone, Debug, Default)]
pub struct OrcaPolicy {
    /// Added to every radius in the robot's ORCA (m): 0 to test, 0.15 for demonstrations
    /// with an invisible robot (CrowdNav's `train.py`), so the demonstrator keeps its
    /// distance from humans who will not yield.
    pub safety_space: f64,
    scratch: OrcaScratch,
}

impl OrcaPolicy {
    pub fn new(safety_space: f64) -> Self {
        OrcaPolicy {
            safety_space,
            scratch: OrcaScratch::default(),
        }
    }
}

impl RobotPolicy for OrcaPolicy {
    fn name(&self) -> &str {
        "orca"
    }
    fn act(&mut self, env: &mut CrowdEnv) -> Action {
        let dt = env.config().time_step;
        let (vx, vy) = orca_velocity(
            env.robot(),
            env.observed_humans().iter(),
            self.safety_space,
            dt,
            env.orca_obstacles(),
            &mut self.scratch,
        );
        // A unicycle robot turns toward ORCA's velocity as far as it can (±π/4) and drives.
        env.config()
            .kinematics
            .fit(&Action::XY { vx, vy }, env.robot().theta)
    }
}

/// Straight to the goal at v_pref (CrowdNav's `linear` policy).
#[derive(Clone, Copy, Debug, Default)]
pub struct LinearPolicy;

impl RobotPolicy for LinearPolicy {
    fn name(&self) -> &str {
        "linear"
    }
    fn act(&mut self, env: &mut CrowdEnv) -> Action {
        let r = env.robot();
        let theta = (r.gy - r.py).atan2(r.gx - r.px);
        let xy = Action::XY {
            vx: theta.cos() * r.v_pref,
            vy: theta.sin() * r.v_pref,
        };
        env.config().kinematics.fit(&xy, r.theta)
    }
}

/// Uniform over an action set. Each episode's draws come from `ChaCha8(seed ⊕ episode seed)`,
/// so an episode's actions depend only on the policy seed and the case.
#[derive(Clone, Debug)]
pub struct RandomPolicy {
    space: ActionSpace,
    seed: u64,
    rng: ChaCha8Rng,
    /// The action set and the v_pref it was built for (rebuilt only when that changes).
    actions: Vec<Action>,
    actions_v_pref: f64,
}

impl RandomPolicy {
    pub fn new(space: ActionSpace, seed: u64) -> Self {
        RandomPolicy {
            space,
            seed,
            rng: ChaCha8Rng::seed_from_u64(seed),
            actions: Vec::new(),
            actions_v_pref: f64::NAN,
        }
    }
}

impl RobotPolicy for RandomPolicy {
    fn name(&self) -> &str {
        "random"
    }
    fn begin_episode(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(mix(self.seed, seed));
    }
    fn act(&mut self, env: &mut CrowdEnv) -> Action {
        let v_pref = env.robot().v_pref;
        if self.actions_v_pref != v_pref {
            self.actions = self.space.build(v_pref);
            self.actions_v_pref = v_pref;
        }
        self.actions[self.rng.random_range(0..self.actions.len())]
    }
    fn action_space(&self) -> Option<ActionSpace> {
        Some(self.space)
    }
}

/// Combines two seeds into one (SplitMix64 finaliser of their combination).
pub fn mix(a: u64, b: u64) -> u64 {
    let mut z = a ^ b
        .wrapping_add(0x9e37_79b9_7f4a_7c15)
        .wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}
