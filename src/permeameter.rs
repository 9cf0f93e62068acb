//! The permeameter: the simulated permeability test behind the `permeability` command (the
//! solver it uses is `fluid::permeability`).
//!
//! `mesofrac permeability SCENE [--out DIR] [--calibrate KAPPA]`: the particles of the scene's
//! specimen are fixed, a pressure drop is applied between the left and right faces (top and
//! bottom sealed), the steady flow through the pore network is solved with faer, and
//! kappa = Q mu L / (A dp) is reported. `--calibrate` finds the residual aperture w0 that gives
//! a target kappa (the published value for this concrete is 4e-16 m^2).

use crate::coupling::network_without_plates;
use crate::error::{Error, Result};
use crate::fluid::permeability::{FlowAxis, calibrate_w0, permeability};
use crate::fluid::pressure::{LinearSolver, SpdSolver};
use crate::scene::{PoreModel, Scene};
use crate::specimen;
use serde::Serialize;
use std::path::Path;

/// Contents of permeability.json.
#[derive(Clone, Debug, Serialize)]
pub struct PermeabilityReport {
    /// Intrinsic permeability [m^2].
    pub kappa_m2: f64,
    pub pore_model: String,
    /// w0 used (after calibration when asked) [m].
    pub residual_aperture: f64,
    pub pressure_drop_pa: f64,
    /// Flow through the outlet [m^3/s].
    pub flow_m3_s: f64,
    pub length_m: f64,
    pub area_m2: f64,
    pub cells: usize,
    pub channels: usize,
    pub particles: usize,
    /// Target of --calibrate, if given [m^2].
    pub calibrated_for_kappa_m2: Option<f64>,
    pub seconds: f64,
}

/// The largest `--dp` taken [Pa].
pub const MAX_PRESSURE_DROP: f64 = 1e9;

/// Runs the permeability mode.
pub fn run(scene_path: &Path, out: Option<&Path>, dp: f64, calibrate: Option<f64>, force: bool) -> Result<PermeabilityReport> {
    let t0 = std::time::Instant::now();
    let scene = Scene::load(scene_path)?;
    // the flow is linear in dp (kappa does not depend on it); above 1 GPa, far beyond what
    // concrete holds, a drop is a typing error
    if !(dp.is_finite() && dp > 0.0 && dp <= MAX_PRESSURE_DROP) {
        return Err(Error::input(format!("--dp {dp:e}; allowed: a pressure drop in (0, {MAX_PRESSURE_DROP:e}] Pa")));
    }
    if let Some(k) = calibrate
        && !(k.is_finite() && k > 0.0)
    {
        return Err(Error::input(format!("--calibrate {k:e}; allowed: a permeability > 0 m^2")));
    }
    if let Some(o) = out {
        crate::files::refuse_non_directory(o)?;
    }
    if let Some(o) = out
        && o.join("permeability.json").exists()
        && !force
    {
        return Err(Error::input(format!("{}: permeability.json exists; pass --force to overwrite", o.display())));
    }
    let sp = specimen::build(&scene)?;
    let mut state = specimen::initial_state(&scene, &sp)?;
    state.plates.active = 0;
    let open = crate::fluid::mesh::BOUNDARY_LEFT | crate::fluid::mesh::BOUNDARY_RIGHT;
    let mut net = network_without_plates(&scene, &state, open).map_err(Error::check)?;
    let mut solver = SpdSolver::new();
    let mu = scene.fluid.water_viscosity;
    let (w0, res) = match calibrate {
        Some(k) => {
            let (w0, _) = calibrate_w0(&mut net, k, FlowAxis::X, &mut solver, LinearSolver::Cholesky).map_err(Error::check)?;
            // a residual aperture wider than the smallest particle is no longer a slit between
            // two touching particles: the network cannot have that permeability
            let r_min = scene.specimen.radius_min;
            if w0 > r_min {
                return Err(Error::input(format!(
                    "--calibrate {k:e}: it takes a residual aperture w0 = {w0:.3e} m, wider than the smallest particle radius ({r_min:e} m); allowed: a permeability this network reaches with w0 <= radius_min"
                )));
            }
            let r = permeability(&net, FlowAxis::X, dp, mu, &mut solver, LinearSolver::Cholesky).map_err(Error::check)?;
            (w0, r)
        }
        None => {
            let r = permeability(&net, FlowAxis::X, dp, mu, &mut solver, LinearSolver::Cholesky).map_err(Error::check)?;
            (scene.fluid.residual_aperture, r)
        }
    };
    let report = PermeabilityReport {
        kappa_m2: res.kappa,
        pore_model: if scene.fluid.pore_model == PoreModel::Merged { "merged".into() } else { "triangle".into() },
        residual_aperture: w0,
        pressure_drop_pa: dp,
        flow_m3_s: res.flow,
        length_m: res.length,
        area_m2: res.area,
        cells: net.n_cells(),
        channels: net.n_channels(),
        particles: state.particles.len(),
        calibrated_for_kappa_m2: calibrate,
        seconds: t0.elapsed().as_secs_f64(),
    };
    if let Some(o) = out {
        std::fs::create_dir_all(o).map_err(|e| Error::io(o, e))?;
        let json = serde_json::to_string_pretty(&report).map_err(|e| Error::check(e.to_string()))?;
        crate::output::atomic_write(&o.join("permeability.json"), json.as_bytes())?;
        state.fluid.network = net;
        crate::output::pictures::network_picture(&o.join("network.png"), &state)?;
    }
    Ok(report)
}
