//! The actor-critic seam ([`PolicyNet`]) and its first network, [`MlpActorCritic`].
//!
//! A policy network maps a batch of observations to the head's inputs (logits or the
//! Gaussian's mean) and a value per row, and backpropagates `∂L/∂outputs` given by the
//! learner (the loss lives in [`super::loss`]). Recurrent and attention networks (DS-RNN,
//! CrowdNav++, HEIGHT) are other implementations: they will add their hidden state and
//! whole-sequence minibatches behind the same outputs.

use super::parts::Towers;
use herd_nn::layers::{ParamGrad, Params};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// What a forward pass gives, per row of the batch.
#[derive(Clone, Debug, PartialEq)]
pub struct NetOut {
    /// The head's inputs, `[batch, head_dim]`: logits (categorical) or mean (Gaussian).
    pub head: Vec<f32>,
    /// `V(s)`, `[batch]`, in the units of the return.
    pub value: Vec<f32>,
}

/// An actor-critic network a PPO learner trains, over sequences.
///
/// A batch is `steps` time steps of `batch` sequences, rows step-major (`t·batch + i`).
/// A recurrent network carries `state_dim()` values per sequence: `state` holds them
/// before the first step and is overwritten with those after the last; a row whose
/// `starts` entry is true begins an episode, so the network zeroes that sequence's state
/// before it (PyTorch-a2c-ppo's `masks`). A feed-forward network has `state_dim() == 0`,
/// ignores `state` and `starts`, and sees `steps·batch` independent rows.
pub trait PolicyNet: Params + Send {
    /// Values per observation row.
    fn obs_dim(&self) -> usize;
    /// Values per row of [`NetOut::head`].
    fn head_dim(&self) -> usize;
    /// Recurrent state per sequence (0: feed-forward).
    fn state_dim(&self) -> usize;
    /// The outputs of `steps × batch` observations `[steps·batch, obs_dim]`, caching what
    /// [`PolicyNet::backward`] needs; `state` `[batch, state_dim]`, `starts` `[steps·batch]`
    /// (or empty: no episode begins inside the batch).
    fn forward(
        &mut self,
        obs: &[f32],
        steps: usize,
        batch: usize,
        state: &mut [f32],
        starts: &[bool],
    ) -> NetOut;
    /// Given `∂L/∂head` `[steps·batch, head_dim]` and `∂L/∂value` `[steps·batch]` for the last
    /// forward, adds `∂L/∂θ` into the gradients (through time for a recurrent network; the
    /// state before the first step is a constant).
    fn backward(&mut self, d_head: &[f32], d_value: &[f32]);
    /// The robot–human attention weights of the last forward, `[steps·batch, humans]`, human
    /// slot j the world's human j (for records and the viewer); empty for a network without
    /// one.
    fn attention(&self) -> &[f32] {
        &[]
    }
}

/// Two MLPs over the observation, actor `obs → h₁ → … → head_dim` and critic
/// `obs → h₁ → … → 1`, tanh after every hidden layer (SB3's `MlpPolicy`). Initialisation:
/// PyTorch's default per [`herd_nn::layers::Linear`] from one ChaCha8 stream (the actor's
/// layers, then the critic's), then the actor's last layer scaled by 0.01 so the first
/// policy is nearly uniform / centred (SB3's and CleanRL's small output gain).
pub struct MlpActorCritic {
    obs_dim: usize,
    head_dim: usize,
    towers: Towers,
}

/// The scale of the actor's last layer at initialisation.
pub const ACTOR_OUT_SCALE: f32 = 0.01;

impl MlpActorCritic {
    /// An MLP actor-critic for `obs_dim` inputs and `head_dim` head values, hidden widths
    /// `hidden`, initialised from `ChaCha8Rng::seed_from_u64(seed)`.
    pub fn new(obs_dim: usize, head_dim: usize, hidden: &[usize], seed: u64) -> MlpActorCritic {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        MlpActorCritic {
            obs_dim,
            head_dim,
            towers: Towers::from_rng(obs_dim, hidden, head_dim, &mut rng),
        }
    }
}

impl Params for MlpActorCritic {
    fn params_and_grads(&mut self) -> Vec<ParamGrad<'_>> {
        self.towers.params_and_grads()
    }
    fn zero_grad(&mut self) {
        self.towers.zero_grad();
    }
}

impl PolicyNet for MlpActorCritic {
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    fn head_dim(&self) -> usize {
        self.head_dim
    }
    fn state_dim(&self) -> usize {
        0
    }
    fn forward(
        &mut self,
        obs: &[f32],
        steps: usize,
        batch: usize,
        _state: &mut [f32],
        _starts: &[bool],
    ) -> NetOut {
        let batch = steps * batch;
        assert_eq!(
            obs.len(),
            batch * self.obs_dim,
            "MlpActorCritic: obs length"
        );
        self.towers.forward(obs, batch)
    }
    fn backward(&mut self, d_head: &[f32], d_value: &[f32]) {
        self.towers.backward(d_head, d_value);
    }
}
