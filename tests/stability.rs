//! Stability map (docs/stability.md): hard cases at the default numerics, each of which must
//! end with finite outputs and exit 0, or be refused up front with exit 2 naming the reason.
//! Never exit 1 (an instability found mid-run), a panic, or a hang.
//!
//! A case is a row of a table: a name and scene edits (dotted key, TOML value) applied to a
//! small base scene (10 x 10 mm, a few thousand steps at most). To add a case, add a row.
//! `WET` holds the pore-fluid rows (saturation x boundary x pore model and the stiff cases).

mod common;
use common::*;
use std::time::{Duration, Instant};

const LIMIT: Duration = Duration::from_secs(600);

/// One row of the map.
struct Case {
    name: &'static str,
    edits: &'static [(&'static str, &'static str)],
}

/// Base scene: 10 x 10 mm, breakable aggregates, 100 1/s, at most 4000 steps.
const BASE: &str = r#"
name = "stability"
seed = 1
[specimen]
width = 0.01
height = 0.01
macroporosity = 0.03
[aggregate]
model = "breakable"
area_fraction = 0.3
diameter_min = 1.0e-3
diameter_max = 3.0e-3
[loading]
strain_rate = 100.0
max_steps = 4000
[output]
every = 20
hash_every = 100
snapshot_every = 2000
pictures = false
"#;

/// Dry hard cases (and wet ones once they pass): must be finite with exit 0, or refused.
const DRY_AND_FIXED: &[Case] = &[
    Case { name: "default 100 1/s", edits: &[] },
    Case { name: "1000 1/s", edits: &[("loading.strain_rate", "1000.0")] },
    Case { name: "5000 1/s", edits: &[("loading.strain_rate", "5000.0")] },
    Case { name: "1e5 1/s (the largest rate allowed)", edits: &[("loading.strain_rate", "1e5")] },
    Case { name: "0.1 1/s (4000 steps)", edits: &[("loading.strain_rate", "0.1")] },
    Case { name: "dt_safety 1.0", edits: &[("numerics.dt_safety", "1.0")] },
    Case { name: "dt_safety 1.0 at 1000 1/s", edits: &[("numerics.dt_safety", "1.0"), ("loading.strain_rate", "1000.0")] },
    Case { name: "damping 0.99", edits: &[("numerics.damping", "0.99")] },
    Case { name: "damping 0", edits: &[("numerics.damping", "0.0")] },
    Case { name: "rigid aggregates", edits: &[("aggregate.model", "\"rigid\"")] },
    Case { name: "breakable factor 10", edits: &[("aggregate.strength_factor", "10.0")] },
    Case { name: "aggregate factor 1000 (largest allowed)", edits: &[("aggregate.strength_factor", "1000.0")] },
    Case { name: "mortar only, no macropores", edits: &[("aggregate.model", "\"none\""), ("specimen.macroporosity", "0.0")] },
    Case { name: "interaction_factor 1.5", edits: &[("specimen.interaction_factor", "1.5")] },
    Case { name: "radius ratio 10", edits: &[("specimen.radius_min", "0.05e-3")] },
    Case { name: "E_c 1e13 (stiffest allowed)", edits: &[("materials.mortar.young", "1e13")] },
    Case { name: "E_c 1e3 (softest allowed)", edits: &[("materials.mortar.young", "1e3")] },
    Case { name: "density 1e5", edits: &[("materials.mortar.density", "1e5")] },
    Case { name: "friction 89 deg", edits: &[("materials.mortar.friction_deg", "89.0")] },
    Case { name: "stiffness ratio 1 (largest allowed) at dt_safety 1", edits: &[("materials.mortar.stiffness_ratio", "1.0"), ("numerics.dt_safety", "1.0")] },
    Case { name: "stiffness ratio 10", edits: &[("materials.mortar.stiffness_ratio", "10.0")] },
];

/// Wet hard cases at the default numerics (the pore fluid's time step and solver are being
/// reworked; measured behaviour in docs/stability.md).
const WET: &[Case] = &[
    Case { name: "wet, saturation 1, sealed", edits: &[("fluid.model", "\"two-phase\""), ("fluid.saturation", "1.0"), ("fluid.boundary", "\"sealed\"")] },
    Case {
        name: "wet, K_w 2.2e10, sealed",
        edits: &[("fluid.model", "\"two-phase\""), ("fluid.water_bulk_modulus", "2.2e10"), ("fluid.boundary", "\"sealed\"")],
    },
    Case { name: "wet, triangle, drained", edits: &[("fluid.model", "\"two-phase\""), ("fluid.pore_model", "\"triangle\"")] },
    Case { name: "wet, triangle, sealed", edits: &[("fluid.model", "\"two-phase\""), ("fluid.pore_model", "\"triangle\""), ("fluid.boundary", "\"sealed\"")] },
    Case { name: "wet, residual_aperture 1e-3", edits: &[("fluid.model", "\"two-phase\""), ("fluid.residual_aperture", "1e-3")] },
    Case { name: "wet, water_viscosity 1e-5 (lowest allowed)", edits: &[("fluid.model", "\"two-phase\""), ("fluid.water_viscosity", "1e-5")] },
    Case {
        name: "wet, remesh every step",
        edits: &[("fluid.model", "\"two-phase\""), ("numerics.remesh_check_interval", "1"), ("numerics.remesh_every", "1")],
    },
    Case { name: "wet, sat 0, drained, merged", edits: &[("fluid.model", "\"two-phase\""), ("fluid.saturation", "0.0")] },
    Case { name: "wet, sat 0, sealed, merged", edits: &[("fluid.model", "\"two-phase\""), ("fluid.saturation", "0.0"), ("fluid.boundary", "\"sealed\"")] },
    Case {
        name: "wet, sat 0, drained, triangle",
        edits: &[("fluid.model", "\"two-phase\""), ("fluid.saturation", "0.0"), ("fluid.pore_model", "\"triangle\"")],
    },
    Case {
        name: "wet, sat 0, sealed, triangle",
        edits: &[("fluid.model", "\"two-phase\""), ("fluid.saturation", "0.0"), ("fluid.boundary", "\"sealed\""), ("fluid.pore_model", "\"triangle\"")],
    },
    Case { name: "wet, sat 0.5, drained, merged", edits: &[("fluid.model", "\"two-phase\""), ("fluid.saturation", "0.5")] },
    Case { name: "wet, sat 0.5, sealed, merged", edits: &[("fluid.model", "\"two-phase\""), ("fluid.saturation", "0.5"), ("fluid.boundary", "\"sealed\"")] },
    Case {
        name: "wet, sat 0.5, drained, triangle",
        edits: &[("fluid.model", "\"two-phase\""), ("fluid.saturation", "0.5"), ("fluid.pore_model", "\"triangle\"")],
    },
    Case {
        name: "wet, sat 0.5, sealed, triangle",
        edits: &[("fluid.model", "\"two-phase\""), ("fluid.saturation", "0.5"), ("fluid.boundary", "\"sealed\""), ("fluid.pore_model", "\"triangle\"")],
    },
    Case { name: "wet, sat 1, drained, merged", edits: &[("fluid.model", "\"two-phase\""), ("fluid.saturation", "1.0")] },
    Case {
        name: "wet, sat 1, drained, triangle",
        edits: &[("fluid.model", "\"two-phase\""), ("fluid.saturation", "1.0"), ("fluid.pore_model", "\"triangle\"")],
    },
];

/// The base scene with a case's edits applied.
fn scene_text(case: &Case) -> String {
    let mut t: toml::Table = BASE.parse().unwrap();
    for (key, value) in case.edits {
        let (path, last) = key.rsplit_once('.').unwrap();
        let mut tab = &mut t;
        for part in path.split('.') {
            tab = tab.entry(part).or_insert(toml::Value::Table(Default::default())).as_table_mut().unwrap();
        }
        let v: toml::Table = format!("v = {value}").parse().unwrap();
        tab.insert(last.to_string(), v["v"].clone());
    }
    toml::to_string(&t).unwrap()
}

/// Every field of curve.csv is a finite number.
fn curve_is_finite(text: &str) -> Result<usize, String> {
    let mut rows = 0;
    for (k, line) in text.lines().enumerate().skip(1) {
        for f in line.split(',') {
            match f.parse::<f64>() {
                Ok(v) if v.is_finite() => {}
                _ => return Err(format!("curve.csv line {}: '{f}'", k + 1)),
            }
        }
        rows += 1;
    }
    Ok(rows)
}

/// Runs one case; Ok(one line for the map) or Err(why it broke the promise).
fn run_case(case: &Case) -> Result<String, String> {
    let t = tempfile::tempdir().unwrap();
    let scene = write_scene(t.path(), "s.toml", &scene_text(case));
    let out = t.path().join("out");
    let t0 = Instant::now();
    let o = mesofrac_within(&["run", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"], LIMIT);
    let wall = t0.elapsed().as_secs_f64();
    match o.status.code() {
        Some(0) => {
            let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
            let rows = curve_is_finite(&std::fs::read_to_string(out.join("curve.csv")).unwrap())?;
            let strength = match s["strength_mpa"].as_f64() {
                Some(v) if v.is_finite() => format!("{v:.2} MPa"),
                Some(v) => return Err(format!("strength {v}")),
                None if s["strength_reason"].is_string() => "null (no balance)".into(),
                None => return Err("strength null without a reason".into()),
            };
            Ok(format!("| {} | 0 | {} | {} | {strength} | {rows} rows, {wall:.1} s |", case.name, s["steps"], s["stop_reason"].as_str().unwrap_or("?")))
        }
        Some(2) => {
            if out.join("summary.json").exists() {
                return Err("exit 2 after writing results (not refused up front)".into());
            }
            let e = stderr(&o);
            Ok(format!("| {} | 2 | - | refused: {} | - | {wall:.1} s |", case.name, e.trim().replace('|', "/")))
        }
        c => Err(format!("exit {c:?}: {}", stderr(&o).trim())),
    }
}

fn run_table(cases: &[Case]) {
    let mut bad = Vec::new();
    for c in cases {
        match run_case(c) {
            Ok(line) => eprintln!("{line}"),
            Err(e) => {
                eprintln!("| {} | FAILED | {e} |", c.name);
                bad.push(format!("{}: {e}", c.name));
            }
        }
    }
    assert!(bad.is_empty(), "cases that broke the stability promise:\n{}", bad.join("\n"));
}

#[test]
fn dry_hard_cases_end_finite_or_are_refused() {
    run_table(DRY_AND_FIXED);
}

#[test]
fn wet_hard_cases_end_finite_or_are_refused() {
    run_table(WET);
}
