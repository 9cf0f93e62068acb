//! The monitor (the last stage of every step): the plate stress from the plate forces, the
//! peak, and the stop rules.
//!
//! - Stress: the mean of the two plates' forces over the specimen's cross-section
//!   (width x thickness) [Pa].
//! - Peak: the largest stress over the steps near dynamic balance (each plate reading at least
//!   half the other), with its strain and step.
//! - Stop: `loading.max_strain`, `loading.max_steps`, the after-peak rule (the stress low-pass
//!   filtered over one wave transit has fallen below `stop_after_peak_ratio` of its peak, with
//!   at least bonds / 200 bonds broken since that peak and after `settle_time`), and the
//!   instability guards (non-finite values; kinetic energy above twice the plate work plus a
//!   floor).

use super::gather::PlateForces;
use super::loading::LoadingParams;
use crate::state::State;

/// Why a run stopped.
#[derive(Clone, Debug, PartialEq)]
pub enum Stop {
    MaxStrain,
    AfterPeak,
    MaxSteps,
    /// Numerical instability, with a message for the user.
    Unstable(String),
}

impl Stop {
    pub fn describe(&self) -> String {
        match self {
            Stop::MaxStrain => "reached loading.max_strain".into(),
            Stop::AfterPeak => "stress fell below loading.stop_after_peak_ratio x peak".into(),
            Stop::MaxSteps => "reached loading.max_steps".into(),
            Stop::Unstable(m) => format!("unstable: {m}"),
        }
    }
}

/// What the monitor saw in one step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Observation {
    /// Mean plate stress [Pa].
    pub stress: f64,
    pub stress_top: f64,
    pub stress_bottom: f64,
    /// Plate strain [-].
    pub strain: f64,
    /// Kinetic energy [J].
    pub kinetic_energy: f64,
}

/// Stress from plate forces [Pa].
pub fn observe(s: &State, forces: PlateForces, kinetic_energy: f64) -> Observation {
    let area = s.width * s.thickness;
    let (top, bottom) = if area > 0.0 { (forces.top / area, forces.bottom / area) } else { (0.0, 0.0) };
    Observation { stress: 0.5 * (top + bottom), stress_top: top, stress_bottom: bottom, strain: s.strain(), kinetic_energy }
}

/// Updates the peak and checks the stop rules; `energy_floor` [J] is the tolerance of the
/// kinetic-energy bound.
pub fn monitor(s: &mut State, l: &LoadingParams, o: &Observation, energy_floor: f64) -> Option<Stop> {
    if !o.kinetic_energy.is_finite() || !o.stress.is_finite() {
        return Some(Stop::Unstable(format!(
            "non-finite kinetic energy or stress at step {}; the time step dt = {:.3e} s is too large (lower numerics.dt or numerics.dt_safety)",
            s.counters.step, s.counters.dt
        )));
    }
    if o.kinetic_energy > 2.0 * s.counters.plate_work + energy_floor {
        return Some(Stop::Unstable(format!(
            "kinetic energy {:.3e} J exceeds the work done by the plate {:.3e} J at step {}; the time step dt = {:.3e} s is too large (lower numerics.dt or numerics.dt_safety)",
            o.kinetic_energy, s.counters.plate_work, s.counters.step, s.counters.dt
        )));
    }
    if s.plates.active == 0 {
        return None;
    }
    let c = &mut s.counters;
    // The peak and the after-peak rule use only steps near dynamic equilibrium (each plate's
    // stress at least half the other's): the impact transient while the stress wave crosses
    // the specimen (bottom plate reads nothing) and plate chatter (top plate momentarily free)
    // are neither strength nor failure.
    let balanced = o.stress_bottom >= 0.5 * o.stress_top && o.stress_top >= 0.5 * o.stress_bottom && o.stress > 0.0;
    if o.stress > c.peak_stress && balanced {
        c.peak_stress = o.stress;
        c.strain_at_peak = o.strain;
        c.peak_step = c.step;
    }
    if o.strain >= l.max_strain {
        return Some(Stop::MaxStrain);
    }
    if l.max_steps > 0 && c.step >= l.max_steps {
        return Some(Stop::MaxSteps);
    }
    // After-peak rule on the stress low-pass filtered over one wave transit (exponential
    // average, one scalar of state): wave reflections make the raw plate stress oscillate by
    // tens of percent, which must not end a run on the plateau.
    let w = if l.filter_time > 0.0 { (c.dt / l.filter_time).min(1.0) } else { 1.0 };
    c.filtered_stress += w * (o.stress - c.filtered_stress);
    let broken: u64 = c.broken.iter().sum();
    if c.filtered_stress > c.filtered_peak {
        c.filtered_peak = c.filtered_stress;
        c.broken_at_filtered_peak = broken;
    }
    // softening is damage: a stress drop with (almost) no bond failing since the peak is a
    // transient (plate seating, wave reflections), not failure
    let bonds: u64 = c.bonds_initial.iter().sum();
    let damaged_since_peak = broken >= c.broken_at_filtered_peak + (bonds / 200).max(1);
    if l.stop_after_peak_ratio > 0.0
        && damaged_since_peak
        && c.time >= l.settle_time
        && c.peak_stress > 0.0
        && o.strain > c.strain_at_peak
        && c.filtered_stress < l.stop_after_peak_ratio * c.filtered_peak
    {
        return Some(Stop::AfterPeak);
    }
    None
}
