//! Scenarios as data: a TOML file names a world, and herd has eight built in.
//!
//! A scenario file has a `name`, a one-line `description` and an `[env]` table: any fields
//! of [`EnvConfig`], with the same names, defaults and checks as a run's `[env]` (the
//! arena's obstacles and walls `[env.obstacles]`, the spawn rules `[env.spawn]`, the crowd
//! `humans` / `min_humans` / `static_humans` / `human_model` / `robot_visible_p`, goal
//! changes `[env.goals]`, the robot `kinematics` / `robot_radius` / `robot_v_pref` and its
//! sensors `[env.sensor]`, `time_step`, `time_limit`). Unknown fields are errors naming the
//! file and the field.
//!
//! ```toml
//! name = "corridor"
//! description = "A 3 m corridor"
//! [env]
//! humans = 4
//! [env.spawn.humans]
//! rule = "regions"
//! starts = [[-6.5, -1.1, -3.5, 1.1]]
//! goals = [[4.5, -1.1, 6.5, 1.1]]
//! [env.spawn.robot]
//! rule = "fixed"
//! start = [-6.0, 0.0]
//! goal = [6.0, 0.0]
//! [env.obstacles]
//! walls = [-7.0, -1.5, 7.0, 1.5]
//! ```
//!
//! A world is a scenario with overrides on top ([`env_config`]): a run's `[env]` with
//! `scenario = "height"` (or a path to a file) starts from that scenario's table, and the
//! run's other `[env]` fields replace its fields one by one (tables merge key by key).
//! `circle` and `square` (and `circle_crossing`, `square_crossing`) are CrowdNav's own
//! placements and need no file: SPEC.md's world, bit for bit.

use std::path::Path;

use crate::config::EnvConfig;
use crate::error::SimError;

/// A built-in scenario: its name and its file's text (`crates/sim/scenarios/NAME.toml`).
const BUILTIN: [(&str, &str); 8] = [
    (
        "circle_crossing",
        include_str!("../scenarios/circle_crossing.toml"),
    ),
    (
        "square_crossing",
        include_str!("../scenarios/square_crossing.toml"),
    ),
    ("dsrnn", include_str!("../scenarios/dsrnn.toml")),
    ("crowdnav_pp", include_str!("../scenarios/crowdnav_pp.toml")),
    ("height", include_str!("../scenarios/height.toml")),
    ("hallway", include_str!("../scenarios/hallway.toml")),
    ("doorway", include_str!("../scenarios/doorway.toml")),
    ("lounge", include_str!("../scenarios/lounge.toml")),
];

/// The values of `env.scenario` that are CrowdNav's placements, not scenario files.
pub const CROWDNAV_PLACEMENTS: [&str; 4] =
    ["circle", "square", "circle_crossing", "square_crossing"];

/// A scenario read from its file.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    pub name: String,
    pub description: String,
    /// The file's `[env]` table.
    pub env: toml::Table,
    /// Where it came from: `built-in NAME` or the file's path.
    pub source: String,
}

/// Every built-in scenario, in the order `herd scenarios` lists them.
pub fn builtin() -> Vec<Scenario> {
    BUILTIN
        .iter()
        .map(|(name, text)| parse(text, &format!("built-in {name}")).expect("tested"))
        .collect()
}

/// The scenario `name_or_path`: a built-in name, or a path to a TOML file (anything with a
/// `/` or ending in `.toml`). Errors name the file and the field.
pub fn load(name_or_path: &str) -> Result<Scenario, SimError> {
    if let Some((name, text)) = BUILTIN.iter().find(|(n, _)| *n == name_or_path) {
        return parse(text, &format!("built-in {name}"));
    }
    if name_or_path.contains('/') || name_or_path.ends_with(".toml") {
        let path = Path::new(name_or_path);
        let text = std::fs::read_to_string(path).map_err(|err| SimError::Io {
            path: path.to_path_buf(),
            err,
        })?;
        return parse(&text, name_or_path);
    }
    let names: Vec<&str> = BUILTIN.iter().map(|(n, _)| *n).collect();
    Err(SimError::invalid(
        "scenario",
        name_or_path,
        &format!(
            "a built-in scenario ({}, or circle / square) or a path to a .toml scenario file",
            names.join(", ")
        ),
    ))
}

fn file_error(source: &str, message: String) -> SimError {
    SimError::File {
        path: source.into(),
        message,
    }
}

/// Parses a scenario file's text (`source` names it in errors) and checks its world.
pub fn parse(text: &str, source: &str) -> Result<Scenario, SimError> {
    let mut table: toml::Table = toml::from_str(text)
        .map_err(|e| file_error(source, format!("not valid TOML: {}", e.message())))?;
    let mut take = |key: &str| match table.remove(key) {
        Some(toml::Value::String(s)) => Ok(s),
        Some(other) => Err(file_error(
            source,
            format!("field `{key}`: a string, not {}", other.type_str()),
        )),
        None => Err(file_error(
            source,
            format!("field `{key}` is missing: every scenario has a name and a description"),
        )),
    };
    let name = take("name")?;
    let description = take("description")?;
    let env = match table.remove("env") {
        Some(toml::Value::Table(t)) => t,
        None => toml::Table::new(),
        Some(_) => return Err(file_error(source, "field `env`: a table".into())),
    };
    if let Some(key) = table.keys().next() {
        return Err(file_error(
            source,
            format!("unknown field `{key}`: a scenario has name, description and [env]"),
        ));
    }
    let scenario = Scenario {
        name,
        description,
        env,
        source: source.to_string(),
    };
    scenario.world(&toml::Table::new())?;
    Ok(scenario)
}

impl Scenario {
    /// This scenario's world with `overrides` (an `[env]` table without `scenario`) on
    /// top, deserialised and validated; errors name the scenario's source.
    pub fn world(&self, overrides: &toml::Table) -> Result<EnvConfig, SimError> {
        let mut table = self.env.clone();
        merge(&mut table, overrides);
        table.insert("name".into(), toml::Value::String(self.name.clone()));
        let cfg = deserialize(table).map_err(|m| file_error(&self.source, m))?;
        cfg.validate()
            .map_err(|e| e.in_file(Path::new(&self.source)))?;
        Ok(cfg)
    }
}

/// An `[env]` table as an [`EnvConfig`]; `Err` names the field.
pub fn deserialize(table: toml::Table) -> Result<EnvConfig, String> {
    serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
        let path = e.path().to_string();
        format!("field `env.{path}`: {}", e.into_inner().message())
    })
}

/// `over` into `base`, key by key; tables merge, everything else replaces.
pub fn merge(base: &mut toml::Table, over: &toml::Table) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

/// Resolves a run's `[env]` table in place: when its `scenario` names a scenario file (a
/// built-in beyond CrowdNav's placements, or a path), the table becomes that scenario's,
/// with the run's other fields on top, `name` set to the scenario's name and `scenario`
/// left out. Tables naming CrowdNav's placements, or none, are left as they are.
pub fn resolve_env_table(env: &mut toml::Table) -> Result<(), SimError> {
    let Some(toml::Value::String(s)) = env.get("scenario") else {
        return Ok(());
    };
    if CROWDNAV_PLACEMENTS.contains(&s.as_str()) {
        return Ok(());
    }
    let scenario = load(s)?;
    let mut overrides = env.clone();
    overrides.remove("scenario");
    let mut table = scenario.env.clone();
    merge(&mut table, &overrides);
    table.insert("name".into(), toml::Value::String(scenario.name.clone()));
    *env = table;
    Ok(())
}

/// The world `name_or_path` with `overrides` on top (see [`Scenario::world`]).
pub fn env_config(name_or_path: &str, overrides: &toml::Table) -> Result<EnvConfig, SimError> {
    load(name_or_path)?.world(overrides)
}
