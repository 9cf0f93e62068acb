//! The inertial measure of a run: how far the specimen is from static equilibrium before the
//! peak, read from the curve rows.
//!
//! The bond law has no rate in it, so everything a strain rate changes in this model comes
//! from inertia, and density scaling by s is an exact similarity (a dry run at rate r with
//! factor s is the unscaled run at r sqrt(s)). The measure that says whether a run, scaled or
//! not, is quasi-static is the one split Hopkinson bar tests use for dynamic equilibrium: the
//! stress imbalance between the two plates, the force that accelerates the specimen,
//!
//!   imbalance = mean |sigma_top - sigma_bottom| / mean sigma
//!
//! over the pre-peak rows from the first one at half the peak stress to the peak. On the
//! reference specimen it grows in proportion to the rate (0.007 at 1 1/s, 0.029 at 5, 0.056
//! at 10, 0.21 at 50 1/s) while f_c stays on its slow-rate plateau up to 5 1/s and is 4.8 %
//! above it at 10 1/s (docs/accuracy.md).
//!
//! The kinetic energy against the plate work, KE / W, is reported too (largest over the same
//! window, and at the peak) but is not the criterion: breaking bonds radiate kinetic energy at
//! any rate, so KE / W has a floor set by the fracture process (6 % on the small 10 mm specimen
//! from 2 to 8 1/s) that says nothing about inertia. The granular inertial number
//! I = rate d sqrt(rho / sigma) is not used either: about 3e-4 at 100 1/s on the reference
//! specimen, "quasi-static" for a granular flow, while f_c is 1.8 times the slow-rate value;
//! it measures particle-scale rearrangement, not the specimen-scale inertia.

use super::curve::CurveRow;

/// Limit of [`Inertia::imbalance`] above which a density-scaled run is reported as not
/// quasi-static: between the reference specimen's 5 1/s (0.029, f_c on the plateau) and
/// 10 1/s (0.056, f_c 4.8 % above it).
pub const IMBALANCE_LIMIT: f64 = 0.04;

/// The measure of one run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertia {
    /// mean |sigma_top - sigma_bottom| / mean sigma over the rows from half the peak stress
    /// to the peak [-].
    pub imbalance: f64,
    /// Largest kinetic energy / plate work over the same rows [-].
    pub kinetic_to_work_pre_peak: f64,
    /// Kinetic energy / plate work at the last row at or before the peak [-].
    pub kinetic_to_work_at_peak: f64,
}

/// The measure from the curve rows and the peak (stress [MPa], step); `None` when no row
/// before the peak reaches half the peak with positive stress and plate work.
pub fn measure(rows: &[CurveRow], peak_mpa: f64, peak_step: u64) -> Option<Inertia> {
    let pre: Vec<&CurveRow> = rows.iter().filter(|r| r.step <= peak_step).collect();
    let start = pre.iter().position(|r| r.stress_mpa >= 0.5 * peak_mpa && r.stress_mpa > 0.0)?;
    let window = &pre[start..];
    let diff: f64 = window.iter().map(|r| (r.stress_top_mpa - r.stress_bottom_mpa).abs()).sum();
    let mean: f64 = window.iter().map(|r| r.stress_mpa).sum();
    let ratio = |r: &CurveRow| (r.plate_work_j > 0.0).then(|| r.kinetic_energy_j / r.plate_work_j);
    let kinetic_to_work_pre_peak = window.iter().filter_map(|r| ratio(r)).fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))))?;
    let kinetic_to_work_at_peak = window.last().and_then(|r| ratio(r))?;
    Some(Inertia { imbalance: diff / mean, kinetic_to_work_pre_peak, kinetic_to_work_at_peak })
}

/// The stderr warning for a run with density scaling `s` whose imbalance exceeds the limit.
/// Unscaled runs are not warned about: their inertia is the physics being asked for.
pub fn warning(s: f64, imbalance: Option<f64>) -> Option<String> {
    let m = imbalance?;
    (s > 1.0 && m > IMBALANCE_LIMIT).then(|| {
        format!(
            "the plates' stresses differed by {:.1} % of the stress before the peak (limit {:.0} %) with numerics.density_scaling = {s}: the scaled run is not quasi-static, so the scaling changed the result (it behaves like an unscaled run at sqrt({s}) = {:.3} times the strain rate); lower the scaling",
            100.0 * m,
            100.0 * IMBALANCE_LIMIT,
            s.sqrt()
        )
    })
}

/// Limit of the mass that adaptive density scaling (`numerics.adaptive_dt_gain`) may add, as a
/// fraction of the particles' mass, before a run warns [-]. Adaptive scaling keeps the physical
/// loading rate (it is no similarity), so the imbalance says nothing about it; what it changes is
/// the specimen's inertia, by the added fraction (docs/accuracy.md, section 3).
pub const ADDED_MASS_LIMIT: f64 = 0.02;

/// The stderr warning for a run whose adaptive density scaling (gain `gain`) added more than
/// [`ADDED_MASS_LIMIT`] of the particle mass.
pub fn added_mass_warning(gain: f64, added: Option<f64>) -> Option<String> {
    let a = added?;
    (gain > 1.0 && a > ADDED_MASS_LIMIT).then(|| {
        format!(
            "numerics.adaptive_dt_gain = {gain} made the particles {:.1} % heavier in all (limit {:.0} %): the specimen's inertia changed by that much, which moves f_c where inertia carries part of it (dynamic rates); lower the gain",
            100.0 * a,
            100.0 * ADDED_MASS_LIMIT
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(step: u64, top: f64, bottom: f64, ke: f64, w: f64) -> CurveRow {
        CurveRow {
            step,
            stress_mpa: 0.5 * (top + bottom),
            stress_top_mpa: top,
            stress_bottom_mpa: bottom,
            kinetic_energy_j: ke,
            plate_work_j: w,
            ..Default::default()
        }
    }

    #[test]
    fn window_starts_at_half_the_peak_and_ends_at_it() {
        let rows = vec![
            row(0, 0.0, 0.0, 0.0, 0.0),
            row(10, 2.0, 0.0, 0.5, 1.0),    // start-up transient, outside the window
            row(20, 5.5, 4.5, 0.3, 10.0),   // half the peak: in
            row(30, 10.0, 10.0, 0.2, 20.0), // the peak
            row(40, 3.0, 9.0, 9.0, 30.0),   // post-peak, outside
        ];
        let m = measure(&rows, 10.0, 30).unwrap();
        assert_eq!(m.imbalance, 1.0 / 15.0);
        assert_eq!(m.kinetic_to_work_pre_peak, 0.03);
        assert_eq!(m.kinetic_to_work_at_peak, 0.01);
        assert!(warning(4.0, Some(m.imbalance)).unwrap().contains("6.7 %"));
        assert_eq!(warning(1.0, Some(m.imbalance)), None, "unscaled runs are not warned about");
        assert_eq!(warning(4.0, Some(0.01)), None);
        assert_eq!(measure(&rows[..1], 10.0, 0), None);
    }
}
