//! Numerics presets (`numerics.preset`): the one table of the knob values each preset stands
//! for. Retune here, and only here, after a new measured front (`mesofrac accuracy`, see
//! docs/accuracy.md); `Numerics::default()` takes the "standard" row, so the defaults of the
//! scene file and of the preset can never drift apart.
//!
//! A preset fills in only the keys the scene file does not give: explicit keys override it.
//! Physics-changing choices (density scaling, pore model, particle sizes) are never part of a
//! preset; a preset changes how accurately the same model is solved, not the model.

use serde::{Deserialize, Serialize};

/// Pressure solver.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum PressureSolver {
    Cholesky,
    Cg,
}

/// Name of a preset.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// Screening: f_c within 5 % of the reference on the measured front.
    Fast,
    /// The default (today's defaults; see [`STANDARD`] for how far it is from the reference).
    #[default]
    Standard,
    /// The fine setting `mesofrac accuracy` measures the others against.
    Reference,
}

impl Preset {
    pub const ALL: [Preset; 3] = [Preset::Fast, Preset::Standard, Preset::Reference];

    pub fn name(self) -> &'static str {
        match self {
            Preset::Fast => "fast",
            Preset::Standard => "standard",
            Preset::Reference => "reference",
        }
    }

    /// The knob values of this preset.
    pub fn values(self) -> &'static PresetValues {
        match self {
            Preset::Fast => &FAST,
            Preset::Standard => &STANDARD,
            Preset::Reference => &REFERENCE,
        }
    }
}

impl PressureSolver {
    /// The scene's spelling.
    pub fn name(self) -> &'static str {
        match self {
            PressureSolver::Cholesky => "cholesky",
            PressureSolver::Cg => "cg",
        }
    }
}

/// The `[numerics]` keys a preset sets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PresetValues {
    /// `numerics.dt_safety` [-].
    pub dt_safety: f64,
    /// `numerics.flow_interval` [steps].
    pub flow_interval: u32,
    /// `numerics.pressure_solver`.
    pub pressure_solver: PressureSolver,
    /// `numerics.pressure_tolerance` [-] (CG only).
    pub pressure_tolerance: f64,
    /// `numerics.remesh_distance` [fraction of radius_min].
    pub remesh_distance: f64,
    /// `numerics.remesh_check_interval` [steps].
    pub remesh_check_interval: u32,
}

/// Keys of `[numerics]` that a preset sets (the scene's spelling).
pub const KEYS: [&str; 6] = ["dt_safety", "flow_interval", "pressure_solver", "pressure_tolerance", "remesh_distance", "remesh_check_interval"];

/// Screening. Dry, measured on the 50 mm reference specimen at 100 1/s (4 realizations per
/// setting, docs/accuracy.md): dt_safety 0.9 gives f_c 2.4 % below the reference with 4.4 times
/// fewer steps. The flow solve runs every 4 steps: on the 20 mm wet specimen at 100 1/s (eight
/// realizations 1e-4 apart in dt per setting) flow_interval 4 gives f_c +1.5 +- 2.0 % of the
/// reference setting and mean stress and pore pressure curves within 0.6 and 1.0 % RMS of it
/// up to the peak (docs/accuracy.md, section 2), for a quarter of the standard preset's
/// exchanges. The other fluid keys stay at the standard values (their coarser values were not
/// measured with realizations that scatter as far as the fracture does).
pub const FAST: PresetValues = PresetValues {
    dt_safety: 0.9,
    flow_interval: 4,
    pressure_solver: PressureSolver::Cg,
    pressure_tolerance: 1e-10,
    remesh_distance: 0.1,
    remesh_check_interval: 10,
};

/// The default. Measured on the reference specimen at 100 1/s (4 realizations per setting,
/// docs/accuracy.md): dt_safety 0.3 gives f_c 0.6 +- 1.0 % below the reference, within the
/// 1 % bar of this preset; the earlier default 0.5 gave 3.1 +- 1.0 % below it (0.5 to 0.9 all
/// 2.4-3.1 % below), so the standard step is 0.3 at 1.7 times the steps of 0.5. The fluid keys,
/// on the 20 mm wet specimen at 100 1/s with 640 realizations per side (docs/accuracy.md,
/// section 2): the exchange every step (flow_interval 1) keeps f_c within -0.04 +- 0.28 % and
/// the strain at peak within -0.29 +- 0.39 % of the reference setting, the curves within 0.06
/// (stress) and 0.19 % (pore pressure) RMS to the peak; every other step (flow_interval 2, the
/// standard value until 2026-12-24) put the strain at peak 1.11 +- 0.37 % early, outside issue
/// 10's 1 % bar, for a sixth to a quarter less wet run time. A geometry check every 10 steps and CG
/// to 1e-10 move nothing that 640 runs resolve (CG to 1e-8 moves the strain at peak by +0.8 +-
/// 0.4 %, so the tolerance stays). `flow_interval = 2` gives the earlier standard preset's
/// numerics (its wet bits up to 367b9e2; the transport rounds differently since).
pub const STANDARD: PresetValues = PresetValues {
    dt_safety: 0.3,
    flow_interval: 1,
    pressure_solver: PressureSolver::Cg,
    pressure_tolerance: 1e-10,
    remesh_distance: 0.1,
    remesh_check_interval: 10,
};

/// The fine setting of the accuracy study. The solver is CG (at 1e-12; a solve that misses
/// it within its iteration limit falls back to Cholesky), as in the other rows: Cholesky, whose
/// bits depend on the CPU type, stays an explicit choice (`numerics.pressure_solver`). The
/// network's geometry follows the particles every step (`remesh_check_interval` 1), as in the
/// reference setting of docs/accuracy.md, section 2, whose strain at peak moves by about half
/// the standard preset's offset when only the geometry lags (before 2026-12-24 this preset
/// left that key at 10).
pub const REFERENCE: PresetValues = PresetValues {
    dt_safety: 0.2,
    flow_interval: 1,
    pressure_solver: PressureSolver::Cg,
    pressure_tolerance: 1e-12,
    remesh_distance: 0.05,
    remesh_check_interval: 1,
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_is_at_least_as_fine_as_standard_and_fast() {
        for p in [&FAST, &STANDARD] {
            assert!(REFERENCE.dt_safety <= p.dt_safety);
            assert!(REFERENCE.flow_interval <= p.flow_interval);
            assert!(REFERENCE.pressure_tolerance <= p.pressure_tolerance);
            assert!(REFERENCE.remesh_distance <= p.remesh_distance);
            assert!(REFERENCE.remesh_check_interval <= p.remesh_check_interval);
        }
        const { assert!(STANDARD.dt_safety <= FAST.dt_safety && STANDARD.flow_interval <= FAST.flow_interval) };
        const { assert!(FAST.dt_safety <= 1.0, "a valid numerics.dt_safety") };
    }
}
