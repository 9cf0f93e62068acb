//! Bad input exits with code 2, names the key or file and what is allowed, writes nothing.

mod common;
use common::*;

fn check_bad(scene_text: &str, expect: &str) {
    let d = tempfile::tempdir().unwrap();
    let scene = write_scene(d.path(), "bad.toml", scene_text);
    let out = d.path().join("out");
    let o = mesofrac(&["run", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{scene_text:?}: {err}");
    assert!(err.contains(expect), "{scene_text:?}: message '{err}' does not name '{expect}'");
    assert!(!err.contains("panicked"), "{err}");
    assert!(!out.exists(), "output written for bad input {scene_text:?}");
    let o = mesofrac(&["check", scene.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "check {scene_text:?}");
}

#[test]
fn malformed_scenes_are_refused_by_key() {
    check_bad("[specimen\nwidth = 0.01", "bad.toml");
    check_bad("[specimen]\nwidht = 0.01\n", "widht");
    check_bad("[specimen]\nwidth = \"wide\"\n", "width");
    check_bad("[specimen]\nwidth = -0.01\n", "specimen.width");
    check_bad("[specimen]\nheight = 0.0\n", "specimen.height");
    check_bad("[materials.mortar]\ndensity = 0.0\n", "materials.mortar.density");
    check_bad("[materials.mortar]\nyoung = -1e9\n", "materials.mortar.young");
    check_bad("[specimen]\nradius_min = 0.3e-3\nradius_max = 0.2e-3\n", "radius_min");
    check_bad("[specimen]\nmacroporosity = 0.6\n", "specimen.macroporosity");
    check_bad("[specimen]\nwidth = 0.01\nheight = 0.01\n[aggregate]\ndiameter_max = 0.02\n", "aggregate.diameter_max");
    check_bad("[loading]\nstrain_rate = 0.0\n", "loading.strain_rate");
    check_bad("[loading]\nstrain_rate = -5.0\n", "loading.strain_rate");
    check_bad("[materials.mortar]\ncohesion = nan\n", "materials.mortar.cohesion");
    check_bad("[aggregate]\nmodel = \"glass\"\n", "model");
    check_bad("[specimen]\nfrom_csv = \"missing.csv\"\n", "missing.csv");
}

/// Like `check_bad`, and the message says every one of `expect` (the key and the true range).
fn check_bad_says(scene_text: &str, expect: &[&str]) {
    check_bad(scene_text, expect[0]);
    let d = tempfile::tempdir().unwrap();
    let scene = write_scene(d.path(), "bad.toml", scene_text);
    let err = stderr(&mesofrac(&["check", scene.to_str().unwrap()]));
    for e in expect {
        assert!(err.contains(e), "{scene_text:?}: message '{err}' does not say '{e}'");
    }
}

const WET: &str = "[specimen]\nwidth = 0.01\nheight = 0.01\n[aggregate]\ndiameter_max = 3e-3\n[fluid]\nmodel = \"two-phase\"\n";

#[test]
fn out_of_range_fluid_values_are_refused_before_the_run() {
    // each passed check, then the run went unstable at step 3 blaming the time step
    for (edit, key, allowed) in [
        ("residual_aperture = 1.0", "fluid.residual_aperture = 1;", "[1e-9, 1e-3] m"),
        ("residual_aperture = 1e300", "fluid.residual_aperture = 1e300", "[1e-9, 1e-3] m"),
        ("water_bulk_modulus = 1e300", "fluid.water_bulk_modulus = 1e300", "[1e6, 1e11] Pa"),
        ("water_bulk_modulus = 1e-300", "fluid.water_bulk_modulus = 1e-300", "[1e6, 1e11] Pa"),
        ("water_viscosity = 1e-300\nair_viscosity = 1e-300", "fluid.water_viscosity = 1e-300", "[1e-5, 10] Pa s"),
        ("air_viscosity = 1e-300", "fluid.air_viscosity = 1e-300", "[1e-7, 1e-3] Pa s"),
        ("air_viscosity = 1.0", "fluid.air_viscosity = 1", "[1e-7, 1e-3] Pa s"),
    ] {
        check_bad_says(&format!("{WET}{edit}\n"), &[key, allowed]);
    }
    // K_w = 1e-300 was refused as fluid.cavitation_pressure, a key the scene does not set
    let d = tempfile::tempdir().unwrap();
    let scene = write_scene(d.path(), "s.toml", &format!("{WET}water_bulk_modulus = 1e-300\n"));
    let err = stderr(&mesofrac(&["check", scene.to_str().unwrap()]));
    assert!(!err.contains("cavitation_pressure"), "{err}");
    // the cavitation bound states the value it comes from
    check_bad_says(&format!("{WET}water_bulk_modulus = 1e7\n"), &["fluid.cavitation_pressure", "fluid.water_bulk_modulus = 1e7 Pa"]);
    // an intact contact's aperture is at most 10 particle radii
    check_bad_says(
        "[specimen]\nradius_min = 1e-5\nradius_max = 2e-5\n[fluid]\nresidual_aperture = 1e-3\n",
        &["fluid.residual_aperture", "10 x specimen.radius_min"],
    );
    // a wet slab's thickness is bounded by the pore water's stiffness (0.01 m runs, 10 m went unstable)
    let wet = WET.replace("height = 0.01\n", "height = 0.01\nthickness = 10.0\n");
    check_bad_says(&wet, &["fluid.water_bulk_modulus, specimen.thickness", "at most 1.5 / (numerics.dt_safety x numerics.adaptive_dt_gain)^2 = 16.667 x"]);
    check_bad_says(&WET.replace("height = 0.01\n", "height = 0.01\nthickness = 11.0\n"), &["specimen.thickness = 11", "[0, 10] m"]);
    check_bad_says(&format!("{WET}depth = 1.0\n"), &["fluid.water_bulk_modulus, fluid.depth"]);
    let d = tempfile::tempdir().unwrap();
    let ok = write_scene(d.path(), "ok.toml", &WET.replace("height = 0.01\n", "height = 0.01\nthickness = 0.01\n"));
    let o = mesofrac(&["check", ok.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

#[test]
fn refusals_state_the_true_range() {
    // each value lies inside the range the message used to state (or is its excluded end)
    for (text, key, allowed) in [
        ("[numerics]\ndamping = 0.995\n", "numerics.damping = 0.995", "[0, 0.99]"),
        ("[numerics]\ndt_safety = 1e-7\n", "numerics.dt_safety = 1e-7", "[1e-6, 1]"),
        ("[numerics]\nverlet_skin = 0.0005\n", "numerics.verlet_skin = 0.0005", "[1e-3, 2]"),
        ("[numerics]\nremesh_distance = 1e-7\n", "numerics.remesh_distance = 1e-7", "[1e-6, 10]"),
        ("[numerics]\ndt = 2.0\n", "numerics.dt = 2", "[0, 1] s"),
        ("[materials.itz]\nratio = 1e-7\n", "materials.itz.ratio = 1e-7", "[1e-6, 10]"),
        ("[loading]\nstop_after_peak_ratio = 0.9995\n", "loading.stop_after_peak_ratio = 0.9995", "[0, 0.999]"),
        ("[loading]\nmax_strain = 1e-10\n", "loading.max_strain = 1e-10", "[1e-9, 0.5]"),
    ] {
        check_bad_says(text, &[key, allowed]);
    }
    // docs/scene.md states the same bounds
    let doc = std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/scene.md")).unwrap();
    for row in [
        "| `damping` | - | `0.05` | [0, 0.99] |",
        "| `dt_safety` | - | `0.3` | [1e-6, 1] |",
        "| `verlet_skin` | - | `0.2` | [1e-3, 2] |",
        "| `ratio` | - | `0.7` | [1e-6, 10] |",
        "| `stop_after_peak_ratio` | - | `0.7` | [0, 0.999] |",
        "| `max_strain` | - | `0.03` | [1e-9, 0.5] |",
    ] {
        assert!(doc.contains(row), "docs/scene.md lacks '{row}'");
    }
}

#[test]
fn refusals_state_the_whole_range_below_and_above() {
    // a positive key refused at 0 said "a finite value > 0", above its range the range
    for (table, key, full, bad) in [
        ("materials.mortar", "young", "[1e3, 1e13] Pa", ["0", "1"]),
        ("materials.mortar", "density", "[1, 1e5] kg/m^3", ["0", "0.5"]),
        ("specimen", "width", "(0, 10] m", ["0", "11"]),
        ("specimen", "height", "(0, 10] m", ["0", "11"]),
        ("fluid", "surface_tension", "(0, 1] N/m", ["0", "2"]),
        ("loading", "strain_rate", "(0, 1e5] 1/s", ["0", "1e8"]),
        ("aggregate", "strength_factor", "(0, 1000]", ["0", "2000"]),
        ("aggregate", "young_factor", "(0, 1000]", ["0", "2000"]),
    ] {
        for v in bad {
            check_bad_says(&format!("[{table}]\n{key} = {v}\n"), &[&format!("{table}.{key} = {v}"), full]);
        }
    }
}

#[test]
fn seed_limit_is_documented_and_dry_scenes_check_their_fluid() {
    let doc = std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/scene.md")).unwrap();
    assert!(doc.contains("| `seed` | - | `42` | [0, 9223372036854775807] |"), "docs/scene.md does not state the seed's limit");
    let d = tempfile::tempdir().unwrap();
    let top = write_scene(d.path(), "s.toml", "seed = 9223372036854775807\n");
    assert_eq!(mesofrac(&["check", top.to_str().unwrap()]).status.code(), Some(0));
    check_bad("seed = 9223372036854775808\n", "seed");
    // [fluid] is checked in a dry scene too, as docs/scene.md says
    check_bad("[fluid]\nmodel = \"none\"\nwater_viscosity = -1\n", "fluid.water_viscosity");
    assert!(doc.contains("its values are checked in every scene"), "docs/scene.md still says [fluid] is only read when wet");
}

#[test]
fn aggregates_crowded_out_by_macropores_name_them() {
    let text = "[specimen]\nwidth = 0.01\nheight = 0.01\nmacroporosity = 0.4\nmacropore_diameter_min = 1e-3\nmacropore_diameter_max = 2e-3\n[aggregate]\narea_fraction = 0.7\ndiameter_min = 1e-3\ndiameter_max = 3e-3\n";
    check_bad_says(text, &["aggregate.area_fraction, specimen.macroporosity", "macropores (specimen.macroporosity = 0.4"]);
}

#[test]
fn malformed_csv_is_refused_with_line() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("p.csv"), "x,y,r,phase,aggregate_id\n0.001,0.001,0.0002,mortar,0\n0.002,abc,0.0002,mortar,0\n").unwrap();
    let scene = write_scene(d.path(), "s.toml", "[specimen]\nfrom_csv = \"p.csv\"\n");
    let out = d.path().join("out");
    let o = mesofrac(&["run", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("line 3") && e.contains("y = 'abc'"), "{e}");
    assert!(!out.exists());
    std::fs::write(d.path().join("p.csv"), "a,b\n1,2\n").unwrap();
    let o = mesofrac(&["run", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("header"), "{}", stderr(&o));
}

#[test]
fn existing_output_is_not_overwritten_without_force() {
    let d = tempfile::tempdir().unwrap();
    let scene = write_scene(d.path(), "s.toml", &mesofrac::builders::small_scene_text(1, 100.0));
    let out = d.path().join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("precious.txt"), "keep").unwrap();
    let o = mesofrac(&["run", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--steps", "10"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(out.join("precious.txt")).unwrap(), "keep");
    let o = mesofrac(&["run", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--steps", "10", "--force"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(out.join("summary.json").exists());
}
