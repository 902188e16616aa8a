//! A network's parameter tensors as checkpoints, gradients and the optimiser see them.
//!
//! Every network here is a list of linear layers in the padded [`Layer`] layout. Layer `l`'s
//! weight (`Wᵀ`, `[fan_in, fpad]`) is [`Sgd`] slot `2l` and its bias (`[fpad]`) slot
//! `2l + 1`, in every call of [`Sgd::update`]; each tensor is also known by its PyTorch
//! `state_dict` name, and is exported in PyTorch layout (weights `[out, in]` row-major,
//! biases `[out]`). Gradients use the layers' own layout: one `(∂L/∂Wᵀ, ∂L/∂b)` pair per
//! layer.

use crate::model::{Layer, Sgd, export};

/// Per layer `(∂L/∂Wᵀ, ∂L/∂b)` in the layer's padded layout.
pub(crate) type LayerGrads = Vec<(Vec<f32>, Vec<f32>)>;

/// The named linear layers of a network (see the module docs).
pub(crate) trait Params {
    /// Tensor names in checkpoint order (PyTorch `state_dict` names).
    fn names(&self) -> Vec<String>;
    /// The layers, in slot order.
    fn layers(&self) -> &[Layer];
    /// The layers, in slot order.
    fn layers_mut(&mut self) -> &mut [Layer];
    /// `(layer index, is_weight)` of a tensor name.
    fn locate(&self, name: &str) -> Option<(usize, bool)>;

    /// PyTorch shape: `[out, in]` for a weight, `[out]` for a bias.
    fn param_shape(&self, name: &str) -> Option<Vec<usize>> {
        let (l, is_w) = self.locate(name)?;
        let layer = &self.layers()[l];
        Some(if is_w {
            vec![layer.fan_out, layer.fan_in]
        } else {
            vec![layer.fan_out]
        })
    }

    /// A copy of the tensor in PyTorch layout.
    fn param(&self, name: &str) -> Option<Vec<f32>> {
        let (l, is_w) = self.locate(name)?;
        let layer = &self.layers()[l];
        Some(export(layer, &layer.wt, &layer.b, is_w))
    }

    /// Overwrites a tensor from PyTorch-layout data; `false` (nothing changed) for an
    /// unknown name or a wrong length.
    fn set_param(&mut self, name: &str, data: &[f32]) -> bool {
        let Some((l, is_w)) = self.locate(name) else {
            return false;
        };
        let layer = &mut self.layers_mut()[l];
        let want = if is_w {
            layer.fan_in * layer.fan_out
        } else {
            layer.fan_out
        };
        if data.len() != want {
            return false;
        }
        if is_w {
            for o in 0..layer.fan_out {
                for i in 0..layer.fan_in {
                    *layer.weight_mut(o, i) = data[o * layer.fan_in + i];
                }
            }
            layer.refresh();
        } else {
            layer.b[..layer.fan_out].copy_from_slice(data);
        }
        true
    }
}

/// Zero gradients shaped like `layers`.
pub(crate) fn zero_grads(layers: &[Layer]) -> LayerGrads {
    layers
        .iter()
        .map(|l| (vec![0.0; l.wt.len()], vec![0.0; l.b.len()]))
        .collect()
}

/// The named tensor of `grads` (shaped like `p`) in PyTorch layout.
pub(crate) fn grad_tensor(p: &impl Params, grads: &LayerGrads, name: &str) -> Option<Vec<f32>> {
    let (l, is_w) = p.locate(name)?;
    let (dwt, db) = grads.get(l)?;
    Some(export(&p.layers()[l], dwt, db, is_w))
}

/// The momentum buffer of the named tensor of `p` in PyTorch layout; `None` before the first
/// step or for an unknown name.
pub(crate) fn momentum_tensor(p: &impl Params, opt: &Sgd, name: &str) -> Option<Vec<f32>> {
    let (l, is_w) = p.locate(name)?;
    let (bw, bb) = (opt.buffer(2 * l)?, opt.buffer(2 * l + 1)?);
    Some(export(&p.layers()[l], bw, bb, is_w))
}

/// One [`Sgd::update`] of `layers` (`S` = 2 × their number: the slots of the module docs)
/// by `grads`, then the transposed copies are refreshed. Allocation-free after the first
/// step.
///
/// # Panics
/// If `S != 2 · layers.len()`, or if `grads` or the momentum state have other shapes.
pub(crate) fn sgd_step<const S: usize>(opt: &mut Sgd, layers: &mut [Layer], grads: &LayerGrads) {
    assert_eq!(2 * layers.len(), S, "two slots per layer");
    assert_eq!(grads.len(), layers.len(), "gradients of another network");
    {
        let mut it = layers
            .iter_mut()
            .flat_map(|l| [&mut l.wt[..], &mut l.b[..]]);
        let mut params: [&mut [f32]; S] = std::array::from_fn(|_| it.next().expect("S slots"));
        let mut git = grads.iter().flat_map(|(w, b)| [&w[..], &b[..]]);
        let g: [&[f32]; S] = std::array::from_fn(|_| git.next().expect("S slots"));
        opt.update(&mut params, &g);
    }
    for layer in layers.iter_mut() {
        layer.refresh();
    }
}

/// Copies `src`'s parameters into `dst` (same shapes) without allocating.
///
/// # Panics
/// If the shapes differ.
pub(crate) fn copy_layers(dst: &mut [Layer], src: &[Layer]) {
    assert_eq!(dst.len(), src.len(), "copy_from: layer counts differ");
    for (d, s) in dst.iter_mut().zip(src) {
        d.wt.copy_from_slice(&s.wt);
        d.b.copy_from_slice(&s.b);
        d.w.copy_from_slice(&s.w);
    }
}
