//! summary.json (docs/model.md section 7).

use serde::Serialize;
use std::collections::BTreeMap;

/// Contents of summary.json.
#[derive(Clone, Debug, Serialize, Default)]
pub struct Summary {
    pub name: String,
    /// Peak mean plate stress [MPa] over the steps at dynamic balance (each plate's stress at
    /// least half the other's); null when no step was at balance (see `strength_reason`).
    pub strength_mpa: Option<f64>,
    /// Plate strain at the peak [-]; null with the strength.
    pub strain_at_peak: Option<f64>,
    /// `strain_at_peak` minus the toe strain (`curve::toe_strain`: the plate travel before the
    /// specimen loads linearly, seating and pore closing) [-]; null without a strength or a
    /// chord modulus.
    pub strain_at_peak_toe_corrected: Option<f64>,
    /// The toe strain itself [-]; null without a chord modulus.
    pub toe_strain: Option<f64>,
    /// Why `strength_mpa` is null (absent when it is not).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub strength_reason: Option<String>,
    /// Initial modulus [GPa]: chord between 10 % and 40 % of the peak, pre-peak; null when the
    /// curve rows at balance do not cross both levels before the peak (see `modulus_reason`).
    pub modulus_gpa: Option<f64>,
    /// Why `modulus_gpa` is null (absent when it is not).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub modulus_reason: Option<String>,
    pub particles: usize,
    /// Bonds at the start.
    pub bonds: u64,
    pub bonds_itz: u64,
    pub bonds_mortar: u64,
    pub bonds_aggregate: u64,
    pub broken_itz: u64,
    pub broken_mortar: u64,
    pub broken_aggregate: u64,
    pub steps: u64,
    /// Time step [s].
    pub dt: f64,
    /// Simulated time [s].
    pub time_s: f64,
    pub final_strain: f64,
    pub stop_reason: String,
    pub threads: usize,
    pub wall_seconds: f64,
    /// Stage name -> wall seconds.
    pub stage_seconds: BTreeMap<String, f64>,
    pub final_state_hash: String,
    /// Interaction evaluations per class over the run (work counters).
    pub interaction_evaluations: BTreeMap<String, u64>,
    /// Damage indicators.
    pub damage: super::damage::Damage,
    /// `numerics.density_scaling` of the run [-].
    pub density_scaling: f64,
    /// `numerics.adaptive_dt_gain` of the run [-] (1 = off).
    pub adaptive_dt_gain: f64,
    /// Adaptive density scaling: the mass it added over the particles' mass without it [-], and
    /// how many particles it made heavier. Absent when the gain is 1.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub added_mass_fraction: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub particles_scaled: Option<u64>,
    /// Inertial measure (`output::inertia`): mean |sigma_top - sigma_bottom| / mean sigma over
    /// the pre-peak rows from half the peak stress on [-]; a density-scaled run above
    /// `IMBALANCE_LIMIT` warns. Absent when the curve gives no such rows.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stress_imbalance_pre_peak: Option<f64>,
    /// Kinetic energy / plate work, largest over the same rows [-].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kinetic_to_work_pre_peak: Option<f64>,
    /// Kinetic energy / plate work at the peak [-].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kinetic_to_work_at_peak: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_pore_pressure_mpa: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean_pore_pressure_mpa: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fluid_mass_error: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fluid_remeshes: Option<u64>,
    /// Wet runs: wall seconds of this process's network rebuilds, the part of
    /// `stage_seconds.fluid_remesh` that is not the remesh criterion (which runs at every check
    /// step); not added to the stage total again.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fluid_rebuild_seconds: Option<f64>,
    /// Pressure solver (`cg` or `cholesky`), exchanges (flow solves) and mean CG iterations
    /// per exchange.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pressure_solver: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fluid_exchanges: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean_solver_iterations: Option<f64>,
    /// Fluid runs: cells whose pressure sits at the closure's cap (`Eos::p_max`, 1 GPa) in the
    /// final state. A cell at the cap does not follow its equation of state any more: its
    /// pressure, and the forces from it, are too low; the run warns on stderr.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cells_at_pressure_cap: Option<u64>,
    /// Fluid runs: curve.csv rows whose max_pore_pressure_mpa is at the cap.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub curve_rows_at_pressure_cap: Option<u64>,
    /// The signal that stopped the run (SIGINT 2, SIGTERM 15), if any; not written to the
    /// file (`stop_reason` says it), read by the command line for its exit code.
    #[serde(skip)]
    pub signal: Option<i32>,
}
