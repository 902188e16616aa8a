//! What the robot keeps of humans it does not see: DS-RNN's last seen state extrapolated at
//! constant velocity ([`LastSeen`]), and optional Gaussian position noise ([`PositionNoise`]).

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::state::ObservableState;

/// DS-RNN's state of a human never seen yet: (15, 15), at rest, radius 0.3 m
/// (`update_last_human_states` with `reset`), far outside its 6 m circle.
pub const NEVER_SEEN: ObservableState = ObservableState {
    px: 15.0,
    py: 15.0,
    vx: 0.0,
    vy: 0.0,
    radius: 0.3,
};

/// DS-RNN's "last seen, extrapolated" memory (`CrowdSimDict.update_last_human_states`): per
/// human, the observable state when detected; while undetected, the last one moved on at its
/// last velocity, p ← p + v·Δt per update. A human unseen since the episode's reset holds
/// [`NEVER_SEEN`] (velocity 0, so it stays there).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LastSeen {
    states: Vec<ObservableState>,
}

impl LastSeen {
    /// An empty memory (call [`LastSeen::reset`] at each episode's start).
    pub fn new() -> LastSeen {
        LastSeen::default()
    }

    /// The episode's first update: each detected human as observed, the others
    /// [`NEVER_SEEN`]. `humans` and `mask` have one entry per human.
    pub fn reset(&mut self, humans: &[ObservableState], mask: &[bool]) {
        self.states.clear();
        self.states.extend(
            humans
                .iter()
                .zip(mask)
                .map(|(h, &seen)| if seen { *h } else { NEVER_SEEN }),
        );
    }

    /// Every later step, after the world moved by `dt` (s): detected humans are stored as
    /// observed; the others are extrapolated at their stored velocity. A world with more
    /// humans than the memory adds them as [`NEVER_SEEN`] first.
    pub fn update(&mut self, humans: &[ObservableState], mask: &[bool], dt: f64) {
        if self.states.len() < humans.len() {
            self.states.resize(humans.len(), NEVER_SEEN);
        }
        self.states.truncate(humans.len());
        for ((s, h), &seen) in self.states.iter_mut().zip(humans).zip(mask) {
            if seen {
                *s = *h;
            } else {
                s.px += s.vx * dt;
                s.py += s.vy * dt;
            }
        }
    }

    /// What the robot is given: one state per human, no mask.
    pub fn states(&self) -> &[ObservableState] {
        &self.states
    }
}

/// Gaussian noise on observed positions: each axis of each position gets an independent
/// N(0, σ²) draw (Box–Muller over a ChaCha8 stream), so a seed gives the same noise on every
/// host. No protocol has it (WORLDS.md §4); seed it per episode (e.g. `mix(seed, stream)`).
#[derive(Clone, Debug)]
pub struct PositionNoise {
    rng: ChaCha8Rng,
    std: f64,
}

impl PositionNoise {
    /// A noise stream of standard deviation `std` (m) from `seed`.
    pub fn new(seed: u64, std: f64) -> PositionNoise {
        PositionNoise {
            rng: ChaCha8Rng::seed_from_u64(seed),
            std,
        }
    }

    /// Adds noise to every human's position in place (velocity and radius untouched).
    /// With σ = 0 nothing changes and nothing is drawn.
    pub fn apply(&mut self, humans: &mut [ObservableState]) {
        if self.std == 0.0 {
            return;
        }
        for h in humans {
            let (zx, zy) = self.normal_pair();
            h.px += self.std * zx;
            h.py += self.std * zy;
        }
    }

    /// Two independent standard normals (Box–Muller).
    fn normal_pair(&mut self) -> (f64, f64) {
        let u1: f64 = 1.0 - self.rng.random::<f64>();
        let u2: f64 = self.rng.random();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        (r * c, r * s)
    }
}
