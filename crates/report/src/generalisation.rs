//! The generalisation table: trained robots (and CrowdNav's ORCA robot) tested, 500 cases
//! each, in worlds they were not trained in — more humans, square crossing, humans of random
//! size and speed, humans who see the robot, and humans who move by another model (the
//! CrowdNav family's social force, PySocialForce's extended social force) — beside the
//! training world.
//!
//! Each world is the model's own `[env]` with one change, so a unicycle robot stays a
//! unicycle and a CADRL model keeps its lookahead; ORCA is tested in the default world's
//! variants.

use std::path::{Path, PathBuf};

use herd_sim::{
    EnvConfig, HumanModel, HumanModels, Metrics, OrcaPolicy, Phase, RobotPolicy, ScenarioKind,
    evaluate,
};
use serde::Serialize;

use crate::ReportError;

/// One test world: its name and the change from the training world.
pub struct World {
    pub name: &'static str,
    pub change: fn(&mut EnvConfig),
}

/// The training world and the six changes of the table.
pub const WORLDS: [World; 7] = [
    World {
        name: "as trained",
        change: |_| {},
    },
    World {
        name: "10 humans",
        change: |e| e.humans = 10,
    },
    World {
        name: "square crossing",
        change: |e| e.scenario = ScenarioKind::Square,
    },
    World {
        name: "randomized humans",
        change: |e| e.randomize_attributes = true,
    },
    World {
        name: "visible robot",
        change: |e| e.robot_visible = true,
    },
    World {
        name: "social-force humans",
        change: |e| e.human_model = HumanModels::One(HumanModel::SocialForce),
    },
    World {
        name: "extended-SFM humans",
        change: |e| e.human_model = HumanModels::One(HumanModel::ExtendedSfm),
    },
];

/// One robot's metrics in every world of [`WORLDS`].
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    pub robot: String,
    /// The run folder (None for ORCA).
    pub run: Option<PathBuf>,
    /// Each world's metrics; None (`null`, "—" in the table) where the robot cannot act
    /// there (a PPO network's fixed human slots in the 10-human world).
    pub worlds: Vec<(String, Option<Metrics>)>,
}

fn row(
    robot: &str,
    run: Option<&Path>,
    base: &EnvConfig,
    policy: &mut dyn RobotPolicy,
    fits: &dyn Fn(&EnvConfig) -> bool,
    episodes: u64,
) -> Result<Row, ReportError> {
    let mut worlds = Vec::new();
    for w in &WORLDS {
        let mut env = base.clone();
        (w.change)(&mut env);
        let m = match fits(&env) {
            true => Some(evaluate(&env, policy, Phase::Test, 0..episodes, &mut [])?),
            false => None,
        };
        worlds.push((w.name.to_string(), m));
    }
    Ok(Row {
        robot: robot.to_string(),
        run: run.map(Path::to_path_buf),
        worlds,
    })
}

/// ORCA's row and one row per `(label, finished run folder)`, `episodes` test cases each.
pub fn generalisation(runs: &[(String, PathBuf)], episodes: u64) -> Result<Vec<Row>, ReportError> {
    let mut rows = vec![row(
        "ORCA",
        None,
        &EnvConfig::default(),
        &mut OrcaPolicy::new(0.0),
        &|_| true,
        episodes,
    )?];
    for (label, dir) in runs {
        let (run, mut policy) = herd_learn::load_policy(dir)?;
        let slots = policy.max_humans();
        let fits = move |e: &EnvConfig| slots.is_none_or(|h| e.max_humans() <= h);
        rows.push(row(
            label,
            Some(dir),
            &run.env,
            &mut policy,
            &fits,
            episodes,
        )?);
    }
    Ok(rows)
}

/// The table: one row per robot, success / collision / time in each world.
pub fn markdown(rows: &[Row], episodes: u64) -> String {
    let mut s = String::from("| Robot |");
    for w in &WORLDS {
        s.push_str(&format!(" {} |", w.name));
    }
    s.push_str("\n|---|");
    s.push_str(&"---|".repeat(WORLDS.len()));
    s.push('\n');
    for r in rows {
        s.push_str(&format!("| {} |", r.robot));
        for (_, m) in &r.worlds {
            let Some(m) = m else {
                s.push_str(" — |");
                continue;
            };
            let time = m.nav_time.map_or("—".to_string(), |t| format!("{t:.2}"));
            s.push_str(&format!(
                " {:.3} / {:.3} / {time} |",
                m.success_rate, m.collision_rate
            ));
        }
        s.push('\n');
    }
    s.push_str(&format!(
        "\nSuccess / collision / navigation time (s) on test cases 0–{} of each world (seeds \
         1000 + k): the training world, then one change each: 10 humans; square crossing; \
         humans with random radius (0.3–0.5 m) and speed (0.5–1.5 m/s); humans who see the \
         robot; humans who move by the CrowdNav family's social force, then by \
         PySocialForce's extended social force, instead of ORCA (the robots were trained \
         among ORCA humans). ORCA is CrowdNav's ORCA robot.\n",
        episodes - 1
    ));
    if rows
        .iter()
        .any(|r| r.worlds.iter().any(|(_, m)| m.is_none()))
    {
        s.push_str(
            "\n— : a world the robot cannot act in (a PPO network observes as many humans as \
             its training world had).\n",
        );
    }
    s
}

/// Writes `generalisation.md` and `generalisation.json` into `out`.
pub fn write(out: &Path, rows: &[Row], episodes: u64) -> Result<(), ReportError> {
    std::fs::create_dir_all(out).map_err(|err| ReportError::Io {
        path: out.to_path_buf(),
        err,
    })?;
    let json = serde_json::to_string_pretty(rows).expect("serialisable");
    herd_learn::error::write_atomic(&out.join("generalisation.json"), json.as_bytes())?;
    herd_learn::error::write_atomic(
        &out.join("generalisation.md"),
        markdown(rows, episodes).as_bytes(),
    )?;
    Ok(())
}
