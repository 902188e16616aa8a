//! Joint-state encoders: the rows a value network reads, from the robot's full state, its
//! goal, the humans' observable states and the robot's kinematics.
//!
//! An [`Encoder`] turns one joint state into `rows × row_dim` f32 values (at least one row),
//! and the lookahead's candidates (the robot after each action, the humans predicted after
//! it) into one batch. Each network kind has its encoder (`ModelConfig::encoder`):
//! - [`Rotate`]: SARL's and CADRL's 13-value robot-centric rows (paper eq. 1,
//!   `herd_sim::observe::rotate_into`), one per human in the world's order.
//! - [`ByDistance`]: LSTM-RL's: the same rows, humans sorted by decreasing distance to the
//!   robot (the closest last, read last by the LSTM). In the lookahead the order is the
//!   present state's, kept for every candidate (CrowdNav sorts the state before predicting).
//! - [`OccupancyMaps`]: OM-SARL's: each row is the 13 values followed by a local map of the
//!   other humans around that human (`cell_num² × channels` values). In the lookahead the
//!   maps are built once per decision from the first candidate's humans and reused for every
//!   candidate (CrowdNav's quirk; with an invisible robot every candidate has the same
//!   humans, so it changes nothing there).
//!
//! A world with no humans is encoded as one placeholder human at rest
//! [`PLACEHOLDER_DISTANCE`] behind the robot (away from the goal, radius 0.3): every network
//! needs at least one row per sample, and a distant human is the in-distribution way of
//! saying "nobody near".
//!
//! **Padding** lives in one place, the [`Padded`] wrapper, which [`for_world`] puts around a
//! kind's encoder for the run's world (`RunConfig::encoder`, `ModelConfig::world_encoder`);
//! the policy acts and the trainer fills its memory through that one encoder (a curriculum's
//! smaller stages are padded to the run's world too). In a world whose observed crowd can be
//! smaller than [`EnvConfig::max_humans`] (a crowd drawn from `min_humans..=humans`, static
//! humans, a sensor that misses some, anything that is not
//! [`EnvConfig::is_crowdnav_world`]), every joint state's humans are padded to
//! `max_humans()` with copies of the [`placeholder`] of the (robot, goal) being encoded,
//! appended after the observed humans, before the kind's encoder sees them: the padded rows
//! are exactly the rows of those humans plus placeholders (for LSTM-RL sorted among them by
//! distance, for OM-SARL in their maps as any human is). Being computed at encode time from
//! (robot, goal), they stay a pure function of the joint state, so HER re-encodes a trace
//! for a new goal with placeholders behind the robot for that goal; and the replay memory
//! holds `max_humans()` rows per state ([`Encoder::rows`]). A state with as many humans as
//! that or more is passed through unchanged. The paper's worlds are not padded (their crowd
//! is fixed), so they keep their bytes.
//!
//! **Obstacles** (`policy.obstacle_rows = true`): [`ObstacleRows`] adds one row per edge of
//! the world's fixed obstacles and walls, the edge's point nearest to the robot encoded as a
//! human at rest of radius 0, after the humans (and their placeholders); it too is computed
//! at encode time from the robot, so it stays a pure function of the joint state. The edges
//! come from the world's configuration (`env.obstacles`'s fixed walls and boxes): obstacles
//! drawn per episode (`random_boxes`) are refused, as neither the observation nor the trace
//! carries them yet.

use herd_sim::observe::{ROW, rotate_into};
use herd_sim::state::norm;
use herd_sim::{EnvConfig, FullState, Kinematics, ObservableState, Observation};

/// Distance (m) of the placeholder human used when the world has no humans.
pub const PLACEHOLDER_DISTANCE: f64 = herd_sim::batch::PADDING_DISTANCE;

/// Turns joint states into a value network's rows.
pub trait Encoder: Send + Sync + std::fmt::Debug {
    /// Values per row.
    fn row_dim(&self) -> usize;

    /// Rows of a joint state with `humans` humans (at least 1: a world without humans has
    /// its placeholder).
    fn rows(&self, humans: usize) -> usize {
        humans.max(1)
    }

    /// The rows of (robot, humans) for `goal`, appended to `out`; returns the number of rows
    /// (at least 1).
    fn encode(
        &self,
        robot: &FullState,
        goal: (f64, f64),
        humans: &[ObservableState],
        out: &mut Vec<f32>,
    ) -> usize;

    /// The rows of every lookahead candidate k — the robot `robots[k]` (for its own goal) and
    /// the humans `humans[k·n..(k+1)·n]` predicted after action k — appended to `out` in
    /// order; returns the rows per candidate. `now` is the observation decided from (the
    /// encoders that order or map humans by the present state read it).
    fn encode_candidates(
        &self,
        _now: &Observation,
        robots: &[FullState],
        humans: &[ObservableState],
        out: &mut Vec<f32>,
    ) -> usize {
        each_candidate(robots, humans, |r, hk| {
            self.encode(r, (r.gx, r.gy), hk, out)
        })
    }
}

/// Calls `encode(robot_k, humans_k)` for every candidate k (`humans` holds `n` per
/// candidate); returns the rows of the last.
fn each_candidate(
    robots: &[FullState],
    humans: &[ObservableState],
    mut encode: impl FnMut(&FullState, &[ObservableState]) -> usize,
) -> usize {
    let n = humans.len() / robots.len().max(1);
    let mut rows = 0;
    for (k, r) in robots.iter().enumerate() {
        rows = encode(r, &humans[k * n..(k + 1) * n]);
    }
    rows
}

/// The one placeholder human of a world without humans, for `robot` heading to `goal`: the
/// simulator's padding human ([`herd_sim::batch::padding_human`], which the Python rows pad
/// with too), [`PLACEHOLDER_DISTANCE`] behind the robot, at rest, radius 0.3 m.
pub fn placeholder(robot: &FullState, goal: (f64, f64)) -> ObservableState {
    herd_sim::batch::padding_human(robot, goal)
}

/// A kind's encoder for `world`: [`Padded`] to `world.max_humans()` unless the world is one
/// of the paper's ([`EnvConfig::is_crowdnav_world`]: a fixed crowd, all seen).
pub fn for_world(inner: Box<dyn Encoder>, world: &EnvConfig) -> Box<dyn Encoder> {
    if world.is_crowdnav_world() {
        inner
    } else {
        Box::new(Padded {
            inner,
            humans: world.max_humans(),
        })
    }
}

/// An encoder whose joint states have at least `humans` humans: fewer are padded with
/// [`placeholder`]s of the (robot, goal) encoded, after the observed ones (module doc).
#[derive(Debug)]
pub struct Padded {
    pub inner: Box<dyn Encoder>,
    /// Humans every joint state is padded to (the world's `max_humans()`).
    pub humans: usize,
}

impl Padded {
    /// `humans` followed by placeholders for (robot, goal), `self.humans` in all.
    fn pad(
        &self,
        robot: &FullState,
        goal: (f64, f64),
        humans: &[ObservableState],
    ) -> Vec<ObservableState> {
        let mut all = humans.to_vec();
        all.resize(self.humans.max(humans.len()), placeholder(robot, goal));
        all
    }
}

impl Encoder for Padded {
    fn row_dim(&self) -> usize {
        self.inner.row_dim()
    }

    fn rows(&self, humans: usize) -> usize {
        self.inner.rows(humans.max(self.humans))
    }

    fn encode(
        &self,
        robot: &FullState,
        goal: (f64, f64),
        humans: &[ObservableState],
        out: &mut Vec<f32>,
    ) -> usize {
        if humans.len() >= self.humans {
            return self.inner.encode(robot, goal, humans, out);
        }
        self.inner
            .encode(robot, goal, &self.pad(robot, goal, humans), out)
    }

    fn encode_candidates(
        &self,
        now: &Observation,
        robots: &[FullState],
        humans: &[ObservableState],
        out: &mut Vec<f32>,
    ) -> usize {
        let n = humans.len() / robots.len().max(1);
        if n >= self.humans {
            return self.inner.encode_candidates(now, robots, humans, out);
        }
        let robot = &now.robot;
        let now = Observation {
            humans: self.pad(robot, (robot.gx, robot.gy), &now.humans),
            ..now.clone()
        };
        let mut padded = Vec::with_capacity(robots.len() * self.humans);
        for (k, r) in robots.iter().enumerate() {
            padded.extend(self.pad(r, (r.gx, r.gy), &humans[k * n..(k + 1) * n]));
        }
        self.inner.encode_candidates(&now, robots, &padded, out)
    }
}

/// The point of the segment `a`–`b` nearest to `p`.
pub fn nearest_on_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    [a[0] + t * dx, a[1] + t * dy]
}

/// An encoder that sees static obstacles as rows: after the humans, one human at rest of
/// radius 0 per edge, at the edge's point nearest to the robot encoded (module doc).
#[derive(Debug)]
pub struct ObstacleRows {
    pub inner: Box<dyn Encoder>,
    /// The obstacles' edges, end points in world frame (m).
    pub edges: Vec<([f64; 2], [f64; 2])>,
}

impl ObstacleRows {
    /// `inner` with the edges of `world`'s fixed obstacles and walls; refused when the
    /// world draws obstacles per episode (`env.obstacles.random_boxes`).
    pub fn of_world(inner: Box<dyn Encoder>, world: &EnvConfig) -> Result<ObstacleRows, String> {
        if world.obstacles.random_boxes.is_some() {
            return Err(
                "policy.obstacle_rows = true: this world draws its obstacles per \
                        episode (env.obstacles.random_boxes), which neither the observation \
                        nor the training trace carries yet; use a world of fixed obstacles or \
                        leave policy.obstacle_rows out"
                    .into(),
            );
        }
        let placed = world.obstacles.fixed().map_err(|e| e.to_string())?;
        let edges = placed.iter().flat_map(|o| o.edges()).collect();
        Ok(ObstacleRows { inner, edges })
    }

    /// `humans` followed by the edges' nearest points to `robot`.
    fn with_edges(&self, robot: &FullState, humans: &[ObservableState]) -> Vec<ObservableState> {
        let mut all = humans.to_vec();
        all.extend(self.edges.iter().map(|&(a, b)| {
            let q = nearest_on_segment([robot.px, robot.py], a, b);
            ObservableState {
                px: q[0],
                py: q[1],
                vx: 0.0,
                vy: 0.0,
                radius: 0.0,
            }
        }));
        all
    }
}

impl Encoder for ObstacleRows {
    fn row_dim(&self) -> usize {
        self.inner.row_dim()
    }

    fn rows(&self, humans: usize) -> usize {
        self.inner.rows(humans + self.edges.len())
    }

    fn encode(
        &self,
        robot: &FullState,
        goal: (f64, f64),
        humans: &[ObservableState],
        out: &mut Vec<f32>,
    ) -> usize {
        self.inner
            .encode(robot, goal, &self.with_edges(robot, humans), out)
    }

    fn encode_candidates(
        &self,
        now: &Observation,
        robots: &[FullState],
        humans: &[ObservableState],
        out: &mut Vec<f32>,
    ) -> usize {
        let n = humans.len() / robots.len().max(1);
        let now = Observation {
            humans: self.with_edges(&now.robot, &now.humans),
            ..now.clone()
        };
        let mut all = Vec::with_capacity(robots.len() * (n + self.edges.len()));
        for (k, r) in robots.iter().enumerate() {
            all.extend(self.with_edges(r, &humans[k * n..(k + 1) * n]));
        }
        self.inner.encode_candidates(&now, robots, &all, out)
    }
}

/// SARL's (and CADRL's) encoder: one 13-value robot-centric row per human, in the world's
/// order; `θ' = θ − rot` for a unicycle robot, 0 for a holonomic one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rotate {
    pub kinematics: Kinematics,
}

impl Encoder for Rotate {
    fn row_dim(&self) -> usize {
        ROW
    }

    fn encode(
        &self,
        robot: &FullState,
        goal: (f64, f64),
        humans: &[ObservableState],
        out: &mut Vec<f32>,
    ) -> usize {
        let unicycle = self.kinematics.has_heading();
        if humans.is_empty() {
            rotate_into(robot, goal, &[placeholder(robot, goal)], unicycle, out);
            1
        } else {
            rotate_into(robot, goal, humans, unicycle, out);
            humans.len()
        }
    }
}

/// LSTM-RL's encoder: [`Rotate`]'s rows, humans by decreasing distance to the robot.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ByDistance {
    pub kinematics: Kinematics,
}

/// The order of `humans` by decreasing distance to `robot` (stable: equal distances keep
/// the world's order, as Python's `sorted(…, reverse=True)` does).
fn farthest_first(robot: &FullState, humans: &[ObservableState]) -> Vec<usize> {
    let d: Vec<f64> = humans
        .iter()
        .map(|h| norm(h.px - robot.px, h.py - robot.py))
        .collect();
    let mut order: Vec<usize> = (0..humans.len()).collect();
    order.sort_by(|&a, &b| d[b].total_cmp(&d[a]));
    order
}

impl ByDistance {
    fn rotate(&self) -> Rotate {
        Rotate {
            kinematics: self.kinematics,
        }
    }

    /// Rows of `humans` taken in `order`.
    fn encode_in(
        &self,
        robot: &FullState,
        goal: (f64, f64),
        humans: &[ObservableState],
        order: &[usize],
        out: &mut Vec<f32>,
    ) -> usize {
        let sorted: Vec<ObservableState> = order.iter().map(|&i| humans[i]).collect();
        self.rotate().encode(robot, goal, &sorted, out)
    }
}

impl Encoder for ByDistance {
    fn row_dim(&self) -> usize {
        ROW
    }

    fn encode(
        &self,
        robot: &FullState,
        goal: (f64, f64),
        humans: &[ObservableState],
        out: &mut Vec<f32>,
    ) -> usize {
        let order = farthest_first(robot, humans);
        self.encode_in(robot, goal, humans, &order, out)
    }

    fn encode_candidates(
        &self,
        now: &Observation,
        robots: &[FullState],
        humans: &[ObservableState],
        out: &mut Vec<f32>,
    ) -> usize {
        let n = humans.len() / robots.len().max(1);
        let order = farthest_first(&now.robot, &now.humans);
        let order = if order.len() == n {
            order
        } else {
            (0..n).collect()
        };
        each_candidate(robots, humans, |r, hk| {
            self.encode_in(r, (r.gx, r.gy), hk, &order, out)
        })
    }
}

/// OM-SARL's encoder: [`Rotate`]'s 13 values, then the local occupancy map of the other
/// humans around each human (CrowdNav's `build_occupancy_maps`, f64, cast to f32).
///
/// For human i with `φ_i = atan2(v_y^i, v_x^i)` and every other human j (humans equal to i
/// in every value are skipped too: CrowdNav's `other_human != human`): `d = ‖p_j − p_i‖`,
/// `ρ = atan2(Δy, Δx) − φ_i`, `(x, y) = d·(cos ρ, sin ρ)`; the cell is
/// `(⌊x/cell_size + cell_num/2⌋, ⌊y/cell_size + cell_num/2⌋)`, j is left out when either
/// index is outside `[0, cell_num)`, and the cell's index is `cell_num·y_idx + x_idx`. With 3
/// channels, cell k holds `[3k] = 1` if any j is in it, `[3k+1]`, `[3k+2]` the means of the
/// js' velocities rotated by `−φ_i` (`‖v_j‖·(cos ψ, sin ψ)`, `ψ = atan2(v_y^j, v_x^j) − φ_i`);
/// with 2 channels only the two means, with 1 only the occupancy. Empty cells are 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OccupancyMaps {
    pub kinematics: Kinematics,
    /// Cells per side of the square map (CrowdNav: 4).
    pub cell_num: usize,
    /// Side of a cell (m) (CrowdNav: 1).
    pub cell_size: f64,
    /// Values per cell: 1 (occupancy), 2 (mean velocity) or 3 (both; CrowdNav's default).
    pub channels: usize,
}

impl OccupancyMaps {
    /// Values of one human's map.
    pub fn map_len(&self) -> usize {
        self.cell_num * self.cell_num * self.channels
    }

    /// The map of every human of `humans`, `map_len()` values each, appended to `out` (f64).
    pub fn maps(&self, humans: &[ObservableState], out: &mut Vec<f64>) {
        let cells = self.cell_num * self.cell_num;
        let half = self.cell_num as f64 / 2.0;
        let mut sums = vec![[0.0f64; 3]; cells];
        let mut counts = vec![0usize; cells];
        for hi in humans {
            sums.iter_mut().for_each(|s| *s = [0.0; 3]);
            counts.iter_mut().for_each(|c| *c = 0);
            let phi = hi.vy.atan2(hi.vx);
            for hj in humans.iter().filter(|hj| *hj != hi) {
                let (dx, dy) = (hj.px - hi.px, hj.py - hi.py);
                let rho = dy.atan2(dx) - phi;
                let d = norm(dx, dy);
                let (x, y) = (rho.cos() * d, rho.sin() * d);
                let xi = (x / self.cell_size + half).floor();
                let yi = (y / self.cell_size + half).floor();
                let inside = |i: f64| i >= 0.0 && i < self.cell_num as f64;
                if !(inside(xi) && inside(yi)) {
                    continue;
                }
                let k = self.cell_num * yi as usize + xi as usize;
                let psi = hj.vy.atan2(hj.vx) - phi;
                let s = norm(hj.vx, hj.vy);
                counts[k] += 1;
                sums[k][0] += 1.0;
                sums[k][1] += psi.cos() * s;
                sums[k][2] += psi.sin() * s;
            }
            for k in 0..cells {
                let mean = |v: f64| {
                    if counts[k] == 0 {
                        0.0
                    } else {
                        v / counts[k] as f64
                    }
                };
                match self.channels {
                    1 => out.push(mean(sums[k][0])),
                    2 => out.extend([mean(sums[k][1]), mean(sums[k][2])]),
                    _ => out.extend([mean(sums[k][0]), mean(sums[k][1]), mean(sums[k][2])]),
                }
            }
        }
    }

    /// Rows of (robot, humans) with the maps `maps` (one per human, or per placeholder).
    fn encode_with(
        &self,
        robot: &FullState,
        goal: (f64, f64),
        humans: &[ObservableState],
        maps: &[f64],
        out: &mut Vec<f32>,
    ) -> usize {
        let mut rows = Vec::new();
        let n = Rotate {
            kinematics: self.kinematics,
        }
        .encode(robot, goal, humans, &mut rows);
        let m = self.map_len();
        for i in 0..n {
            out.extend_from_slice(&rows[i * ROW..(i + 1) * ROW]);
            match maps.get(i * m..(i + 1) * m) {
                Some(map) => out.extend(map.iter().map(|&v| v as f32)),
                None => out.extend(std::iter::repeat_n(0.0f32, m)),
            }
        }
        n
    }
}

impl Encoder for OccupancyMaps {
    fn row_dim(&self) -> usize {
        ROW + self.map_len()
    }

    fn encode(
        &self,
        robot: &FullState,
        goal: (f64, f64),
        humans: &[ObservableState],
        out: &mut Vec<f32>,
    ) -> usize {
        let mut maps = Vec::new();
        self.maps(humans, &mut maps);
        self.encode_with(robot, goal, humans, &maps, out)
    }

    fn encode_candidates(
        &self,
        _now: &Observation,
        robots: &[FullState],
        humans: &[ObservableState],
        out: &mut Vec<f32>,
    ) -> usize {
        let n = humans.len() / robots.len().max(1);
        let mut maps = Vec::new();
        self.maps(&humans[..n.min(humans.len())], &mut maps);
        each_candidate(robots, humans, |r, hk| {
            self.encode_with(r, (r.gx, r.gy), hk, &maps, out)
        })
    }
}
