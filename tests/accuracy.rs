//! `mesofrac accuracy`, density scaling and the presets: the ladder on a small specimen, the
//! exact similarity of a density-scaled run, adaptive (per-particle) scaling at the physical
//! rate, the resolution knob's fixed mesostructure, bad knob input.

mod common;
use common::*;
use mesofrac::accuracy::knobs::Knob;
use mesofrac::scene::Scene;
use std::path::Path;

/// A 10 x 10 mm specimen with the scene defaults (uncalibrated mortar), 100 1/s: about a
/// second a run.
fn small(rate: f64, extra: &str) -> String {
    format!("{}{extra}", mesofrac::builders::small_scene_text(11, rate))
}

/// accuracy.csv rows as (id, column -> value).
fn table(out: &Path) -> Vec<(String, std::collections::BTreeMap<String, String>)> {
    let text = std::fs::read_to_string(out.join("accuracy.csv")).unwrap();
    let mut lines = text.lines();
    let head: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    lines
        .map(|l| {
            let cols: Vec<String> = l.split(',').map(String::from).collect();
            assert_eq!(cols.len(), head.len(), "{l}");
            (cols[0].clone(), head.iter().cloned().zip(cols).collect())
        })
        .collect()
}

fn num(row: &std::collections::BTreeMap<String, String>, k: &str) -> f64 {
    row[k].parse().unwrap_or_else(|_| panic!("{k} = {}", row[k]))
}

#[test]
fn ladder_on_a_small_specimen() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = write_scene(tmp.path(), "s.toml", &small(100.0, ""));
    let out = tmp.path().join("acc");
    // the ladder starts at the reference preset's dt_safety, so that case equals the reference
    let ref_dt = mesofrac::presets::REFERENCE.dt_safety;
    let knobs = format!("dt_safety={ref_dt}:0.5:0.9,density_scaling=16:256");
    let args = ["accuracy", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--knobs", &knobs, "--jobs", "2", "--threads", "1"];
    let o = mesofrac(&args);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    for f in ["accuracy.csv", "accuracy.md", "pareto.png", "cases/reference/summary.json", "cases/reference.case.json", "cases/noise/summary.json"] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    assert!(stdout(&o).contains(&format!("| dt_safety | {ref_dt} (= reference) |")), "{}", stdout(&o));
    let rows = table(&out);
    let get = |id: &str| &rows.iter().find(|r| r.0 == id).unwrap_or_else(|| panic!("no row {id}")).1;
    // the reference, and a knob value equal to it, have zero error
    for id in ["reference".to_string(), format!("dt_safety={ref_dt}")] {
        for k in ["err_strength", "err_strain_at_peak", "err_modulus"] {
            assert_eq!(num(get(&id), k), 0.0, "{id} {k}");
        }
    }
    assert!(num(get("reference"), "max_rss_mib") > 1.0);
    // the time step follows dt_safety exactly, and the cost falls with it
    let (r, a, b) = (get("reference"), get("dt_safety=0.5"), get("dt_safety=0.9"));
    assert!((num(a, "dt_s") / num(r, "dt_s") - 2.5).abs() < 1e-12);
    assert!((num(b, "dt_s") / num(r, "dt_s") - 4.5).abs() < 1e-12);
    assert!(num(r, "steps") > num(a, "steps") && num(a, "steps") > num(b, "steps"));
    // density scaling at 100 1/s: the run is the unscaled one at 400 and 1600 1/s, the error in
    // f_c grows with the factor (the model's rate effect), and so does the imbalance
    let (s16, s256) = (get("density_scaling=16"), get("density_scaling=256"));
    assert!(num(s16, "err_strength") > 0.05, "{}", num(s16, "err_strength"));
    assert!(num(s256, "err_strength") > num(s16, "err_strength"));
    assert!(num(s16, "stress_imbalance_pre_peak") > num(r, "stress_imbalance_pre_peak"));
    // a finished case is not redone
    let t0 = std::fs::metadata(out.join("cases/reference.case.json")).unwrap().modified().unwrap();
    let again = mesofrac(&args);
    assert_eq!(again.status.code(), Some(0), "{}", stderr(&again));
    assert!(!stderr(&again).contains("accuracy: case"), "{}", stderr(&again));
    assert_eq!(std::fs::metadata(out.join("cases/reference.case.json")).unwrap().modified().unwrap(), t0);
    // another setting in the same directory is refused rather than mixed in
    let other = write_scene(tmp.path(), "o.toml", &small(50.0, ""));
    let o = mesofrac(&["accuracy", other.to_str().unwrap(), "--out", out.to_str().unwrap(), "--knobs", "dt_safety=0.5"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

/// Without fracture there is no chaos: the noise floor is the stopping granularity (the noise
/// case's dt is shorter by a relative `REALIZATION_STEP` = 1e-4, so the run stops on another
/// step, one strain increment of about 1/700 of the final strain away: measured 0.15 %), and
/// the time step, from dt_safety 0.2 to 0.9, moves the stress of an elastic specimen by well
/// under 1 %. (With
/// fracture the error in f_c is not monotone in dt_safety: chaos dominates; docs/accuracy.md.)
#[test]
fn time_step_does_not_bias_an_elastic_response() {
    let tmp = tempfile::tempdir().unwrap();
    let text = small(50.0, "")
        .replace("model = \"breakable\"", "model = \"none\"")
        .replace("macroporosity = 0.03", "macroporosity = 0.0")
        .replace("max_strain = 0.03", "max_strain = 0.002\nstop_after_peak_ratio = 0.0")
        + "[materials.mortar]\ncohesion = 1e12\ntensile = 1e12\n";
    let scene = write_scene(tmp.path(), "e.toml", &text);
    let out = tmp.path().join("acc");
    let o = mesofrac(&["accuracy", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--knobs", "dt_safety=0.5:0.9", "--threads", "1"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let rows = table(&out);
    assert_eq!(rows.len(), 4);
    for (id, r) in &rows[1..] {
        let e = num(r, "err_strength").abs();
        assert!(e < if id == "noise" { 3e-3 } else { 0.01 }, "{id}: {e}");
    }
}

fn run_summary(dir: &Path, name: &str, text: &str) -> (serde_json::Value, String) {
    let scene = write_scene(dir, &format!("{name}.toml"), text);
    let out = dir.join(name);
    let o = mesofrac(&["run", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--threads", "1", "--quiet"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let s = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    (s, stderr(&o))
}

/// Density scaling by s is the unscaled run at sqrt(s) times the rate: for s a power of 4
/// every scaled quantity is an exact binary rescaling, so the two runs agree bit for bit in
/// everything that has no time unit; for other factors they agree to the noise floor.
#[test]
fn scaled_run_is_the_unscaled_run_at_sqrt_s_times_the_rate() {
    let tmp = tempfile::tempdir().unwrap();
    let (fast, _) = run_summary(tmp.path(), "u100", &small(100.0, ""));
    let (scaled, warn) = run_summary(tmp.path(), "s25", &small(25.0, "[numerics]\ndensity_scaling = 16\n"));
    for k in ["strength_mpa", "strain_at_peak", "modulus_gpa", "steps", "broken_itz", "broken_mortar", "stress_imbalance_pre_peak"] {
        assert_eq!(scaled[k], fast[k], "{k}");
    }
    // (serde_json's default float parser may be 1 ulp off, so these compare to 2 ulp)
    let four = |k: &str| scaled[k].as_f64().unwrap() / (4.0 * fast[k].as_f64().unwrap()) - 1.0;
    assert!(four("dt").abs() < 4.5e-16 && four("time_s").abs() < 4.5e-16, "{} {}", four("dt"), four("time_s"));
    // 100 1/s is far from quasi-static: the scaled run says so
    assert!(fast["stress_imbalance_pre_peak"].as_f64().unwrap() > mesofrac::output::inertia::IMBALANCE_LIMIT);
    assert!(warn.contains("not quasi-static") && warn.contains("density_scaling = 16"), "{warn}");
    // a factor that is not a power of 4 rounds differently: same answer within the noise
    let (other, _) = run_summary(tmp.path(), "s2", &small(100.0 / 2f64.sqrt(), "[numerics]\ndensity_scaling = 2\n"));
    let (a, b) = (other["strength_mpa"].as_f64().unwrap(), fast["strength_mpa"].as_f64().unwrap());
    assert!((a / b - 1.0).abs() < 0.03, "{a} vs {b}");
}

#[test]
fn wet_scaled_scene_warns_and_check_prints_the_resolved_numerics() {
    let tmp = tempfile::tempdir().unwrap();
    let wet = small(100.0, "[fluid]\nmodel = \"two-phase\"\n[numerics]\npreset = \"fast\"\ndensity_scaling = 100\nflow_interval = 3\n");
    let p = write_scene(tmp.path(), "w.toml", &wet);
    let o = mesofrac(&["check", p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = stdout(&o);
    let fast = mesofrac::presets::Preset::Fast.values();
    assert!(text.contains(&format!("numerics: preset fast: dt_safety {}", fast.dt_safety)), "{text}");
    assert!(text.contains("density_scaling 100") && text.contains("flow_interval 3,"), "{text}");
    assert!(text.contains("warning: numerics.density_scaling = 100 on a wet scene"), "{text}");
}

/// The resolution knob changes only the discretisation: the macropores and the aggregate
/// outlines come from their own random streams, independent of the particle radii.
#[test]
fn resolution_variants_keep_the_mesostructure() {
    let base = Scene::parse(&small(100.0, ""), "t").unwrap();
    let reference = mesofrac::accuracy::reference_scene(&base);
    let specimen = |f: &str| {
        let mut s = reference.clone();
        Knob::Resolution.apply(&mut s, f).unwrap();
        s.validate().unwrap();
        mesofrac::specimen::build(&s).unwrap()
    };
    let (fine, mid, coarse) = (specimen("0.5"), specimen("1"), specimen("2"));
    assert!(!mid.aggregates.is_empty() && !mid.macropores.is_empty());
    for sp in [&fine, &coarse] {
        assert_eq!(sp.macropores, mid.macropores);
        assert_eq!(sp.aggregates, mid.aggregates);
    }
    assert!(fine.len() > 3 * mid.len() && mid.len() > 3 * coarse.len(), "{} {} {}", fine.len(), mid.len(), coarse.len());
}

#[test]
fn bad_knob_names_and_values_exit_2_naming_them() {
    let tmp = tempfile::tempdir().unwrap();
    let dry = write_scene(tmp.path(), "d.toml", &small(100.0, ""));
    let wet = write_scene(tmp.path(), "w.toml", &small(100.0, "[fluid]\nmodel = \"two-phase\"\n"));
    let out = tmp.path().join("never");
    for (scene, knobs, word) in [
        (&dry, "dt_safty", "dt_safty"),
        (&dry, "dt_safety=1.5", "numerics.dt_safety"),
        (&dry, "dt_safety=fast", "fast"),
        (&dry, "density_scaling=0.5", "numerics.density_scaling"),
        (&dry, "resolution=-2", "resolution=-2"),
        (&wet, "pore_model=cubes", "cubes"),
        (&wet, "flow_interval=2.5", "flow_interval=2.5"),
        (&wet, "pressure_solver=lu", "lu"),
        (&dry, "dt_safety,dt_safety", "twice"),
    ] {
        let o = mesofrac(&["accuracy", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--knobs", knobs]);
        assert_eq!(o.status.code(), Some(2), "{knobs}: {}", stderr(&o));
        assert!(stderr(&o).contains(word), "{knobs}: {}", stderr(&o));
    }
    let o = mesofrac(&["accuracy", dry.to_str().unwrap(), "--out", out.to_str().unwrap(), "--jobs", "0"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(!out.exists(), "bad input must not create the output directory");
    let o = mesofrac(&["accuracy", "--scaling", "--out", out.to_str().unwrap(), "--sizes", "5000,x"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--sizes"), "{}", stderr(&o));
}

/// (strain, stress MPa) of a run's curve.csv, the rows up to the peak step.
fn pre_peak_curve(run: &Path, peak_step: u64) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(run.join("curve.csv")).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |k: &str| head.iter().position(|h| *h == k).unwrap();
    let (step, strain, stress) = (col("step"), col("strain"), col("stress_mpa"));
    lines
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|c| c[step].parse::<u64>().unwrap() <= peak_step)
        .map(|c| (c[strain].parse().unwrap(), c[stress].parse().unwrap()))
        .collect()
}

/// Adaptive density scaling keeps the physical loading rate: on the small specimen at 100 1/s,
/// gain 1.5 runs at 1.5 times the step and adds a little mass (reported in summary.json and by
/// `check`); its stress-strain curve up to 70 % of the peak follows the unscaled run at the
/// same step (dt_safety x 1.5, measured RMS 0.7 % of the peak), while uniform scaling with the
/// same gain (s = 2.25, the unscaled run at 150 1/s) does not (13 %). A gain that adds more
/// than the limit warns.
#[test]
fn adaptive_scaling_keeps_the_rate_and_reports_the_added_mass() {
    let tmp = tempfile::tempdir().unwrap();
    let safety = 1.5 * mesofrac::presets::STANDARD.dt_safety;
    let (u, _) = run_summary(tmp.path(), "u", &small(100.0, &format!("[numerics]\ndt_safety = {safety}\n")));
    let gained = small(100.0, "[numerics]\nadaptive_dt_gain = 1.5\n");
    let (a, warn) = run_summary(tmp.path(), "a", &gained);
    let (s, _) = run_summary(tmp.path(), "s", &small(100.0, &format!("[numerics]\ndt_safety = {safety}\ndensity_scaling = 2.25\n")));
    let f = |s: &serde_json::Value, k: &str| s[k].as_f64().unwrap_or_else(|| panic!("{k}: {}", s[k]));
    assert!((f(&a, "dt") / f(&u, "dt") - 1.0).abs() < 1e-12, "{} {}", f(&a, "dt"), f(&u, "dt"));
    let added = f(&a, "added_mass_fraction");
    assert!(added > 0.0 && added < mesofrac::output::inertia::ADDED_MASS_LIMIT, "{added}");
    assert!(a["particles_scaled"].as_u64().unwrap() > 0 && u.get("added_mass_fraction").is_none());
    assert!(!warn.contains("adaptive_dt_gain"), "{warn}");
    // RMS difference of a run's stress from the unscaled one's, at the unscaled rows' strains up
    // to 70 % of the peak, over the peak
    let cu = pre_peak_curve(&tmp.path().join("u"), f(&u, "steps") as u64);
    let peak = f(&u, "strength_mpa");
    let rows: Vec<(f64, f64)> = cu.iter().copied().skip(1).take_while(|r| r.1 < 0.7 * peak).collect();
    assert!(rows.len() > 10, "{} rows", rows.len());
    let rms = |name: &str, run: &serde_json::Value| {
        let c = pre_peak_curve(&tmp.path().join(name), f(run, "steps") as u64);
        let at = |e: f64| {
            let k = c.iter().position(|r| r.0 >= e).unwrap();
            let (p, q) = (c[k - 1], c[k]);
            p.1 + (q.1 - p.1) * (e - p.0) / (q.0 - p.0)
        };
        (rows.iter().map(|r| (at(r.0) - r.1).powi(2)).sum::<f64>() / rows.len() as f64).sqrt() / peak
    };
    let (ra, rs) = (rms("a", &a), rms("s", &s));
    assert!(ra < 0.015, "adaptive: RMS difference {ra} of the peak");
    assert!(rs > 0.05, "uniform: RMS difference {rs} of the peak");
    let scene = write_scene(tmp.path(), "a.toml", &gained);
    let o = mesofrac(&["check", scene.to_str().unwrap()]);
    assert!(stdout(&o).contains("adaptive density scaling: dt gain 1.5,"), "{}", stdout(&o));
    let (_, warn) = run_summary(tmp.path(), "a3", &small(100.0, "[numerics]\nadaptive_dt_gain = 3\n"));
    assert!(warn.contains("numerics.adaptive_dt_gain = 3 made the particles"), "{warn}");
}
