//! safetensors checkpoints of the networks and of the optimiser state.
//!
//! Network files hold the tensors named like CrowdNav's `state_dict`, little-endian F32,
//! weights `[out, in]`, biases `[out]`, plus one metadata entry holding the network's config
//! JSON under a key naming the kind:
//!
//! | kind      | metadata key          | tensors                                               |
//! |-----------|-----------------------|-------------------------------------------------------|
//! | `sarl`    | `herd-sarl-config`    | `mlp1.0.weight`, `mlp1.0.bias`, …, `mlp3.6.bias` (22) |
//! | `cadrl`   | `herd-cadrl-config`   | `value_network.{0,2,4,6}.{weight,bias}` (8)           |
//! | `lstm_rl` | `herd-lstm-rl-config` | `mlp.{0,2,4,6}.{weight,bias}`, `lstm.{weight,bias}_{ih,hh}_l0` (12) |
//!
//! Files without the metadata (e.g. written by PyTorch's
//! `safetensors.torch.save_file(model.state_dict())`) are accepted: the layer sizes are
//! inferred from the shapes. A file of another kind is refused with
//! [`NnError::WrongKind`], naming the kind it holds.
//!
//! Optimiser files hold `momentum.<tensor name>` for all the network's tensors (absent
//! before the first step) and metadata `{"herd-sgd": {"lr", "momentum", "steps"}}` (f32
//! written in shortest round-trip form, so loading restores them bit-exactly). Both formats
//! produce identical bytes for identical state.
//!
//! Writes are atomic: temp file in the same directory, `fsync`, rename, `fsync` of the
//! directory (best effort).

use crate::config::SarlConfig;
use crate::error::NnError;
use crate::model::{Sarl, Sgd, import};
use crate::params::Params;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use std::collections::HashMap;
use std::io::Write;
use std::path::Path;

/// Metadata key holding the [`SarlConfig`] JSON.
const CONFIG_KEY: &str = "herd-sarl-config";
/// Every network kind: (kind, metadata key of its config, a tensor only it has).
const KINDS: [(&str, &str, &str); 3] = [
    ("sarl", CONFIG_KEY, "mlp1.0.weight"),
    ("cadrl", "herd-cadrl-config", "value_network.0.weight"),
    ("lstm_rl", "herd-lstm-rl-config", "lstm.weight_ih_l0"),
];
/// Metadata key holding the optimiser hyper-parameters JSON.
const SGD_KEY: &str = "herd-sgd";

#[derive(serde::Serialize, serde::Deserialize)]
struct SgdMeta {
    lr: f32,
    momentum: f32,
    steps: u64,
}

fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn serialize(
    tensors: Vec<(String, Vec<usize>, Vec<f32>)>,
    meta: HashMap<String, String>,
) -> Vec<u8> {
    let bytes: Vec<(String, Vec<usize>, Vec<u8>)> = tensors
        .into_iter()
        .map(|(n, s, v)| (n, s, f32_bytes(&v)))
        .collect();
    let views: Vec<(String, TensorView<'_>)> = bytes
        .iter()
        .map(|(n, s, b)| {
            let view = TensorView::new(Dtype::F32, s.clone(), b).expect("shape matches data");
            (n.clone(), view)
        })
        .collect();
    safetensors::tensor::serialize(views, Some(meta)).expect("in-memory serialisation cannot fail")
}

/// Writes `bytes` to `path` atomically (same-directory temp file, fsync, rename).
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), NnError> {
    let io = |source| NnError::Io {
        path: path.to_path_buf(),
        source,
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| io(std::io::Error::other("path has no file name")))?;
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)?;
        if let Ok(d) = std::fs::File::open(&dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
}

pub(crate) fn read_file(path: &Path) -> Result<Vec<u8>, NnError> {
    std::fs::read(path).map_err(|source| NnError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Parses the container; on failure tries to name the tensor whose data is cut off.
type Meta = HashMap<String, String>;

fn parse<'a>(bytes: &'a [u8], src: &str) -> Result<(SafeTensors<'a>, Meta), NnError> {
    let st = SafeTensors::deserialize(bytes).map_err(|e| diagnose(bytes, src, e))?;
    let (_, header) = SafeTensors::read_metadata(bytes).map_err(|e| diagnose(bytes, src, e))?;
    Ok((st, header.metadata().clone().unwrap_or_default()))
}

fn diagnose(bytes: &[u8], src: &str, err: safetensors::SafeTensorError) -> NnError {
    let format = |reason: String| NnError::Format {
        source_name: src.to_string(),
        reason,
    };
    if bytes.len() < 8 {
        return format(format!(
            "file too short ({} bytes) for a header",
            bytes.len()
        ));
    }
    let n = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes"));
    let Some(end) = usize::try_from(n).ok().and_then(|n| n.checked_add(8)) else {
        return format(format!("header length {n} is absurd ({err})"));
    };
    if end > bytes.len() {
        return format(format!(
            "header truncated: header needs {end} bytes, file has {} ({err})",
            bytes.len()
        ));
    }
    let data_len = bytes.len() - end;
    let Ok(serde_json::Value::Object(map)) = serde_json::from_slice(&bytes[8..end]) else {
        return format(format!("header is not a JSON object ({err})"));
    };
    let mut cut: Vec<(u64, u64, &str)> = map
        .iter()
        .filter(|(k, _)| k.as_str() != "__metadata__")
        .filter_map(|(k, v)| {
            let o = v.get("data_offsets")?.as_array()?;
            Some((o.first()?.as_u64()?, o.get(1)?.as_u64()?, k.as_str()))
        })
        .filter(|&(_, e, _)| e > data_len as u64)
        .collect();
    cut.sort();
    if let Some(&(s, e, name)) = cut.first() {
        return NnError::BadTensor {
            source_name: src.to_string(),
            tensor: name.to_string(),
            reason: format!(
                "data truncated: needs bytes {s}..{e} of the data section, which has only {data_len} bytes"
            ),
        };
    }
    format(err.to_string())
}

/// Reads a tensor as f32, checking dtype, shape and finiteness.
fn get(st: &SafeTensors<'_>, name: &str, shape: &[usize], src: &str) -> Result<Vec<f32>, NnError> {
    let bad = |reason: String| NnError::BadTensor {
        source_name: src.to_string(),
        tensor: name.to_string(),
        reason,
    };
    let view = st.tensor(name).map_err(|_| NnError::MissingTensor {
        source_name: src.to_string(),
        tensor: name.to_string(),
    })?;
    if view.dtype() != Dtype::F32 {
        return Err(bad(format!("dtype is {:?}, expected F32", view.dtype())));
    }
    if view.shape() != shape {
        return Err(bad(format!(
            "shape is {:?}, expected {:?}",
            view.shape(),
            shape
        )));
    }
    let data = view.data();
    let values: Vec<f32> = data
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
        .collect();
    if let Some((i, v)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(bad(format!("non-finite value {v} at flat index {i}")));
    }
    Ok(values)
}

/// The shape of a 2-D weight `[out, in]` (for inferring sizes of files without metadata).
pub(crate) fn shape_of(st: &SafeTensors<'_>, name: &str, src: &str) -> Result<Vec<usize>, NnError> {
    let view = st.tensor(name).map_err(|_| NnError::MissingTensor {
        source_name: src.to_string(),
        tensor: name.to_string(),
    })?;
    if view.shape().len() != 2 {
        return Err(NnError::BadTensor {
            source_name: src.to_string(),
            tensor: name.to_string(),
            reason: format!(
                "shape is {:?}, expected a 2-D [out, in] weight",
                view.shape()
            ),
        });
    }
    Ok(view.shape().to_vec())
}

/// The kind of network a file holds: from its config metadata key, else from its tensor
/// names (optionally prefixed, e.g. `momentum.`); `None` if neither tells.
fn kind_of(st: &SafeTensors<'_>, meta: &Meta, prefix: &str) -> Option<&'static str> {
    KINDS
        .iter()
        .find(|(_, key, _)| meta.contains_key(*key))
        .or_else(|| {
            KINDS
                .iter()
                .find(|(_, _, t)| st.tensor(&format!("{prefix}{t}")).is_ok())
        })
        .map(|&(kind, _, _)| kind)
}

/// A network kind's checkpoint format (see the module docs).
pub(crate) trait NetFile: Params + Sized {
    /// The config (layer sizes) stored as JSON in the metadata.
    type Config: serde::Serialize + serde::de::DeserializeOwned;
    /// [`crate::ValueNet::kind`].
    const KIND: &'static str;
    /// Metadata key of the config JSON.
    const CONFIG_KEY: &'static str;
    /// The network's config.
    fn config(&self) -> &Self::Config;
    /// Sizes from the tensor shapes of a file without metadata.
    fn infer_config(st: &SafeTensors<'_>, src: &str) -> Result<Self::Config, NnError>;
    /// Checks the config ([`NnError::Config`] if unusable).
    fn validate(cfg: &Self::Config) -> Result<(), NnError>;
    /// All-zero parameters for a valid `cfg`.
    fn zeros(cfg: &Self::Config) -> Self;
}

/// The checkpoint bytes of `net`.
pub(crate) fn net_to_bytes<N: NetFile>(net: &N) -> Vec<u8> {
    let tensors = net
        .names()
        .into_iter()
        .map(|n| {
            let shape = net.param_shape(&n).expect("known name");
            let data = net.param(&n).expect("known name");
            (n, shape, data)
        })
        .collect();
    // A single metadata key keeps the file bytes deterministic.
    let meta = HashMap::from([(
        N::CONFIG_KEY.to_string(),
        serde_json::to_string(net.config()).expect("config serialises"),
    )]);
    serialize(tensors, meta)
}

/// Parses checkpoint bytes of kind `N`: validates the kind, names, dtype (F32), shapes and
/// finiteness.
pub(crate) fn net_from_bytes<N: NetFile>(bytes: &[u8], src: &str) -> Result<N, NnError> {
    let (st, meta) = parse(bytes, src)?;
    let format = |reason: String| NnError::Format {
        source_name: src.to_string(),
        reason,
    };
    let cfg = match meta.get(N::CONFIG_KEY) {
        Some(json) => {
            serde_json::from_str(json).map_err(|e| format(format!("bad `config` metadata: {e}")))?
        }
        None => match kind_of(&st, &meta, "") {
            Some(found) if found != N::KIND => {
                return Err(NnError::WrongKind {
                    source_name: src.to_string(),
                    expected: N::KIND,
                    found,
                });
            }
            _ => N::infer_config(&st, src)?,
        },
    };
    N::validate(&cfg).map_err(|e| format(e.to_string()))?;
    let mut net = N::zeros(&cfg);
    for name in net.names() {
        let shape = net.param_shape(&name).expect("known name");
        let data = get(&st, &name, &shape, src)?;
        let ok = net.set_param(&name, &data);
        debug_assert!(ok);
    }
    Ok(net)
}

/// Optimiser state of `net`'s optimiser `opt` as safetensors bytes: `momentum.<name>`
/// tensors in PyTorch layout (omitted before the first step) and `lr`/`momentum`/`steps`
/// metadata.
pub(crate) fn sgd_to_bytes(opt: &Sgd, net: &impl Params) -> Vec<u8> {
    let mut tensors = Vec::new();
    if opt.state.is_some() {
        for n in net.names() {
            let shape = net.param_shape(&n).expect("known name");
            let data = crate::params::momentum_tensor(net, opt, &n).expect("state present");
            tensors.push((format!("momentum.{n}"), shape, data));
        }
    }
    let m = SgdMeta {
        lr: opt.lr,
        momentum: opt.momentum,
        steps: opt.steps,
    };
    let meta = HashMap::from([(
        SGD_KEY.to_string(),
        serde_json::to_string(&m).expect("metadata serialises"),
    )]);
    serialize(tensors, meta)
}

/// Parses optimiser state written by [`sgd_to_bytes`] for `net` (kind `kind`).
pub(crate) fn sgd_from_bytes(
    bytes: &[u8],
    src: &str,
    net: &impl Params,
    kind: &'static str,
) -> Result<Sgd, NnError> {
    let (st, meta) = parse(bytes, src)?;
    let format = |reason: String| NnError::Format {
        source_name: src.to_string(),
        reason,
    };
    let json = meta
        .get(SGD_KEY)
        .ok_or_else(|| format(format!("missing `{SGD_KEY}` metadata")))?;
    let m: SgdMeta =
        serde_json::from_str(json).map_err(|e| format(format!("bad `{SGD_KEY}` metadata: {e}")))?;
    let mut opt = Sgd::new(m.lr, m.momentum);
    opt.steps = m.steps;
    if !st.is_empty() {
        let names = net.names();
        if st.tensor(&format!("momentum.{}", names[0])).is_err()
            && let Some(found) = kind_of(&st, &HashMap::new(), "momentum.")
            && found != kind
        {
            return Err(NnError::WrongKind {
                source_name: src.to_string(),
                expected: kind,
                found,
            });
        }
        let layers = net.layers();
        let mut state: Vec<Vec<f32>> = layers
            .iter()
            .flat_map(|l| [vec![0.0; l.wt.len()], vec![0.0; l.b.len()]])
            .collect();
        for n in names {
            let shape = net.param_shape(&n).expect("known name");
            let tname = format!("momentum.{n}");
            let data = get(&st, &tname, &shape, src)?;
            let (l, is_w) = net.locate(&n).expect("known name");
            let (bw, bb) = state[2 * l..2 * l + 2].split_at_mut(1);
            import(&layers[l], &mut bw[0], &mut bb[0], is_w, &data);
        }
        opt.state = Some(state);
    }
    Ok(opt)
}

impl NetFile for Sarl {
    type Config = SarlConfig;
    const KIND: &'static str = "sarl";
    const CONFIG_KEY: &'static str = CONFIG_KEY;
    fn config(&self) -> &SarlConfig {
        &self.cfg
    }
    fn infer_config(st: &SafeTensors<'_>, src: &str) -> Result<SarlConfig, NnError> {
        let s = |n: &str| shape_of(st, n, src);
        let w0 = s("mlp1.0.weight")?;
        let m30 = s("mlp3.0.weight")?;
        let mlp2_out = s("mlp2.2.weight")?[0];
        let self_state_dim = m30[1]
            .checked_sub(mlp2_out)
            .ok_or_else(|| NnError::BadTensor {
                source_name: src.to_string(),
                tensor: "mlp3.0.weight".into(),
                reason: format!(
                    "input width {} is smaller than mlp2's output {mlp2_out}",
                    m30[1]
                ),
            })?;
        Ok(SarlConfig {
            input_dim: w0[1],
            self_state_dim,
            mlp1_dims: [w0[0], s("mlp1.2.weight")?[0]],
            mlp2_dims: [s("mlp2.0.weight")?[0], mlp2_out],
            attention_dims: [s("attention.0.weight")?[0], s("attention.2.weight")?[0]],
            mlp3_dims: [m30[0], s("mlp3.2.weight")?[0], s("mlp3.4.weight")?[0]],
        })
    }
    fn validate(cfg: &SarlConfig) -> Result<(), NnError> {
        cfg.validate()
    }
    fn zeros(cfg: &SarlConfig) -> Sarl {
        Sarl::zeros(cfg)
    }
}

impl Sarl {
    /// The checkpoint as safetensors bytes (see the module docs of `io`).
    pub fn to_bytes(&self) -> Vec<u8> {
        net_to_bytes(self)
    }

    /// Parses safetensors bytes. `source_name` (a path or description) is used in
    /// error messages. Validates names, dtype (F32), shapes and finiteness.
    pub fn from_bytes(bytes: &[u8], source_name: &str) -> Result<Sarl, NnError> {
        net_from_bytes(bytes, source_name)
    }

    /// Writes the checkpoint atomically to `path`.
    pub fn save_safetensors(&self, path: impl AsRef<Path>) -> Result<(), NnError> {
        write_atomic(path.as_ref(), &self.to_bytes())
    }

    /// Reads a checkpoint written by [`Sarl::save_safetensors`] (or a PyTorch
    /// `state_dict` saved as safetensors with the same names).
    pub fn load_safetensors(path: impl AsRef<Path>) -> Result<Sarl, NnError> {
        let path = path.as_ref();
        Sarl::from_bytes(&read_file(path)?, &path.display().to_string())
    }
}

impl Sgd {
    /// Optimiser state as safetensors bytes: `momentum.<name>` tensors in PyTorch
    /// layout (omitted before the first step) and `lr`/`momentum`/`steps` metadata.
    pub fn to_bytes(&self, model: &Sarl) -> Vec<u8> {
        sgd_to_bytes(self, model)
    }

    /// Parses optimiser state for `model`'s configuration.
    pub fn from_bytes(bytes: &[u8], source_name: &str, model: &Sarl) -> Result<Sgd, NnError> {
        sgd_from_bytes(bytes, source_name, model, "sarl")
    }

    /// Writes the optimiser state atomically to `path`.
    pub fn save_safetensors(&self, model: &Sarl, path: impl AsRef<Path>) -> Result<(), NnError> {
        write_atomic(path.as_ref(), &self.to_bytes(model))
    }

    /// Reads optimiser state written by [`Sgd::save_safetensors`] for `model`.
    pub fn load_safetensors(path: impl AsRef<Path>, model: &Sarl) -> Result<Sgd, NnError> {
        let path = path.as_ref();
        Sgd::from_bytes(&read_file(path)?, &path.display().to_string(), model)
    }
}

/// The parameters of a network built from [`crate::layers`] (or any list of named
/// tensors), as safetensors: tensor `k` of `params` is stored as `{k:03}.{name}` (layers'
/// names repeat: `weight`, `bias`), with `meta` as the file's metadata. Atomic.
pub fn save_params(
    params: &mut [crate::layers::ParamGrad<'_>],
    meta: HashMap<String, String>,
    path: impl AsRef<Path>,
) -> Result<(), NnError> {
    let tensors = params
        .iter()
        .enumerate()
        .map(|(k, p)| {
            (
                format!("{k:03}.{}", p.name),
                p.shape.clone(),
                p.value.to_vec(),
            )
        })
        .collect();
    write_atomic(path.as_ref(), &serialize(tensors, meta))
}

/// Loads a [`save_params`] file into `params` (the same list, in the same order): every
/// tensor is checked for its name, shape and finiteness before any value is written.
/// Returns the file's metadata.
pub fn load_params(
    params: &mut [crate::layers::ParamGrad<'_>],
    path: impl AsRef<Path>,
) -> Result<HashMap<String, String>, NnError> {
    let path = path.as_ref();
    let src = path.display().to_string();
    let bytes = read_file(path)?;
    let (st, meta) = parse(&bytes, &src)?;
    let mut values = Vec::with_capacity(params.len());
    for (k, p) in params.iter().enumerate() {
        values.push(get(&st, &format!("{k:03}.{}", p.name), &p.shape, &src)?);
    }
    if st.len() != params.len() {
        return Err(NnError::Format {
            source_name: src,
            reason: format!(
                "holds {} tensors, the network has {}: it is another network's file",
                st.len(),
                params.len()
            ),
        });
    }
    for (p, v) in params.iter_mut().zip(values) {
        p.value.copy_from_slice(&v);
    }
    Ok(meta)
}

/// Metadata key of an Adam file's step count and hyper-parameters.
const ADAM_KEY: &str = "herd-adam";

#[derive(serde::Serialize, serde::Deserialize)]
struct AdamMeta {
    lr: f32,
    beta1: f32,
    beta2: f32,
    eps: f32,
    t: u64,
}

/// Adam's state as safetensors: `m.{k:03}`, `v.{k:03}` per tensor (none before the first
/// step) and the step count with the hyper-parameters as metadata (f32 in shortest
/// round-trip form, so they load bit-exactly). Atomic.
pub fn save_adam(adam: &crate::adam::Adam, path: impl AsRef<Path>) -> Result<(), NnError> {
    let mut tensors = Vec::new();
    for (k, (m, v)) in adam.m.iter().zip(&adam.v).enumerate() {
        tensors.push((format!("m.{k:03}"), vec![m.len()], m.clone()));
        tensors.push((format!("v.{k:03}"), vec![v.len()], v.clone()));
    }
    let meta = AdamMeta {
        lr: adam.lr,
        beta1: adam.beta1,
        beta2: adam.beta2,
        eps: adam.eps,
        t: adam.t,
    };
    let mut map = HashMap::new();
    map.insert(
        ADAM_KEY.to_string(),
        serde_json::to_string(&meta).expect("serialisable"),
    );
    write_atomic(path.as_ref(), &serialize(tensors, map))
}

/// Loads a [`save_adam`] file for the parameter tensors of `sizes` (values per tensor).
pub fn load_adam(path: impl AsRef<Path>, sizes: &[usize]) -> Result<crate::adam::Adam, NnError> {
    let path = path.as_ref();
    let src = path.display().to_string();
    let bytes = read_file(path)?;
    let (st, meta) = parse(&bytes, &src)?;
    let bad = |reason: String| NnError::Format {
        source_name: src.clone(),
        reason,
    };
    let m: AdamMeta = meta
        .get(ADAM_KEY)
        .and_then(|j| serde_json::from_str(j).ok())
        .ok_or_else(|| bad(format!("no `{ADAM_KEY}` metadata: not an Adam state file")))?;
    let mut adam = crate::adam::Adam::new(m.lr);
    (adam.beta1, adam.beta2, adam.eps, adam.t) = (m.beta1, m.beta2, m.eps, m.t);
    if st.is_empty() {
        return Ok(adam);
    }
    if st.len() != 2 * sizes.len() {
        return Err(bad(format!(
            "holds moments of {} tensors, the network has {}",
            st.len() / 2,
            sizes.len()
        )));
    }
    for (k, &n) in sizes.iter().enumerate() {
        adam.m.push(get(&st, &format!("m.{k:03}"), &[n], &src)?);
        adam.v.push(get(&st, &format!("v.{k:03}"), &[n], &src)?);
    }
    Ok(adam)
}
