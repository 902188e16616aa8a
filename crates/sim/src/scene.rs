//! RVO2 scene files for `herd orca`: the schema of the reference `vectors.json`.
//!
//! `{"cases": [{"name", "time_step", "agents": [{"position", "velocity", "pref_velocity",
//! "radius", "max_speed", "neighbor_dist", "max_neighbors", "time_horizon",
//! "time_horizon_obst"}], "obstacles": [[[x, y], …]], "steps", "pref_rule"}],
//! "linear_programs": [...]}`. `pref_rule` is `fixed` (preferred velocities stay as given) or
//! `toward_antipode_clipped` (before every step, `g − p` clipped to norm ≤ 1 in f64 from the
//! f32 position, with `g = −initial position`, rounded to f32). `expected` and `description`
//! are ignored; any other unknown field is an error, as is a NaN, ∞, negative radius or
//! non-positive time step.

use std::collections::BTreeMap;
use std::path::Path;

use herd_orca::{AgentParams, Line, Simulator, Vector2, linear_program2, linear_program3};
use serde::{Deserialize, Serialize};

use crate::error::SimError;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    #[serde(default)]
    pub cases: Vec<SceneCase>,
    #[serde(default)]
    pub linear_programs: Vec<LinearProgramCase>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum PrefRule {
    #[default]
    Fixed,
    TowardAntipodeClipped,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneCase {
    pub name: String,
    #[serde(default)]
    pub description: Option<String>,
    pub time_step: f64,
    pub agents: Vec<SceneAgent>,
    #[serde(default)]
    pub obstacles: Vec<Vec<[f64; 2]>>,
    pub steps: u32,
    #[serde(default)]
    pub pref_rule: PrefRule,
    #[serde(default)]
    pub expected: Option<serde_json::Value>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneAgent {
    pub position: [f64; 2],
    pub velocity: [f64; 2],
    pub pref_velocity: [f64; 2],
    pub radius: f64,
    pub max_speed: f64,
    pub neighbor_dist: f64,
    pub max_neighbors: u32,
    pub time_horizon: f64,
    pub time_horizon_obst: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneLine {
    pub point: [f64; 2],
    pub direction: [f64; 2],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinearProgramCase {
    pub name: String,
    #[serde(default)]
    pub description: Option<String>,
    pub radius: f64,
    pub opt_velocity: [f64; 2],
    pub direction_opt: bool,
    #[serde(default)]
    pub num_obstacle_lines: u32,
    pub lines: Vec<SceneLine>,
    #[serde(default)]
    pub expected: Option<serde_json::Value>,
}

/// One agent after one step: what `herd orca` prints.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct AgentOut {
    pub velocity: [f64; 2],
    pub position: [f64; 2],
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct CaseOut {
    pub name: String,
    /// Step number (from 1) → every agent, in input order.
    pub steps: BTreeMap<u32, Vec<AgentOut>>,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct LinearProgramOut {
    pub name: String,
    pub lp2_ret: usize,
    pub lp2: [f64; 2],
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lp3: Option<[f64; 2]>,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SceneOut {
    pub cases: Vec<CaseOut>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub linear_programs: Vec<LinearProgramOut>,
}

/// Largest number of steps a scene may ask for (a guard against typos such as 1e9).
pub const MAX_STEPS: u32 = 1_000_000;

impl SceneFile {
    /// Reads and validates a scene file. Errors name the file and the field
    /// (e.g. `cases[0].agents[1].radius`) and say what is allowed.
    pub fn load(path: &Path) -> Result<SceneFile, SimError> {
        let text = std::fs::read_to_string(path).map_err(|err| SimError::Io {
            path: path.to_path_buf(),
            err,
        })?;
        Self::parse(&text).map_err(|e| e.in_file(path))
    }

    /// Parses and validates scene JSON.
    pub fn parse(text: &str) -> Result<SceneFile, SimError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let file: SceneFile = serde_path_to_error::deserialize(de).map_err(|e| {
            let field = e.path().to_string();
            let inner = e.into_inner();
            let hint = if inner.to_string().contains("expected value") {
                " (NaN and Infinity are not numbers in JSON; every value must be finite)"
            } else {
                ""
            };
            SimError::File {
                path: Default::default(),
                message: format!("field `{field}`: {inner}{hint}"),
            }
        })?;
        file.validate()?;
        Ok(file)
    }

    fn validate(&self) -> Result<(), SimError> {
        for (c, case) in self.cases.iter().enumerate() {
            let at = |f: &str| format!("cases[{c}].{f}");
            positive(&at("time_step"), case.time_step)?;
            if case.steps == 0 || case.steps > MAX_STEPS {
                return Err(SimError::invalid(
                    &at("steps"),
                    case.steps,
                    &format!("an integer from 1 to {MAX_STEPS}"),
                ));
            }
            for (a, ag) in case.agents.iter().enumerate() {
                let at = |f: &str| format!("cases[{c}].agents[{a}].{f}");
                finite2(&at("position"), ag.position)?;
                finite2(&at("velocity"), ag.velocity)?;
                finite2(&at("pref_velocity"), ag.pref_velocity)?;
                non_negative(&at("radius"), ag.radius)?;
                non_negative(&at("max_speed"), ag.max_speed)?;
                non_negative(&at("neighbor_dist"), ag.neighbor_dist)?;
                positive(&at("time_horizon"), ag.time_horizon)?;
                positive(&at("time_horizon_obst"), ag.time_horizon_obst)?;
            }
            for (o, poly) in case.obstacles.iter().enumerate() {
                if poly.len() < 2 {
                    return Err(SimError::invalid(
                        &at(&format!("obstacles[{o}]")),
                        format!("{} vertices", poly.len()),
                        "a list of at least 2 vertices",
                    ));
                }
                for (k, v) in poly.iter().enumerate() {
                    finite2(&at(&format!("obstacles[{o}][{k}]")), *v)?;
                }
                for k in 0..poly.len() {
                    let next = poly[(k + 1) % poly.len()];
                    if poly.len() > 2 || k == 0 {
                        let d = (next[0] - poly[k][0]).abs() + (next[1] - poly[k][1]).abs();
                        if d == 0.0 {
                            return Err(SimError::invalid(
                                &at(&format!("obstacles[{o}][{k}]")),
                                format!("{:?}", poly[k]),
                                "distinct from the next vertex (a zero-length edge has no direction)",
                            ));
                        }
                    }
                }
            }
        }
        for (l, lp) in self.linear_programs.iter().enumerate() {
            let at = |f: &str| format!("linear_programs[{l}].{f}");
            non_negative(&at("radius"), lp.radius)?;
            finite2(&at("opt_velocity"), lp.opt_velocity)?;
            if lp.num_obstacle_lines as usize > lp.lines.len() {
                return Err(SimError::invalid(
                    &at("num_obstacle_lines"),
                    lp.num_obstacle_lines,
                    "at most the number of lines",
                ));
            }
            for (k, line) in lp.lines.iter().enumerate() {
                finite2(&at(&format!("lines[{k}].point")), line.point)?;
                finite2(&at(&format!("lines[{k}].direction")), line.direction)?;
            }
        }
        Ok(())
    }

    /// Runs every case and linear program.
    pub fn run(&self) -> SceneOut {
        SceneOut {
            cases: self.cases.iter().map(run_case).collect(),
            linear_programs: self.linear_programs.iter().map(run_lp).collect(),
        }
    }
}

fn positive(field: &str, v: f64) -> Result<(), SimError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(SimError::invalid(field, v, "a finite number > 0"))
    }
}

fn non_negative(field: &str, v: f64) -> Result<(), SimError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(SimError::invalid(field, v, "a finite number ≥ 0"))
    }
}

fn finite2(field: &str, v: [f64; 2]) -> Result<(), SimError> {
    if v[0].is_finite() && v[1].is_finite() {
        Ok(())
    } else {
        Err(SimError::invalid(
            field,
            format!("[{}, {}]", v[0], v[1]),
            "two finite numbers",
        ))
    }
}

fn v2(v: [f64; 2]) -> Vector2 {
    Vector2::new(v[0] as f32, v[1] as f32)
}

fn out2(v: Vector2) -> [f64; 2] {
    [v.x as f64, v.y as f64]
}

fn run_case(case: &SceneCase) -> CaseOut {
    let mut sim = Simulator::new(case.time_step as f32);
    for a in &case.agents {
        sim.add_agent(
            v2(a.position),
            v2(a.velocity),
            v2(a.pref_velocity),
            AgentParams {
                radius: a.radius as f32,
                max_speed: a.max_speed as f32,
                neighbor_dist: a.neighbor_dist as f32,
                max_neighbors: a.max_neighbors as usize,
                time_horizon: a.time_horizon as f32,
                time_horizon_obst: a.time_horizon_obst as f32,
            },
        );
    }
    for poly in &case.obstacles {
        let verts: Vec<Vector2> = poly.iter().map(|&v| v2(v)).collect();
        sim.add_obstacle(&verts);
    }
    let mut steps = BTreeMap::new();
    for step in 1..=case.steps {
        if case.pref_rule == PrefRule::TowardAntipodeClipped {
            for (i, a) in case.agents.iter().enumerate() {
                let p = sim.agents()[i].position;
                let dx = -a.position[0] - p.x as f64;
                let dy = -a.position[1] - p.y as f64;
                let speed = (dx * dx + dy * dy).sqrt();
                let (dx, dy) = if speed > 1.0 {
                    (dx / speed, dy / speed)
                } else {
                    (dx, dy)
                };
                sim.agent_mut(i).pref_velocity = Vector2::new(dx as f32, dy as f32);
            }
        }
        sim.do_step();
        steps.insert(
            step,
            sim.agents()
                .iter()
                .map(|a| AgentOut {
                    velocity: out2(a.velocity),
                    position: out2(a.position),
                })
                .collect(),
        );
    }
    CaseOut {
        name: case.name.clone(),
        steps,
    }
}

fn run_lp(lp: &LinearProgramCase) -> LinearProgramOut {
    let lines: Vec<Line> = lp
        .lines
        .iter()
        .map(|l| Line {
            point: v2(l.point),
            direction: v2(l.direction),
        })
        .collect();
    let mut result = Vector2::ZERO;
    let radius = lp.radius as f32;
    let ret = linear_program2(
        &lines,
        radius,
        v2(lp.opt_velocity),
        lp.direction_opt,
        &mut result,
    );
    let lp2 = out2(result);
    let lp3 = (ret < lines.len()).then(|| {
        let mut proj = Vec::new();
        linear_program3(
            &lines,
            lp.num_obstacle_lines as usize,
            ret,
            radius,
            &mut result,
            &mut proj,
        );
        out2(result)
    });
    LinearProgramOut {
        name: lp.name.clone(),
        lp2_ret: ret,
        lp2,
        lp3,
    }
}
