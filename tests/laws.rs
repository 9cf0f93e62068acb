//! Closed-form checks of the DEM's rules (issue 14): local damping, the plate contact, the
//! time-step estimate and its stability limit, and the stress monitor's peak and stop rules.
//! Each test states its formula; each expected value is computed from it, never retyped.

use mesofrac::builders::{disks, free_pipeline, free_state, mortar_scene};
use mesofrac::dem::collide::Adjacency;
use mesofrac::dem::gather::PlateForces;
use mesofrac::dem::gather::{ForceInputs, particle_force};
use mesofrac::dem::law::ContactLaw;
use mesofrac::dem::loading::LoadingParams;
use mesofrac::dem::monitor::{Observation, Stop, monitor, observe};
use mesofrac::dem::timestep::critical_step;
use mesofrac::scene::Scene;
use mesofrac::state::{BondClass, Interactions, Kind, Phase, State};

/// Particle radius of the two-particle tests [m].
const R: f64 = 1.0e-4;

/// Two bonded mortar particles at rest at their reference distance 2 R along x, with local
/// damping `alpha`; returns the state (plates off) and K_n, m.
fn bonded_pair(alpha: f64) -> (State, mesofrac::pipeline::Pipeline, f64, f64) {
    let scene = mortar_scene(alpha);
    let s = free_state(&scene, &disks(&[(0.0, 0.0, R), (2.0 * R, 0.0, R)]));
    assert_eq!(s.interactions.len(), 1);
    assert_eq!(s.interactions.kind[0], Kind::Bond as u32);
    let (kn, m) = (s.interactions.kn[0], s.particles.mass[0]);
    (s, free_pipeline(&scene), kn, m)
}

/// Successive extrema of the bond's stretch u = (x_j - x_i) - 2 R over `steps` steps: the
/// stretch where the relative velocity changes sign.
fn stretch_extrema(s: &mut State, pipe: &mut mesofrac::pipeline::Pipeline, steps: usize) -> Vec<f64> {
    let mut out = Vec::new();
    let mut v_prev = s.particles.vx[1] - s.particles.vx[0];
    for _ in 0..steps {
        let u_before = s.particles.x[1] - s.particles.x[0] - 2.0 * R;
        pipe.step(s);
        let v = s.particles.vx[1] - s.particles.vx[0];
        if v_prev != 0.0 && v.signum() != v_prev.signum() {
            // leapfrog: the velocity turned between the half steps around this position
            out.push(u_before);
        }
        v_prev = v;
    }
    out
}

/// Local non-viscous damping (Cundall; YADE NewtonIntegrator): the force is scaled by (1 - a)
/// while the mass moves towards equilibrium and by (1 + a) while it moves away. For a mass on
/// a linear spring k the work over the two quarters of a half cycle gives
/// (1 - a) k A_0^2 / 2 = (1 + a) k A_1^2 / 2, so per half cycle the energy falls by
/// (1 - a)/(1 + a) and the amplitude by sqrt((1 - a)/(1 + a)); per full cycle the amplitude
/// falls by (1 - a)/(1 + a). (The issue writes "(1 - a)/(1 + a) of the amplitude per half
/// cycle"; the closed form above is per full cycle.) The symmetric bonded pair is exactly one
/// mass m on a spring 2 K_n for each particle. Tolerance 0.1 % per half cycle (measured: at
/// most 0.043 % at a = 0.2, 0.005 % at a = 0.05): the force's sign is judged at the mid-step
/// velocity, so the switch between (1 - a) and (1 + a) lands within one step (50 steps per
/// half period here), and the sampled extremum misses the true one by O((omega dt)^2).
#[test]
fn local_damping_decrement_per_half_cycle() {
    for alpha in [0.05, 0.2] {
        let (mut s, mut pipe, kn, m) = bonded_pair(alpha);
        let period = 2.0 * std::f64::consts::PI * (m / (2.0 * kn)).sqrt();
        s.counters.dt = period / 100.0;
        // a stretch well below the tensile limit
        let a0 = 0.5 * s.interactions.tensile_limit[0] / kn;
        s.particles.x[1] += a0;
        let ext = stretch_extrema(&mut s, &mut pipe, 800);
        assert!(ext.len() >= 12, "{} extrema", ext.len());
        let half = ((1.0 - alpha) / (1.0 + alpha)).sqrt();
        let mut amp = vec![a0];
        amp.extend(ext.iter().map(|u| u.abs()));
        for k in 0..10 {
            let ratio = amp[k + 1] / amp[k];
            assert!((ratio - half).abs() < 1e-3 * half, "alpha {alpha}: half cycle {k}: ratio {ratio} vs sqrt((1-a)/(1+a)) = {half}");
            // extrema alternate in sign: the mass swings through equilibrium
            assert!(ext[k] * ext[k + 1] < 0.0);
        }
        let full = amp[10] / amp[8];
        let want = (1.0 - alpha) / (1.0 + alpha);
        assert!((full - want).abs() < 2e-3 * want, "alpha {alpha}: full cycle {full} vs (1-a)/(1+a) = {want}");
    }
}

/// Plate contact: a particle of radius r overlapping a plate by delta gets F = K_wall delta
/// along the plate normal, K_wall = 2 E r with E the particle's phase modulus (mortar E, the
/// aggregate E times its young factor), compression only; the plate totals book the same force.
#[test]
fn plate_contact_force_is_two_e_r_times_overlap() {
    let scene = Scene::default();
    let law = ContactLaw::from_scene(&scene);
    let e_mortar = scene.materials.mortar.young;
    let a = &scene.aggregate;
    let e_agg = a.young_factor.unwrap_or(a.strength_factor) * e_mortar;
    assert_eq!(law.plate_young, [e_mortar, e_agg]);
    let mut adj = Adjacency::default();
    adj.build(1, &Interactions::default());
    let (top, bottom) = (1.0e-3, 0.0);
    let inp = ForceInputs { adj: &adj, pair: &[], plates: Some((top, bottom)), plate_young: law.plate_young, external: None };
    let r = 2.0e-4;
    for (phase, e) in [(Phase::Mortar, e_mortar), (Phase::Aggregate, e_agg)] {
        let k_wall = 2.0 * e * r;
        for delta in [1e-9, 3e-7, 2e-6] {
            // against the top plate: pushed down
            let (f, pf) = particle_force(0, inp.adj.of(0), top - r + delta, r, || phase as u32, &inp);
            let want = k_wall * delta;
            assert!((f[1] + want).abs() <= 1e-9 * want, "{phase:?} top: {} vs {}", f[1], -want);
            assert!((pf.top - want).abs() <= 1e-9 * want && pf.bottom == 0.0);
            assert_eq!((f[0], f[2]), (0.0, 0.0));
            // against the bottom plate: pushed up
            let (f, pf) = particle_force(0, inp.adj.of(0), bottom + r - delta, r, || phase as u32, &inp);
            assert!((f[1] - want).abs() <= 1e-9 * want, "{phase:?} bottom: {} vs {want}", f[1]);
            assert!((pf.bottom - want).abs() <= 1e-9 * want && pf.top == 0.0);
        }
        // a gap pulls nothing
        let (f, pf) = particle_force(0, inp.adj.of(0), 0.5 * (top + bottom), r, || phase as u32, &inp);
        assert_eq!((f[1], pf), (0.0, PlateForces::default()));
    }
    // and the plates' stiffness reaches the time step: a particle on a plate has K = 2 E r
    let state = plate_particle_state(&scene, r);
    let dt = mesofrac::dem::timestep::stable_step(&state, &law);
    let want = (state.particles.mass[0] / (2.0 * e_mortar * r)).sqrt();
    assert!((dt - want).abs() <= 1e-12 * want, "dt {dt} vs sqrt(m / 2 E r) = {want}");
}

/// One free mortar particle of radius r resting on the bottom plate of a 1 mm gap.
fn plate_particle_state(scene: &Scene, r: f64) -> State {
    let mut s = State::default();
    s.particles.push(0.0, r, r, scene.particle_density(), Phase::Mortar, 0);
    s.plates.active = 1;
    (s.plates.top_y, s.plates.top_y0) = (1.0e-3, 1.0e-3);
    s
}

/// Time step estimate (src/dem/timestep.rs): dt_est = min_i sqrt(m_i / K_i), K_i the sum of
/// the normal stiffnesses on particle i plus any extra (plates, fluid). For the bonded pair
/// that is sqrt(m / K_n). The leapfrog (central difference) is stable for omega dt < 2; the
/// pair's relative motion has omega = sqrt(2 K_n / m), so the true limit is
/// dt_crit = 2 / omega = sqrt(2) dt_est: the estimate is conservative by sqrt(2). Checked by
/// running undamped at 0.98 dt_crit (the stretch stays bounded) and at 1.02 dt_crit (it grows
/// by more than 100 times within 20 steps: |lambda| = 1.49 per step).
#[test]
fn time_step_estimate_and_leapfrog_stability_limit() {
    let (s, _, kn, m) = bonded_pair(0.0);
    let est = critical_step(&s.particles, &s.interactions, |_| 0.0).unwrap();
    assert_eq!(est, (m / kn).sqrt());
    let extra = 0.5 * kn;
    let with_plate = critical_step(&s.particles, &s.interactions, |q| if q == 1 { extra } else { 0.0 }).unwrap();
    assert_eq!(with_plate, (m / (kn + extra)).sqrt());
    // a candidate (not touching) carries no stiffness; with nothing touching there is no estimate
    let mut c = Interactions::default();
    c.push(0, 1, Kind::Candidate, mesofrac::state::BondClass::Mortar, 2.0 * R, kn, 0.0, 0.0, 0.0);
    assert_eq!(critical_step(&s.particles, &c, |_| 0.0), None);

    let dt_crit = 2.0 / (2.0 * kn / m).sqrt();
    assert!((dt_crit - 2f64.sqrt() * est).abs() <= 1e-12 * dt_crit);
    let growth = |factor: f64, steps: usize| {
        let (mut s, mut pipe, kn, _) = bonded_pair(0.0);
        // far below the tensile limit, so that the growing case stays a bond for 20 steps
        let a0 = 1e-6 * s.interactions.tensile_limit[0] / kn;
        s.particles.x[1] += a0;
        s.counters.dt = factor * dt_crit;
        let mut largest: f64 = 0.0;
        for _ in 0..steps {
            pipe.step(&mut s);
            largest = largest.max((s.particles.x[1] - s.particles.x[0] - 2.0 * R).abs());
        }
        assert_eq!(s.interactions.kind[0], Kind::Bond as u32);
        largest / a0
    };
    let below = growth(0.98, 400);
    // below the limit the amplitude is at most 1 / sqrt(1 - (omega dt / 2)^2) = 5.0 times a0
    assert!(below <= 1.0 / (1.0 - 0.98f64.powi(2)).sqrt() * (1.0 + 1e-9), "0.98 dt_crit: amplitude x{below}");
    let above = growth(1.02, 20);
    assert!(above > 100.0, "1.02 dt_crit: amplitude only x{above}");
}

/// Loading parameters for the monitor tests: no filter (the filtered stress is the stress),
/// no settle time, after-peak ratio 0.5, max strain 1 %, no step limit.
fn loading() -> LoadingParams {
    LoadingParams { speed: 1.0, ramp_time: 0.0, max_strain: 0.01, stop_after_peak_ratio: 0.5, max_steps: 0, settle_time: 0.0, filter_time: 0.0 }
}

/// A loaded state for the monitor: plates on, 1000 intact mortar bonds, dt = 1 ns.
fn monitored_state() -> State {
    let mut s = State::default();
    s.plates.active = 1;
    (s.plates.top_y, s.plates.top_y0) = (0.01, 0.01);
    (s.width, s.thickness) = (0.01, 0.01);
    s.counters.bonds_initial = [1000, 0, 0];
    s.counters.dt = 1e-9;
    s
}

/// One observation with the given plate stresses [Pa] and strain, at rest.
fn obs(top: f64, bottom: f64, strain: f64) -> Observation {
    Observation { stress: 0.5 * (top + bottom), stress_top: top, stress_bottom: bottom, strain, kinetic_energy: 0.0 }
}

/// Monitors one step (counting it) and returns the verdict.
fn see(s: &mut State, l: &LoadingParams, o: Observation) -> Option<Stop> {
    s.counters.step += 1;
    s.counters.time += s.counters.dt;
    monitor(s, l, &o, 0.0)
}

/// Stress: sigma = F / (width t) per plate, the mean of the two; the peak is the largest mean
/// stress over steps in dynamic balance (each plate at least half the other), with its strain
/// and step.
#[test]
fn monitor_tracks_the_balanced_peak() {
    let s0 = monitored_state();
    let o = observe(&s0, PlateForces { top: 3.0e3, bottom: 1.0e3 }, 0.5);
    let area = s0.width * s0.thickness;
    assert_eq!((o.stress_top, o.stress_bottom, o.stress), (3.0e3 / area, 1.0e3 / area, 2.0e3 / area));
    assert_eq!(o.kinetic_energy, 0.5);

    let (mut s, l) = (s0, loading());
    assert_eq!(see(&mut s, &l, obs(10e6, 8e6, 1e-3)), None);
    assert_eq!((s.counters.peak_stress, s.counters.strain_at_peak, s.counters.peak_step), (9e6, 1e-3, 1));
    // larger mean stress, but the bottom plate reads less than half the top: a transient
    assert_eq!(see(&mut s, &l, obs(40e6, 19e6, 2e-3)), None);
    assert_eq!(s.counters.peak_stress, 9e6);
    // the same with the roles swapped (top plate momentarily free)
    assert_eq!(see(&mut s, &l, obs(19e6, 40e6, 2e-3)), None);
    assert_eq!(s.counters.peak_stress, 9e6);
    // balanced at exactly half: counts
    assert_eq!(see(&mut s, &l, obs(20e6, 10e6, 3e-3)), None);
    assert_eq!((s.counters.peak_stress, s.counters.strain_at_peak, s.counters.peak_step), (15e6, 3e-3, 4));
    // a lower balanced stress leaves the peak
    assert_eq!(see(&mut s, &l, obs(12e6, 12e6, 4e-3)), None);
    assert_eq!((s.counters.peak_stress, s.counters.peak_step), (15e6, 4));
}

/// After-peak rule: the run stops when the (filtered) stress falls below
/// stop_after_peak_ratio x the filtered peak, past the peak strain, after the settle time,
/// and only once at least max(1, bonds / 200) bonds broke since the filtered peak (here
/// 1000 / 200 = 5): a drop without damage is a transient.
#[test]
fn monitor_stops_after_the_peak_only_with_damage() {
    let (mut s, l) = (monitored_state(), loading());
    let need = (s.counters.bonds_initial.iter().sum::<u64>() / 200).max(1);
    assert_eq!(see(&mut s, &l, obs(10e6, 10e6, 1e-3)), None);
    assert_eq!(s.counters.filtered_peak, 10e6);
    // far below the ratio, but no bond broke: no stop
    assert_eq!(see(&mut s, &l, obs(1e6, 1e6, 2e-3)), None);
    *s.counters.broken_mut(BondClass::Mortar) = need - 1;
    assert_eq!(see(&mut s, &l, obs(1e6, 1e6, 2e-3)), None, "one bond short of the damage rule");
    *s.counters.broken_mut(BondClass::Mortar) = need;
    // just above the ratio: keeps going
    let ratio = l.stop_after_peak_ratio;
    assert_eq!(see(&mut s, &l, obs(ratio * 10e6 * 1.001, ratio * 10e6 * 1.001, 2e-3)), None);
    assert_eq!(see(&mut s, &l, obs(ratio * 10e6 * 0.999, ratio * 10e6 * 0.999, 2e-3)), Some(Stop::AfterPeak));

    // the same history inside the settle time does not stop
    let mut settle = loading();
    settle.settle_time = 1.0;
    let mut s = monitored_state();
    see(&mut s, &settle, obs(10e6, 10e6, 1e-3));
    *s.counters.broken_mut(BondClass::Mortar) = need;
    assert_eq!(see(&mut s, &settle, obs(1e6, 1e6, 2e-3)), None);
    // ratio 0 switches the rule off
    let mut off = loading();
    off.stop_after_peak_ratio = 0.0;
    let mut s = monitored_state();
    see(&mut s, &off, obs(10e6, 10e6, 1e-3));
    *s.counters.broken_mut(BondClass::Mortar) = need;
    assert_eq!(see(&mut s, &off, obs(1e6, 1e6, 2e-3)), None);
}

/// The filter of the after-peak rule: an exponential average with weight w = dt / filter_time,
/// so a step in stress from 0 to S gives S (1 - (1 - w)^n) after n steps.
#[test]
fn monitor_filter_is_an_exponential_average() {
    let mut l = loading();
    let mut s = monitored_state();
    l.filter_time = 8.0 * s.counters.dt;
    let w = s.counters.dt / l.filter_time;
    let stress = 10e6;
    for n in 1..=20 {
        see(&mut s, &l, obs(stress, stress, 1e-4));
        let want = stress * (1.0 - (1.0 - w).powi(n));
        assert!((s.counters.filtered_stress - want).abs() <= 1e-12 * stress, "step {n}: {} vs {want}", s.counters.filtered_stress);
    }
}

/// The other stop rules: max strain, max steps, and the stability guard (kinetic energy above
/// twice the plate work plus the floor, or a non-finite stress).
#[test]
fn monitor_stops_at_max_strain_max_steps_and_instability() {
    let l = loading();
    let mut s = monitored_state();
    assert_eq!(see(&mut s, &l, obs(1e6, 1e6, l.max_strain * (1.0 - 1e-12))), None);
    assert_eq!(see(&mut s, &l, obs(1e6, 1e6, l.max_strain)), Some(Stop::MaxStrain));

    let mut ls = loading();
    ls.max_steps = 3;
    let mut s = monitored_state();
    assert_eq!(see(&mut s, &ls, obs(1e6, 1e6, 1e-4)), None);
    assert_eq!(see(&mut s, &ls, obs(1e6, 1e6, 1e-4)), None);
    assert_eq!(see(&mut s, &ls, obs(1e6, 1e6, 1e-4)), Some(Stop::MaxSteps));

    let mut s = monitored_state();
    s.counters.plate_work = 1.0;
    let floor = 0.25;
    let mut o = obs(1e6, 1e6, 1e-4);
    o.kinetic_energy = 2.0 * s.counters.plate_work + floor;
    assert_eq!(monitor(&mut s, &l, &o, floor), None, "at the bound");
    o.kinetic_energy = (2.0 * s.counters.plate_work + floor) * (1.0 + 1e-12);
    assert!(matches!(monitor(&mut s, &l, &o, floor), Some(Stop::Unstable(_))));
    let mut o = obs(f64::NAN, 1e6, 1e-4);
    o.stress = f64::NAN;
    assert!(matches!(monitor(&mut s, &l, &o, floor), Some(Stop::Unstable(_))));
}
