//! `ReplayMemory`: a ring buffer of transitions (SPEC §7), with a fixed number of rows per
//! state (a stage's humans; in a world whose observed crowd varies, its most, the encoder
//! padding each state to it: [`crate::encoder::Padded`]).
//!
//! Each transition holds the encoded state rows `J_t` (N × row_dim f32), the next state
//! `J_{t+1}`, the training reward, whether it ended the episode, and a stored target (the
//! Monte-Carlo return for imitation learning, or the TD target computed at push time in
//! CrowdNav's mode). When full, the oldest transition is overwritten.

use std::collections::HashMap;
use std::path::Path;

use safetensors::tensor::{Dtype, SafeTensors, TensorView};

use crate::error::{LearnError, write_atomic};

/// The metadata entry of a saved memory: its sizes as JSON (`capacity`, `humans`, `row_dim`,
/// `head`).
const META_KEY: &str = "herd-memory";

/// The replay memory.
#[derive(Clone, Debug, PartialEq)]
pub struct ReplayMemory {
    capacity: usize,
    humans: usize,
    row_dim: usize,
    row_len: usize,
    states: Vec<f32>,
    next_states: Vec<f32>,
    rewards: Vec<f32>,
    dones: Vec<f32>,
    targets: Vec<f32>,
    len: usize,
    head: usize,
}

impl ReplayMemory {
    /// An empty memory of `capacity` transitions with `humans` rows of `row_dim` values per
    /// state.
    pub fn new(capacity: usize, humans: usize, row_dim: usize) -> Self {
        ReplayMemory {
            capacity,
            humans,
            row_dim,
            row_len: humans * row_dim,
            states: Vec::new(),
            next_states: Vec::new(),
            rewards: Vec::new(),
            dones: Vec::new(),
            targets: Vec::new(),
            len: 0,
            head: 0,
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    pub fn capacity(&self) -> usize {
        self.capacity
    }
    /// Rows per state.
    pub fn humans(&self) -> usize {
        self.humans
    }
    /// Values per row.
    pub fn row_dim(&self) -> usize {
        self.row_dim
    }
    /// The slot the next `push` writes (what it overwrites once the memory is full).
    pub fn next_slot(&self) -> usize {
        self.head
    }

    /// Adds a transition, overwriting the oldest when full.
    pub fn push(&mut self, state: &[f32], next: &[f32], reward: f32, done: bool, target: f32) {
        assert_eq!(state.len(), self.row_len);
        assert_eq!(next.len(), self.row_len);
        let d = if done { 1.0 } else { 0.0 };
        if self.len < self.capacity {
            self.states.extend_from_slice(state);
            self.next_states.extend_from_slice(next);
            self.rewards.push(reward);
            self.dones.push(d);
            self.targets.push(target);
            self.len += 1;
        } else {
            let i = self.head;
            let r = i * self.row_len..(i + 1) * self.row_len;
            self.states[r.clone()].copy_from_slice(state);
            self.next_states[r].copy_from_slice(next);
            self.rewards[i] = reward;
            self.dones[i] = d;
            self.targets[i] = target;
        }
        self.head = (self.head + 1) % self.capacity;
    }

    pub fn state(&self, i: usize) -> &[f32] {
        &self.states[i * self.row_len..(i + 1) * self.row_len]
    }
    pub fn next_state(&self, i: usize) -> &[f32] {
        &self.next_states[i * self.row_len..(i + 1) * self.row_len]
    }
    pub fn reward(&self, i: usize) -> f32 {
        self.rewards[i]
    }
    pub fn done(&self, i: usize) -> bool {
        self.dones[i] != 0.0
    }
    pub fn target(&self, i: usize) -> f32 {
        self.targets[i]
    }

    /// Saves the memory (safetensors, written atomically).
    pub fn save(&self, path: &Path) -> Result<(), LearnError> {
        let n = self.len;
        let bytes = |v: &[f32]| -> Vec<u8> { v.iter().flat_map(|x| x.to_le_bytes()).collect() };
        let data = [
            ("states", bytes(&self.states), vec![n, self.row_len]),
            (
                "next_states",
                bytes(&self.next_states),
                vec![n, self.row_len],
            ),
            ("rewards", bytes(&self.rewards), vec![n]),
            ("dones", bytes(&self.dones), vec![n]),
            ("targets", bytes(&self.targets), vec![n]),
        ];
        let views: Vec<(String, TensorView)> = data
            .iter()
            .map(|(name, b, shape)| {
                (
                    name.to_string(),
                    TensorView::new(Dtype::F32, shape.clone(), b).expect("consistent shape"),
                )
            })
            .collect();
        // One metadata entry: a header of several is written in a `HashMap`'s order, which
        // differs from run to run, and the file must be the same bytes for the same memory.
        let sizes = serde_json::json!({
            "capacity": self.capacity,
            "humans": self.humans,
            "row_dim": self.row_dim,
            "head": self.head,
        });
        let meta = HashMap::from([(META_KEY.to_string(), sizes.to_string())]);
        let out = safetensors::tensor::serialize(views, Some(meta))
            .map_err(|e| LearnError::run(path, format!("cannot serialise memory: {e}")))?;
        write_atomic(path, &out)
    }

    /// Loads a memory written by [`ReplayMemory::save`].
    pub fn load(path: &Path) -> Result<Self, LearnError> {
        let bytes = std::fs::read(path).map_err(|e| LearnError::io(path, e))?;
        let bad = |m: String| LearnError::run(path, format!("corrupt replay memory: {m}"));
        let (_, header) =
            SafeTensors::read_metadata(&bytes).map_err(|e| bad(format!("header: {e}")))?;
        let mut meta = header.metadata().clone().unwrap_or_default();
        // Memories written before [`META_KEY`] hold the sizes as metadata entries of their own.
        if let Some(sizes) = meta.remove(META_KEY) {
            let sizes: std::collections::BTreeMap<String, usize> = serde_json::from_str(&sizes)
                .map_err(|e| bad(format!("metadata `{META_KEY}`: {e}")))?;
            meta.extend(sizes.into_iter().map(|(k, v)| (k, v.to_string())));
        }
        let get = |k: &str| -> Result<usize, LearnError> {
            meta.get(k)
                .and_then(|v| v.parse().ok())
                .ok_or_else(|| bad(format!("metadata `{k}` missing")))
        };
        let (capacity, humans, head) = (get("capacity")?, get("humans")?, get("head")?);
        // Memories from before the network family have 13-value rows and no `row_dim`.
        let row_dim = match meta.get("row_dim") {
            None => herd_sim::observe::ROW,
            Some(_) => get("row_dim")?,
        };
        let st = SafeTensors::deserialize(&bytes).map_err(|e| bad(e.to_string()))?;
        let tensor = |name: &str| -> Result<Vec<f32>, LearnError> {
            let t = st
                .tensor(name)
                .map_err(|e| bad(format!("tensor `{name}`: {e}")))?;
            if t.dtype() != Dtype::F32 {
                return Err(bad(format!("tensor `{name}` is not F32")));
            }
            Ok(t.data()
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect())
        };
        let mut m = ReplayMemory::new(capacity, humans, row_dim);
        m.states = tensor("states")?;
        m.next_states = tensor("next_states")?;
        m.rewards = tensor("rewards")?;
        m.dones = tensor("dones")?;
        m.targets = tensor("targets")?;
        m.len = m.rewards.len();
        m.head = head;
        let consistent = m.len <= capacity
            && head < capacity.max(1)
            && m.states.len() == m.len * m.row_len
            && m.next_states.len() == m.len * m.row_len
            && m.dones.len() == m.len
            && m.targets.len() == m.len;
        if !consistent {
            return Err(bad("tensor sizes disagree with the metadata".to_string()));
        }
        if m.states
            .iter()
            .chain(&m.next_states)
            .chain(&m.rewards)
            .chain(&m.targets)
            .any(|x| !x.is_finite())
        {
            return Err(bad("a value is NaN or infinite".to_string()));
        }
        Ok(m)
    }
}
