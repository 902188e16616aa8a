//! `ModelConfig`: the `[model]` table of a run, tagged by `kind`, and everything a network
//! kind decides: its value network, its encoder, and CrowdNav's quirks that come with it.
//!
//! ```toml
//! [model]
//! kind = "sarl"          # the default; a [model] table without `kind` is SARL's
//! mlp1_dims = [150, 100] # the kind's own fields, checked: unknown ones are errors
//! ```
//!
//! Adding a network kind touches its network (in `herd-nn`), its encoder
//! ([`crate::encoder`]) and its variant here; the trainer and the policy only see
//! `Box<dyn ValueNet>` and `Box<dyn Encoder>`.

use std::path::Path;

use serde::{Deserialize, Serialize};

use herd_nn::{Cadrl, CadrlConfig, LstmRl, LstmRlConfig, Sarl, SarlConfig, ValueNet};
use herd_sim::observe::{ROW, SELF_DIM};
use herd_sim::{EnvConfig, Kinematics};

use crate::config::Lookahead;
use crate::encoder::{ByDistance, Encoder, OccupancyMaps, Rotate};
use crate::error::LearnError;

/// The value network of a run and its sizes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ModelConfig {
    /// SARL (the paper's; CrowdNav's `sarl.py` with `with_global_state = true`).
    Sarl(SarlConfig),
    /// CADRL (`cadrl.py`): one (robot, human) row at a time, the minimum over humans.
    Cadrl(CadrlModel),
    /// LSTM-RL (`lstm_rl.py`, `ValueNetwork1`): an LSTM over the rows, closest human last.
    LstmRl(LstmRlConfig),
    /// OM-SARL (`sarl.py` with `with_om = true`; the SARL paper's LM-SARL): SARL on rows
    /// extended by each human's local occupancy map.
    OmSarl(OmSarlConfig),
}

/// CADRL's `[model]` fields.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CadrlModel {
    /// Hidden widths of `mlp(13, [.., .., .., 1])` (CrowdNav: 150, 100, 100).
    pub mlp_dims: [usize; 3],
    /// Train and validate with `env.humans` humans. CrowdNav's CADRL has
    /// `multiagent_training = false`: its training and validation world has 1 human, and
    /// only the test world has 5 (quirk, kept by default so results compare).
    pub multiagent_training: bool,
    /// Query the true simulator in the lookahead whatever `policy.lookahead` says
    /// (CrowdNav's `cadrl.py` always calls `env.onestep_lookahead`; quirk, on by default).
    pub always_query_env: bool,
}

impl Default for CadrlModel {
    fn default() -> Self {
        CadrlModel {
            mlp_dims: CadrlConfig::default().mlp_dims,
            multiagent_training: false,
            always_query_env: true,
        }
    }
}

impl CadrlModel {
    /// The network's sizes.
    pub fn network(&self) -> CadrlConfig {
        CadrlConfig {
            input_dim: ROW,
            mlp_dims: self.mlp_dims,
        }
    }
}

/// OM-SARL's `[model]` fields: SARL's widths (the input width follows from the map) and the
/// occupancy map's (CrowdNav's `[om]` section).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OmSarlConfig {
    pub mlp1_dims: [usize; 2],
    pub mlp2_dims: [usize; 2],
    pub attention_dims: [usize; 2],
    pub mlp3_dims: [usize; 3],
    /// Cells per side of each human's map (CrowdNav: 4).
    pub cell_num: usize,
    /// Side of a cell (m) (CrowdNav: 1).
    pub cell_size: f64,
    /// Values per cell: 1 occupancy, 2 mean relative velocity, 3 both (CrowdNav: 3).
    pub om_channel_size: usize,
}

impl Default for OmSarlConfig {
    fn default() -> Self {
        let s = SarlConfig::default();
        OmSarlConfig {
            mlp1_dims: s.mlp1_dims,
            mlp2_dims: s.mlp2_dims,
            attention_dims: s.attention_dims,
            mlp3_dims: s.mlp3_dims,
            cell_num: 4,
            cell_size: 1.0,
            om_channel_size: 3,
        }
    }
}

impl OmSarlConfig {
    /// The encoder of these maps.
    pub fn maps(&self, kinematics: Kinematics) -> OccupancyMaps {
        OccupancyMaps {
            kinematics,
            cell_num: self.cell_num,
            cell_size: self.cell_size,
            channels: self.om_channel_size,
        }
    }

    /// The network's sizes: SARL's with `13 + cell_num²·channels` inputs per row.
    pub fn network(&self) -> SarlConfig {
        SarlConfig {
            input_dim: self.maps(Kinematics::Holonomic).row_dim(),
            self_state_dim: SELF_DIM,
            mlp1_dims: self.mlp1_dims,
            mlp2_dims: self.mlp2_dims,
            attention_dims: self.attention_dims,
            mlp3_dims: self.mlp3_dims,
        }
    }
}

impl Default for ModelConfig {
    fn default() -> Self {
        ModelConfig::Sarl(SarlConfig::default())
    }
}

impl ModelConfig {
    /// The kind's name in configs and checkpoints.
    pub fn kind(&self) -> &'static str {
        match self {
            ModelConfig::Sarl(_) => "sarl",
            ModelConfig::Cadrl(_) => "cadrl",
            ModelConfig::LstmRl(_) => "lstm_rl",
            ModelConfig::OmSarl(_) => "om_sarl",
        }
    }

    /// A freshly initialised network.
    pub fn build(&self, seed: u64) -> Box<dyn ValueNet> {
        match self {
            ModelConfig::Sarl(c) => Box::new(Sarl::new(c, seed)),
            ModelConfig::Cadrl(c) => Box::new(Cadrl::new(&c.network(), seed)),
            ModelConfig::LstmRl(c) => Box::new(LstmRl::new(c, seed)),
            ModelConfig::OmSarl(c) => Box::new(Sarl::new(&c.network(), seed)),
        }
    }

    /// The network of a checkpoint file, refused unless it is of this kind and these sizes.
    pub fn load(&self, path: &Path) -> Result<Box<dyn ValueNet>, LearnError> {
        let checked = |same: bool, net: Box<dyn ValueNet>| {
            if same {
                Ok(net)
            } else {
                Err(sizes_differ(path))
            }
        };
        match self {
            ModelConfig::Sarl(c) => {
                let m = Sarl::load_safetensors(path)?;
                checked(m.config() == c, Box::new(m))
            }
            ModelConfig::Cadrl(c) => {
                let m = Cadrl::load_safetensors(path)?;
                checked(m.config() == &c.network(), Box::new(m))
            }
            ModelConfig::LstmRl(c) => {
                let m = LstmRl::load_safetensors(path)?;
                checked(m.config() == c, Box::new(m))
            }
            ModelConfig::OmSarl(c) => {
                let m = Sarl::load_safetensors(path)?;
                checked(m.config() == &c.network(), Box::new(m))
            }
        }
    }

    /// The kind's joint-state encoder for a robot of `kinematics`.
    pub fn encoder(&self, kinematics: Kinematics) -> Box<dyn Encoder> {
        match self {
            ModelConfig::Sarl(_) | ModelConfig::Cadrl(_) => Box::new(Rotate { kinematics }),
            ModelConfig::LstmRl(_) => Box::new(ByDistance { kinematics }),
            ModelConfig::OmSarl(c) => Box::new(c.maps(kinematics)),
        }
    }

    /// The kind's encoder for `world` (its robot's kinematics), padded to the world's most
    /// humans where its observed crowd varies ([`crate::encoder::for_world`]); a run's
    /// encoder ([`crate::RunConfig::encoder`]) is this one, with its obstacles' rows if asked.
    pub fn world_encoder(&self, world: &EnvConfig) -> Box<dyn Encoder> {
        crate::encoder::for_world(self.encoder(world.kinematics), world)
    }

    /// Humans in the training and validation worlds of a stage meant to have `humans`.
    pub fn stage_humans(&self, humans: usize) -> usize {
        match self {
            ModelConfig::Cadrl(c) if !c.multiagent_training => humans.min(1),
            _ => humans,
        }
    }

    /// The lookahead this kind uses when the config asks for `configured`.
    pub fn lookahead(&self, configured: Lookahead) -> Lookahead {
        match self {
            ModelConfig::Cadrl(c) if c.always_query_env => Lookahead::QueryEnv,
            _ => configured,
        }
    }

    /// Range checks of the kind's fields; the message names the field and the fix.
    pub fn validate(&self) -> Result<(), String> {
        match self {
            ModelConfig::Sarl(c) => {
                c.validate().map_err(|e| format!("model: {e}"))?;
                check_rows(c.input_dim, c.self_state_dim, ROW)
            }
            ModelConfig::Cadrl(c) => c.network().validate().map_err(|e| format!("model: {e}")),
            ModelConfig::LstmRl(c) => {
                c.validate().map_err(|e| format!("model: {e}"))?;
                check_rows(c.input_dim, c.self_state_dim, ROW)
            }
            ModelConfig::OmSarl(c) => {
                if !(1..=16).contains(&c.cell_num) {
                    return Err(format!("model.cell_num = {}: must be 1 to 16", c.cell_num));
                }
                if !(c.cell_size.is_finite() && c.cell_size > 0.0) {
                    return Err(format!(
                        "model.cell_size = {}: must be a finite number > 0 (metres)",
                        c.cell_size
                    ));
                }
                if !(1..=3).contains(&c.om_channel_size) {
                    return Err(format!(
                        "model.om_channel_size = {}: must be 1, 2 or 3",
                        c.om_channel_size
                    ));
                }
                c.network().validate().map_err(|e| format!("model: {e}"))
            }
        }
    }
}

fn sizes_differ(path: &Path) -> LearnError {
    LearnError::run(
        path,
        "network kind or sizes differ from the run's config.toml",
    )
}

/// The network must read the rows its encoder writes.
fn check_rows(input_dim: usize, self_state_dim: usize, row: usize) -> Result<(), String> {
    if input_dim != row || self_state_dim != SELF_DIM {
        return Err(format!(
            "model.input_dim = {input_dim}, model.self_state_dim = {self_state_dim}: this \
             kind's rows have {row} values of which {SELF_DIM} are the robot's; leave these \
             at {row} and {SELF_DIM}"
        ));
    }
    Ok(())
}
