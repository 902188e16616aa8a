//! PySocialForce's extended social force model (Helbing & Molnár 1995's desired force,
//! Moussaïd et al. 2009's social term, Moussaïd et al. 2010's group forces; WORLDS.md §2),
//! in f64, as `pysocialforce.Simulator(state, groups, obstacles).step()` computes it with its
//! default configuration (pysocialforce 1.1.2, `forces.py`, `scene.py`, `utils/config.py`).
//!
//! Agent i at p with velocity v, goal g, maximum speed v_max; the forces, each times its
//! factor ([`Params`]), added in PySocialForce's order
//! desired + social + obstacle + coherence + repulsion + gaze:
//! - desired: (ê_g·v_max − v)/τ if ‖g − p‖ > 0.2 m, else −v/τ, τ = `relaxation_time`;
//! - social, over every other agent j (d = ‖p_i − p_j‖, ê = (p_i − p_j)/d):
//!   D = λ(v_j − v_i) + ê, t = D/‖D‖, θ = angle(t) − angle(ê) (not wrapped to (−π, π]),
//!   B = γ‖D‖, f = exp(−d/B − (n'Bθ)²)·t − sign(θ)·exp(−d/B − (nBθ)²)·(−t_y, t_x);
//! - obstacle: every segment sampled at int(10·length) points (numpy's `linspace`, both
//!   ends included); each point q with dist = ‖p − q‖ − 0.35 < 3.35 adds
//!   (p − q)/‖p − q‖·exp(−dist/0.2);
//! - groups (given as lists of agent indices; an agent may be in several): coherence
//!   (c − p)·(tanh(0 − (m − 1)/2) + 1)/2 with c the group's centre and m its size (the 0
//!   stands for ‖c − p‖, see the quirks);
//!   repulsion Σ (p_i − p_j) over members with ‖p_i − p_j‖ ≤ 0.55; gaze (groups of 2 or more)
//!   ‖r‖·(ê_g·r̂)/‖g − p‖·ê_g, r = (centre of the other members) − p;
//! - v' = cap(v + Δt·ΣF, v_max), v' = 0 when ‖g − p‖ < 0.5 m, then p += v'·Δt.
//!
//! [`step`] is exactly "every agent's velocity from the state at t ([`velocity`]), then
//! everyone moves", which is what PySocialForce does too (all forces from one state array,
//! then one vectorised update).
//!
//! PySocialForce's quirks, kept so that the two compare directly:
//! - the effective Δt is 0.4 s ([`PYSOCIALFORCE_DT`]): `PedState` asks the top-level
//!   configuration for `step_width`, which lives under `[scene]` (1.0 there), so the lookup
//!   misses and its default 0.4 is used; `tau`, `agent_radius` and `max_speed_multiplier`
//!   miss the same way, but their defaults equal the `[scene]` values;
//! - v_max = 1.3 × the speed at construction ([`Agent::new`]): a pedestrian created at rest
//!   never moves;
//! - the state's τ column is carried but unused: the desired force relaxes over the
//!   configuration's `relaxation_time` (0.5 s) for every agent;
//! - the group forces are `GroupCoherenceForceAlt` and `GroupGazeForceAlt`, whose
//!   configuration sections do not exist, so their factors are 1 (not the 3 and 4 of
//!   `[group_coherence_force]` and `[group_gaze_force]`);
//! - group coherence is meant to soften with ‖c − p‖ (`tanh(‖c − p‖ − (m − 1)/2)`), but
//!   `GroupCoherenceForceAlt` takes that norm with `stateutils.speeds`, which reads columns
//!   2:4 of its argument: of the 2-column c − p that is nothing, so the norm is 0 and the
//!   force is (c − p) times a constant of the group's size (0.269 for pairs, 0.119 for
//!   three);
//! - θ is not wrapped, so for ê pointing near ±π the angle term sees |θ| up to 2π.
//!
//! Where herd differs, only for inputs whose PySocialForce numbers are NaN: a pair with
//! ‖D‖ = 0 adds no social force (PySocialForce: 0 for d > 0, NaN at d = 0), and a group
//! member exactly at its goal gets no gaze force (PySocialForce: NaN, then zeroed by the
//! stop rule, so the velocities agree).
//!
//! Operations are PySocialForce's, in its order (norms inside its numba-compiled
//! `stateutils` as `hypot`, numpy's as √(x² + y²)). A last bit still differs now and then
//! (numba's BLAS `nrm2` against `hypot` in about 1 norm of 4,000, numpy's SIMD `tanh`):
//! `crates/py/tests/test_crowd.py` finds stable scenes within 5e-8 relative of PySocialForce
//! over 100 steps (it requires 1e-6) and every step of chaotic ones (agents squeezed between
//! walls, where such a bit grows tenfold in 3 steps) within 1e-15 of the step PySocialForce
//! takes from the same state (it requires 1e-12).

use crate::SimError;
use crate::state::norm;

/// PySocialForce's effective time step (s): the default of its `step_width` lookup, which
/// misses the `[scene]` value 1.0 of its `default.toml` (see the module doc).
pub const PYSOCIALFORCE_DT: f64 = 0.4;

/// Samples per segment are capped (PySocialForce would allocate them all): a segment longer
/// than this (m) is refused.
pub const MAX_SEGMENT_LENGTH: f64 = 1e5;

/// The model's numbers, PySocialForce 1.1.2's default configuration (`utils/config.py`'s
/// `DefaultConfig`, as its lookups resolve; section and key in each field's doc).
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    /// Relaxation time τ of the desired force (s): `[desired_force] relaxation_time`, 0.5.
    pub relaxation_time: f64,
    /// Inside this distance of its goal an agent is driven to rest (m):
    /// `[desired_force] goal_threshold`, 0.2.
    pub goal_threshold: f64,
    /// Factor of the desired force: `[desired_force] factor`, 1.
    pub desired_factor: f64,
    /// Factor of the social force: `[social_force] factor`, 5.1.
    pub social_factor: f64,
    /// λ, weight of the velocity difference in the interaction vector (s):
    /// `[social_force] lambda_importance`, 2.
    pub lambda_importance: f64,
    /// γ, B = γ‖D‖ (m per unit of ‖D‖): `[social_force] gamma`, 0.35.
    pub gamma: f64,
    /// n, the angular width of the sideways term: `[social_force] n`, 2.
    pub n: f64,
    /// n', the angular width of the velocity term: `[social_force] n_prime`, 3.
    pub n_prime: f64,
    /// Factor of the obstacle force: `[obstacle_force] factor`, 10.
    pub obstacle_factor: f64,
    /// Decay length of the obstacle force (m): `[obstacle_force] sigma`, 0.2.
    pub obstacle_sigma: f64,
    /// Obstacle points farther than this from the agent's edge are ignored (m):
    /// `[obstacle_force] threshold`, 3 (the agent's radius is added to it).
    pub obstacle_threshold: f64,
    /// Agent radius (m): the default 0.35 of `PedState`'s `agent_radius` lookup.
    pub agent_radius: f64,
    /// Obstacle samples per metre of segment: the default 10 of the simulator's
    /// `resolution` lookup.
    pub resolution: f64,
    /// Factor of group coherence: 1 (`GroupCoherenceForceAlt` has no section).
    pub coherence_factor: f64,
    /// Factor of group repulsion: `[group_repulsive_force] factor`, 1.
    pub group_repulsion_factor: f64,
    /// Members closer than this repel each other (m): `[group_repulsive_force] threshold`,
    /// 0.55.
    pub group_repulsion_threshold: f64,
    /// Factor of group gaze: 1 (`GroupGazeForceAlt` has no section).
    pub gaze_factor: f64,
    /// v_max = this × the speed at construction: `PedState`'s `max_speed_multiplier`, 1.3.
    pub max_speed_multiplier: f64,
    /// Inside this distance of its goal an agent stops (m): 0.5, fixed in `PedState.step`.
    pub stop_radius: f64,
    /// τ of a state given without one (s): `PedState`'s `tau` default, 0.5 (carried only).
    pub default_tau: f64,
}

impl Params {
    /// The time step (s) the model integrates below: 2·`relaxation_time`, beyond which the
    /// explicit Euler step of the desired force's relaxation oscillates or diverges.
    pub fn max_time_step(&self) -> f64 {
        2.0 * self.relaxation_time
    }
}

impl Default for Params {
    fn default() -> Self {
        Params {
            relaxation_time: 0.5,
            goal_threshold: 0.2,
            desired_factor: 1.0,
            social_factor: 5.1,
            lambda_importance: 2.0,
            gamma: 0.35,
            n: 2.0,
            n_prime: 3.0,
            obstacle_factor: 10.0,
            obstacle_sigma: 0.2,
            obstacle_threshold: 3.0,
            agent_radius: 0.35,
            resolution: 10.0,
            coherence_factor: 1.0,
            group_repulsion_factor: 1.0,
            group_repulsion_threshold: 0.55,
            gaze_factor: 1.0,
            max_speed_multiplier: 1.3,
            stop_radius: 0.5,
            default_tau: 0.5,
        }
    }
}

/// One pedestrian, world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Agent {
    /// Position (m).
    pub pos: [f64; 2],
    /// Velocity (m/s).
    pub vel: [f64; 2],
    /// Goal (m).
    pub goal: [f64; 2],
    /// τ of the state (s); carried, unused by the forces (see the module doc).
    pub tau: f64,
    /// Maximum speed (m/s): [`Params::max_speed_multiplier`] × the speed at construction.
    pub max_speed: f64,
}

impl Agent {
    /// An agent whose maximum speed is `p.max_speed_multiplier` × its speed now.
    pub fn new(pos: [f64; 2], vel: [f64; 2], goal: [f64; 2], tau: f64, p: &Params) -> Agent {
        Agent {
            pos,
            vel,
            goal,
            tau,
            max_speed: p.max_speed_multiplier * nrm2(vel),
        }
    }
}

/// A crowd: the agents, in PySocialForce's order (groups index into it).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Crowd {
    /// The agents.
    pub agents: Vec<Agent>,
}

/// The names of a state row's columns, for error messages.
pub const COLUMNS: [&str; 7] = ["x", "y", "vx", "vy", "gx", "gy", "tau"];

impl Crowd {
    /// A crowd from PySocialForce state rows `[x, y, vx, vy, gx, gy, τ]`, each maximum speed
    /// from the row's speed; every value must be finite and τ positive.
    pub fn from_rows(rows: &[[f64; 7]], p: &Params) -> Result<Crowd, SimError> {
        let agents = rows
            .iter()
            .map(|r| Agent::new([r[0], r[1]], [r[2], r[3]], [r[4], r[5]], r[6], p))
            .collect();
        let crowd = Crowd { agents };
        check_agents(&crowd.agents)?;
        Ok(crowd)
    }

    /// Agent i as `[x, y, vx, vy]`.
    pub fn row(&self, i: usize) -> [f64; 4] {
        let a = &self.agents[i];
        [a.pos[0], a.pos[1], a.vel[0], a.vel[1]]
    }
}

/// numba's `np.linalg.norm` of `v` (PySocialForce's jitted `stateutils`): BLAS `nrm2`, whose
/// result is nearly always the correctly rounded ‖v‖, as `hypot`'s is (they differ in about
/// 1 case in 4,000, √(x² + y²) in 1 in 6).
fn nrm2(v: [f64; 2]) -> f64 {
    v[0].hypot(v[1])
}

/// `v / ‖v‖` and `‖v‖`, zero for the zero vector (PySocialForce's `stateutils.normalize`).
fn normalize(v: [f64; 2]) -> ([f64; 2], f64) {
    let n = nrm2(v);
    if n == 0.0 {
        ([0.0, 0.0], 0.0)
    } else {
        ([v[0] / n, v[1] / n], n)
    }
}

/// numpy's `sign`: −1, 0 or 1 (NaN stays NaN).
fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        x
    }
}

fn add(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] + b[0], a[1] + b[1]]
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn scale(a: [f64; 2], s: f64) -> [f64; 2] {
    [a[0] * s, a[1] * s]
}

/// The desired force on `a` (with its factor).
pub fn desired_force(a: &Agent, p: &Params) -> [f64; 2] {
    let (dir, dist) = normalize(sub(a.goal, a.pos));
    let f = if dist > p.goal_threshold {
        sub(scale(dir, a.max_speed), a.vel)
    } else {
        scale(a.vel, -1.0)
    };
    scale(
        [f[0] / p.relaxation_time, f[1] / p.relaxation_time],
        p.desired_factor,
    )
}

/// The social force on agent `me` from every other agent (with its factor).
pub fn social_force(me: usize, agents: &[Agent], p: &Params) -> [f64; 2] {
    let a = &agents[me];
    let mut sum = [0.0, 0.0];
    for (j, b) in agents.iter().enumerate() {
        if j == me {
            continue;
        }
        let (e, d) = normalize(sub(a.pos, b.pos));
        // −(v_i − v_j), as PySocialForce writes it (the same bits as v_j − v_i).
        let vel_diff = scale(sub(a.vel, b.vel), -1.0);
        let (t, len) = normalize(add(scale(vel_diff, p.lambda_importance), e));
        let theta = t[1].atan2(t[0]) - e[1].atan2(e[0]);
        let big_b = p.gamma * len;
        if big_b == 0.0 {
            continue; // D = 0: no direction (see the module doc)
        }
        let x_v = p.n_prime * big_b * theta;
        let x_a = p.n * big_b * theta;
        let along = (-d / big_b - x_v * x_v).exp();
        let side = -sign(theta) * (-d / big_b - x_a * x_a).exp();
        let f = add(scale(t, along), scale([-t[1], t[0]], side));
        sum = add(sum, f);
    }
    scale(sum, p.social_factor)
}

/// The points PySocialForce samples segment `(x1, x2, y1, y2)` at: numpy's
/// `linspace(start, end, int(resolution·length))` in x and in y (none for segments shorter
/// than 1/resolution, the start alone below 2/resolution).
pub fn segment_points(seg: [f64; 4], resolution: f64) -> impl Iterator<Item = [f64; 2]> {
    let (num, xs, ys) = samples(seg, resolution);
    (0..num).map(move |k| [xs.at(k), ys.at(k)])
}

/// How many points [`segment_points`] samples `seg` at, and their x and y `linspace`s.
fn samples(seg: [f64; 4], resolution: f64) -> (usize, Linspace, Linspace) {
    let [x1, x2, y1, y2] = seg;
    let num = (norm(x1 - x2, y1 - y2) * resolution) as usize;
    (num, Linspace::new(x1, x2, num), Linspace::new(y1, y2, num))
}

/// numpy's `linspace(start, stop, num)` (endpoint included), value by value.
struct Linspace {
    start: f64,
    stop: f64,
    delta: f64,
    div: f64,
    step: f64,
    num: usize,
}

impl Linspace {
    fn new(start: f64, stop: f64, num: usize) -> Linspace {
        let delta = stop - start;
        let div = num.saturating_sub(1) as f64;
        let step = if num > 1 { delta / div } else { f64::NAN };
        Linspace {
            start,
            stop,
            delta,
            div,
            step,
            num,
        }
    }

    fn at(&self, k: usize) -> f64 {
        if self.num > 1 && k == self.num - 1 {
            self.stop
        } else if self.num <= 1 {
            k as f64 * self.delta + self.start
        } else if self.step == 0.0 {
            // numpy's branch for steps that underflow (gh-5437): (k/div)·delta.
            (k as f64 / self.div) * self.delta + self.start
        } else {
            k as f64 * self.step + self.start
        }
    }
}

/// The indices of segment `seg`'s `num` samples that may lie within `reach` of `q`: every
/// other sample is farther (the ±1 and the caller's margin cover the rounding of the samples
/// onto the segment).
fn samples_within(q: [f64; 2], seg: [f64; 4], num: usize, reach: f64) -> std::ops::Range<usize> {
    let [x1, x2, y1, y2] = seg;
    let ab = [x2 - x1, y2 - y1];
    let l2 = ab[0] * ab[0] + ab[1] * ab[1];
    if num <= 1 || l2 == 0.0 {
        return 0..num;
    }
    let aq = [q[0] - x1, q[1] - y1];
    let u = (aq[0] * ab[0] + aq[1] * ab[1]) / l2;
    let h2 = (aq[0] * ab[1] - aq[1] * ab[0]).powi(2) / l2;
    if h2 > reach * reach {
        return 0..0;
    }
    let w = ((reach * reach - h2) / l2).sqrt();
    let last = (num - 1) as f64;
    let lo = ((u - w) * last).floor() - 1.0;
    let hi = ((u + w) * last).ceil() + 1.0;
    if hi < 0.0 || lo > last {
        return 0..0;
    }
    lo.max(0.0) as usize..(hi.min(last) as usize + 1)
}

/// The obstacle force on `a` from the sampled segments (with its factor).
pub fn obstacle_force(a: &Agent, obstacles: &[[f64; 4]], p: &Params) -> [f64; 2] {
    let threshold = p.obstacle_threshold + p.agent_radius;
    // Samples beyond the threshold are masked out by PySocialForce, so leaving them out adds
    // exactly nothing less; the margin covers the samples' rounding.
    let reach = threshold + p.agent_radius + 1e-6;
    let mut sum = [0.0, 0.0];
    for &seg in obstacles {
        let (num, xs, ys) = samples(seg, p.resolution);
        for k in samples_within(a.pos, seg, num, reach) {
            let (dir, d) = normalize(sub(a.pos, [xs.at(k), ys.at(k)]));
            let dist = d - p.agent_radius;
            if dist < threshold {
                sum = add(sum, scale(dir, (-dist / p.obstacle_sigma).exp()));
            }
        }
    }
    scale(sum, p.obstacle_factor)
}

/// The centre of `members`' positions, skipping member `skip` (PySocialForce's
/// `center_of_mass`: the sum in order, over the count).
fn centre(agents: &[Agent], members: &[usize], skip: Option<usize>) -> [f64; 2] {
    let mut sum = [0.0, 0.0];
    let mut count = 0usize;
    for (k, &m) in members.iter().enumerate() {
        if Some(k) != skip {
            sum = add(sum, agents[m].pos);
            count += 1;
        }
    }
    [sum[0] / count as f64, sum[1] / count as f64]
}

/// The group forces on agent `me`: coherence, repulsion and gaze, each with its factor,
/// summed over the groups it is in.
pub fn group_forces(
    me: usize,
    agents: &[Agent],
    groups: &[Vec<usize>],
    p: &Params,
) -> [[f64; 2]; 3] {
    let (mut coherence, mut repulsion, mut gaze) = ([0.0, 0.0], [0.0, 0.0], [0.0, 0.0]);
    let a = &agents[me];
    for g in groups {
        let Some(k) = g.iter().position(|&m| m == me) else {
            continue;
        };
        let threshold = (g.len() as f64 - 1.0) / 2.0;
        let to_com = sub(centre(agents, g, None), a.pos);
        // PySocialForce's ‖c − p‖ here is `stateutils.speeds(c − p)`, the norm of columns
        // 2:4 of a 2-column array: always 0 (see the module doc).
        let soft = ((0.0 - threshold).tanh() + 1.0) / 2.0;
        coherence = add(coherence, scale(to_com, soft));
        let mut rep = [0.0, 0.0];
        for &m in g.iter().filter(|&&m| m != me) {
            let diff = sub(a.pos, agents[m].pos);
            if nrm2(diff) <= p.group_repulsion_threshold {
                rep = add(rep, diff);
            }
        }
        repulsion = add(repulsion, rep);
        if g.len() >= 2 {
            let (dir, dist) = normalize(sub(a.goal, a.pos));
            let (com_dir, com_dist) = normalize(sub(centre(agents, g, Some(k)), a.pos));
            if dist > 0.0 {
                let prod = dir[0] * com_dir[0] + dir[1] * com_dir[1];
                gaze = add(gaze, scale(dir, com_dist * prod / dist));
            }
        }
    }
    [
        scale(coherence, p.coherence_factor),
        scale(repulsion, p.group_repulsion_factor),
        scale(gaze, p.gaze_factor),
    ]
}

/// Agent `me`'s velocity for the next `dt` (s) from the state at t only: v + Δt·ΣF capped
/// at its maximum speed, zero within [`Params::stop_radius`] of its goal.
///
/// `groups` index into `agents`; inputs are checked by [`check`] (this function does not
/// check them again).
///
/// # Panics
/// If `me` or a member of a group `me` is in is not an index of `agents`.
pub fn velocity(
    me: usize,
    agents: &[Agent],
    obstacles: &[[f64; 4]],
    groups: &[Vec<usize>],
    p: &Params,
    dt: f64,
) -> [f64; 2] {
    let a = &agents[me];
    let [coherence, repulsion, gaze] = group_forces(me, agents, groups, p);
    let mut force = desired_force(a, p);
    for f in [
        social_force(me, agents, p),
        obstacle_force(a, obstacles, p),
        coherence,
        repulsion,
        gaze,
    ] {
        force = add(force, f);
    }
    let v = add(a.vel, scale(force, dt));
    let speed = norm(v[0], v[1]);
    let factor = if speed == 0.0 {
        0.0
    } else {
        (a.max_speed / speed).min(1.0)
    };
    if normalize(sub(a.goal, a.pos)).1 < p.stop_radius {
        return [0.0, 0.0];
    }
    scale(v, factor)
}

/// One step of the whole crowd: every agent's [`velocity`] from the state at t, then
/// everyone moves (p += v'·Δt). Checks the inputs first ([`check`]).
pub fn step(
    crowd: &mut Crowd,
    obstacles: &[[f64; 4]],
    groups: &[Vec<usize>],
    p: &Params,
    dt: f64,
) -> Result<(), SimError> {
    check(&crowd.agents, obstacles, groups, p, dt)?;
    step_checked(crowd, obstacles, groups, p, dt);
    Ok(())
}

/// [`step`] without the checks (for loops that checked once).
fn step_checked(
    crowd: &mut Crowd,
    obstacles: &[[f64; 4]],
    groups: &[Vec<usize>],
    p: &Params,
    dt: f64,
) {
    let v: Vec<[f64; 2]> = (0..crowd.agents.len())
        .map(|i| velocity(i, &crowd.agents, obstacles, groups, p, dt))
        .collect();
    for (a, v) in crowd.agents.iter_mut().zip(v) {
        a.pos = add(a.pos, scale(v, dt));
        a.vel = v;
    }
}

/// `steps` steps of the crowd, writing `[x, y, vx, vy]` of every agent after each step into
/// `out` (`steps × n × 4` values, step-major). Checks the inputs once.
pub fn rollout_into(
    crowd: &mut Crowd,
    obstacles: &[[f64; 4]],
    groups: &[Vec<usize>],
    p: &Params,
    dt: f64,
    out: &mut [f64],
) -> Result<(), SimError> {
    check(&crowd.agents, obstacles, groups, p, dt)?;
    let n = crowd.agents.len();
    if n == 0 {
        return Ok(());
    }
    for frame in out.chunks_exact_mut(n * 4) {
        step_checked(crowd, obstacles, groups, p, dt);
        for (i, row) in frame.chunks_exact_mut(4).enumerate() {
            row.copy_from_slice(&crowd.row(i));
        }
    }
    Ok(())
}

/// Checks a scenario: finite agents with τ > 0 and a finite maximum speed ≥ 0; finite
/// obstacle segments at most [`MAX_SEGMENT_LENGTH`] long; groups of distinct, existing
/// members; 0 < Δt < 2τ (explicit Euler of the desired force's relaxation oscillates or
/// diverges beyond); the parameters' scales positive.
pub fn check(
    agents: &[Agent],
    obstacles: &[[f64; 4]],
    groups: &[Vec<usize>],
    p: &Params,
    dt: f64,
) -> Result<(), SimError> {
    check_params(p)?;
    check_agents(agents)?;
    let limit = p.max_time_step();
    if !(dt > 0.0 && dt < limit) {
        return Err(SimError::invalid(
            "dt",
            dt,
            &format!(
                "in (0, {limit}) s: positive, and below 2·relaxation_time, beyond which the \
                 explicit Euler step of the desired force oscillates (PySocialForce's own is \
                 {PYSOCIALFORCE_DT})"
            ),
        ));
    }
    for (k, s) in obstacles.iter().enumerate() {
        if let Some(c) = s.iter().position(|v| !v.is_finite()) {
            let col = ["x1", "x2", "y1", "y2"][c];
            return Err(SimError::invalid(
                &format!("obstacles[{k}][{c}] ({col})"),
                s[c],
                "finite (a segment is (x1, x2, y1, y2))",
            ));
        }
        let length = norm(s[0] - s[1], s[2] - s[3]);
        if length > MAX_SEGMENT_LENGTH {
            return Err(SimError::invalid(
                &format!("obstacles[{k}] (length)"),
                length,
                &format!("at most {MAX_SEGMENT_LENGTH} m (split longer walls into segments)"),
            ));
        }
    }
    check_groups(agents.len(), groups)
}

fn check_agents(agents: &[Agent]) -> Result<(), SimError> {
    for (i, a) in agents.iter().enumerate() {
        let values = [
            a.pos[0], a.pos[1], a.vel[0], a.vel[1], a.goal[0], a.goal[1], a.tau,
        ];
        if let Some(k) = values.iter().position(|v| !v.is_finite()) {
            return Err(SimError::invalid(
                &format!("state[{i}][{k}] ({})", COLUMNS[k]),
                values[k],
                "finite (a number, not NaN or ±inf)",
            ));
        }
        if a.tau <= 0.0 {
            return Err(SimError::invalid(
                &format!("state[{i}][6] (tau)"),
                a.tau,
                "positive (a relaxation time in s; PySocialForce's default is 0.5)",
            ));
        }
        if !(a.max_speed >= 0.0 && a.max_speed.is_finite()) {
            return Err(SimError::invalid(
                &format!("agent {i} max_speed"),
                a.max_speed,
                "finite and ≥ 0 (m/s)",
            ));
        }
    }
    Ok(())
}

fn check_groups(n: usize, groups: &[Vec<usize>]) -> Result<(), SimError> {
    for (k, g) in groups.iter().enumerate() {
        if g.is_empty() {
            return Err(SimError::invalid(
                &format!("groups[{k}]"),
                "[]",
                "a list of at least one agent index (leave empty groups out)",
            ));
        }
        for (pos, &m) in g.iter().enumerate() {
            if m >= n {
                return Err(SimError::invalid(
                    &format!("groups[{k}][{pos}]"),
                    m,
                    &format!("an agent index below {n} (the number of state rows)"),
                ));
            }
            if g[..pos].contains(&m) {
                return Err(SimError::invalid(
                    &format!("groups[{k}][{pos}]"),
                    m,
                    "a member not already in the group (list each agent once per group)",
                ));
            }
        }
    }
    Ok(())
}

fn check_params(p: &Params) -> Result<(), SimError> {
    let positive = [
        ("relaxation_time", p.relaxation_time),
        ("gamma", p.gamma),
        ("obstacle_sigma", p.obstacle_sigma),
    ];
    let finite = [
        ("goal_threshold", p.goal_threshold),
        ("desired_factor", p.desired_factor),
        ("social_factor", p.social_factor),
        ("lambda_importance", p.lambda_importance),
        ("n", p.n),
        ("n_prime", p.n_prime),
        ("obstacle_factor", p.obstacle_factor),
        ("obstacle_threshold", p.obstacle_threshold),
        ("agent_radius", p.agent_radius),
        ("coherence_factor", p.coherence_factor),
        ("group_repulsion_factor", p.group_repulsion_factor),
        ("group_repulsion_threshold", p.group_repulsion_threshold),
        ("gaze_factor", p.gaze_factor),
        ("max_speed_multiplier", p.max_speed_multiplier),
        ("stop_radius", p.stop_radius),
    ];
    for (name, v) in positive {
        if !(v > 0.0 && v.is_finite()) {
            return Err(SimError::invalid(name, v, "finite and positive"));
        }
    }
    for (name, v) in finite {
        if !v.is_finite() {
            return Err(SimError::invalid(name, v, "finite"));
        }
    }
    if !(p.resolution >= 0.0 && p.resolution <= 1e3) {
        return Err(SimError::invalid(
            "resolution",
            p.resolution,
            "in [0, 1000] samples per metre",
        ));
    }
    Ok(())
}
