//! `EnvConfig`: every number of the world, with SPEC's (and CrowdNav's `env.config`) defaults.
//!
//! Deserialised from the `[env]` table of a run's TOML file; unknown fields are rejected so a
//! typo never silently falls back to a default. [`EnvConfig::validate`] checks ranges.

use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::humans::{HumanModel, HumanModels};
use crate::layout::{GoalChange, ObstacleConfig, SpawnConfig};
use crate::metrics::IntrusionMetric;
use crate::sensing::SensorConfig;

/// How humans are placed (SPEC §2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScenarioKind {
    /// On a circle of radius `circle_radius` with noise, goal at the antipode (the paper's).
    #[serde(alias = "circle_crossing")]
    Circle,
    /// Start in one x-half of a square of side `square_width`, goal in the other.
    #[serde(alias = "square_crossing")]
    Square,
}

impl std::str::FromStr for ScenarioKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "circle" | "circle_crossing" => Ok(ScenarioKind::Circle),
            "square" | "square_crossing" => Ok(ScenarioKind::Square),
            _ => Err(format!("unknown scenario '{s}' (allowed: circle, square)")),
        }
    }
}

pub use crate::kinematics::Kinematics;

/// How the discomfort penalty scales (SPEC §3 point 4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DiscomfortScale {
    /// CrowdNav: `(dmin − d_c)·factor·dt` (default; the numbers in the references use it).
    TimeStep,
    /// The paper's text: `(dmin − d_c)·factor`.
    Paper,
}

/// Reward constants (SPEC §3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    /// Sparse reward for reaching the goal.
    pub success_reward: f64,
    /// Sparse reward for a collision.
    pub collision_penalty: f64,
    /// Danger zone d_c (m): closer than this to a human (boundary to boundary) is a Danger step.
    pub discomfort_dist: f64,
    /// Factor of the discomfort penalty.
    pub discomfort_penalty_factor: f64,
    pub discomfort_scale: DiscomfortScale,
    /// Reward shaping (paper eq. 6), used for training only.
    pub shaping: bool,
    /// Shaped reward for reaching the goal.
    pub shaped_success_reward: f64,
    /// Shaped reward for a collision.
    pub shaped_collision_penalty: f64,
    /// α of the shaped reward's distance term `−α·‖p − g‖` (per step, 1/m).
    pub shaping_alpha: f64,
    /// The potential coefficient k (1/m) of the DS-RNN / CrowdNav++ / HEIGHT family's
    /// training reward (PROTOCOLS.md "Rewards"), training only: set, a step's training reward
    /// is, in this order, Timeout → 0; any collision (human, obstacle, wall) →
    /// `collision_penalty`; ReachGoal → `success_reward`; Danger →
    /// `(dmin − discomfort_dist)·discomfort_penalty_factor·dt` (so `discomfort_scale` must be
    /// `time_step`); otherwise `k·(d_prev − d)`, `d` the robot's distance to its goal after the
    /// step and `d_prev` the one after the last step of this last branch (the protocols'
    /// quirk: a Danger step does not update it, so the next potential term spans both steps;
    /// at reset it is the initial distance). Not with `shaping`. The sparse reward is
    /// unchanged. DS-RNN's reward is `success_reward = 10`, `collision_penalty = -20`,
    /// `discomfort_dist = 0.25`, `discomfort_penalty_factor = 10`, `potential = 2`.
    /// Not written when unset, so resolved configs keep their bytes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub potential: Option<f64>,
    /// HEIGHT's clip of the potential term (reward units, > 0; HEIGHT 0.1): the last
    /// branch's `k·(d_prev − d)` is clamped to `±potential_clip` (its `max_abs_pot_reward`).
    /// Needs `potential`. Not written when unset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub potential_clip: Option<f64>,
    /// A penalty on the step's turn Δθ (rad), `−factor·Δθ²` (factor in 1/rad²), added to
    /// every step's training reward, each branch (the sources add it after the branches):
    /// DS-RNN's unicycle `factor = 2`, CrowdNav++'s `factor = 4.5`. Δθ is the commanded
    /// change of heading (`Delta`'s dr, `Rot`'s r; the TurtleBot's ω·dt). Needs `potential`
    /// and a robot with a heading. Not written when unset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heading_change_penalty: Option<MotionPenalty>,
    /// A penalty on the robot's angular velocity ω (rad/s) in the step, `−factor·ω²`
    /// (factor in s²/rad²), clipped to `±clip`, every step: HEIGHT's `factor = 0.05,
    /// clip = 0.05` (its `spin_factor`, `max_abs_rot_penalty`). Needs `potential` and a
    /// robot with a heading. Not written when unset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spin_penalty: Option<MotionPenalty>,
    /// A penalty on driving backwards, `−factor·|v|` when the step's signed speed v (m/s)
    /// is negative (factor in s/m), clipped to `±clip`, every step: DS-RNN's and CrowdNav++'s
    /// `factor = 2`; HEIGHT's `factor = 0.1, clip = 0.05`. Needs `potential` and a robot
    /// with a heading. Not written when unset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub backward_penalty: Option<MotionPenalty>,
    /// A cost subtracted from every step's training reward (reward units, ≥ 0): HEIGHT's
    /// `constant_penalty = -0.025` is `step_cost = 0.025`. Needs `potential`. Not written
    /// when unset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub step_cost: Option<f64>,
    /// CrowdNav++'s prediction penalty ([`PredictionPenalty`]), added to every step's
    /// training reward. Needs `potential`. Not written when unset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prediction_penalty: Option<PredictionPenalty>,
}

/// A penalty on one quantity of the robot's motion: `−factor·x` (x per field), clipped to
/// `±clip` when `clip` is set ([`RewardConfig::heading_change_penalty`], `spin_penalty`,
/// `backward_penalty`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionPenalty {
    /// The factor (≥ 0; units per field).
    pub factor: f64,
    /// The largest size of the penalty (reward units, > 0); absent: unclipped.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clip: Option<f64>,
}

impl MotionPenalty {
    /// `−factor·x`, clipped to `±clip`.
    pub fn of(&self, x: f64) -> f64 {
        let p = -self.factor * x;
        match self.clip {
            Some(c) => p.clamp(-c, c),
            None => p,
        }
    }
}

/// CrowdNav++'s prediction penalty (its `CrowdSimPred.calc_reward` and the GST wrapper's
/// `VecPretextNormalize.process_obs_rew`): after the step, for every human the robot's
/// sensor detects and k = 1..=`steps`, the constant-velocity prediction `p_h + k·dt·v_h` (the
/// human's position and velocity after the step) is within `radius` of the robot's position
/// (centre distance `< radius`) → `−base/2^(k+1)`; the step's penalty is the smallest
/// (most negative) of these, 0 if none. CrowdNav++: `steps = 5, radius = 0.6` (robot and
/// human radius, fixed), `base = 20` (−collision_penalty): −5, −2.5, …, −0.3125.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PredictionPenalty {
    /// Predicted steps (1 to 16).
    pub steps: u32,
    /// The intrusion distance between centres (m, > 0).
    pub radius: f64,
    /// The penalty's scale: `−base/2^(k+1)` at predicted step k (reward units, ≥ 0).
    pub base: f64,
}

impl Default for RewardConfig {
    fn default() -> Self {
        RewardConfig {
            success_reward: 1.0,
            collision_penalty: -0.25,
            discomfort_dist: 0.2,
            discomfort_penalty_factor: 0.5,
            discomfort_scale: DiscomfortScale::TimeStep,
            shaping: false,
            shaped_success_reward: 2.0,
            shaped_collision_penalty: -1.0,
            shaping_alpha: 0.002,
            potential: None,
            potential_clip: None,
            heading_change_penalty: None,
            spin_penalty: None,
            backward_penalty: None,
            step_cost: None,
            prediction_penalty: None,
        }
    }
}

impl RewardConfig {
    /// Checks `potential`: finite, and neither with `shaping` (two training rewards) nor
    /// with the paper's discomfort scale (the protocols' Danger term has the `dt`).
    fn validate_potential(&self) -> Result<(), SimError> {
        let Some(k) = self.potential else {
            return Ok(());
        };
        if !k.is_finite() {
            return Err(SimError::invalid(
                "env.reward.potential",
                k,
                "a finite number (1/m)",
            ));
        }
        if self.shaping {
            return Err(SimError::invalid(
                "env.reward.potential",
                k,
                "unset while env.reward.shaping = true (two training rewards): \
                 set env.reward.shaping = false, or leave env.reward.potential out",
            ));
        }
        if self.discomfort_scale != DiscomfortScale::TimeStep {
            return Err(SimError::invalid(
                "env.reward.potential",
                k,
                "unset while env.reward.discomfort_scale = \"paper\" (the potential reward's \
                 Danger term is scaled by dt): set env.reward.discomfort_scale = \"time_step\"",
            ));
        }
        Ok(())
    }

    /// The protocols' terms beyond the potential that are set, by config path.
    fn protocol_terms_set(&self) -> impl Iterator<Item = &'static str> {
        [
            ("env.reward.potential_clip", self.potential_clip.is_some()),
            (
                "env.reward.heading_change_penalty",
                self.heading_change_penalty.is_some(),
            ),
            ("env.reward.spin_penalty", self.spin_penalty.is_some()),
            (
                "env.reward.backward_penalty",
                self.backward_penalty.is_some(),
            ),
            ("env.reward.step_cost", self.step_cost.is_some()),
            (
                "env.reward.prediction_penalty",
                self.prediction_penalty.is_some(),
            ),
        ]
        .into_iter()
        .filter_map(|(f, set)| set.then_some(f))
    }

    /// Checks the protocols' terms beyond the potential: each only with `potential` set,
    /// the motion penalties only for a robot with a heading, every number in range.
    fn validate_protocol_terms(&self, kinematics: Kinematics) -> Result<(), SimError> {
        if self.potential.is_none()
            && let Some(field) = self.protocol_terms_set().next()
        {
            return Err(SimError::invalid(
                field,
                "set",
                "unset without env.reward.potential (it adds to the protocols' potential \
                 training reward): set env.reward.potential, or leave it out",
            ));
        }
        let motion = [
            (
                "env.reward.heading_change_penalty",
                &self.heading_change_penalty,
            ),
            ("env.reward.spin_penalty", &self.spin_penalty),
            ("env.reward.backward_penalty", &self.backward_penalty),
        ];
        for (field, p) in motion {
            let Some(p) = p else { continue };
            p.validate(field)?;
            if !kinematics.has_heading() {
                return Err(SimError::invalid(
                    field,
                    "set",
                    "unset for a holonomic robot (the protocols' unicycle terms): set \
                     env.kinematics to a robot with a heading (dsrnn_unicycle, \
                     crowdnav_pp_unicycle, turtlebot, unicycle), or leave it out",
                ));
            }
        }
        if let Some(c) = self.potential_clip
            && !(c.is_finite() && c > 0.0)
        {
            return Err(SimError::invalid(
                "env.reward.potential_clip",
                c,
                "a finite number > 0 (HEIGHT: 0.1)",
            ));
        }
        if let Some(c) = self.step_cost
            && !(c.is_finite() && c >= 0.0)
        {
            return Err(SimError::invalid(
                "env.reward.step_cost",
                c,
                "a finite number ≥ 0, subtracted every step (HEIGHT: 0.025)",
            ));
        }
        match &self.prediction_penalty {
            Some(p) => p.validate(),
            None => Ok(()),
        }
    }
}

impl MotionPenalty {
    /// Checks a finite `factor ≥ 0` and a finite `clip > 0`; `field` is its config path.
    fn validate(&self, field: &str) -> Result<(), SimError> {
        if !(self.factor.is_finite() && self.factor >= 0.0) {
            return Err(SimError::invalid(
                &format!("{field}.factor"),
                self.factor,
                "a finite number ≥ 0 (the penalty is −factor·x)",
            ));
        }
        if let Some(c) = self.clip
            && !(c.is_finite() && c > 0.0)
        {
            return Err(SimError::invalid(
                &format!("{field}.clip"),
                c,
                "a finite number > 0, or leave clip out (unclipped)",
            ));
        }
        Ok(())
    }
}

impl PredictionPenalty {
    /// Checks `steps` in 1..=16, a finite `radius > 0` and a finite `base ≥ 0`.
    fn validate(&self) -> Result<(), SimError> {
        const FIELD: &str = "env.reward.prediction_penalty";
        if !(1..=16).contains(&self.steps) {
            return Err(SimError::invalid(
                &format!("{FIELD}.steps"),
                self.steps,
                "1 to 16 (CrowdNav++: 5)",
            ));
        }
        if !(self.radius.is_finite() && self.radius > 0.0) {
            return Err(SimError::invalid(
                &format!("{FIELD}.radius"),
                self.radius,
                "a finite distance > 0 (m; CrowdNav++: 0.6)",
            ));
        }
        if !(self.base.is_finite() && self.base >= 0.0) {
            return Err(SimError::invalid(
                &format!("{FIELD}.base"),
                self.base,
                "a finite number ≥ 0 (CrowdNav++: 20, the penalty −base/2^(k+1))",
            ));
        }
        Ok(())
    }
}

/// The world (SPEC §1–3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvConfig {
    /// Δt (s). 0.25 s as in CrowdNav.
    pub time_step: f64,
    /// Episode time limit (s); Timeout is declared when the time before a step is
    /// ≥ `time_limit − 1` (CrowdNav's rule, so at most 97 steps with the defaults).
    pub time_limit: f64,
    /// Number of humans (0 allowed).
    pub humans: usize,
    pub scenario: ScenarioKind,
    /// Radius (m) of the circle humans start on, and of the robot's start/goal.
    pub circle_radius: f64,
    /// Side (m) of the square-crossing area.
    pub square_width: f64,
    /// Whether humans see the robot (false: the paper's setting, humans ignore it).
    pub robot_visible: bool,
    /// Humans draw v_pref ~ U(0.5, 1.5) and radius ~ U(0.3, 0.5).
    pub randomize_attributes: bool,
    /// How the humans move ([`crate::humans`]): one model (`"orca"`, the default;
    /// `"social_force"`, `"extended_sfm"`) or a table of probabilities each human draws
    /// from per episode.
    /// Not written when it is ORCA, so resolved configs keep their bytes.
    #[serde(skip_serializing_if = "HumanModels::is_default")]
    pub human_model: HumanModels,
    pub human_radius: f64,
    pub human_v_pref: f64,
    pub robot_radius: f64,
    pub robot_v_pref: f64,
    pub kinematics: Kinematics,
    pub reward: RewardConfig,
    /// The robot's sensors ([`crate::sensing`]): field of view, range, occlusion, lidar,
    /// what is kept of unseen humans. The default sees every human with no lidar (SPEC's
    /// world), and is then not written, so resolved configs keep their bytes.
    #[serde(skip_serializing_if = "SensorConfig::is_default")]
    pub sensor: SensorConfig,
    /// The scenario this world was made from ([`crate::scenarios`]), for the reader; the
    /// fields above and below are the world. Absent for worlds set up field by field.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// With it, each episode draws its number of moving humans uniformly from
    /// `min_humans..=humans` (HEIGHT: 5–9); observations are padded to the most.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_humans: Option<usize>,
    /// Humans that never move (HEIGHT: 0–2), placed by the spawn rule after the moving
    /// ones; they see nothing and stand at their start.
    #[serde(skip_serializing_if = "is_zero")]
    pub static_humans: usize,
    /// With it, each episode draws the number of static humans from
    /// `min_static_humans..=static_humans`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_static_humans: Option<usize>,
    /// With it, each moving human sees the robot with this probability per episode
    /// (HEIGHT: 0.2), in place of `robot_visible`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robot_visible_p: Option<f64>,
    /// The robot reaches its goal within this distance (m) of it; absent: its radius
    /// (CrowdNav). DS-RNN and HEIGHT use 0.3, CrowdNav++'s unicycle 0.6.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub goal_radius: Option<f64>,
    /// Where the robot and the humans start and go ([`crate::layout::SpawnConfig`]).
    #[serde(skip_serializing_if = "SpawnConfig::is_default")]
    pub spawn: SpawnConfig,
    /// Static obstacles and walls ([`crate::layout::ObstacleConfig`]).
    #[serde(skip_serializing_if = "ObstacleConfig::is_default")]
    pub obstacles: ObstacleConfig,
    /// How humans' goals change during an episode ([`crate::layout::GoalChange`]).
    #[serde(skip_serializing_if = "GoalChange::is_default")]
    pub goals: GoalChange,
    /// CrowdNav++'s intrusion ratio in the episode summaries and metrics
    /// ([`crate::metrics::IntrusionMetric`]; its world: `{ steps = 5, radius = 0.6 }`).
    /// Absent: not computed, and absent from every summary and metrics file. Not written
    /// when unset, so resolved configs keep their bytes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub intrusion_metric: Option<IntrusionMetric>,
}

/// The largest absolute value of `p`'s coordinates.
fn far(p: &[f64]) -> f64 {
    p.iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig {
            time_step: 0.25,
            time_limit: 25.0,
            humans: 5,
            scenario: ScenarioKind::Circle,
            circle_radius: 4.0,
            square_width: 10.0,
            robot_visible: false,
            randomize_attributes: false,
            human_model: HumanModels::default(),
            human_radius: 0.3,
            human_v_pref: 1.0,
            robot_radius: 0.3,
            robot_v_pref: 1.0,
            kinematics: Kinematics::Holonomic,
            reward: RewardConfig::default(),
            sensor: SensorConfig::default(),
            name: None,
            min_humans: None,
            static_humans: 0,
            min_static_humans: None,
            robot_visible_p: None,
            goal_radius: None,
            spawn: SpawnConfig::default(),
            obstacles: ObstacleConfig::default(),
            goals: GoalChange::default(),
            intrusion_metric: None,
        }
    }
}

impl EnvConfig {
    /// Checks every number for range and finiteness, and that the crowd fits the scenario
    /// ([`crate::scenario::check_fits`]); `Err` names the field and what is allowed.
    pub fn validate(&self) -> Result<(), SimError> {
        let positive = [
            ("env.time_step", self.time_step),
            ("env.time_limit", self.time_limit),
            ("env.circle_radius", self.circle_radius),
            ("env.square_width", self.square_width),
            ("env.human_radius", self.human_radius),
            ("env.human_v_pref", self.human_v_pref),
            ("env.robot_radius", self.robot_radius),
            ("env.robot_v_pref", self.robot_v_pref),
        ];
        for (field, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(SimError::invalid(field, v, "a finite number > 0"));
            }
        }
        let r = &self.reward;
        let finite = [
            ("env.reward.success_reward", r.success_reward),
            ("env.reward.collision_penalty", r.collision_penalty),
            (
                "env.reward.discomfort_penalty_factor",
                r.discomfort_penalty_factor,
            ),
            ("env.reward.shaped_success_reward", r.shaped_success_reward),
            (
                "env.reward.shaped_collision_penalty",
                r.shaped_collision_penalty,
            ),
            ("env.reward.shaping_alpha", r.shaping_alpha),
        ];
        for (field, v) in finite {
            if !v.is_finite() {
                return Err(SimError::invalid(field, v, "a finite number"));
            }
        }
        if !(r.discomfort_dist.is_finite() && r.discomfort_dist >= 0.0) {
            return Err(SimError::invalid(
                "env.reward.discomfort_dist",
                r.discomfort_dist,
                "a finite number ≥ 0",
            ));
        }
        r.validate_potential()?;
        r.validate_protocol_terms(self.kinematics)?;
        if let Some(m) = &self.intrusion_metric {
            m.validate()?;
        }
        if self.humans > 1000 {
            return Err(SimError::invalid(
                "env.humans",
                self.humans as f64,
                "0 to 1000",
            ));
        }
        self.human_model.validate()?;
        self.sensor.validate("env.sensor")?;
        self.validate_crowd()?;
        self.obstacles.validate()?;
        self.goals.validate()?;
        self.validate_spawn()?;
        let limit = crate::extended_sfm::Params::default().max_time_step();
        let sfm = self
            .human_model
            .weights()
            .iter()
            .any(|&(m, _)| m == HumanModel::ExtendedSfm);
        if sfm && self.time_step >= limit {
            return Err(SimError::invalid(
                "env.time_step",
                self.time_step,
                &format!(
                    "below {limit} s with extended_sfm humans (2 × its relaxation time, \
                     beyond which its explicit Euler step oscillates)"
                ),
            ));
        }
        // Last: it draws scenes from the numbers checked above.
        crate::scenario::check_fits(self)
    }

    /// The half-width (m) of a square view about the origin that shows the world: CrowdNav's
    /// `max(circle_radius, square_width / 2) + 2` in its worlds; else the walls (+ 0.5), or
    /// without walls the farthest spawn, goal or obstacle coordinate (+ 2).
    pub fn view_extent(&self) -> f64 {
        use crate::layout::{HumanSpawn, RobotSpawn};
        if self.spawn.is_crowdnav() && !self.obstacles.any() {
            return self.circle_radius.max(self.square_width / 2.0) + 2.0;
        }
        if let Some(w) = &self.obstacles.walls {
            return far(w) + 0.5;
        }
        let mut e = self.layout_extent();
        if self.spawn.humans == HumanSpawn::Crowdnav {
            e = e.max(self.circle_radius.max(self.square_width / 2.0));
        }
        if self.spawn.robot == RobotSpawn::Crowdnav {
            e = e.max(self.circle_radius);
        }
        e + 2.0
    }

    /// The farthest coordinate (m, per axis, from the origin) of the spawn rules beyond
    /// CrowdNav's (a spawn circle's radius and noise, spawn rectangles, the robot's square or
    /// fixed points) and of every wall, polygon and box (random boxes: their corners' range
    /// and largest side); 0 for CrowdNav's own rules and no obstacles.
    pub fn layout_extent(&self) -> f64 {
        use crate::layout::{HumanSpawn, RobotSpawn};
        let mut e: f64 = match &self.spawn.humans {
            HumanSpawn::Crowdnav => 0.0,
            HumanSpawn::Circle { radius, noise, .. } => radius.abs() + noise.abs(),
            HumanSpawn::Regions { starts, goals, .. } => {
                starts.iter().chain(goals).fold(0.0, |e, r| e.max(far(r)))
            }
        };
        match &self.spawn.robot {
            RobotSpawn::Crowdnav => {}
            RobotSpawn::Random { half_width, .. } => e = e.max(half_width.abs()),
            RobotSpawn::Fixed { start, goal, .. } => e = e.max(far(start)).max(far(goal)),
        }
        let o = &self.obstacles;
        if let Some(w) = &o.walls {
            e = e.max(far(w));
        }
        e = o.polygons.iter().flatten().fold(e, |e, v| e.max(far(v)));
        e = o.boxes.iter().fold(e, |e, b| e.max(far(b)));
        if let Some(r) = &o.random_boxes {
            e = e
                .max(r.corner_min.abs())
                .max(r.corner_max.abs() + r.side_max);
        }
        e
    }

    /// The most humans an episode can have (moving and static): what observations pad to.
    pub fn max_humans(&self) -> usize {
        self.humans + self.static_humans
    }

    /// Whether every episode has the same humans, all seeing the robot alike, in a world
    /// with no obstacles and a sensor that sees everything: SPEC's world and CrowdNav's.
    pub fn is_crowdnav_world(&self) -> bool {
        self.min_humans.is_none()
            && self.static_humans == 0
            && self.robot_visible_p.is_none()
            && self.spawn.is_crowdnav()
            && !self.obstacles.any()
            && self.sensor.is_default()
            && self.goals.is_default()
    }

    fn validate_crowd(&self) -> Result<(), SimError> {
        let ranges = [
            ("env.min_humans", self.min_humans, self.humans, "env.humans"),
            (
                "env.min_static_humans",
                self.min_static_humans,
                self.static_humans,
                "env.static_humans",
            ),
        ];
        for (field, min, max, max_field) in ranges {
            if let Some(m) = min
                && m > max
            {
                return Err(SimError::invalid(
                    field,
                    m,
                    &format!("at most {max_field} = {max}"),
                ));
            }
        }
        if self.static_humans > 1000 {
            return Err(SimError::invalid(
                "env.static_humans",
                self.static_humans,
                "0 to 1000",
            ));
        }
        if let Some(p) = self.robot_visible_p
            && !(0.0..=1.0).contains(&p)
        {
            return Err(SimError::invalid(
                "env.robot_visible_p",
                p,
                "a probability in [0, 1]",
            ));
        }
        if let Some(g) = self.goal_radius
            && !(g.is_finite() && g > 0.0)
        {
            return Err(SimError::invalid(
                "env.goal_radius",
                g,
                "a finite number > 0",
            ));
        }
        Ok(())
    }

    fn validate_spawn(&self) -> Result<(), SimError> {
        use crate::layout::{HumanSpawn, RobotSpawn};
        let finite = |field: &str, vals: &[f64]| -> Result<(), SimError> {
            match vals.iter().find(|v| !v.is_finite()) {
                Some(v) => Err(SimError::invalid(field, v, "finite numbers")),
                None => Ok(()),
            }
        };
        match &self.spawn.humans {
            HumanSpawn::Crowdnav => {}
            HumanSpawn::Circle {
                radius,
                noise,
                gap,
                robot_clearance,
                ..
            } => finite(
                "env.spawn.humans",
                &[*radius, *noise, *gap, *robot_clearance],
            )?,
            HumanSpawn::Regions {
                starts,
                goals,
                gap,
                robot_clearance,
            } => {
                if starts.is_empty() || starts.len() != goals.len() {
                    return Err(SimError::invalid(
                        "env.spawn.humans.goals",
                        format!("{} starts, {} goals", starts.len(), goals.len()),
                        "one goal rectangle per start rectangle, at least one",
                    ));
                }
                for r in starts.iter().chain(goals) {
                    finite("env.spawn.humans", r)?;
                    if !(r[0] <= r[2] && r[1] <= r[3]) {
                        return Err(SimError::invalid(
                            "env.spawn.humans",
                            format!("{r:?}"),
                            "rectangles [x_min, y_min, x_max, y_max]",
                        ));
                    }
                }
                finite("env.spawn.humans", &[*gap, *robot_clearance])?;
            }
        }
        match &self.spawn.robot {
            RobotSpawn::Crowdnav => Ok(()),
            RobotSpawn::Fixed { start, goal, theta } => {
                finite("env.spawn.robot.start", start)?;
                finite("env.spawn.robot.goal", goal)?;
                finite("env.spawn.robot.theta", &[theta.unwrap_or(0.0)])
            }
            RobotSpawn::Random {
                half_width,
                min_dist,
                max_dist,
                ..
            } => {
                finite("env.spawn.robot", &[*half_width, *min_dist])?;
                let reach = 2.0 * std::f64::consts::SQRT_2 * half_width;
                if !(*half_width > 0.0 && *min_dist <= reach && min_dist <= max_dist) {
                    return Err(SimError::invalid(
                        "env.spawn.robot",
                        format!(
                            "half_width {half_width}, min_dist {min_dist}, max_dist {max_dist}"
                        ),
                        "half_width > 0 and min_dist ≤ max_dist, min_dist within the square's diagonal",
                    ));
                }
                Ok(())
            }
        }
    }
}
