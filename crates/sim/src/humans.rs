//! How humans move: the seam of the world's human motion models (WORLDS.md §2).
//!
//! A world's `[env] human_model` names one [`HumanModel`] for every human, or a mixture: a
//! table of probabilities from which each human draws its model at every reset
//! ([`HumanModels`]):
//!
//! ```toml
//! [env]
//! human_model = "social_force"                        # every human (or "extended_sfm")
//! # human_model = { orca = 0.5, social_force = 0.5 }  # each human draws, per episode
//! ```
//!
//! Left out it is ORCA (every committed run and reference test), and a resolved config
//! holding ORCA does not write the field, so run folders keep their bytes.
//!
//! **The contract** every model keeps: a human's action is a function of the state at t
//! (its own full state, what it observes of the others — the robot only when visible — and
//! Δt) and of the model it was given at reset, nothing else: no memory between steps, no
//! randomness while stepping. `CrowdEnv::peek` (the lookahead's `TrueStep` world model)
//! predicts the humans by computing their actions from the state at t and then restores
//! the world; a model with state of its own would make a peek differ from the step that
//! follows it, and with an invisible robot the peek even reuses the actions it computed
//! for the step after it.
//!
//! A mixture's draws come from a stream of their own, seeded by the episode's seed
//! ([`MODEL_STREAM`]), never from the scenario's MT19937: the humans are placed exactly as
//! with one model, and circle and square crossing stay CrowdNav's bit for bit.
//!
//! To add a model: a variant of [`HumanModel`] (its `snake_case` name is its config name),
//! a function of the contract's inputs in a module of its own (as
//! [`crate::social_force::social_force_velocity`]), and its arm in
//! `CrowdEnv::compute_human_actions`.

use std::collections::BTreeMap;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::extended_sfm;
use crate::policy::mix;
use crate::state::FullState;

/// One human motion model.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum HumanModel {
    /// CrowdNav's ORCA, RVO2-exact ([`crate::crowd_orca`]).
    #[default]
    Orca,
    /// The CrowdNav family's social force ([`crate::social_force`]).
    SocialForce,
    /// PySocialForce's extended social force model ([`crate::extended_sfm`]), as a world
    /// uses it: see [`extended_sfm_agents`].
    ExtendedSfm,
    /// Never moves: a world's static humans (`env.static_humans`), given by the world,
    /// not by `env.human_model`.
    Static,
}

impl HumanModel {
    /// Every model, in the order of a mixture's draws.
    pub const ALL: [HumanModel; 3] = [
        HumanModel::Orca,
        HumanModel::SocialForce,
        HumanModel::ExtendedSfm,
    ];

    /// Its config name.
    pub fn name(self) -> &'static str {
        match self {
            HumanModel::Orca => "orca",
            HumanModel::SocialForce => "social_force",
            HumanModel::ExtendedSfm => "extended_sfm",
            HumanModel::Static => "static",
        }
    }
}

impl std::fmt::Display for HumanModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for HumanModel {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        HumanModel::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                format!("unknown human model '{s}' (allowed: orca, social_force, extended_sfm)")
            })
    }
}

/// `[env] human_model`: one model for every human, or a mixture (model → probability).
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum HumanModels {
    /// Every human moves by this model.
    One(HumanModel),
    /// Each human draws its model per episode with these probabilities (≥ 0, summing to 1).
    Mix(BTreeMap<HumanModel, f64>),
}

impl Default for HumanModels {
    fn default() -> Self {
        HumanModels::One(HumanModel::Orca)
    }
}

/// Extended-SFM humans' maximum speed: this × v_pref (PySocialForce's multiplier of the
/// initial speed, which is 0 for humans that start at rest).
pub const EXTENDED_SFM_MAX_SPEED: f64 = 1.3;

/// τ of every extended-SFM human (s): PySocialForce's default (carried, unused by its
/// forces).
pub const EXTENDED_SFM_TAU: f64 = 0.5;

/// The crowd as the extended social force sees it, into `out`: every human, then the robot
/// when it is visible (the extended social force sums over every agent given).
///
/// PySocialForce gives each pedestrian 1.3 × its speed at construction as maximum speed;
/// the world's humans start at rest, so they would never move: here the maximum is
/// 1.3·v_pref, fixed for the episode. τ = 0.5 s, no groups and no obstacles (the world
/// has none), and the world's Δt (0.25 s by default), not PySocialForce's effective 0.4 s.
/// The extended social force needs Δt < 2·τ_relax = 1 s ([`crate::EnvConfig::validate`]).
pub fn extended_sfm_agents(
    humans: &[FullState],
    robot: Option<&FullState>,
    out: &mut Vec<extended_sfm::Agent>,
) {
    out.clear();
    out.extend(humans.iter().chain(robot).map(|a| extended_sfm::Agent {
        pos: [a.px, a.py],
        vel: [a.vx, a.vy],
        goal: [a.gx, a.gy],
        tau: EXTENDED_SFM_TAU,
        max_speed: EXTENDED_SFM_MAX_SPEED * a.v_pref,
    }));
}

/// The command line's spelling (`herd simulate --human-model …`): a model name
/// (`social_force`, or `social-force`) or a mixture, `orca=0.5,social_force=0.5`.
impl std::str::FromStr for HumanModels {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let name = |n: &str| n.trim().replace('-', "_").parse::<HumanModel>();
        if !s.contains('=') {
            return name(s).map(HumanModels::One);
        }
        let mut p = BTreeMap::new();
        for part in s.split(',') {
            let (n, w) = part.split_once('=').ok_or_else(|| {
                format!("'{part}': expected MODEL=PROBABILITY, e.g. orca=0.5,social_force=0.5")
            })?;
            let w: f64 = w
                .trim()
                .parse()
                .map_err(|_| format!("'{part}': the probability is not a number"))?;
            if p.insert(name(n)?, w).is_some() {
                return Err(format!("human model '{}' given twice", n.trim()));
            }
        }
        Ok(HumanModels::Mix(p))
    }
}

/// What `[env] human_model` takes.
const EXPECTING: &str = "a human model (orca, social_force, extended_sfm) or a table of \
                         probabilities, e.g. { orca = 0.5, social_force = 0.5 }";

impl<'de> Deserialize<'de> for HumanModels {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(HumanModelsVisitor)
    }
}

/// Reads a name or a table, naming an unknown model (serde's untagged enums would not).
struct HumanModelsVisitor;

impl<'de> serde::de::Visitor<'de> for HumanModelsVisitor {
    type Value = HumanModels;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str(EXPECTING)
    }

    fn visit_str<E: serde::de::Error>(self, s: &str) -> Result<HumanModels, E> {
        s.parse().map(HumanModels::One).map_err(E::custom)
    }

    fn visit_map<M: serde::de::MapAccess<'de>>(self, mut map: M) -> Result<HumanModels, M::Error> {
        let mut p = BTreeMap::new();
        while let Some((name, w)) = map.next_entry::<String, f64>()? {
            let m: HumanModel = name.parse().map_err(serde::de::Error::custom)?;
            if p.insert(m, w).is_some() {
                return Err(serde::de::Error::custom(format!(
                    "human model '{name}' given twice"
                )));
            }
        }
        Ok(HumanModels::Mix(p))
    }
}

/// Salt of the stream a mixture draws from (`mix(episode seed, MODEL_STREAM)` seeds a
/// ChaCha8; one uniform number per human, in human order).
pub const MODEL_STREAM: u64 = 0x6875_6d61_6e5f_6d6f;

/// How far a mixture's probabilities may sum from 1.
const SUM_TOLERANCE: f64 = 1e-9;

impl HumanModels {
    /// ORCA for everyone, the default (not written into a resolved config).
    pub fn is_default(&self) -> bool {
        *self == HumanModels::default()
    }

    /// Every model that can occur (probability > 0 in a mixture), with its probability.
    pub fn weights(&self) -> Vec<(HumanModel, f64)> {
        match self {
            HumanModels::One(m) => vec![(*m, 1.0)],
            HumanModels::Mix(p) => p
                .iter()
                .filter(|&(_, &w)| w > 0.0)
                .map(|(&m, &w)| (m, w))
                .collect(),
        }
    }

    /// Checks a mixture's probabilities, and that every model in it is in the world.
    pub fn validate(&self) -> Result<(), SimError> {
        if let HumanModels::Mix(p) = self {
            if p.is_empty() {
                return Err(SimError::invalid(
                    "env.human_model",
                    "{}",
                    "a model name or a table of at least one model's probability, e.g. \
                     { orca = 0.5, social_force = 0.5 }",
                ));
            }
            for (m, &w) in p {
                if !(w.is_finite() && w >= 0.0) {
                    return Err(SimError::invalid(
                        &format!("env.human_model.{m}"),
                        w,
                        "a probability: a finite number ≥ 0",
                    ));
                }
            }
            let sum: f64 = p.values().sum();
            if (sum - 1.0).abs() > SUM_TOLERANCE {
                return Err(SimError::invalid(
                    "env.human_model",
                    format!("probabilities summing to {sum}"),
                    "probabilities summing to 1 (each human draws its model from them)",
                ));
            }
        }
        Ok(())
    }

    /// The model of each of `humans` humans in the episode of scenario seed `seed` (a
    /// mixture draws them; one model draws nothing).
    pub fn assign(&self, seed: u64, humans: usize, out: &mut Vec<HumanModel>) {
        out.clear();
        let HumanModels::Mix(_) = self else {
            out.resize(humans, self.uniform().unwrap_or_default());
            return;
        };
        let weights = self.weights();
        let mut rng = ChaCha8Rng::seed_from_u64(mix(seed, MODEL_STREAM));
        out.extend((0..humans).map(|_| {
            let u: f64 = rng.random();
            let mut cumulative = 0.0;
            for &(m, w) in &weights {
                cumulative += w;
                if u < cumulative {
                    return m;
                }
            }
            // u within rounding of 1: the last model.
            weights.last().map_or(HumanModel::Orca, |&(m, _)| m)
        }));
    }

    /// The one model of every human, when there is one (not a mixture).
    pub fn uniform(&self) -> Option<HumanModel> {
        match self {
            HumanModels::One(m) => Some(*m),
            HumanModels::Mix(_) => None,
        }
    }
}
