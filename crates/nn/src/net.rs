//! The value-network seam: what the lookahead policy and the trainer need of a network.
//!
//! A value network maps each sample of `humans` rows of `row_dim` values (`[batch, humans,
//! row_dim]`, row-major f32) to one value `V` per sample, and learns by
//! `L = (1/B) Σ_b (V_b − y_b)²` with [`Sgd`]. Every network here ([`crate::Sarl`] and the
//! others of CrowdNav's family) implements [`ValueNet`]; the learning crate holds a
//! `Box<dyn ValueNet>` and never names a concrete network.
//!
//! [`Workspace`] is the scratch memory of every network: each network keeps its own buffers
//! in it under its own type ([`Workspace::scratch`]), so one workspace serves a policy
//! whatever network it has, and a new network needs no change here.

use std::any::Any;
use std::fmt::Debug;
use std::path::Path;

use crate::error::NnError;
use crate::model::Sgd;

/// Reusable scratch buffers for the forward and backward passes of any network. Pass the
/// same one to every call so that the hot path does not allocate.
#[derive(Default)]
pub struct Workspace {
    slots: Vec<Box<dyn Any + Send>>,
}

impl Debug for Workspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Workspace({} scratch slots)", self.slots.len())
    }
}

impl Workspace {
    /// An empty workspace; buffers are allocated on first use.
    pub fn new() -> Workspace {
        Workspace::default()
    }

    /// The scratch of type `T` (made on first use): each network's own buffers.
    pub fn scratch<T: Default + Send + 'static>(&mut self) -> &mut T {
        let i = match self.slots.iter().position(|s| s.is::<T>()) {
            Some(i) => i,
            None => {
                self.slots.push(Box::new(T::default()));
                self.slots.len() - 1
            }
        };
        self.slots[i].downcast_mut().expect("slot holds a T")
    }
}

/// A value network `V([humans, row_dim]) → R` with its training step and checkpoints.
pub trait ValueNet: Send + Debug {
    /// The network's name in configs and checkpoints: `sarl`, `cadrl`, `lstm_rl`, …
    fn kind(&self) -> &'static str;

    /// Values per row (13 for the robot-centric rows, 61 for OM-SARL's).
    fn row_dim(&self) -> usize;

    /// Number of trainable scalars (equal to CrowdNav's PyTorch module).
    fn num_params(&self) -> usize;

    /// `V` of each of `batch` samples of `humans` rows into `out` (`[batch]`).
    ///
    /// # Panics
    /// If `humans == 0` or a slice length does not match.
    fn forward(
        &self,
        input: &[f32],
        batch: usize,
        humans: usize,
        ws: &mut Workspace,
        out: &mut [f32],
    );

    /// Like [`ValueNet::forward`], and writes each human's attention weight (`[batch,
    /// humans]`) into `attention` when the network has attention; returns whether it did.
    fn forward_with_attention(
        &self,
        input: &[f32],
        batch: usize,
        humans: usize,
        ws: &mut Workspace,
        out: &mut [f32],
        _attention: &mut [f32],
    ) -> bool {
        self.forward(input, batch, humans, ws, out);
        false
    }

    /// One optimisation step on `(input, targets)`: forward, MSE loss, backward, `opt`'s
    /// update. Returns the loss before the update.
    fn train_step(
        &mut self,
        input: &[f32],
        batch: usize,
        humans: usize,
        targets: &[f32],
        opt: &mut Sgd,
        ws: &mut Workspace,
    ) -> f32;

    /// Overwrites the parameters with `other`'s (the target-network copy).
    ///
    /// # Panics
    /// If `other` is another kind of network or has other sizes.
    fn copy_from(&mut self, other: &dyn ValueNet);

    /// A copy of the network (parameters only).
    fn clone_box(&self) -> Box<dyn ValueNet>;

    /// For [`ValueNet::copy_from`]'s downcast.
    fn as_any(&self) -> &dyn Any;

    /// Tensor names in checkpoint order (PyTorch `state_dict` names).
    fn tensor_names(&self) -> Vec<String>;

    /// A copy of a named tensor in PyTorch layout with its shape.
    fn tensor(&self, name: &str) -> Option<(Vec<usize>, Vec<f32>)>;

    /// The checkpoint as safetensors bytes, with the network's config in the metadata.
    fn to_bytes(&self) -> Vec<u8>;

    /// The optimiser's state for this network as safetensors bytes.
    fn optimizer_to_bytes(&self, opt: &Sgd) -> Vec<u8>;

    /// Parses optimiser state written by [`ValueNet::optimizer_to_bytes`] for this network.
    fn optimizer_from_bytes(&self, bytes: &[u8], source_name: &str) -> Result<Sgd, NnError>;

    /// Writes the checkpoint atomically.
    fn save(&self, path: &Path) -> Result<(), NnError> {
        crate::io::write_atomic(path, &self.to_bytes())
    }

    /// Writes the optimiser state atomically.
    fn save_optimizer(&self, opt: &Sgd, path: &Path) -> Result<(), NnError> {
        crate::io::write_atomic(path, &self.optimizer_to_bytes(opt))
    }

    /// Reads optimiser state written by [`ValueNet::save_optimizer`].
    fn load_optimizer(&self, path: &Path) -> Result<Sgd, NnError> {
        let bytes = crate::io::read_file(path)?;
        self.optimizer_from_bytes(&bytes, &path.display().to_string())
    }
}

impl Clone for Box<dyn ValueNet> {
    fn clone(&self) -> Self {
        self.clone_box()
    }
}

/// `other` as a `T`, for [`ValueNet::copy_from`].
///
/// # Panics
/// If `other` is another kind of network.
pub fn same_kind<'a, T: 'static>(me: &dyn ValueNet, other: &'a dyn ValueNet) -> &'a T {
    other.as_any().downcast_ref::<T>().unwrap_or_else(|| {
        panic!(
            "copy_from: a {} network cannot copy a {} network",
            me.kind(),
            other.kind()
        )
    })
}

/// The [`ValueNet`] methods every network of this crate implements the same way: by its
/// inherent method of the same name, with its checkpoint kind, its `cfg.input_dim` rows and
/// `cfg.num_params()`.
macro_rules! delegate_value_net {
    ($t:ty) => {
        fn kind(&self) -> &'static str {
            <$t as $crate::io::NetFile>::KIND
        }
        fn row_dim(&self) -> usize {
            self.cfg.input_dim
        }
        fn num_params(&self) -> usize {
            self.cfg.num_params()
        }
        fn forward(
            &self,
            input: &[f32],
            batch: usize,
            humans: usize,
            ws: &mut $crate::Workspace,
            out: &mut [f32],
        ) {
            <$t>::forward(self, input, batch, humans, ws, out)
        }
        fn train_step(
            &mut self,
            input: &[f32],
            batch: usize,
            humans: usize,
            targets: &[f32],
            opt: &mut $crate::Sgd,
            ws: &mut $crate::Workspace,
        ) -> f32 {
            <$t>::train_step(self, input, batch, humans, targets, opt, ws)
        }
        fn copy_from(&mut self, other: &dyn $crate::ValueNet) {
            let other = $crate::same_kind::<$t>(self, other);
            <$t>::copy_from(self, other)
        }
        fn clone_box(&self) -> Box<dyn $crate::ValueNet> {
            Box::new(self.clone())
        }
        fn as_any(&self) -> &dyn std::any::Any {
            self
        }
        fn tensor_names(&self) -> Vec<String> {
            <$t>::tensor_names()
        }
        fn to_bytes(&self) -> Vec<u8> {
            <$t>::to_bytes(self)
        }
    };
}
pub(crate) use delegate_value_net;

impl ValueNet for crate::Sarl {
    crate::net::delegate_value_net!(crate::Sarl);
    fn forward_with_attention(
        &self,
        input: &[f32],
        batch: usize,
        humans: usize,
        ws: &mut Workspace,
        out: &mut [f32],
        attention: &mut [f32],
    ) -> bool {
        crate::Sarl::forward_with_attention(self, input, batch, humans, ws, out, attention);
        true
    }
    fn tensor(&self, name: &str) -> Option<(Vec<usize>, Vec<f32>)> {
        Some((self.tensor_shape(name)?, crate::Sarl::tensor(self, name)?))
    }
    fn optimizer_to_bytes(&self, opt: &Sgd) -> Vec<u8> {
        opt.to_bytes(self)
    }
    fn optimizer_from_bytes(&self, bytes: &[u8], source_name: &str) -> Result<Sgd, NnError> {
        Sgd::from_bytes(bytes, source_name, self)
    }
}
