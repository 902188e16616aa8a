//! Checkpoints and their digests: what a run saves every `checkpoint_every` episodes, and the
//! SHA-256 of every file it saves, checked before anything is loaded.
//!
//! A checkpoint is a folder `checkpoint/ckpt-<stage>-<episode>/` (the model, the target
//! network, the optimiser and the replay memory) named by the pointer `checkpoint/latest.json`,
//! which is replaced atomically once the folder is complete and also records each file's
//! SHA-256. On resume every file is hashed and compared before it is read, so a flipped bit
//! (a disk, a copy, an edit) is an error naming the file, not a model that trains on from
//! wrong weights. Pointers written before digests were recorded have none: their checkpoints
//! resume unverified, as they always did.
//!
//! The finished model gets the same protection from `model.safetensors.sha256` beside it (the
//! format of `sha256sum`, so `sha256sum -c` checks it too), checked by
//! [`crate::load_run`] when present (run folders written before it have none).

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{LearnError, write_atomic};

/// The files of a value run's checkpoint folder.
pub(crate) const VALUE_FILES: [&str; 4] = [
    "model.safetensors",
    "target.safetensors",
    "optimizer.safetensors",
    "memory.safetensors",
];

/// Where in the schedule a checkpoint stands.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(crate) struct CheckpointState {
    /// Stage index (0-based).
    pub stage: usize,
    /// Next RL episode of that stage (its memory is initialised and IL is done).
    pub stage_episode: u64,
    /// RL episodes done in all stages.
    pub global_episode: u64,
    /// Next training case (seed 2000 + case).
    pub train_case: u64,
    /// Wall time (s) spent on the run up to this checkpoint, over all sittings.
    #[serde(default)]
    pub train_seconds: f64,
}

/// `checkpoint/latest.json`: the folder and the learner's position `S` (a value run's
/// [`CheckpointState`], a PPO run's `ppo::run::Position`).
#[derive(Debug, Serialize, Deserialize)]
pub(crate) struct Pointer<S> {
    /// The checkpoint folder, beside the pointer.
    pub name: String,
    pub state: S,
    /// SHA-256 (lowercase hex) of each file of the folder; absent in pointers written before
    /// digests were recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sha256: Option<BTreeMap<String, String>>,
}

/// The SHA-256 of `bytes`, in lowercase hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn file_sha256(path: &Path) -> Result<String, LearnError> {
    let bytes = std::fs::read(path).map_err(|e| LearnError::io(path, e))?;
    Ok(sha256_hex(&bytes))
}

/// The error of a file whose digest is not the one recorded for it.
fn mismatch(path: &Path, recorded_in: &Path, fix: &str) -> LearnError {
    LearnError::run(
        path,
        format!(
            "SHA-256 differs from the one recorded in {}: the file was damaged or changed \
             after it was written; {fix}",
            recorded_in.display()
        ),
    )
}

impl<S: Serialize + serde::de::DeserializeOwned> Pointer<S> {
    /// Writes the pointer of the complete checkpoint folder `ck/name` holding `files`, with
    /// their digests, atomically.
    pub fn write(ck: &Path, name: &str, files: &[&str], state: S) -> Result<(), LearnError> {
        let d = ck.join(name);
        let mut sha256 = BTreeMap::new();
        for &f in files {
            sha256.insert(f.to_string(), file_sha256(&d.join(f))?);
        }
        let p = Pointer {
            name: name.to_string(),
            state,
            sha256: Some(sha256),
        };
        let text = serde_json::to_string(&p).expect("serialisable");
        write_atomic(&ck.join("latest.json"), text.as_bytes())
    }

    /// Reads `pointer` (`checkpoint/latest.json`).
    pub fn read(pointer: &Path) -> Result<Pointer<S>, LearnError> {
        let text = std::fs::read_to_string(pointer).map_err(|e| LearnError::io(pointer, e))?;
        serde_json::from_str(&text).map_err(|e| {
            LearnError::run(
                pointer,
                format!(
                    "corrupt checkpoint pointer ({e}); delete the checkpoint folder to restart"
                ),
            )
        })
    }

    /// Checks every one of `files` in the checkpoint folder against its recorded digest
    /// (nothing to check in a pointer written before digests were recorded).
    pub fn verify(&self, pointer: &Path, files: &[&str]) -> Result<(), LearnError> {
        let Some(sha256) = &self.sha256 else {
            return Ok(());
        };
        let ck = pointer.parent().unwrap_or(Path::new("."));
        let fix = format!(
            "restore {} from a backup, or delete {} and resume to start the run over, or \
             train into a new --out folder",
            ck.join(&self.name).display(),
            ck.display()
        );
        for &f in files {
            let path = ck.join(&self.name).join(f);
            match sha256.get(f) {
                Some(want) if *want == file_sha256(&path)? => {}
                _ => return Err(mismatch(&path, pointer, &fix)),
            }
        }
        Ok(())
    }
}

/// The digest file of a run's final model.
pub(crate) const MODEL_DIGEST: &str = "model.safetensors.sha256";

/// Records the SHA-256 of `dir/model.safetensors` in `dir/model.safetensors.sha256`.
pub(crate) fn write_model_digest(dir: &Path) -> Result<(), LearnError> {
    let digest = file_sha256(&dir.join("model.safetensors"))?;
    let line = format!("{digest}  model.safetensors\n");
    write_atomic(&dir.join(MODEL_DIGEST), line.as_bytes())
}

/// Checks `dir/model.safetensors` against `dir/model.safetensors.sha256` when the run folder
/// has one (folders written before it was recorded have none).
pub(crate) fn verify_model(dir: &Path) -> Result<(), LearnError> {
    let sidecar = dir.join(MODEL_DIGEST);
    let text = match std::fs::read_to_string(&sidecar) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(LearnError::io(&sidecar, e)),
    };
    let model = dir.join("model.safetensors");
    let want = text.split_whitespace().next().unwrap_or_default();
    if want != file_sha256(&model)? {
        return Err(mismatch(
            &model,
            &sidecar,
            "restore the run folder from a backup, or train it again",
        ));
    }
    Ok(())
}
