//! What the robot's sensors are: `[env.sensor]` (WORLDS.md §4), defaults that see everything.
//!
//! HEIGHT's sensors, every field written out ([`SensorConfig::height`]; CrowdNav++'s is
//! `range = 5.0` alone, [`SensorConfig::crowdnav_pp`]):
//!
//! ```toml
//! [env.sensor]
//! fov = 6.283185307179586                   # rad, (0, 2π], centred on the heading
//! # range = 5.0                             # m, centre distance − r_robot − r_human; absent = ∞
//! occlusion = { rays = 180, range = 25.0 }  # absent: nothing occludes
//! lidar = { rays = 180, range = 25.0 }      # absent: no lidar
//! unseen = "mask"                           # or "last_seen" (DS-RNN)
//! noise_std = 0.0                           # m, Gaussian noise on observed positions
//! ```

use std::f64::consts::TAU;

use serde::{Deserialize, Serialize};

use crate::error::SimError;

/// The robot's sensors. The default sees every human, everywhere, with no lidar: the
/// circle-crossing world of SPEC.md and CrowdNav.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    /// Field of view (rad), centred on the robot's heading; a human is in view when the angle
    /// between the heading and the direction to its centre is ≤ fov/2. Default 2π (all
    /// around: DS-RNN and CrowdNav++ use 360°; HEIGHT's rays go all around).
    pub fov: f64,
    /// Detection range (m) between edges: a human is in range when its centre distance −
    /// r_robot − r_human ≤ range (CrowdNav++: 5 m). Absent: unlimited (DS-RNN, CrowdNav).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub range: Option<f64>,
    /// Occlusion by ray casting (HEIGHT: 180 rays, range 25 m): a human in view and range
    /// is detected only when a ray hits it before any other human or obstacle edge (see
    /// [`crate::sensing::detect`]). Absent: nothing occludes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub occlusion: Option<Rays>,
    /// A lidar of obstacles and walls, humans excluded (HEIGHT: 180 rays, range 25 m).
    /// Absent: no lidar.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lidar: Option<Rays>,
    /// What the robot is given of a human it does not detect. Default: masked
    /// (CrowdNav++, HEIGHT).
    pub unseen: Unseen,
    /// Standard deviation (m) of the Gaussian noise added to each observed position and
    /// axis ([`crate::sensing::PositionNoise`]). Default 0: no protocol has sensor noise.
    pub noise_std: f64,
}

impl Default for SensorConfig {
    fn default() -> SensorConfig {
        SensorConfig {
            fov: TAU,
            range: None,
            occlusion: None,
            lidar: None,
            unseen: Unseen::Mask,
            noise_std: 0.0,
        }
    }
}

/// A fan of rays all around the robot: ray k at angle k·2π/rays counter-clockwise from the
/// heading (HEIGHT: 180 rays 2° apart, 25 m).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rays {
    /// Number of rays (≥ 1).
    pub rays: u32,
    /// How far a ray reaches (m, > 0, finite).
    pub range: f64,
}

impl Rays {
    /// HEIGHT's fan: 180 rays, 2° apart, 25 m.
    pub const HEIGHT: Rays = Rays {
        rays: 180,
        range: 25.0,
    };

    /// Checks `rays ≥ 1` and a finite positive range; `field` is the table's config path.
    pub fn validate(&self, field: &str) -> Result<(), SimError> {
        if self.rays == 0 {
            return Err(SimError::invalid(
                &format!("{field}.rays"),
                0,
                "at least 1 ray (HEIGHT: 180); leave the table out for none",
            ));
        }
        if !(self.range.is_finite() && self.range > 0.0) {
            return Err(SimError::invalid(
                &format!("{field}.range"),
                self.range,
                "a finite distance > 0 (m; HEIGHT: 25)",
            ));
        }
        Ok(())
    }
}

/// What the robot is given of an undetected human.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Unseen {
    /// Left out behind a mask (CrowdNav++: padded with 15, `visible_masks`; HEIGHT).
    #[default]
    Mask,
    /// DS-RNN: the last seen state, extrapolated at constant velocity
    /// ([`crate::sensing::LastSeen`]), no mask.
    LastSeen,
}

impl SensorConfig {
    /// CrowdNav++'s sensor: 360° and 5 m between edges, no occlusion, no lidar.
    pub fn crowdnav_pp() -> SensorConfig {
        SensorConfig {
            range: Some(5.0),
            ..SensorConfig::default()
        }
    }

    /// HEIGHT's sensors: 360°, occlusion by 180 rays and a 180-ray lidar, both 25 m.
    pub fn height() -> SensorConfig {
        SensorConfig {
            occlusion: Some(Rays::HEIGHT),
            lidar: Some(Rays::HEIGHT),
            ..SensorConfig::default()
        }
    }

    /// Whether this is the default sensor (sees everything, no lidar).
    pub fn is_default(&self) -> bool {
        *self == SensorConfig::default()
    }

    /// Checks every field; `field` is the table's config path (`env.sensor`).
    pub fn validate(&self, field: &str) -> Result<(), SimError> {
        if !(self.fov > 0.0 && self.fov <= TAU) {
            return Err(SimError::invalid(
                &format!("{field}.fov"),
                self.fov,
                "an angle in (0, 2π] rad (2π = 6.283185307179586 sees all around)",
            ));
        }
        if let Some(r) = self.range
            && (r.is_nan() || r < 0.0)
        {
            return Err(SimError::invalid(
                &format!("{field}.range"),
                r,
                "a distance ≥ 0 (m, between edges; CrowdNav++: 5), or absent for unlimited",
            ));
        }
        if let Some(o) = &self.occlusion {
            o.validate(&format!("{field}.occlusion"))?;
        }
        if let Some(l) = &self.lidar {
            l.validate(&format!("{field}.lidar"))?;
        }
        if !(self.noise_std >= 0.0 && self.noise_std.is_finite()) {
            return Err(SimError::invalid(
                &format!("{field}.noise_std"),
                self.noise_std,
                "a finite standard deviation ≥ 0 (m; 0 = no noise)",
            ));
        }
        Ok(())
    }
}
