//! What a world holds beyond CrowdNav's circle (WORLDS.md §3, §5): where the robot and the
//! humans start and go (`[env.spawn]`), the static obstacles and walls (`[env.obstacles]`)
//! and how the crowd changes during an episode (`[env.goals]`).
//!
//! Every table defaults to CrowdNav's world (the circle or square placement named by
//! `env.scenario`, no obstacles, goals that never change) and is then not written, so
//! resolved configs of today's worlds keep their bytes. A scenario file
//! ([`crate::scenarios`]) fills them:
//!
//! ```toml
//! [env.spawn]
//! humans = { rule = "circle", radius = 4.0, noise = 4.0, gap = 0.25, robot_clearance = 3.0 }
//! robot = { rule = "random", half_width = 4.0, min_dist = 5.0, max_dist = 6.0, random_heading = true }
//! [env.obstacles]
//! walls = [-6.0, -6.0, 6.0, 6.0]       # a clockwise rectangle bounding the arena
//! polygons = [[[0, 0], [1, 0], [1, 1]]] # counter-clockwise solid; 2 vertices a segment
//! random_boxes = { count = [8, 12] }    # HEIGHT's boxes, drawn per episode
//! [env.goals]
//! random_every = 5.0                    # s; each human, with probability random_p
//! random_p = 0.25
//! at_goal = "new_goal"                  # or "replace", "stay" (the default)
//! ```
//!
//! Randomness beyond CrowdNav's placement (these spawns, boxes, counts, visibility, goal
//! changes) comes from ChaCha8 streams seeded by `mix(episode seed, stream)`, never from the
//! scenario's MT19937, so circle and square crossing stay CrowdNav's bit for bit.

use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::sensing::Obstacle;

/// An axis-aligned rectangle `[x_min, y_min, x_max, y_max]` (m, world frame).
pub type Rect = [f64; 4];

/// `[env.spawn]`: where the robot and the humans start and go.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SpawnConfig {
    pub humans: HumanSpawn,
    pub robot: RobotSpawn,
}

impl SpawnConfig {
    pub fn is_default(&self) -> bool {
        *self == SpawnConfig::default()
    }

    /// Whether both rules are CrowdNav's (placed by `env.scenario` with numpy's MT19937).
    pub fn is_crowdnav(&self) -> bool {
        self.humans == HumanSpawn::Crowdnav && self.robot == RobotSpawn::Crowdnav
    }
}

/// How each human's start and goal are drawn.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "rule", rename_all = "snake_case", deny_unknown_fields)]
pub enum HumanSpawn {
    /// CrowdNav's circle or square crossing, by `env.scenario` (SPEC §2), exact.
    #[default]
    Crowdnav,
    /// On a circle of `radius` (m) about the origin with per-axis noise, goal at the
    /// antipode `−p` (DS-RNN, CrowdNav++, HEIGHT): noise `(U − 0.5)·noise` per axis, or
    /// `U·noise` with `positive_noise` (CrowdNav++'s quirk). Redrawn while within
    /// `r + r' + gap` of an agent's position or goal, within `robot_clearance` (m, centre
    /// distance) of the robot's start, or inside an obstacle inflated by `r + 0.25`.
    Circle {
        radius: f64,
        #[serde(default = "one")]
        noise: f64,
        #[serde(default)]
        positive_noise: bool,
        #[serde(default = "quarter")]
        gap: f64,
        #[serde(default)]
        robot_clearance: f64,
    },
    /// Start uniform in one of `starts`, goal uniform in the matching rectangle of `goals`
    /// (pair k drawn uniformly): corridors, doorways, rooms. Redrawn as for `circle`.
    Regions {
        starts: Vec<Rect>,
        goals: Vec<Rect>,
        #[serde(default = "quarter")]
        gap: f64,
        #[serde(default)]
        robot_clearance: f64,
    },
}

/// How the robot's start, goal and heading are drawn.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "rule", rename_all = "snake_case", deny_unknown_fields)]
pub enum RobotSpawn {
    /// CrowdNav's: start `(0, −R)`, goal `(0, R)`, heading π/2 (`R` = `env.circle_radius`).
    #[default]
    Crowdnav,
    /// Start and goal uniform in `[−half_width, half_width]²`, redrawn until they are
    /// `min_dist`–`max_dist` m apart and clear of the obstacles (inflated by r + 0.25);
    /// heading toward the goal, or uniform with `random_heading`. With `min_crossings`, the
    /// start–goal segment must also cross at least that many obstacles, a rule dropped
    /// after 100 tries (HEIGHT's quirk).
    Random {
        half_width: f64,
        min_dist: f64,
        /// m; not written while infinite (the default), which JSON cannot hold.
        #[serde(default = "infinite", skip_serializing_if = "is_infinite")]
        max_dist: f64,
        #[serde(default)]
        random_heading: bool,
        #[serde(default)]
        min_crossings: u32,
    },
    /// A fixed start, goal and heading (rad; toward the goal when absent).
    Fixed {
        start: [f64; 2],
        goal: [f64; 2],
        #[serde(default)]
        theta: Option<f64>,
    },
}

fn one() -> f64 {
    1.0
}
fn quarter() -> f64 {
    0.25
}
fn infinite() -> f64 {
    f64::INFINITY
}
fn is_infinite(x: &f64) -> bool {
    *x == f64::INFINITY
}

/// `[env.obstacles]`: the world's static obstacles and walls.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObstacleConfig {
    /// Walls bounding the arena: the rectangle's edges, as a clockwise polygon (RVO2's
    /// "bounds an area"). Robot collisions with them count as wall collisions.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub walls: Option<Rect>,
    /// Vertex lists (m): 2 vertices a segment, more a simple polygon, counter-clockwise for
    /// a solid obstacle, clockwise for walls bounding an area.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub polygons: Vec<Vec<[f64; 2]>>,
    /// Axis-aligned solid boxes `[x_min, y_min, x_max, y_max]`.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub boxes: Vec<Rect>,
    /// HEIGHT's random boxes, drawn anew every episode.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub random_boxes: Option<RandomBoxes>,
}

/// HEIGHT's random obstacle world (WORLDS.md §3): `count` boxes (uniform over the closed
/// range), sides `N(side_mean, side_std)` clipped to `[side_min, side_max]`, lower-left
/// corner `U(corner_min, corner_max)²`, each at least `gap` m from the others (the gap
/// shrinks by 0.1 after every 100 failed tries).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RandomBoxes {
    pub count: [u32; 2],
    pub side_mean: f64,
    pub side_std: f64,
    pub side_min: f64,
    pub side_max: f64,
    pub corner_min: f64,
    pub corner_max: f64,
    pub gap: f64,
}

impl Default for RandomBoxes {
    fn default() -> RandomBoxes {
        RandomBoxes {
            count: [8, 12],
            side_mean: 1.0,
            side_std: 0.6,
            side_min: 0.1,
            side_max: 5.0,
            corner_min: -5.5,
            corner_max: 3.5,
            gap: 1.0,
        }
    }
}

impl ObstacleConfig {
    pub fn is_default(&self) -> bool {
        *self == ObstacleConfig::default()
    }

    /// Whether the world has obstacles of any kind.
    pub fn any(&self) -> bool {
        !self.is_default()
    }

    /// The fixed obstacles (walls, polygons, boxes), validated; `Err` names the field.
    pub fn fixed(&self) -> Result<Vec<Obstacle>, SimError> {
        let mut out = Vec::new();
        if let Some(w) = self.walls {
            check_rect("env.obstacles.walls", w)?;
            let [x0, y0, x1, y1] = w;
            let cw = [[x0, y0], [x0, y1], [x1, y1], [x1, y0]];
            out.push(Obstacle::polygon("env.obstacles.walls", &cw)?);
        }
        for (k, p) in self.polygons.iter().enumerate() {
            out.push(Obstacle::from_vertices(
                &format!("env.obstacles.polygons[{k}]"),
                p,
            )?);
        }
        for (k, &b) in self.boxes.iter().enumerate() {
            let field = format!("env.obstacles.boxes[{k}]");
            check_rect(&field, b)?;
            out.push(Obstacle::aabb(&field, [b[0], b[1]], [b[2], b[3]])?);
        }
        Ok(out)
    }

    /// Checks every field (the fixed obstacles and the random boxes' numbers).
    pub fn validate(&self) -> Result<(), SimError> {
        self.fixed()?;
        if let Some(r) = &self.random_boxes {
            let f = "env.obstacles.random_boxes";
            if r.count[0] > r.count[1] || r.count[1] > 100 {
                return Err(SimError::invalid(
                    &format!("{f}.count"),
                    format!("{:?}", r.count),
                    "[min, max] with min ≤ max ≤ 100",
                ));
            }
            let sides = r.side_min > 0.0 && r.side_min <= r.side_max && r.side_std >= 0.0;
            let all = [
                r.side_mean,
                r.side_std,
                r.side_min,
                r.side_max,
                r.corner_min,
                r.corner_max,
                r.gap,
            ];
            if !(sides && all.iter().all(|v| v.is_finite()) && r.corner_min < r.corner_max) {
                return Err(SimError::invalid(
                    f,
                    format!("{r:?}"),
                    "finite numbers with 0 < side_min ≤ side_max, side_std ≥ 0 and \
                     corner_min < corner_max",
                ));
            }
        }
        Ok(())
    }
}

fn check_rect(field: &str, r: Rect) -> Result<(), SimError> {
    if r.iter().all(|v| v.is_finite()) && r[0] < r[2] && r[1] < r[3] {
        Ok(())
    } else {
        Err(SimError::invalid(
            field,
            format!("{r:?}"),
            "[x_min, y_min, x_max, y_max], finite, with x_min < x_max and y_min < y_max",
        ))
    }
}

/// What a human that reaches its goal does.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AtGoal {
    /// Stays there (CrowdNav).
    #[default]
    Stay,
    /// Gets a new goal by the spawn rule (DS-RNN's end-goal changing).
    NewGoal,
    /// Is replaced by a freshly spawned human (CrowdNav++).
    Replace,
}

/// `[env.goals]`: how humans' goals change during an episode (WORLDS.md §5).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GoalChange {
    /// Every this many seconds (s) each moving human gets a new goal with probability
    /// `random_p` (DS-RNN 5 s / 0.25, CrowdNav++ 5 s / 0.5). Absent: never.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub random_every: Option<f64>,
    pub random_p: f64,
    /// The successors' quirk: they test `t % every == 0` in floats, which with dt = 0.1
    /// never holds. `true` reproduces that exact test; `false` (default) fires at every
    /// step that crosses a multiple of `random_every`.
    pub exact_time_quirk: bool,
    /// What a human within its radius of its goal does.
    pub at_goal: AtGoal,
    /// HEIGHT: every 10 steps a human whose mean speed over its last ≤ 20 steps is below
    /// 0.1 m/s gets a new goal.
    pub unstick: bool,
}

impl GoalChange {
    pub fn is_default(&self) -> bool {
        *self == GoalChange::default()
    }

    pub fn validate(&self) -> Result<(), SimError> {
        if let Some(e) = self.random_every
            && !(e.is_finite() && e > 0.0)
        {
            return Err(SimError::invalid(
                "env.goals.random_every",
                e,
                "a finite number of seconds > 0",
            ));
        }
        if !(0.0..=1.0).contains(&self.random_p) {
            return Err(SimError::invalid(
                "env.goals.random_p",
                self.random_p,
                "a probability in [0, 1]",
            ));
        }
        Ok(())
    }
}
