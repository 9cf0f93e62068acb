//! Pore fluid coupled to the DEM (issues 5 and 6): permeability mode, dry scenes untouched by
//! fluid parameters, mass conservation through coupled steps and remeshes, determinism.

mod common;
use common::*;
use mesofrac::builders::small_scene_text;
use mesofrac::pipeline::Stage;
use mesofrac::run::Job;
use mesofrac::scene::Scene;

fn wet_text(extra_fluid: &str, extra_numerics: &str) -> String {
    small_scene_text(21, 200.0)
        .replace("width = 0.01\nheight = 0.01", "width = 0.006\nheight = 0.006")
        .replace("diameter_max = 3.0e-3", "diameter_max = 2.0e-3")
        .replace("[output]", &format!("[fluid]\nmodel = \"two-phase\"\nsaturation = 0.8\n{extra_fluid}\n[numerics]\n{extra_numerics}\n[output]"))
}

#[test]
fn permeability_mode_reports_and_calibrates() {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/permeability_10mm.toml");
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("perm");
    let o = mesofrac(&["permeability", scene, "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("permeability.json")).unwrap()).unwrap();
    let k = v["kappa_m2"].as_f64().unwrap();
    for key in ["pore_model", "residual_aperture", "pressure_drop_pa", "cells", "channels"] {
        assert!(!v[key].is_null(), "{key}");
    }
    // the intact network with the scene's w0 (1.3 um) is near the published 4e-16 m^2:
    // measured 4.414e-16 m^2 in this tree, asserted within 5 % of that (and so within 15 % of
    // the published value)
    let w0_scene = Scene::parse(&std::fs::read_to_string(scene).unwrap(), "permeability_10mm.toml").unwrap().fluid.residual_aperture;
    assert_eq!(v["residual_aperture"].as_f64().unwrap(), w0_scene);
    assert!((k / 4.414e-16 - 1.0).abs() < 0.05, "kappa {k} m^2, measured before 4.414e-16");
    assert!(out.join("network.png").exists());
    // independent of the pressure drop
    let o2 = mesofrac(&["permeability", scene, "--dp", "1000"]);
    let k2: f64 = stdout(&o2).split_whitespace().nth(2).unwrap().parse().unwrap();
    assert!((k2 - k).abs() < 1e-4 * k, "{k2} vs {k}");
    // calibration hits the target
    let o3 = mesofrac(&["permeability", scene, "--calibrate", "4e-16", "--out", out.to_str().unwrap(), "--force"]);
    assert!(o3.status.success(), "{}", stderr(&o3));
    let v3: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("permeability.json")).unwrap()).unwrap();
    assert!((v3["kappa_m2"].as_f64().unwrap() - 4e-16).abs() < 1e-3 * 4e-16);
    let w0 = v3["residual_aperture"].as_f64().unwrap();
    // kappa ~ w0^3 where the S2S channels control it
    let expect = w0_scene * (4e-16 / k).cbrt();
    assert!((w0 - expect).abs() < 0.05 * expect, "w0 {w0} vs cube-law estimate {expect}");
    // refused, exit 2 naming the flag: a drop past 1 GPa, a target that needs slits wider
    // than the particles (1 m^2 would take w0 = 0.17 m on this 10 mm specimen), an --out
    // that is a file
    let file = d.path().join("a_file");
    std::fs::write(&file, "x").unwrap();
    for (args, expect) in [
        (vec!["--dp", "1e300"], "--dp 1e300; allowed: a pressure drop in (0, 1e9] Pa"),
        (vec!["--calibrate", "1"], "wider than the smallest particle radius"),
        (vec!["--out", file.to_str().unwrap()], "exists and is not a directory"),
    ] {
        let o = mesofrac(&[&["permeability", scene][..], &args].concat());
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(expect), "{args:?}: {}", stderr(&o));
    }
}

#[test]
fn dry_scene_ignores_fluid_parameters() {
    let dry = small_scene_text(22, 200.0);
    let other = dry.replace(
        "[output]",
        "[fluid]\nmodel = \"none\"\nwater_viscosity = 5.0e-3\nwater_bulk_modulus = 1.0e9\nresidual_aperture = 3.0e-6\nsaturation = 0.2\n[output]",
    );
    let mut a = job(&dry);
    let mut b = job(&other);
    assert!(!a.pipeline.stages.iter().any(|s| matches!(s, Stage::FluidFlow | Stage::FluidGeometry | Stage::FluidRemesh | Stage::FluidForces)));
    assert_eq!(a.state.fluid.network.n_cells(), 0, "a dry scene builds no mesh");
    a.advance(Some(300), |_| {}).unwrap();
    b.advance(Some(300), |_| {}).unwrap();
    assert_eq!(a.manifest, b.manifest);
}

#[test]
fn sealed_coupled_run_conserves_mass_through_remeshes() {
    let text = wet_text("boundary = \"sealed\"", "remesh_every = 100");
    let mut j = job(&text);
    assert!(j.pipeline.stages.contains(&Stage::FluidFlow));
    let (w0, a0) = j.state.fluid.total_mass();
    j.advance(Some(500), |_| {}).unwrap();
    let (w1, a1) = j.state.fluid.total_mass();
    assert!(j.state.fluid.remeshes >= 2, "{} remeshes", j.state.fluid.remeshes);
    assert!(((w1 - w0) / w0).abs() < 1e-12, "water {w0:e} -> {w1:e}");
    assert!(((a1 - a0) / a0).abs() < 1e-12, "air {a0:e} -> {a1:e}");
    assert!(j.state.counters.max_pore_pressure > 1e5, "compression raised the pore pressure");
    j.state.canonicalize().expect("finite");
}

/// `Pipeline::invalidate` (for a state replaced from outside) drops every cache, the fluid
/// step's too, and the run goes on with the same bits: the scratch holds nothing a result
/// depends on. A wet run invalidated every 37 steps, through remeshes, ends where one that
/// never was does.
#[test]
fn invalidated_scratch_changes_no_wet_bits() {
    let text = wet_text("boundary = \"sealed\"", "remesh_every = 50");
    let run = |every: Option<u64>| {
        let mut j = job(&text);
        for k in 1..=240u64 {
            j.pipeline.step(&mut j.state);
            if every.is_some_and(|e| k % e == 0) {
                j.pipeline.invalidate();
            }
        }
        assert!(j.state.fluid.remeshes >= 4, "{} remeshes", j.state.fluid.remeshes);
        mesofrac::state::hash::state_digest(&j.state)
    };
    assert_eq!(run(None), run(Some(37)));
}

#[test]
fn remesh_at_every_step_stays_finite_and_conserves() {
    let text = wet_text("boundary = \"sealed\"", "remesh_every = 1\nflow_interval = 1\nremesh_check_interval = 1");
    let mut j = job(&text);
    let (w0, a0) = j.state.fluid.total_mass();
    j.advance(Some(60), |_| {}).unwrap();
    assert!(j.state.fluid.remeshes >= 50, "{} remeshes", j.state.fluid.remeshes);
    // the rebuilds are timed apart from the criterion, as a part of the fluid_remesh stage
    let t = &j.pipeline.timers;
    let stage = t.seconds.iter().find(|e| e.0 == mesofrac::pipeline::Stage::FluidRemesh).map(|e| e.1).unwrap();
    assert!(t.rebuild_seconds > 0.0 && t.rebuild_seconds <= stage, "rebuilds {} s of a {} s stage", t.rebuild_seconds, stage);
    let (w1, a1) = j.state.fluid.total_mass();
    assert!(((w1 - w0) / w0).abs() < 1e-12 && ((a1 - a0) / a0).abs() < 1e-12);
    j.state.canonicalize().expect("finite");
}

#[test]
fn wet_runs_are_thread_count_invariant_and_replay() {
    let d = tempfile::tempdir().unwrap();
    let text =
        wet_text("", "").replace("max_strain = 0.03", "max_strain = 0.03\nmax_steps = 300").replace("pictures = false", "pictures = true\nvtk_every = 150");
    assert!(text.contains("pictures = true") && text.contains("max_steps = 300"));
    let scene = write_scene(d.path(), "w.toml", &text);
    let mut m = Vec::new();
    for t in ["1", "3"] {
        let out = d.path().join(format!("t{t}"));
        let o = mesofrac(&["run", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--threads", t, "--quiet"]);
        assert!(o.status.success(), "{}", stderr(&o));
        m.push(manifest(&out));
    }
    assert_eq!(m[0], m[1]);
    let out = d.path().join("t1");
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(s["fluid_mass_error"].as_f64().unwrap().abs() < 1e-9);
    assert!(s["fluid_rebuild_seconds"].as_f64().unwrap() <= s["stage_seconds"]["fluid_remesh"].as_f64().unwrap());
    assert!(s["max_pore_pressure_mpa"].as_f64().unwrap() > 0.1);
    let curve = std::fs::read_to_string(out.join("curve.csv")).unwrap();
    assert!(
        curve.lines().next().unwrap().ends_with("mean_pore_pressure_mpa,max_pore_pressure_mpa,max_fluid_velocity_m_s,water_mass_kg,air_mass_kg,plate_work_j")
    );
    // pictures are on: the wet run draws its pore-pressure map
    assert!(out.join("pore_pressure.png").exists(), "no pore_pressure.png");
    let cells = mesofrac::output::vtk::read_pvd(&out.join("cells.pvd")).unwrap();
    assert!(cells.len() >= 2);
    let v = mesofrac::output::vtk::read_vtu_summary(&out.join(&cells[0].file)).unwrap();
    assert!(v.num_points > 0 && v.point_arrays.iter().any(|a| a == "gauge_pressure_pa"));
    let o = mesofrac(&["replay", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}{}", stdout(&o), stderr(&o));
}

#[test]
fn wet_pulverised_at_1000_per_second_stays_finite_with_mass_conserved() {
    let text = wet_text("boundary = \"sealed\"", "")
        .replace("strain_rate = 200", "strain_rate = 1000")
        .replace("max_strain = 0.03", "max_strain = 0.03\nstop_after_peak_ratio = 0.0");
    let mut j = job(&text);
    let (w0, a0) = j.state.fluid.total_mass();
    j.advance(None, |_| {}).unwrap();
    let (w1, a1) = j.state.fluid.total_mass();
    assert!(((w1 + a1) - (w0 + a0)).abs() < 1e-12 * (w0 + a0));
    j.state.canonicalize().expect("finite");
    assert!(j.pipeline.last.kinetic_energy <= j.state.counters.plate_work);
}

/// A network large enough for faer's supernodal Cholesky: the pressure solve must still give
/// the same bits for every thread count.
#[test]
fn larger_wet_network_is_thread_count_invariant() {
    let text = small_scene_text(23, 200.0)
        .replace("width = 0.01\nheight = 0.01", "width = 0.02\nheight = 0.02")
        .replace("[output]", "[fluid]\nmodel = \"two-phase\"\nsaturation = 1.0\n[output]")
        .replace("max_strain = 0.03", "max_strain = 0.03\nmax_steps = 60")
        .replace("hash_every = 50", "hash_every = 20");
    let scene = Scene::parse(&text, "t").unwrap();
    let mut manifests = Vec::new();
    for threads in [1, 2, 3] {
        let m = mesofrac::run::with_threads(threads, || {
            let mut j = Job::start(scene.clone(), text.clone()).unwrap();
            j.record_start().unwrap();
            j.advance(None, |_| {}).unwrap();
            j.manifest
        })
        .unwrap();
        manifests.push(m);
    }
    assert!(manifests[0].entries.len() >= 4);
    assert_eq!(manifests[0], manifests[1]);
    assert_eq!(manifests[0], manifests[2]);
}

/// SPEC section 1 / issue 6: a fully saturated specimen at 100 1/s is stronger than the dry one
/// of the same seed. The bundled reference scenes (50 x 50 mm, seed 42; the wet one adds the
/// [fluid] table, alpha_q = 1), run until the stress has fallen to 0.9 of the peak (the peak
/// does not depend on when the run stops). Measured: dry 59.8 MPa, wet 64.7 MPa (+8 %).
/// It is a deterministic comparison of one seed, as the issue asks, not a general law of the
/// model: on a 20 mm specimen of the same seed wet is only 3 % stronger at 100 1/s.
#[test]
fn saturated_specimen_at_100_per_second_is_stronger_than_dry() {
    let root = env!("CARGO_MANIFEST_DIR");
    let scene =
        |name: &str| std::fs::read_to_string(format!("{root}/scenes/{name}")).unwrap().replace("stop_after_peak_ratio = 0.7", "stop_after_peak_ratio = 0.9");
    let (dry, wet) = (scene("dry_100.toml"), scene("wet_100.toml"));
    assert!(dry.contains("stop_after_peak_ratio = 0.9") && wet.contains("saturation = 1.0") && wet.contains("strain_rate = 100.0"));
    let strength = |text: &str| {
        let mut j = job(text);
        j.advance(None, |_| {}).unwrap();
        assert!(j.state.counters.peak_step > 0);
        (j.state.counters.peak_stress / 1e6, j.state.counters.strain_at_peak)
    };
    let ((fd, ed), (fw, ew)) = (strength(&dry), strength(&wet));
    eprintln!("50 mm, 100 1/s: dry {fd:.1} MPa at {:.3} %, wet {fw:.1} MPa at {:.3} % ({:+.1} %)", 100.0 * ed, 100.0 * ew, 100.0 * (fw / fd - 1.0));
    // the measured 59.8 MPa (above), within 10 % so that a legitimate model change passes
    // and a broken calibration (the published 83 MPa is further off) does not
    assert!((fd / 59.8 - 1.0).abs() < 0.10, "dry strength {fd} MPa, measured before 59.8 MPa");
    assert!(fw > fd, "wet {fw} MPa is not stronger than dry {fd} MPa");
}

/// Broken bonds need no remesh: before each flow solve every S2S channel takes its contact's
/// current opening from the DEM, so a crack conducts (w0 + opening)^3 as soon as it opens.
#[test]
fn cracks_conduct_as_they_open_without_a_remesh() {
    let text = wet_text("boundary = \"sealed\"", "remesh_distance = 10.0")
        .replace("strain_rate = 200", "strain_rate = 1000")
        .replace("max_strain = 0.03", "max_strain = 0.03\nstop_after_peak_ratio = 0.0");
    let mut j = job(&text);
    let remeshes0 = j.state.fluid.remeshes;
    let w0 = j.state.fluid.network.residual_aperture;
    assert!(j.state.fluid.network.channel_opening.iter().all(|&o| o == 0.0), "intact specimen");
    // cracks open and conduct before the network is ever rebuilt (it is rebuilt only when a
    // triangle collapses, whatever the remesh distance)
    let mut opened_before_remesh = false;
    // the pipeline's updates look only at the channels not at an intact bond and those whose
    // bond broke since (`ApertureScratch::live`): every 50 steps its openings must be those
    // of a pass over every channel with a fresh scratch, bit for bit
    let (mut checked, mut checked_with_breaks, mut breaks_seen) = (0, 0, 0);
    j.advance(Some(3000), |jj| {
        let f = &jj.state.fluid;
        opened_before_remesh |= f.remeshes == remeshes0 && f.network.channel_opening.iter().any(|&o| o > 0.0);
        if jj.state.counters.step % 50 == 0 {
            let mut alone = jj.state.clone();
            alone.fluid.network.channel_opening.iter_mut().for_each(|o| *o = -1.0);
            mesofrac::coupling::Coupling::update_apertures(&mut alone, &mut mesofrac::fluid::ApertureScratch::default());
            let (a, b) = (&alone.fluid.network, &f.network);
            assert!(
                a.channel_opening == b.channel_opening && a.channel_width == b.channel_width && a.channel_conductance == b.channel_conductance,
                "step {}: the pipeline's openings differ from a full pass",
                jj.state.counters.step
            );
            checked += 1;
            let breaks = jj.state.broken_bonds.len();
            checked_with_breaks += usize::from(breaks > breaks_seen);
            breaks_seen = breaks;
        }
    })
    .unwrap();
    assert!(checked >= 20 && checked_with_breaks >= 10, "{checked} checks, {checked_with_breaks} after new breaks");
    assert!(opened_before_remesh, "no S2S channel opened before the first remesh");
    assert!(j.state.counters.broken.iter().sum::<u64>() > 20, "bonds broke");
    let (s, net) = (&j.state, &j.state.fluid.network);
    let mut open = 0;
    for c in 0..net.n_channels() {
        let [i, k] = net.channel_vertices[c];
        if i == u32::MAX || net.channel_opening[c] == 0.0 {
            continue;
        }
        open += 1;
        // the pair is no longer bonded, and the channel's width and conductance follow the opening
        let bonded = (0..s.interactions.len())
            .any(|q| (s.interactions.i[q], s.interactions.j[q]) == (i, k) && s.interactions.kind[q] == mesofrac::state::Kind::Bond as u32);
        assert!(!bonded, "channel {c} of a bonded pair is open");
        let w = w0 + net.channel_opening[c];
        assert_eq!(net.channel_width[c], w);
        let g = w * w * w * net.thickness / (12.0 * net.channel_length[c]);
        assert!((net.channel_conductance[c] - g).abs() <= 1e-15 * g);
    }
    assert!(open > 0, "no S2S channel opened although {} bonds broke", s.counters.broken.iter().sum::<u64>());
    // the openings do not depend on the interaction each channel remembers from the last
    // update (a guess checked before use): none, the right ones, or wrong ones
    let mut scratch = mesofrac::fluid::ApertureScratch::default();
    let with = |scratch: &mut mesofrac::fluid::ApertureScratch| {
        let mut st = j.state.clone();
        st.fluid.network.channel_opening.iter_mut().for_each(|o| *o = -1.0);
        // the openings were edited from outside: the next update must set every channel
        scratch.unsync();
        mesofrac::coupling::Coupling::update_apertures(&mut st, scratch);
        st.fluid.network
    };
    let fresh = with(&mut scratch);
    assert!(fresh.channel_opening.iter().any(|&o| o > 0.0), "open channels after the update");
    assert!(scratch.hint.iter().any(|&h| h != u32::MAX), "some channels found their interaction");
    // every S2S channel got its pair's opening, with its width and conductance (the T2T
    // channels kept theirs)
    for (k, &c) in fresh.s2s_by_pair.iter().enumerate() {
        let c = c as usize;
        assert_eq!(fresh.channel_opening[c], scratch.open[k], "channel {c}");
        assert_eq!(fresh.channel_width[c], w0 + scratch.open[k]);
    }
    assert_eq!(fresh.channel_opening.iter().filter(|&&o| o == -1.0).count(), fresh.n_channels() - fresh.s2s_by_pair.len(), "T2T channels untouched");
    let same = |a: &mesofrac::fluid::network::Network, b: &mesofrac::fluid::network::Network| {
        a.channel_opening == b.channel_opening && a.channel_width == b.channel_width && a.channel_conductance == b.channel_conductance
    };
    assert!(same(&with(&mut scratch), &fresh), "with the hints of the last update");
    let n = s.interactions.len() as u32;
    for h in scratch.hint.iter_mut() {
        *h = if *h == u32::MAX { 0 } else { (*h + 1) % n };
    }
    assert!(same(&with(&mut scratch), &fresh), "with wrong hints");
    assert!(same(&with(&mut mesofrac::fluid::ApertureScratch::default()), &fresh), "with a fresh scratch");
    // A scratch in step with the network writes only the openings that changed: after the
    // particles move, a few of them (serial writes) or most of them (the parallel pass over
    // every channel), the network is the one a fresh scratch gives, bit for bit.
    let mut st = j.state.clone();
    let mut synced = mesofrac::fluid::ApertureScratch::default();
    mesofrac::coupling::Coupling::update_apertures(&mut st, &mut synced);
    assert!(same(&st.fluid.network, &fresh) && synced.is_synced(st.fluid.remeshes));
    let n_open = |net: &mesofrac::fluid::network::Network| net.channel_opening.iter().filter(|&&o| o > 0.0).count();
    // a few particles of open channels, moved 10 nm along x; then every particle, the
    // packing stretched by 1e-3 about its centre with every bond broken (most S2S channels
    // open: the parallel pass)
    let few: Vec<usize> = fresh
        .s2s_by_pair
        .iter()
        .filter(|&&c| fresh.channel_opening[c as usize] > 0.0)
        .map(|&c| fresh.channel_vertices[c as usize][0] as usize)
        .take(40)
        .collect();
    let all: Vec<usize> = (0..st.particles.len()).collect();
    let n = st.particles.len() as f64;
    let (cx, cy) = (st.particles.x.iter().sum::<f64>() / n, st.particles.y.iter().sum::<f64>() / n);
    for (moved, stretch, dx) in [(&few, 1.0, 1e-8), (&all, 1.0 + 1e-3, 0.0)] {
        let moved = moved.as_slice();
        if stretch > 1.0 {
            // broken as the contact kernel breaks them: the kind, and the record the synced
            // scratch learns them from
            let c = &mut st.interactions;
            for k in 0..c.len() {
                if c.kind[k] == mesofrac::state::Kind::Bond as u32 {
                    c.kind[k] = mesofrac::state::Kind::Broken as u32;
                    let b = &mut st.broken_bonds;
                    b.i.push(c.i[k]);
                    b.j.push(c.j[k]);
                    b.class.push(c.class[k]);
                    b.step.push(st.counters.step);
                    b.mode.push(0);
                }
            }
        }
        for &q in moved {
            let p = &mut st.particles;
            p.x[q] = cx + (p.x[q] - cx) * stretch + dx;
            p.y[q] = cy + (p.y[q] - cy) * stretch;
        }
        let moved = moved.len();
        let before = st.fluid.network.channel_opening.clone();
        mesofrac::coupling::Coupling::update_apertures(&mut st, &mut synced);
        let changed = before.iter().zip(&st.fluid.network.channel_opening).filter(|(a, b)| a != b).count();
        let mut alone = st.clone();
        alone.fluid.network.channel_opening.iter_mut().for_each(|o| *o = -1.0);
        mesofrac::coupling::Coupling::update_apertures(&mut alone, &mut mesofrac::fluid::ApertureScratch::default());
        eprintln!("{moved} particles moved: {changed} of {} openings changed, {} open", st.fluid.network.s2s_by_pair.len(), n_open(&st.fluid.network));
        assert!(changed > 0, "{moved} particles moved, no opening changed");
        if stretch > 1.0 {
            assert!(16 * changed > st.fluid.network.s2s_by_pair.len(), "too few changes for the parallel pass");
        }
        assert!(same(&st.fluid.network, &alone.fluid.network), "{moved} particles moved: the synced update differs from a fresh one");
    }
}

/// The reference wet specimen (16.8k cells, above the size where the fluid loops run in
/// parallel): the same hashes on 1 and 2 threads through flow solves (every 10 steps) and
/// remeshes (forced by a tiny remesh distance and an instant plate start), with both
/// pressure solvers.
#[test]
fn reference_wet_network_is_thread_count_invariant() {
    let base = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/wet_100.toml")).unwrap();
    for solver in ["cholesky", "cg"] {
        let text = format!("{base}\n[numerics]\npressure_solver = \"{solver}\"\nremesh_distance = 1e-4\n")
            .replace("max_strain = 0.03", "max_strain = 0.03\nmax_steps = 40")
            .replace("ramp_time = 30.0e-6", "ramp_time = 0.0")
            .replace("hash_every = 100", "hash_every = 10");
        let scene = Scene::parse(&text, "t").unwrap();
        let mut runs = Vec::new();
        for threads in [1, 2] {
            let r = mesofrac::run::with_threads(threads, || {
                let mut j = Job::start(scene.clone(), text.clone()).unwrap();
                assert!(j.state.fluid.network.n_cells() > 8192, "large enough for the parallel fluid loops");
                j.record_start().unwrap();
                j.advance(None, |_| {}).unwrap();
                (j.manifest, j.state.fluid.remeshes)
            })
            .unwrap();
            runs.push(r);
        }
        assert!(runs[0].0.entries.len() >= 4);
        assert!(runs[0].1 >= 1, "{solver}: no remesh");
        assert_eq!(runs[0], runs[1], "{solver}");
    }
}

/// A remesh moves volumes with the masses (issue 10): a new cell's pressure is the mix of its
/// sources' (for water, the volume-weighted mean of their pressures), so no cell's pressure
/// jumps beyond what mixing implies; and the totals do not change.
#[test]
fn remesh_keeps_cell_pressures_continuous() {
    let text = wet_text("boundary = \"sealed\"", "").replace("saturation = 0.8", "saturation = 1.0");
    let mut j = job(&text);
    j.advance(Some(1500), |_| {}).unwrap();
    let s = &mut j.state;
    let coupling = mesofrac::coupling::Coupling::from_scene(&j.scene).unwrap();
    let old = s.fluid.clone();
    let plates = [s.plates.bottom_y, s.plates.top_y];
    let p = &s.particles;
    // rebuild the network from the moved particles
    let net = coupling.network(s).unwrap();
    let keys = mesofrac::fluid::triangle_keys(&old.network);
    let w = mesofrac::fluid::transfer_weights(&keys, &old.network, &net, &p.x, &p.y, &p.radius, plates);
    let (x, y, r) = (p.x.clone(), p.y.clone(), p.radius.clone());
    s.fluid.remesh(net, &keys, &x, &y, &r, plates, old.broken_ref, &coupling.fluid);
    let new = &s.fluid;
    // expected: per new cell, the mix of its sources in the transfer's proportions
    let nold = old.network.n_cells();
    let mut wsum = vec![0.0; nold];
    for &(a, _, wt) in &w {
        wsum[a as usize] += wt;
    }
    let mut vol = vec![0.0; new.network.n_cells()];
    let mut pv = vec![0.0; new.network.n_cells()];
    for &(a, c, wt) in &w {
        let (a, c) = (a as usize, c as usize);
        let v = old.volume[a].max(old.volume_floor[a]) * wt / wsum[a];
        vol[c] += v;
        pv[c] += v * old.pressure[a];
    }
    let (mut checked, mut moved) = (0, 0);
    for c in 0..new.network.n_cells() {
        if vol[c] <= 0.0 || new.network.is_reservoir(c) || new.cavitated[c] != 0 || new.air_mass[c] > 0.0 {
            continue;
        }
        let mix = pv[c] / vol[c];
        let scale = (mix - 1e5).abs().max(1e5);
        assert!((new.pressure[c] - mix).abs() <= 1e-6 * scale + 1e-9 * mix.abs(), "cell {c}: {} Pa after the remesh, sources mix to {mix} Pa", new.pressure[c]);
        checked += 1;
        if (mix - 1e5).abs() > 1e4 {
            moved += 1;
        }
    }
    assert!(checked > 50 && moved > 10, "{checked} cells checked, {moved} away from p0");
    let (w0, a0) = old.total_mass();
    let (w1, a1) = new.total_mass();
    assert!((w1 - w0).abs() <= 1e-13 * w0 && (a1 - a0).abs() <= 1e-13 * a0.max(1e-30));
}

/// Issue 10, "no accuracy given away": the default pore-fluid numerics (flow solve every step
/// since 2026-12-24, every 2 steps before; CG to 1e-10, geometry checked every 10 steps) against the
/// reference setting (flow solve every step, CG to 1e-12, geometry every step), same dt, on the
/// calibrated 10 mm wet specimen at 100 1/s. Up to 70 % of the reference peak, the RMS
/// difference of the stress curves stays within 1 % of the peak and that of the mean excess
/// pore pressure within 2 % of its largest value. Measured with the exchange every step: 0.72 %
/// and 1.24 % (largest single row 4.7 % and 9.7 %: a bond that breaks in one run before the
/// other; this one run is one realization, see below); every 2 steps, before: 0.08 % and 0.08 %
/// (largest row 0.86 % and 0.90 %), a run that stayed on the reference's branch longer; 0.21 %
/// and 0.54 % before the fluid step's rework; flow_interval = 50 gave 3.8 % and 6.6 % and failed. On the 20 mm and 50 mm specimens, with realizations, the same
/// comparison is in docs/accuracy.md, section 2 ("The fluid defaults against the reference
/// setting"). RMS, not the
/// largest row: the run is chaotic once bonds break (one flipped bit in one particle's x at
/// step 100 moves single rows by 0.4 % here and by 5 % at 80 % of the peak), so a bond that
/// breaks a step earlier shows as a short wave of about 1 % that says nothing about accuracy.
#[test]
fn default_fluid_numerics_follow_the_reference_setting_before_the_peak() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/small_wet_calibrated.toml")).unwrap();
    let base = Scene::parse(&text, "small_wet_calibrated.toml").unwrap();
    let defaults = Scene::default().numerics;
    assert_eq!((base.numerics.flow_interval, base.numerics.remesh_check_interval), (defaults.flow_interval, defaults.remesh_check_interval));
    let mut reference = base.clone();
    reference.numerics.flow_interval = 1;
    reference.numerics.pressure_tolerance = 1e-12;
    reference.numerics.remesh_check_interval = 1;
    let curve = |scene: Scene| {
        let mut j = Job::start(scene, text.clone()).unwrap();
        j.advance(None, |_| {}).unwrap();
        j.curve.iter().map(|r| (r.step, r.stress_mpa, r.fluid.unwrap().mean_pore_pressure_mpa)).collect::<Vec<_>>()
    };
    let (r, d) = (curve(reference), curve(base));
    let peak = r.iter().map(|x| x.1).fold(0.0, f64::max);
    let p0 = r[0].2;
    let upto: Vec<_> = r.iter().take_while(|x| x.1 <= 0.7 * peak).collect();
    let excess = upto.iter().map(|x| (x.2 - p0).abs()).fold(0.0, f64::max);
    assert!(upto.len() > 100 && excess > 0.5, "{} rows before 70 % of the peak, excess pore pressure {excess} MPa", upto.len());
    let (mut ss, mut sp, mut ms, mut mp) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for (a, b) in upto.iter().zip(&d) {
        assert_eq!(a.0, b.0, "curve rows at the same steps (same dt)");
        let (es, ep) = ((b.1 - a.1) / peak, (b.2 - a.2) / excess);
        (ss, sp, ms, mp) = (ss + es * es, sp + ep * ep, ms.max(es.abs()), mp.max(ep.abs()));
    }
    let n = upto.len() as f64;
    let (rs, rp) = ((ss / n).sqrt(), (sp / n).sqrt());
    eprintln!(
        "reference peak {peak:.2} MPa; up to 70 %: stress RMS {:.3} % (largest {:.3} %) of the peak, mean pore pressure RMS {:.3} % (largest {:.3} %) of the max excess {excess:.3} MPa",
        100.0 * rs,
        100.0 * ms,
        100.0 * rp,
        100.0 * mp
    );
    assert!(rs <= 0.01, "stress curve off the reference by {:.2} % RMS of the peak", 100.0 * rs);
    assert!(rp <= 0.02, "mean pore pressure off the reference by {:.2} % RMS of its excess", 100.0 * rp);
}
