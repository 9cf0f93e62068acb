//! DEM validations of docs/model.md section 8 against analytic values.

use mesofrac::builders::{chain, disks, free_pipeline, free_state, hex_lattice, mortar_scene};
use mesofrac::dem::contacts;
use mesofrac::state::particles::fix;
use mesofrac::state::{Kind, State};

const R: f64 = 1.0e-4;

fn pair_state(d: f64) -> State {
    let scene = mortar_scene(0.0);
    let mut s = free_state(&scene, &disks(&[(0.0, 0.0, R), (2.0 * R, 0.0, R)]));
    // move j to distance d along x
    s.particles.x[1] = d;
    s
}

/// Two bonded particles oscillate with period 2 pi sqrt(m_eff / K_n); without damping the
/// energy is kept.
#[test]
fn two_particle_period_and_energy() {
    let scene = mortar_scene(0.0);
    let mut s = pair_state(2.0 * R);
    assert_eq!(s.interactions.kind[0], Kind::Bond as u32);
    let kn = s.interactions.kn[0];
    let m = s.particles.mass[0];
    let m_eff = m * m / (2.0 * m);
    let period = 2.0 * std::f64::consts::PI * (m_eff / kn).sqrt();
    // small initial stretch (well below the tensile limit)
    let delta = 0.1 * s.interactions.tensile_limit[0] / kn;
    s.particles.x[1] += delta;
    s.counters.dt = period / 200.0;
    let mut pipe = free_pipeline(&scene);
    let energy = |s: &State, vx0: f64, vx1: f64| {
        let u = s.interactions.d_ref[0] - (s.particles.x[1] - s.particles.x[0]);
        0.5 * m * (vx0 * vx0 + vx1 * vx1) + 0.5 * kn * u * u
    };
    let e0 = energy(&s, 0.0, 0.0);
    let mut crossings = Vec::new();
    let mut prev = s.particles.x[1] - s.particles.x[0] - 2.0 * R;
    let mut max_dev: f64 = 0.0;
    for step in 0..4000 {
        // velocities at integer times from the half steps around them
        let (v0a, v1a) = (s.particles.vx[0], s.particles.vx[1]);
        pipe.step(&mut s);
        let (v0b, v1b) = (s.particles.vx[0], s.particles.vx[1]);
        let gap = s.particles.x[1] - s.particles.x[0] - 2.0 * R;
        if step > 0 {
            // energy at the start of this step: positions then, velocities averaged
            let mut t = s.clone();
            t.particles.x[0] -= s.counters.dt * v0b;
            t.particles.x[1] -= s.counters.dt * v1b;
            let e = energy(&t, 0.5 * (v0a + v0b), 0.5 * (v1a + v1b));
            max_dev = max_dev.max((e - e0).abs() / e0);
        }
        if prev > 0.0 && gap <= 0.0 {
            // linear interpolation of the downward zero crossing
            let f = prev / (prev - gap);
            crossings.push((step as f64 + f) * s.counters.dt);
        }
        prev = gap;
    }
    assert!(crossings.len() >= 15, "{} crossings", crossings.len());
    let measured = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    let rel = (measured - period).abs() / period;
    assert!(rel < 1e-3, "period {measured:e} vs analytic {period:e} (rel {rel:e})");
    assert!(max_dev < 1e-3, "energy deviation {max_dev:e}");
    // with damping the energy decays
    let mut sd = pair_state(2.0 * R + delta);
    sd.counters.dt = period / 200.0;
    let mut pd = free_pipeline(&mortar_scene(0.1));
    for _ in 0..2000 {
        pd.step(&mut sd);
    }
    let ed = energy(&sd, sd.particles.vx[0], sd.particles.vx[1]);
    assert!(ed < 0.1 * e0, "damped energy {ed:e} vs {e0:e}");
}

fn kernel(s: &mut State) -> (Vec<contacts::Break>, Vec<f64>) {
    let mut out = Vec::new();
    let tan = mesofrac::dem::law::ContactLaw::from_scene(&mortar_scene(0.0)).tan_friction;
    let (mut bodies, mut fixed) = (Vec::new(), Vec::new());
    mesofrac::dem::bodies::pack(&s.particles, &mut bodies);
    contacts::pack_constants(&s.interactions, &mut fixed);
    let b = contacts::compute(&bodies, &fixed, &mut s.interactions, tan, s.counters.dt, &mut out);
    (b, out.iter().map(|c| c[3]).collect())
}

/// A bond holds exactly up to T R^2 in tension and breaks beyond it.
#[test]
fn bond_breaks_at_tensile_limit() {
    for (factor, breaks) in [(1.0 - 1e-6, false), (1.0 + 1e-6, true)] {
        let mut s = pair_state(2.0 * R);
        let (kn, tl) = (s.interactions.kn[0], s.interactions.tensile_limit[0]);
        assert!((tl - 25e6 * R * R).abs() < 1e-12 * tl, "T R^2");
        s.particles.x[1] = 2.0 * R + factor * tl / kn;
        s.counters.dt = 1e-9;
        let (b, normal) = kernel(&mut s);
        assert_eq!(!b.is_empty(), breaks, "factor {factor}");
        if breaks {
            assert_eq!(b[0].mode, contacts::BreakMode::Tension);
            assert_eq!(s.interactions.kind[0], Kind::Broken as u32);
            assert_eq!(normal[0], 0.0, "a broken bond carries no tension");
        } else {
            assert!((normal[0] + factor * tl).abs() < 1e-6 * tl);
        }
    }
}

/// A bond holds exactly up to C R^2 + F_n tan(mu) in shear and breaks beyond it; afterwards
/// the shear force is capped at F_n tan(mu).
#[test]
fn bond_breaks_at_shear_limit() {
    let tan = (18.0f64).to_radians().tan();
    for (factor, breaks) in [(1.0 - 1e-6, false), (1.0 + 1e-6, true)] {
        let mut s = pair_state(2.0 * R);
        let (kn, ks, sl) = (s.interactions.kn[0], s.interactions.ks[0], s.interactions.shear_limit[0]);
        assert!((sl - 140e6 * R * R).abs() < 1e-12 * sl, "C R^2");
        // compress a little: F_n = 0.2 C R^2
        let fnorm = 0.2 * sl;
        s.particles.x[1] = 2.0 * R - fnorm / kn;
        let fn_exact = kn * (2.0 * R - s.particles.x[1]);
        let limit = sl + fn_exact * tan;
        // one step of tangential motion of j along +t (= +y here) giving |F_s| = factor x limit
        s.counters.dt = 1e-8;
        s.particles.vy[1] = factor * limit / (ks * s.counters.dt);
        let (b, normal) = kernel(&mut s);
        assert_eq!(!b.is_empty(), breaks, "factor {factor}");
        let fs = s.interactions.shear_force[0];
        if breaks {
            assert_eq!(b[0].mode, contacts::BreakMode::Shear);
            assert!((fs.abs() - normal[0] * tan).abs() < 1e-9 * fs.abs(), "capped at F_n tan(mu)");
        } else {
            assert!((fs.abs() - factor * limit).abs() < 1e-9 * limit);
        }
    }
}

/// A frictional contact slides at |F_s| = F_n tan(mu) and carries no tension.
#[test]
fn coulomb_sliding() {
    let scene = mortar_scene(0.0);
    let mut s = pair_state(2.0 * R);
    s.interactions.kind[0] = Kind::Contact as u32;
    s.interactions.d_ref[0] = 2.0 * R;
    let kn = s.interactions.kn[0];
    let fnorm = 0.01 * s.interactions.shear_limit[0];
    s.particles.x[1] = 2.0 * R - fnorm / kn;
    let fn_exact = kn * (2.0 * R - s.particles.x[1]);
    s.particles.fixity = vec![fix::ALL, fix::ALL];
    s.particles.vy[1] = 1.0;
    s.counters.dt = 1e-9;
    let tan = (18.0f64).to_radians().tan();
    let mut pipe = free_pipeline(&scene);
    for _ in 0..200 {
        pipe.step(&mut s);
    }
    let fs = s.interactions.shear_force[0];
    let f_n = pipe.normal_forces()[0];
    assert!((f_n - fn_exact).abs() < 0.02 * fn_exact, "normal force {f_n:e} vs {fn_exact:e}");
    assert!((fs.abs() - f_n * tan).abs() < 1e-12 * f_n * tan, "sliding force {fs:e} vs F_n tan(mu) {:e}", f_n * tan);
    assert!(fs < 0.0, "friction opposes the motion of j along +t");
    // pulled apart: no tension, the contact disappears
    s.particles.vy[1] = 0.0;
    s.particles.x[1] = 2.0 * R + 1e-9;
    pipe.particles_changed();
    pipe.step(&mut s);
    assert_eq!(s.interactions.kind[0], Kind::Candidate as u32);
    assert_eq!(pipe.normal_forces()[0], 0.0);
}

/// Quasi-static uniaxial stress on a regular hexagonal lattice gives the analytic 2D modulus of
/// its spring network: E_2D = 2 sqrt(3) k_n (k_n + k_s) / (3 k_n + k_s) (affine, exact for this
/// lattice), i.e. E = E_2D / t.
#[test]
fn hex_lattice_modulus() {
    let (nx, ny) = (40usize, 24usize);
    let scene = mortar_scene(0.0);
    let mut sp = hex_lattice(nx, ny, R);
    sp.sort_spatially();
    let mut s = free_state(&scene, &sp);
    let kn = s.interactions.kn[0];
    let ks = s.interactions.ks[0];
    let p = &s.particles;
    let (ymin, ymax) = (p.y.iter().cloned().fold(f64::MAX, f64::min), p.y.iter().cloned().fold(f64::MIN, f64::max));
    let bottom: Vec<usize> = (0..p.len()).filter(|&k| p.y[k] < ymin + 0.1 * R).collect();
    let top: Vec<usize> = (0..p.len()).filter(|&k| p.y[k] > ymax - 0.1 * R).collect();
    assert_eq!(bottom.len(), nx);
    for &k in bottom.iter().chain(&top) {
        s.particles.fixity[k] = fix::Y;
    }
    // strain by moving the top row, then relax with strong damping
    let height = ymax - ymin;
    let strain = 1e-5;
    let period = 2.0 * std::f64::consts::PI * (s.particles.mass[0] / kn).sqrt();
    s.counters.dt = period / 30.0;
    let ramp = 400;
    let v = strain * height / (ramp as f64 * s.counters.dt);
    for &k in &top {
        s.particles.vy[k] = -v;
    }
    let mut pipe = free_pipeline(&mortar_scene(0.7));
    pipe.keep_particle_forces = true;
    for _ in 0..ramp {
        pipe.step(&mut s);
    }
    for &k in &top {
        s.particles.vy[k] = 0.0;
    }
    pipe.particles_changed();
    for _ in 0..6000 {
        pipe.step(&mut s);
    }
    pipe.step(&mut s);
    // force on the top row from the lattice
    let f = pipe.particle_forces();
    let force: f64 = top.iter().map(|&k| f.fy[k]).sum();
    let width = nx as f64 * 2.0 * R;
    let t = s.thickness;
    let stress = force / (width * t);
    // strain from interior rows (away from the fixed rows)
    let p = &s.particles;
    let row_y = |y0: f64| {
        let ks: Vec<usize> = (0..p.len()).filter(|&k| (p.y0[k] - y0).abs() < 0.1 * R).collect();
        ks.iter().map(|&k| p.y[k] - p.y0[k]).sum::<f64>() / ks.len() as f64
    };
    let h = R * 3f64.sqrt();
    let (ya, yb) = (ymin + 6.0 * h, ymin + 17.0 * h);
    let eps = -(row_y(yb) - row_y(ya)) / (yb - ya);
    let measured = stress / eps;
    let e2d = 2.0 * 3f64.sqrt() * kn * (kn + ks) / (3.0 * kn + ks);
    let analytic = e2d / t;
    let rel = (measured - analytic).abs() / analytic;
    assert!(rel < 0.03, "E measured {measured:e} Pa vs analytic {analytic:e} Pa (rel {rel:.4})");
}

/// A compression pulse travels along a bonded chain at c = spacing * sqrt(K_n / m).
#[test]
fn chain_wave_speed() {
    let n = 240;
    let scene = mortar_scene(0.0);
    let mut s = free_state(&scene, &chain(n, R));
    let kn = s.interactions.kn[0];
    let m = s.particles.mass[0];
    let c = 2.0 * R * (kn / m).sqrt();
    let period = 2.0 * std::f64::consts::PI * (m / kn).sqrt();
    s.counters.dt = period / 50.0;
    let v0 = 1e-3;
    s.particles.fixity[0] = fix::ALL;
    s.particles.vx[0] = v0;
    let mut pipe = free_pipeline(&scene);
    let (ka, kb) = (60usize, 180usize);
    let (mut ta, mut tb) = (None, None);
    let (mut prev_a, mut prev_b) = (0.0, 0.0);
    for step in 0..20000 {
        pipe.step(&mut s);
        let t = (step + 1) as f64 * s.counters.dt;
        let (va, vb) = (s.particles.vx[ka], s.particles.vx[kb]);
        if ta.is_none() && va >= 0.5 * v0 {
            ta = Some(t - s.counters.dt * (va - 0.5 * v0) / (va - prev_a));
        }
        if tb.is_none() && vb >= 0.5 * v0 {
            tb = Some(t - s.counters.dt * (vb - 0.5 * v0) / (vb - prev_b));
            break;
        }
        prev_a = va;
        prev_b = vb;
    }
    let (ta, tb) = (ta.expect("front reached a"), tb.expect("front reached b"));
    let measured = (kb - ka) as f64 * 2.0 * R / (tb - ta);
    let rel = (measured - c).abs() / c;
    assert!(rel < 0.01, "wave speed {measured:e} vs {c:e} (rel {rel:.4})");
}

/// Ahead of a wave front the explicit scheme carries a precursor that falls by orders of
/// magnitude per particle; velocities below `dem::TINY_VELOCITY` are set to zero
/// (`dem::flush_tiny`), so no velocity ever enters the subnormal range (where x86 arithmetic is
/// many times slower), while the disturbance still spreads.
#[test]
fn precursor_of_a_wave_stops_at_the_velocity_floor() {
    let n = 240;
    let scene = mortar_scene(0.0);
    let mut s = free_state(&scene, &chain(n, R));
    let (kn, m) = (s.interactions.kn[0], s.particles.mass[0]);
    s.counters.dt = 2.0 * std::f64::consts::PI * (m / kn).sqrt() / 50.0;
    // a transverse push: the bonds' shear springs take increments from relative velocities,
    // so the precursor is not cut off by the coordinates' last place (as a pure compression
    // pulse is)
    s.particles.fixity[0] = fix::ALL;
    s.particles.vy[0] = 1e-3;
    let mut pipe = free_pipeline(&scene);
    let floor = mesofrac::dem::TINY_VELOCITY;
    let mut floored = 0;
    for step in 0..200 {
        pipe.step(&mut s);
        let p = &s.particles;
        for (k, v) in p.vx.iter().zip(&p.vy).zip(&p.omega).enumerate().flat_map(|(k, ((a, b), c))| [(k, *a), (k, *b), (k, *c)]) {
            assert!(v == 0.0 || v.abs() >= floor, "step {step}: particle {k} has a velocity component {v:e}, below the floor {floor:e}");
        }
        floored = floored.max(p.vy.iter().rposition(|&v| v != 0.0).unwrap_or(0));
    }
    // the disturbance reached some tens of particles, not all 200 a scheme without the floor
    // would reach in 200 steps (one contact per step), and the far end is at rest
    assert!((10..150).contains(&floored), "farthest moving particle {floored}");
    let p = &s.particles;
    assert_eq!([p.vx[n - 1], p.vy[n - 1], p.omega[n - 1]], [0.0; 3]);
    // and the floor itself: below it zero, at or above it unchanged, NaN passes
    use mesofrac::dem::flush_tiny;
    assert_eq!(flush_tiny(0.99 * floor), 0.0);
    assert_eq!(flush_tiny(-0.99 * floor), 0.0);
    assert_eq!(flush_tiny(f64::from_bits(1)), 0.0);
    assert_eq!(flush_tiny(floor), floor);
    assert_eq!(flush_tiny(-2e-3), -2e-3);
    assert!(flush_tiny(f64::NAN).is_nan());
}
