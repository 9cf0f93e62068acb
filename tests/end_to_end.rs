//! A small specimen runs to failure with a peak and softening; hard cases stay finite.

mod common;
use common::*;
use mesofrac::builders::small_scene_text;
use mesofrac::dem::monitor::Stop;
use mesofrac::scene::Scene;

/// The small dry specimen (seed 3, 100 1/s, default micro-parameters) peaks and softens until
/// the after-peak rule stops it. Measured in this tree: peak 2.456 MPa at strain 0.372 %,
/// 183 of 1364 bonds broken. The bounds are those values within 10 % (peak) and 20 % (strain at
/// peak), so that a legitimate model change passes and a broken law does not.
#[test]
fn small_specimen_peaks_and_softens() {
    let mut j = job(&small_scene_text(3, 100.0));
    let stop = j.advance(None, |_| {}).unwrap();
    assert_eq!(stop, Some(Stop::AfterPeak), "stopped by {stop:?}");
    let c = &j.state.counters;
    let peak = c.peak_stress;
    assert!((peak / 2.456e6 - 1.0).abs() < 0.10, "peak {peak} Pa, measured before 2.456e6 Pa");
    assert!((c.strain_at_peak / 3.72e-3 - 1.0).abs() < 0.20, "strain at peak {}, measured before 3.72e-3", c.strain_at_peak);
    assert!(c.strain_at_peak < j.state.strain());
    // the run ended below the after-peak ratio of the scene (the default, read not retyped)
    let ratio = j.scene.loading.stop_after_peak_ratio;
    assert_eq!(ratio, Scene::default().loading.stop_after_peak_ratio);
    let last = j.curve.last().unwrap();
    assert!(last.stress_mpa < ratio * peak * 1e-6 + 1e-9, "last stress {} MPa vs {ratio} x peak", last.stress_mpa);
    // failure is damage: at least the bonds / 200 of the damage rule broke, and far more here
    let (broken, bonds) = (c.broken.iter().sum::<u64>(), c.bonds_initial.iter().sum::<u64>());
    assert!(broken > bonds / 20, "bonds broke: {:?} of {:?}", c.broken, c.bonds_initial);
    // the curve rises before the peak: stress at half the peak strain is well above zero
    let half = j.curve.iter().find(|r| r.strain >= 0.5 * c.strain_at_peak).unwrap();
    assert!(half.stress_mpa > 0.2 * peak * 1e-6, "pre-peak stress {}", half.stress_mpa);
}

#[test]
fn pulverised_at_1000_per_second_stays_finite() {
    let mut sc = scene(&small_scene_text(5, 1000.0));
    sc.loading.max_strain = 0.05;
    sc.loading.stop_after_peak_ratio = 0.0;
    let mut j = job_of(sc);
    let stop = j.advance(None, |_| {}).unwrap();
    assert_eq!(stop, Some(Stop::MaxStrain));
    j.state.canonicalize().expect("no NaN anywhere");
    let c = &j.state.counters;
    let ke = j.pipeline.last.kinetic_energy;
    assert!(ke.is_finite() && ke <= c.plate_work, "kinetic {ke} J vs work {} J", c.plate_work);
    let broken: u64 = c.broken.iter().sum();
    let bonds: u64 = c.bonds_initial.iter().sum();
    assert!(broken as f64 > 0.3 * bonds as f64, "pulverised: {broken} of {bonds} bonds broken");
}

#[test]
fn time_step_at_the_safety_limit_is_stable() {
    let mut sc = scene(&small_scene_text(5, 200.0));
    sc.numerics.dt_safety = 1.0;
    let mut j = job_of(sc);
    let r = j.advance(Some(3000), |_| {});
    assert!(r.is_ok(), "{:?}", r.err());
    j.state.canonicalize().unwrap();
}

#[test]
fn time_step_far_beyond_the_limit_is_detected() {
    let base = job(&small_scene_text(5, 200.0));
    let dt = base.state.counters.dt;
    let mut sc = scene(&small_scene_text(5, 200.0));
    sc.numerics.dt = 20.0 * dt;
    let mut j = job_of(sc);
    let e = j.advance(Some(5000), |_| {}).unwrap_err();
    assert_eq!(e.exit_code(), 1);
    let m = e.to_string();
    assert!(m.contains("unstable") && m.contains("numerics.dt"), "{m}");
    assert!(j.state.counters.step < 5000, "detected early, at step {}", j.state.counters.step);
}
