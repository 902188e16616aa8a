//! Layer sizes of the SARL value network.

use serde::{Deserialize, Serialize};

/// Layer widths of the SARL network (CrowdNav `sarl.py`, `with_global_state = True`).
///
/// Defaults: input 13 features per row of which the first 6 are the robot's self
/// state; mlp1 `13→150→100`; mlp2 `100→100→50`; attention `200→100→100→1`; mlp3
/// `56→150→100→100→1`. Total 96,502 parameters.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SarlConfig {
    /// Features per (robot, human) row: self state followed by the human's state (13).
    pub input_dim: usize,
    /// Leading features of each row that form the robot's self state `S` (6).
    pub self_state_dim: usize,
    /// Hidden and output width of mlp1; the output is the embedding `e_i` (`[150, 100]`).
    pub mlp1_dims: [usize; 2],
    /// Hidden and output width of mlp2; the output is the feature `h_i` (`[100, 50]`).
    pub mlp2_dims: [usize; 2],
    /// Hidden widths of the attention MLP; a final width-1 layer is implied (`[100, 100]`).
    pub attention_dims: [usize; 2],
    /// Hidden widths of mlp3; a final width-1 layer (the value) is implied (`[150, 100, 100]`).
    pub mlp3_dims: [usize; 3],
}

impl Default for SarlConfig {
    fn default() -> Self {
        SarlConfig {
            input_dim: 13,
            self_state_dim: 6,
            mlp1_dims: [150, 100],
            mlp2_dims: [100, 50],
            attention_dims: [100, 100],
            mlp3_dims: [150, 100, 100],
        }
    }
}

impl SarlConfig {
    /// `(fan_in, fan_out)` of the 11 linear layers, in [`crate::LAYER_NAMES`] order.
    pub fn layer_shapes(&self) -> [(usize, usize); 11] {
        let e = self.mlp1_dims[1];
        [
            (self.input_dim, self.mlp1_dims[0]),
            (self.mlp1_dims[0], e),
            (e, self.mlp2_dims[0]),
            (self.mlp2_dims[0], self.mlp2_dims[1]),
            (2 * e, self.attention_dims[0]),
            (self.attention_dims[0], self.attention_dims[1]),
            (self.attention_dims[1], 1),
            (self.self_state_dim + self.mlp2_dims[1], self.mlp3_dims[0]),
            (self.mlp3_dims[0], self.mlp3_dims[1]),
            (self.mlp3_dims[1], self.mlp3_dims[2]),
            (self.mlp3_dims[2], 1),
        ]
    }

    /// Number of trainable scalars: Σ over layers of `fan_in·fan_out + fan_out`.
    pub fn num_params(&self) -> usize {
        self.layer_shapes().iter().map(|&(i, o)| i * o + o).sum()
    }

    /// Checks that every width is positive and `self_state_dim <= input_dim`.
    pub fn validate(&self) -> Result<(), crate::NnError> {
        let widths = self
            .mlp1_dims
            .iter()
            .chain(&self.mlp2_dims)
            .chain(&self.attention_dims)
            .chain(&self.mlp3_dims);
        if self.input_dim == 0 || widths.into_iter().any(|&w| w == 0) {
            return Err(crate::NnError::Config("all widths must be positive".into()));
        }
        if self.self_state_dim > self.input_dim {
            return Err(crate::NnError::Config(format!(
                "self_state_dim {} exceeds input_dim {}",
                self.self_state_dim, self.input_dim
            )));
        }
        Ok(())
    }
}
