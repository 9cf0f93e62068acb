//! The hostile-input corpus in tests/hostile/: every scene there is checked (and the ones
//! that pass are run for a few steps); each must end with its expected exit code (first line
//! `# expect: N`, 0 or 2), never a panic or a hang. Add a file to add a case.

mod common;
use common::*;
use std::path::Path;
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(60);

fn corpus() -> Vec<(std::path::PathBuf, i32)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/hostile");
    let mut v: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|p| {
            let text = String::from_utf8_lossy(&std::fs::read(&p).unwrap()).into_owned();
            let exp = text.lines().next().and_then(|l| l.strip_prefix("# expect: ")).map(|v| v.trim().parse::<i32>().unwrap());
            (p.clone(), exp.unwrap_or_else(|| panic!("{}: first line must be '# expect: N'", p.display())))
        })
        .collect();
    v.sort();
    v
}

#[test]
fn corpus_scenes_exit_as_expected_without_panic_or_hang() {
    let cases = corpus();
    assert!(cases.len() >= 30, "corpus has {} scenes", cases.len());
    let t = tempfile::tempdir().unwrap();
    for (k, (scene, expect)) in cases.iter().enumerate() {
        let s = scene.to_str().unwrap();
        let o = mesofrac_within(&["check", s], LIMIT);
        assert_clean_exit(&o, s);
        assert_eq!(o.status.code(), Some(*expect), "check {s}: {}", stderr(&o));
        let out = t.path().join(format!("run{k}"));
        let o = mesofrac_within(&["run", s, "--out", out.to_str().unwrap(), "--quiet", "--steps", "20"], LIMIT);
        assert_clean_exit(&o, s);
        assert_eq!(o.status.code(), Some(*expect), "run {s}: {}", stderr(&o));
        if *expect == 2 {
            assert!(!out.exists(), "run {s} wrote output for refused input");
        }
    }
}

#[test]
fn refusals_name_the_key_or_file() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/hostile");
    for (name, needle) in [
        ("width_1e15", "specimen.width = 1e15"),
        ("radius_min_1e-6_too_many", "--max-particles"),
        ("young_subnormal", "materials.mortar.young"),
        ("density_1e300", "materials.mortar.density"),
        ("young_factor_1e300", "aggregate.young_factor"),
        ("dt_too_coarse", "at least 100 steps"),
        ("dt_fixed_too_coarse", "numerics.dt"),
        ("csv_identical_pair", "lines 2 and 3 overlap"),
        ("csv_200_at_one_point", "overlap"),
        ("csv_deep_overlap", "overlap"),
        ("csv_huge_coordinate", "x = 1e300"),
        ("csv_huge_span", "span"),
        ("csv_tiny_radius", "r = 1e-300"),
        ("csv_directory", "not a regular file"),
        ("pixel_size_1", "specimen.image.pixel_size"),
        ("macropores_1e-5_half", "specimen.macropore_diameter_min = 1e-5 m is smaller than the largest particle diameter"),
        ("macropores_1e-6_half", "allowed: >= 2 x specimen.radius_max"),
        ("macropores_10um_3pct", "specimen.macropore_diameter_min = 1e-5"),
        ("macropores_too_many", "allowed: at most 10000"),
        ("wet_thickness_10", "fluid.water_bulk_modulus, specimen.thickness"),
        ("wet_residual_aperture_1", "fluid.residual_aperture = 1; allowed: an aperture in [1e-9, 1e-3] m"),
        ("wet_bulk_modulus_1e300", "fluid.water_bulk_modulus = 1e300; allowed: a modulus in [1e6, 1e11] Pa"),
        ("wet_viscosity_1e-300", "fluid.water_viscosity = 1e-300; allowed: a viscosity in [1e-5, 10] Pa s"),
    ] {
        let p = dir.join(format!("{name}.toml"));
        let o = mesofrac_within(&["check", p.to_str().unwrap()], LIMIT);
        assert_eq!(o.status.code(), Some(2), "{name}");
        assert!(stderr(&o).contains(needle), "{name}: '{}' does not say '{needle}'", stderr(&o));
    }
}

#[test]
fn max_particles_flag_raises_and_lowers_the_limit() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/hostile");
    let p = dir.join("valid_small.toml");
    let o = mesofrac_within(&["check", p.to_str().unwrap(), "--max-particles", "100"], LIMIT);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("limit is 100"), "{}", stderr(&o));
    let o = mesofrac_within(&["check", p.to_str().unwrap(), "--max-particles", "100000"], LIMIT);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

/// A thread count far beyond the cores is refused before anything is built or written (it once
/// started 100,000 threads and stalled the machine); up to the limit it runs.
#[test]
fn thread_counts_beyond_the_limit_are_refused() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/hostile");
    let p = dir.join("valid_small.toml");
    let t = tempfile::tempdir().unwrap();
    let max = mesofrac::awake::max_threads();
    for n in [max + 1, 100_000] {
        let out = t.path().join(format!("out{n}"));
        let o = mesofrac_within(&["run", p.to_str().unwrap(), "--out", out.to_str().unwrap(), "--steps", "5", "--threads", &n.to_string(), "--quiet"], LIMIT);
        assert_eq!(o.status.code(), Some(2), "--threads {n}: {}", stderr(&o));
        assert!(stderr(&o).contains(&format!("--threads {n}; allowed: 0 (one per core) to {max}")), "{}", stderr(&o));
        assert!(!out.exists(), "--threads {n} wrote {}", out.display());
    }
    let o = mesofrac_within(&["bench", "--size", "1000", "--steps", "5", "--warmup", "0", "--dry-only", "--threads", &format!("1,{}", max + 1)], LIMIT);
    assert_eq!(o.status.code(), Some(2), "bench: {}", stderr(&o));
    assert!(stderr(&o).contains(&format!("--threads {}; allowed", max + 1)), "{}", stderr(&o));
    let out = t.path().join("at_limit");
    let o = mesofrac_within(&["run", p.to_str().unwrap(), "--out", out.to_str().unwrap(), "--steps", "5", "--threads", &max.to_string(), "--quiet"], LIMIT);
    assert_eq!(o.status.code(), Some(0), "--threads {max}: {}", stderr(&o));
    // bisect checks its second executable before it compares anything (it exited 0 when the
    // runs agreed)
    let o = mesofrac_within(&["bisect", out.to_str().unwrap(), out.to_str().unwrap(), "--exe-b", "/nonexistent/mesofrac"], LIMIT);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--exe-b /nonexistent/mesofrac: no such executable"), "{}", stderr(&o));
    // the scaling curve's sizes have bench's floor (10 ran 1004 particles without a word)
    let o = mesofrac_within(&["accuracy", "--scaling", "--out", t.path().join("sc").to_str().unwrap(), "--sizes", "10"], LIMIT);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--sizes: 10; allowed: particle counts of at least 1000"), "{}", stderr(&o));
}

#[cfg(unix)]
#[test]
fn fifo_and_device_inputs_are_refused_without_blocking() {
    let t = tempfile::tempdir().unwrap();
    let fifo = t.path().join("p.csv");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: mkfifo on a path in our own temporary directory.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o644) }, 0);
    for (key, path) in [("from_csv", fifo.to_str().unwrap()), ("from_image", fifo.to_str().unwrap()), ("from_csv", "/dev/zero")] {
        let scene = write_scene(t.path(), "s.toml", &format!("[specimen]\n{key} = \"{path}\"\n"));
        let o = mesofrac_within(&["check", scene.to_str().unwrap()], Duration::from_secs(20));
        assert_eq!(o.status.code(), Some(2), "{key} = {path}: {}", stderr(&o));
        assert!(stderr(&o).contains("not a regular file"), "{}", stderr(&o));
    }
    // the scene itself, and a snapshot
    let o = mesofrac_within(&["check", fifo.to_str().unwrap()], Duration::from_secs(20));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let o = mesofrac_within(&["hash", fifo.to_str().unwrap()], Duration::from_secs(20));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

#[cfg(target_os = "linux")]
#[test]
fn a_full_output_device_is_exit_2_not_a_panic() {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/hostile/valid_small.toml");
    let full = std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
    let o = std::process::Command::new(exe()).args(["check", scene.to_str().unwrap()]).stdout(full).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("stdout"), "{}", stderr(&o));
    // stderr full on an error: the message cannot be written, the code still says it
    let full = std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
    let o = std::process::Command::new(exe()).args(["check", "/nonexistent.toml"]).stderr(full).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
}
