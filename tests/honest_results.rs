//! Results that do not exist are reported as absent, with the reason, not as numbers: no
//! strength without a step at dynamic balance; cells at the pore-pressure cap are counted.

mod common;
use common::*;
use mesofrac::builders::small_scene_text;
use mesofrac::output::curve::{CurveRow, FluidColumns};
use mesofrac::run::Job;
use mesofrac::scene::Scene;
use std::time::Duration;

#[test]
fn no_step_at_dynamic_balance_means_no_strength() {
    let t = tempfile::tempdir().unwrap();
    let scene = write_scene(t.path(), "fast.toml", &small_scene_text(1, 5000.0));
    let out = t.path().join("out");
    let o = mesofrac_within(&["run", scene.to_str().unwrap(), "--out", out.to_str().unwrap()], Duration::from_secs(120));
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stdout(&o).contains("no strength"), "{}", stdout(&o));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(s["strength_mpa"].is_null() && s["strain_at_peak"].is_null(), "{s}");
    assert!(s["strength_reason"].as_str().unwrap().contains("dynamic balance"), "{s}");
    assert!(s["modulus_gpa"].is_null() && s["modulus_reason"].is_string(), "{s}");
    // a run that does reach balance has a strength and no reason
    let scene = write_scene(t.path(), "slow.toml", &small_scene_text(1, 100.0));
    let out = t.path().join("out2");
    let o = mesofrac_within(&["run", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"], Duration::from_secs(120));
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(s["strength_mpa"].as_f64().unwrap() > 0.0 && s.get("strength_reason").is_none(), "{s}");
    // a run stopped by --steps before any balance says so, not that the loading was too fast
    let out = t.path().join("out3");
    let o = mesofrac_within(&["run", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--steps", "3"], Duration::from_secs(120));
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let why = s["strength_reason"].as_str().unwrap();
    assert!(why.contains("stopped at step 3") && why.contains("run --resume") && !why.contains("strain_rate"), "{why}");
    // and a resume with --steps at or below the step reached takes none, and says why
    let o = mesofrac_within(&["run", "--resume", out.to_str().unwrap(), "--quiet", "--steps", "2"], Duration::from_secs(120));
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("--steps 2 counts the steps in total, and the run is already at step 3"), "{}", stderr(&o));
}

#[test]
fn cells_at_the_pressure_cap_are_counted() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/small_wet.toml")).unwrap();
    let mut job = Job::start(Scene::parse(&text, "small_wet").unwrap(), text.clone()).unwrap();
    assert_eq!(job.pressure_cap_counts(), (Some(0), Some(0)));
    let cap = job.pipeline.coupling.as_ref().unwrap().fluid.eos.p_max;
    job.state.fluid.pressure[0] = cap;
    job.state.fluid.pressure[1] = cap;
    let at = |max_mpa: f64| FluidColumns { mean_pore_pressure_mpa: 0.1, max_pore_pressure_mpa: max_mpa, ..Default::default() };
    let mut row = CurveRow { fluid: Some(at(cap * 1e-6)), ..Default::default() };
    job.curve.push(row.clone());
    row.fluid = Some(at(0.5 * cap * 1e-6));
    job.curve.push(row);
    assert_eq!(job.pressure_cap_counts(), (Some(2), Some(1)));
    // a dry job has no such counts (the keys are left out of summary.json)
    let dry = Job::start(Scene::parse(&small_scene_text(1, 100.0), "dry").unwrap(), String::new()).unwrap();
    assert_eq!(dry.pressure_cap_counts(), (None, None));
}
