//! Loading: the top plate moves down at v = strain_rate * height (optionally ramped linearly
//! over `ramp_time`), the bottom plate stays. Stress, peak and stop rules are the monitor's
//! (`crate::dem::monitor`).

use super::gather::PlateForces;
use crate::state::State;

/// Loading parameters from the scene.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadingParams {
    /// Final top plate speed [m/s] (> 0, moving down).
    pub speed: f64,
    /// Linear ramp [s].
    pub ramp_time: f64,
    pub max_strain: f64,
    pub stop_after_peak_ratio: f64,
    pub max_steps: u64,
    /// The after-peak rule waits this long [s]: two transits of the P wave across the
    /// specimen, so that early transients cannot end a run.
    pub settle_time: f64,
    /// Time constant of the stress filter of the after-peak rule [s]: one wave transit.
    pub filter_time: f64,
}

/// Plate speed at time t [m/s].
pub fn speed_at(l: &LoadingParams, t: f64) -> f64 {
    if l.ramp_time > 0.0 && t < l.ramp_time { l.speed * t / l.ramp_time } else { l.speed }
}

/// Moves the top plate over one step and books the plate's work.
pub fn move_plates(s: &mut State, l: &LoadingParams, forces: PlateForces) {
    if s.plates.active == 0 {
        return;
    }
    let dt = s.counters.dt;
    let v = speed_at(l, s.counters.time + 0.5 * dt);
    s.plates.top_velocity = -v;
    s.plates.top_y -= v * dt;
    s.counters.plate_work += forces.top * v * dt;
}

/// Top plate displacement after time t [m]: the integral of the (ramped) speed.
pub fn displacement_at(l: &LoadingParams, t: f64) -> f64 {
    if l.ramp_time > 0.0 && t < l.ramp_time {
        0.5 * l.speed * t * t / l.ramp_time
    } else if l.ramp_time > 0.0 {
        l.speed * (t - 0.5 * l.ramp_time)
    } else {
        l.speed * t
    }
}
