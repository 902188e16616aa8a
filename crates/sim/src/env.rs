//! `CrowdEnv`: CrowdNav's `CrowdSim` — reset to a case, step with a robot action.
//!
//! One step with robot action a at time t (SPEC §3):
//! 1. every human picks its action from the state at t by its model ([`crate::humans`]:
//!    ORCA by default; humans see each other, and the robot only when it is visible);
//! 2. for each human, the relative segment from `p_h − p_r` to that plus `(v_h − a)·dt`, with
//!    the human's *current* velocity; `d_i` = its distance to the origin − r_h − r_r;
//!    collision if some `d_i < 0` (the scan stops there, as CrowdNav's does), `dmin = min d_i`;
//! 3. goal reached if `‖p_r + a·dt − g‖ < r_r`;
//! 4. the event by priority (see [`crate::reward`]);
//! 5. everyone moves (`p += v·dt`, f64) and `t += dt`.

use crate::config::{EnvConfig, RewardConfig};
use crate::crowd_orca::{OrcaObstacles, OrcaScratch, orca_velocity};
use crate::error::SimError;
use crate::extended_sfm::{self, Agent, Params as ExtendedSfmParams};
use crate::humans::{HumanModel, extended_sfm_agents};
use crate::reward::Event;
use crate::scenario::{Phase, Scene, generate};
use std::sync::Arc;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::goals::GoalChanges;
use crate::policy::mix;
use crate::sensing::{
    self, Edges, LastSeen, Obstacle, Pose, PositionNoise, Scratch as SensingScratch, Unseen,
};
use crate::social_force::social_force_velocity;
use crate::state::{Action, FullState, ObservableState, Observation, norm};

/// Salt of the stream of who sees the robot (`robot_visible_p`).
pub const VISIBILITY_STREAM: u64 = 0x7669_7369_626c_6521;
/// Salt of the sensor noise's stream.
pub const NOISE_STREAM: u64 = 0x6e6f_6973_655f_5f5f;

/// The result of one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepResult {
    pub event: Event,
    /// The sparse reward (what evaluation scores).
    pub reward: f64,
    /// The reward used for training (potential when `reward.potential` is set, shaped when
    /// `reward.shaping` is on, else `reward`).
    pub train_reward: f64,
    /// Whether the episode ended.
    pub done: bool,
    /// The smallest boundary-to-boundary distance (m) to a human during the step, on the
    /// swept segments of step 2: negative at a Collision (the first human found inside),
    /// ∞ with no humans.
    pub dmin: f64,
}

/// What a step would do, without doing it (CrowdNav's `step(action, update=False)`).
#[derive(Clone, Debug, PartialEq)]
pub struct Peek {
    pub result: StepResult,
    /// The humans after the step.
    pub humans: Vec<ObservableState>,
    /// The robot after the step.
    pub robot: FullState,
}

/// The crowd world.
#[derive(Clone, Debug)]
pub struct CrowdEnv {
    cfg: EnvConfig,
    robot: FullState,
    humans: Vec<FullState>,
    observables: Vec<ObservableState>,
    human_actions: Vec<(f64, f64)>,
    /// Each human's model for this episode (drawn at reset from `env.human_model`'s mixture).
    models: Vec<HumanModel>,
    /// The extended social force's view of the crowd (humans, then a visible robot), rebuilt
    /// at every step that has extended-SFM humans.
    sfm_agents: Vec<Agent>,
    /// Whether `human_actions` are those of the current state (set by a peek of a world
    /// whose humans ignore the robot: every candidate action then meets the same humans'
    /// actions, so the lookahead's peeks compute them once per decision, not per action).
    human_actions_fresh: bool,
    global_time: f64,
    phase: Phase,
    case: u64,
    seed: u64,
    scratch: OrcaScratch,
    /// This episode's static obstacles and walls (the scenario's, and any drawn per episode).
    obstacles: Arc<Vec<Obstacle>>,
    /// The obstacles as the world's other users need them (ORCA, social force, rays).
    statics: Statics,
    /// The index of the first static human (humans `static_from..` never move).
    static_from: usize,
    /// Whether each human sees the robot this episode.
    sees_robot: Vec<bool>,
    /// The robot's sensing of the present state.
    sensed: Sensed,
    /// Whether the sensor is the default one, which sees every human and has no lidar
    /// (`cfg.sensor.is_default()`, asked once: the config never changes).
    sees_all: bool,
    /// Goal changes during the episode ([`crate::layout::GoalChange`]).
    goal_changes: GoalChanges,
    /// The potential reward's d_prev (m): the robot's distance to its goal at reset, then
    /// after each step whose training reward took the potential's last branch
    /// ([`crate::RewardConfig::potential`]). Only `step` changes it, never a peek.
    potential_prev: f64,
    /// Who the sensor detects after a step, for CrowdNav++'s prediction penalty (scratch of
    /// `advance`, which a peek runs too; the robot's own reading stays in `sensed`).
    prediction_mask: Vec<bool>,
}

/// The episode's obstacles in the forms the world uses: RVO2 obstacles (f32, for ORCA),
/// PySocialForce segments `[x1, x2, y1, y2]` (extended SFM), the edges the rays and the
/// robot's collision test see, and which edges are walls.
#[derive(Clone, Debug, Default)]
struct Statics {
    orca: OrcaObstacles,
    sfm: Vec<[f64; 4]>,
    edges: Edges,
    /// `(a, b, wall)` per edge, for the robot's collision test.
    segments: Vec<([f64; 2], [f64; 2], bool)>,
}

/// What the robot senses now: the detected humans' mask, the lidar's ranges and the
/// humans as the robot observes them (detected only, or last seen; noisy with noise).
#[derive(Clone, Debug, Default)]
struct Sensed {
    /// Empty with the default sensor (every human seen).
    detected: Vec<bool>,
    /// Empty without a lidar.
    lidar: Vec<f64>,
    observed: Vec<ObservableState>,
    scratch: SensingScratch,
    last_seen: LastSeen,
    noise: Option<PositionNoise>,
}

impl CrowdEnv {
    /// A world with this configuration, with no humans until [`CrowdEnv::reset`].
    pub fn new(cfg: EnvConfig) -> Self {
        let empty = EnvConfig {
            humans: 0,
            ..cfg.clone()
        };
        let scene = generate(&empty, 0).expect("a scene with no humans always exists");
        let sees_all = cfg.sensor.is_default();
        let mut env = CrowdEnv {
            cfg,
            robot: scene.robot,
            humans: Vec::new(),
            observables: Vec::new(),
            human_actions: Vec::new(),
            models: Vec::new(),
            sfm_agents: Vec::new(),
            human_actions_fresh: false,
            global_time: 0.0,
            phase: Phase::Val,
            case: 0,
            seed: 0,
            scratch: OrcaScratch::default(),
            obstacles: Arc::default(),
            statics: Statics::default(),
            static_from: 0,
            sees_robot: Vec::new(),
            sensed: Sensed::default(),
            sees_all,
            goal_changes: GoalChanges::default(),
            potential_prev: 0.0,
            prediction_mask: Vec::new(),
        };
        env.set_scene(scene);
        env
    }

    /// Starts case `case` of `phase` (its seed is `phase.seed(case)`). Fails only when the
    /// humans cannot all be placed (see [`crate::scenario::MAX_ATTEMPTS`]).
    pub fn reset(&mut self, phase: Phase, case: u64) -> Result<(), SimError> {
        let seed = phase.seed(case);
        self.phase = phase;
        self.case = case;
        self.seed = seed;
        let scene = generate(&self.cfg, seed)?;
        self.set_scene(scene);
        Ok(())
    }

    /// Starts from a given scene (for tests and custom scenarios); a mixture of human
    /// models is drawn for it from the seed of the last reset (0 before any).
    pub fn set_scene(&mut self, scene: Scene) {
        self.robot = scene.robot;
        self.humans = scene.humans;
        let n = self.humans.len();
        self.static_from = n - scene.static_humans.min(n);
        self.cfg.human_model.assign(self.seed, n, &mut self.models);
        for m in &mut self.models[self.static_from..] {
            *m = HumanModel::Static;
        }
        self.assign_visibility();
        self.obstacles = Arc::new(scene.obstacles);
        self.statics = Statics::new(&self.obstacles);
        self.global_time = 0.0;
        self.human_actions_fresh = false;
        self.goal_changes.reset(&self.cfg, self.seed, n);
        self.potential_prev = self.goal_distance();
        self.refresh_observables();
        self.sense(true);
    }

    /// The robot's distance to its goal now (m).
    fn goal_distance(&self) -> f64 {
        norm(self.robot.px - self.robot.gx, self.robot.py - self.robot.gy)
    }

    /// The potential reward's d_prev (m): the distance to the goal the next step's potential
    /// term is measured from ([`crate::RewardConfig::potential`]).
    pub fn potential_prev(&self) -> f64 {
        self.potential_prev
    }

    /// Who sees the robot: every moving human by `robot_visible`, or each with
    /// probability `robot_visible_p` (a stream of its own); static humans see nothing.
    fn assign_visibility(&mut self) {
        let n = self.humans.len();
        self.sees_robot.clear();
        match self.cfg.robot_visible_p {
            None => self.sees_robot.resize(n, self.cfg.robot_visible),
            Some(p) => {
                let mut rng = ChaCha8Rng::seed_from_u64(mix(self.seed, VISIBILITY_STREAM));
                self.sees_robot
                    .extend((0..n).map(|_| rng.random::<f64>() < p));
            }
        }
        for v in &mut self.sees_robot[self.static_from..] {
            *v = false;
        }
    }

    /// Whether any human's action depends on where the robot is.
    fn robot_seen(&self) -> bool {
        self.sees_robot.iter().any(|&v| v)
    }

    /// The robot's sensors on the present state (`reset`: the first reading of an episode).
    fn sense(&mut self, reset: bool) {
        let s = &mut self.sensed;
        if self.sees_all {
            s.detected.clear();
            s.lidar.clear();
            return;
        }
        let pose = self.pose();
        let cfg = &self.cfg.sensor;
        let s = &mut self.sensed;
        sensing::sense(
            &pose,
            &self.observables,
            cfg,
            &self.statics.edges,
            &mut s.scratch,
            &mut s.detected,
            &mut s.lidar,
        );
        s.observed.clear();
        match cfg.unseen {
            Unseen::Mask => s.observed.extend(
                self.observables
                    .iter()
                    .zip(&s.detected)
                    .filter(|&(_, &d)| d)
                    .map(|(h, _)| *h),
            ),
            Unseen::LastSeen => {
                if reset {
                    s.last_seen.reset(&self.observables, &s.detected);
                } else {
                    s.last_seen
                        .update(&self.observables, &s.detected, self.cfg.time_step);
                }
                s.observed.extend_from_slice(s.last_seen.states());
            }
        }
        if reset {
            s.noise = (cfg.noise_std > 0.0)
                .then(|| PositionNoise::new(mix(self.seed, NOISE_STREAM), cfg.noise_std));
        }
        if let Some(noise) = &mut s.noise {
            noise.apply(&mut s.observed);
        }
    }

    /// The robot's pose for its sensors: a unicycle faces θ; a holonomic robot faces its
    /// velocity (CrowdNav++), or θ while it stands still.
    fn pose(&self) -> Pose {
        let mut pose = Pose::of(&self.robot);
        let r = &self.robot;
        if self.cfg.kinematics == crate::Kinematics::Holonomic && (r.vx != 0.0 || r.vy != 0.0) {
            pose.theta = r.vy.atan2(r.vx);
        }
        pose
    }

    fn refresh_observables(&mut self) {
        self.observables.clear();
        self.observables
            .extend(self.humans.iter().map(FullState::observable));
    }

    pub fn config(&self) -> &EnvConfig {
        &self.cfg
    }
    pub fn robot(&self) -> &FullState {
        &self.robot
    }
    /// The humans' full states (goals included): for records and metrics, not for policies.
    pub fn humans(&self) -> &[FullState] {
        &self.humans
    }
    /// What the robot sees now: its own full state, the humans' observable states, Δt and
    /// its kinematics (what a policy decides from).
    pub fn observation(&self) -> Observation {
        let mut obs = Observation::empty(self.cfg.time_step, self.cfg.kinematics);
        self.observe_into(&mut obs);
        obs
    }

    /// [`CrowdEnv::observation`] into an existing one, reusing its allocation.
    pub fn observe_into(&self, obs: &mut Observation) {
        obs.robot = self.robot;
        obs.humans.clear();
        obs.humans.extend_from_slice(self.observed_humans());
        obs.time_step = self.cfg.time_step;
        obs.kinematics = self.cfg.kinematics;
        if !Arc::ptr_eq(&obs.obstacles, &self.obstacles) {
            obs.obstacles = Arc::clone(&self.obstacles);
        }
    }

    /// Every human's observable state, seen or not (the truth: for scripted robots,
    /// records and metrics; a learned policy reads [`CrowdEnv::observed_humans`]).
    pub fn human_observables(&self) -> &[ObservableState] {
        &self.observables
    }

    /// The humans as the robot's sensor gives them: every human with the default sensor,
    /// else the detected ones (in human order) or, with `unseen = "last_seen"`, every
    /// human's last seen state extrapolated; with noise when the sensor has it.
    pub fn observed_humans(&self) -> &[ObservableState] {
        if self.sees_all {
            &self.observables
        } else {
            &self.sensed.observed
        }
    }
    /// Time since the episode began (s).
    pub fn global_time(&self) -> f64 {
        self.global_time
    }
    pub fn phase(&self) -> Phase {
        self.phase
    }
    pub fn case(&self) -> u64 {
        self.case
    }
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// This episode's static obstacles and walls.
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    /// The lidar's ranges now (m), ray k at `θ + k·2π/n`; `None` for a robot without one.
    pub fn lidar(&self) -> Option<&[f64]> {
        let l = &self.sensed.lidar;
        (!l.is_empty()).then_some(&l[..])
    }

    /// Which humans the robot detects now; `None` when it sees every human.
    pub fn detected(&self) -> Option<&[bool]> {
        let d = &self.sensed.detected;
        (!d.is_empty()).then_some(&d[..])
    }

    /// The obstacles as RVO2 obstacles (f32), for an ORCA robot.
    pub fn orca_obstacles(&self) -> &OrcaObstacles {
        &self.statics.orca
    }

    /// Whether each obstacle of [`CrowdEnv::obstacles`] is a wall.
    pub fn walls(&self) -> impl Iterator<Item = bool> + '_ {
        self.obstacles.iter().map(Obstacle::is_wall)
    }

    /// How many humans (the last ones) are static this episode.
    pub fn static_humans(&self) -> usize {
        self.humans.len() - self.static_from
    }

    /// Whether each human sees the robot this episode.
    pub fn sees_robot(&self) -> &[bool] {
        &self.sees_robot
    }

    /// Each human's motion model in this episode, in human order.
    pub fn human_models(&self) -> &[HumanModel] {
        &self.models
    }

    /// Every human's action from the current state by its model, into `human_actions`.
    ///
    /// The contract of [`crate::humans`]: an action depends on the state at t (and the
    /// model assigned at reset) only. [`CrowdEnv::peek`] relies on it.
    fn compute_human_actions(&mut self) {
        let robot_obs = self.robot.observable();
        let dt = self.cfg.time_step;
        self.human_actions.clear();
        let sfm = self.models.contains(&HumanModel::ExtendedSfm).then(|| {
            let robot = self.robot_seen().then_some(&self.robot);
            extended_sfm_agents(&self.humans, robot, &mut self.sfm_agents);
            ExtendedSfmParams::default()
        });
        let crowd = self.humans.len();
        for i in 0..crowd {
            let visible = self.sees_robot[i];
            let others = self
                .observables
                .iter()
                .enumerate()
                .filter(move |&(j, _)| j != i)
                .map(|(_, o)| o)
                .chain(visible.then_some(&robot_obs));
            let me = &self.humans[i];
            let a = match self.models[i] {
                HumanModel::Orca => {
                    orca_velocity(me, others, 0.0, dt, &self.statics.orca, &mut self.scratch)
                }
                HumanModel::SocialForce => social_force_velocity(me, others, dt),
                HumanModel::ExtendedSfm => {
                    let p = sfm.as_ref().expect("built above for extended-SFM humans");
                    // A human that does not see the robot is given the crowd without it
                    // (the robot, when in the list, is its last agent).
                    let agents = match (visible, self.sfm_agents.len() > crowd) {
                        (false, true) => &self.sfm_agents[..crowd],
                        _ => &self.sfm_agents[..],
                    };
                    let [vx, vy] = extended_sfm::velocity(i, agents, &self.statics.sfm, &[], p, dt);
                    (vx, vy)
                }
                HumanModel::Static => (0.0, 0.0),
            };
            self.human_actions.push(a);
        }
    }

    /// Steps 2–4 of the step: the event and rewards of `action` (one the robot can follow,
    /// see [`crate::Kinematics::fit`]) leading the robot to `next`, from the current state.
    fn evaluate(&self, action: &Action, next: &FullState) -> StepResult {
        let dt = self.cfg.time_step;
        let (avx, avy) = match action {
            // A change of motion: the chord the robot moves along this step.
            Action::Delta { .. } => (
                (next.px - self.robot.px) / dt,
                (next.py - self.robot.py) / dt,
            ),
            a => a.velocity(self.robot.theta),
        };
        let mut dmin = f64::INFINITY;
        let mut collision = false;
        for h in &self.humans {
            let px = h.px - self.robot.px;
            let py = h.py - self.robot.py;
            let vx = h.vx - avx;
            let vy = h.vy - avy;
            let ex = px + vx * dt;
            let ey = py + vy * dt;
            let closest =
                point_to_segment_dist(px, py, ex, ey, 0.0, 0.0) - h.radius - self.robot.radius;
            if closest < 0.0 {
                collision = true;
                dmin = closest;
                break;
            } else if closest < dmin {
                dmin = closest;
            }
        }
        let goal_distance = norm(next.px - self.robot.gx, next.py - self.robot.gy);
        let goal_radius = self.cfg.goal_radius.unwrap_or(self.robot.radius);
        let reaching_goal = goal_distance < goal_radius;
        let reward_cfg = &self.cfg.reward;
        let event = if self.global_time >= self.cfg.time_limit - 1.0 {
            Event::Timeout
        } else if collision {
            Event::Collision
        } else if let Some(wall) = self.statics.hit(&self.robot, next) {
            if wall {
                Event::CollisionWall
            } else {
                Event::CollisionObstacle
            }
        } else if reaching_goal {
            Event::ReachGoal
        } else if dmin < reward_cfg.discomfort_dist {
            Event::Danger { dmin }
        } else {
            Event::Nothing
        };
        let mut train_reward =
            reward_cfg.training_from(&event, dt, goal_distance, self.potential_prev);
        if reward_cfg.potential.is_some() && reward_cfg.has_motion_terms() {
            let motion = self
                .cfg
                .kinematics
                .step_motion(&self.robot, action, next, dt);
            train_reward += reward_cfg.motion_terms(&motion);
        }
        StepResult {
            event,
            reward: reward_cfg.sparse(&event, dt),
            train_reward,
            done: event.is_terminal(),
            dmin,
        }
    }

    /// CrowdNav++'s prediction penalty of the state after a step (everyone moved, before the
    /// goal changes: CrowdNav++ computes it from the observation its step makes before
    /// them), for the humans the sensor detects in it ([`crate::config::PredictionPenalty`]).
    fn prediction_penalty(&mut self, p: &crate::config::PredictionPenalty) -> f64 {
        let detected = if self.sees_all {
            None
        } else {
            let pose = self.pose();
            sensing::detect(
                &pose,
                &self.observables,
                &self.cfg.sensor,
                &self.statics.edges,
                &mut self.sensed.scratch,
                &mut self.prediction_mask,
            );
            Some(&self.prediction_mask[..])
        };
        let robot = [self.robot.px, self.robot.py];
        p.of(robot, &self.observables, detected, self.cfg.time_step)
    }

    /// One step of the world with the robot taking `action` (a command its kinematics
    /// cannot follow is fitted to them first: [`crate::Kinematics::fit`]).
    pub fn step(&mut self, action: &Action) -> StepResult {
        let result = self.advance(action);
        if self.cfg.reward.potential.is_some() && RewardConfig::updates_potential(&result.event) {
            self.potential_prev = self.goal_distance();
        }
        if !self.goal_changes.is_off() {
            self.goal_changes.apply(
                &self.cfg,
                self.global_time,
                &mut self.humans[..self.static_from],
                &self.human_actions,
                &self.robot,
            );
            self.refresh_observables();
        }
        self.sense(false);
        result
    }

    /// Steps 1–5 of the step (what a peek predicts): the humans' actions, the event and
    /// rewards, everyone's motion and the clock; not the goal changes and the sensors.
    fn advance(&mut self, action: &Action) -> StepResult {
        if !self.human_actions_fresh {
            self.compute_human_actions();
        }
        self.human_actions_fresh = false;
        let kinematics = self.cfg.kinematics;
        let action = kinematics.fit(action, self.robot.theta);
        let dt = self.cfg.time_step;
        let next = kinematics.propagate(&self.robot, &action, dt);
        let result = self.evaluate(&action, &next);
        self.robot = next;
        // Humans.
        for (h, &(hvx, hvy)) in self.humans.iter_mut().zip(&self.human_actions) {
            h.px += hvx * dt;
            h.py += hvy * dt;
            h.vx = hvx;
            h.vy = hvy;
        }
        self.refresh_observables();
        self.global_time += dt;
        let mut result = result;
        if let (Some(p), Some(_)) = (
            self.cfg.reward.prediction_penalty,
            self.cfg.reward.potential,
        ) {
            result.train_reward += self.prediction_penalty(&p);
        }
        result
    }

    /// What `step(action)` would return and lead to, without changing the world (for the
    /// `query_env` lookahead, `TrueStep`; its training reward is the step's, the potential's
    /// measured from the same d_prev, which the peek leaves as it was). It computes the
    /// humans' actions from the state at t, as the step does: exact because every human
    /// model's action depends on that state (and the models assigned at reset) only
    /// ([`crate::humans`]).
    pub fn peek(&mut self, action: &Action) -> Peek {
        let saved_robot = self.robot;
        let saved_humans = self.humans.clone();
        let saved_time = self.global_time;
        let result = self.advance(action);
        let peek = Peek {
            result,
            humans: self.observables.clone(),
            robot: self.robot,
        };
        self.robot = saved_robot;
        self.humans = saved_humans;
        self.global_time = saved_time;
        self.refresh_observables();
        // The humans' actions of the restored state are those just computed, unless they
        // depend on where the robot is (a visible robot).
        self.human_actions_fresh = !self.robot_seen();
        peek
    }
}

impl Statics {
    fn new(obstacles: &[Obstacle]) -> Statics {
        let mut s = Statics {
            edges: Edges::new(obstacles),
            ..Statics::default()
        };
        for o in obstacles {
            let v: Vec<herd_orca::Vector2> = o
                .vertices()
                .iter()
                .map(|p| herd_orca::Vector2::new(p[0] as f32, p[1] as f32))
                .collect();
            s.orca.push(&v);
            let wall = o.is_wall();
            for (a, b) in o.edges() {
                s.sfm.push([a[0], b[0], a[1], b[1]]);
                s.segments.push((a, b, wall));
            }
        }
        s
    }

    /// Whether the robot's disc, moving from `from` to `to` in a straight line, meets an
    /// edge: `Some(true)` a wall's, `Some(false)` an obstacle's (walls first), `None` none.
    /// Edges whose bounding box lies beyond the path's grown by r + [`HIT_MARGIN`] are
    /// skipped unmeasured (they are farther than r).
    fn hit(&self, from: &FullState, to: &FullState) -> Option<bool> {
        let (p, q, r) = ([from.px, from.py], [to.px, to.py], from.radius);
        let reach = r + HIT_MARGIN;
        let lo = [p[0].min(q[0]) - reach, p[1].min(q[1]) - reach];
        let hi = [p[0].max(q[0]) + reach, p[1].max(q[1]) + reach];
        let mut hit = None;
        for &(a, b, wall) in &self.segments {
            let apart = a[0].max(b[0]) < lo[0]
                || a[0].min(b[0]) > hi[0]
                || a[1].max(b[1]) < lo[1]
                || a[1].min(b[1]) > hi[1];
            if !apart && segment_distance(p, q, a, b) < r {
                if wall {
                    return Some(true);
                }
                hit = Some(false);
            }
        }
        hit
    }
}

/// How much farther than the robot's radius (m) an edge's bounding box must be from the
/// robot's path's for [`Statics::hit`] to skip the edge: an edge that far is more than
/// r + 1e-6 m away, and [`segment_distance`] errs by ~1e-14 m in an arena of tens of
/// metres, so a skipped edge never was a hit.
const HIT_MARGIN: f64 = 1e-6;

/// The distance between the segments `p`–`q` and `a`–`b` (0 when they cross).
fn segment_distance(p: [f64; 2], q: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let cross = |o: [f64; 2], u: [f64; 2], v: [f64; 2]| {
        (u[0] - o[0]) * (v[1] - o[1]) - (u[1] - o[1]) * (v[0] - o[0])
    };
    let (d1, d2) = (cross(a, b, p), cross(a, b, q));
    let (d3, d4) = (cross(p, q, a), cross(p, q, b));
    if (d1 > 0.0) != (d2 > 0.0) && (d3 > 0.0) != (d4 > 0.0) && d1 != 0.0 && d3 != 0.0 {
        return 0.0;
    }
    let d = |x: [f64; 2], s: [f64; 2], e: [f64; 2]| {
        point_to_segment_dist(s[0], s[1], e[0], e[1], x[0], x[1])
    };
    d(p, a, b).min(d(q, a, b)).min(d(a, p, q)).min(d(b, p, q))
}

/// CrowdNav's `point_to_segment_dist`: distance from (x3, y3) to the segment (x1, y1)–(x2, y2).
pub fn point_to_segment_dist(x1: f64, y1: f64, x2: f64, y2: f64, x3: f64, y3: f64) -> f64 {
    let px = x2 - x1;
    let py = y2 - y1;
    if px == 0.0 && py == 0.0 {
        return norm(x3 - x1, y3 - y1);
    }
    let u = (((x3 - x1) * px + (y3 - y1) * py) / (px * px + py * py)).clamp(0.0, 1.0);
    let x = x1 + u * px;
    let y = y1 + u * py;
    norm(x - x3, y - y3)
}
