//! Layer sizes of the value networks: SARL (and OM-SARL), CADRL, LSTM-RL.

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

/// Layer widths of the CADRL value network (CrowdNav `cadrl.py`: `mlp(13, [150, 100, 100,
/// 1])`).
///
/// Defaults: one row of 13 features (the robot's self state and one human's), Linear
/// `13→150`, ReLU, `150→100`, ReLU, `100→100`, ReLU, `100→1`. Total 27,401 parameters.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CadrlConfig {
    /// Features per (robot, human) row (13, CrowdNav's `joint_state_dim`).
    pub input_dim: usize,
    /// Hidden widths; a final width-1 layer (the value) is implied (`[150, 100, 100]`,
    /// CrowdNav's `cadrl.mlp_dims = 150, 100, 100, 1`).
    pub mlp_dims: [usize; 3],
}

impl Default for CadrlConfig {
    fn default() -> Self {
        CadrlConfig {
            input_dim: 13,
            mlp_dims: [150, 100, 100],
        }
    }
}

impl CadrlConfig {
    /// `(fan_in, fan_out)` of the 4 linear layers (`value_network.0`, `.2`, `.4`, `.6`).
    pub fn layer_shapes(&self) -> [(usize, usize); 4] {
        let [a, b, c] = self.mlp_dims;
        [(self.input_dim, a), (a, b), (b, c), (c, 1)]
    }

    /// Number of trainable scalars: Σ over layers of `fan_in·fan_out + fan_out`.
    pub fn num_params(&self) -> usize {
        self.layer_shapes().iter().map(|&(i, o)| i * o + o).sum()
    }

    /// Checks that every width is positive.
    pub fn validate(&self) -> Result<(), crate::NnError> {
        if self.input_dim == 0 || self.mlp_dims.contains(&0) {
            return Err(crate::NnError::Config("all widths must be positive".into()));
        }
        Ok(())
    }
}

/// Layer widths of the LSTM-RL value network (CrowdNav `lstm_rl.py`, `ValueNetwork1`).
///
/// Defaults: rows of 13 features of which the first 6 are the robot's self state; an LSTM
/// `13→50` over the rows; `mlp(6 + 50, [150, 100, 100, 1])`. Total 46,851 parameters
/// (LSTM 13,000, mlp 33,851).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LstmRlConfig {
    /// Features per (robot, human) row (13).
    pub input_dim: usize,
    /// Leading features of row 0 that form the robot's self state `S` (6).
    pub self_state_dim: usize,
    /// Width of the LSTM's hidden and cell state (50, CrowdNav's
    /// `lstm_rl.global_state_dim`).
    pub lstm_hidden_dim: usize,
    /// Hidden widths of the mlp on `[S, h_N]`; a final width-1 layer is implied
    /// (`[150, 100, 100]`).
    pub mlp_dims: [usize; 3],
}

impl Default for LstmRlConfig {
    fn default() -> Self {
        LstmRlConfig {
            input_dim: 13,
            self_state_dim: 6,
            lstm_hidden_dim: 50,
            mlp_dims: [150, 100, 100],
        }
    }
}

impl LstmRlConfig {
    /// `(fan_in, fan_out)` of the 4 mlp layers (`mlp.0`, `.2`, `.4`, `.6`).
    pub fn mlp_shapes(&self) -> [(usize, usize); 4] {
        let [a, b, c] = self.mlp_dims;
        [
            (self.self_state_dim + self.lstm_hidden_dim, a),
            (a, b),
            (b, c),
            (c, 1),
        ]
    }

    /// Number of trainable scalars: the mlp's plus the LSTM's `4H·(input_dim + H) + 2·4H`.
    pub fn num_params(&self) -> usize {
        let h = self.lstm_hidden_dim;
        let mlp: usize = self.mlp_shapes().iter().map(|&(i, o)| i * o + o).sum();
        mlp + 4 * h * (self.input_dim + h) + 8 * h
    }

    /// Checks that every width is positive and `self_state_dim <= input_dim`.
    pub fn validate(&self) -> Result<(), crate::NnError> {
        if self.input_dim == 0 || self.lstm_hidden_dim == 0 || self.mlp_dims.contains(&0) {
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
