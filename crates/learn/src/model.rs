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

use herd_nn::{Sarl, SarlConfig, ValueNet};
use herd_sim::Kinematics;
use herd_sim::observe::{ROW, SELF_DIM};

use crate::config::Lookahead;
use crate::encoder::{Encoder, Rotate};
use crate::error::LearnError;

/// The value network of a run and its sizes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ModelConfig {
    /// SARL (the paper's; CrowdNav's `sarl.py` with `with_global_state = true`).
    Sarl(SarlConfig),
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
        }
    }

    /// A freshly initialised network.
    pub fn build(&self, seed: u64) -> Box<dyn ValueNet> {
        match self {
            ModelConfig::Sarl(c) => Box::new(Sarl::new(c, seed)),
        }
    }

    /// The network of a checkpoint file, refused unless it is of this kind and these sizes.
    pub fn load(&self, path: &Path) -> Result<Box<dyn ValueNet>, LearnError> {
        fn checked<N: ValueNet + 'static, C: PartialEq>(
            net: N,
            got: &C,
            want: &C,
            path: &Path,
        ) -> Result<Box<dyn ValueNet>, LearnError> {
            if got != want {
                return Err(sizes_differ(path));
            }
            Ok(Box::new(net))
        }
        match self {
            ModelConfig::Sarl(c) => {
                let m = Sarl::load_safetensors(path)?;
                let got = m.config().clone();
                checked(m, &got, c, path)
            }
        }
    }

    /// The kind's joint-state encoder for a robot of `kinematics`.
    pub fn encoder(&self, kinematics: Kinematics) -> Box<dyn Encoder> {
        match self {
            ModelConfig::Sarl(_) => Box::new(Rotate { kinematics }),
        }
    }

    /// Humans in the training and validation worlds of a stage meant to have `humans`.
    pub fn stage_humans(&self, humans: usize) -> usize {
        humans
    }

    /// The lookahead this kind uses when the config asks for `configured`.
    pub fn lookahead(&self, configured: Lookahead) -> Lookahead {
        configured
    }

    /// Range checks of the kind's fields; the message names the field and the fix.
    pub fn validate(&self) -> Result<(), String> {
        match self {
            ModelConfig::Sarl(c) => {
                c.validate().map_err(|e| format!("model: {e}"))?;
                check_rows(c.input_dim, c.self_state_dim, ROW)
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
