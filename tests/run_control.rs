//! Control of a run directory: SIGINT / SIGTERM stop cleanly and resume byte for byte,
//! `--steps N` then `--resume` equals an uninterrupted run, one writer per directory,
//! `--force` clears the old outputs, `pack` never overwrites a run's files.

mod common;
use common::*;
use mesofrac::builders::small_scene_text;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const LIMIT: Duration = Duration::from_secs(120);

/// A dry 10 mm scene of about 20k steps (a few seconds), long enough to be interrupted.
fn slow_scene(dir: &Path) -> PathBuf {
    write_scene(dir, "slow.toml", &small_scene_text(3, 10.0))
}

fn run_args<'a>(scene: &'a str, out: &'a str) -> Vec<&'a str> {
    vec!["run", scene, "--out", out, "--quiet"]
}

fn same_records(a: &Path, b: &Path) {
    for f in ["curve.csv", "replay/manifest.csv"] {
        let (x, y) = (std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap());
        assert!(x == y, "{f} of {} and {} differ", a.display(), b.display());
    }
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// Starts a run and waits until its loop is running (the step-0 snapshot exists).
fn start_run(scene: &Path, out: &Path) -> std::process::Child {
    let child =
        Command::new(exe()).args(run_args(scene.to_str().unwrap(), out.to_str().unwrap())).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
    let t0 = Instant::now();
    while !out.join("replay/snap_000000000.mfs").exists() {
        assert!(t0.elapsed() < LIMIT, "the run did not start");
        std::thread::sleep(Duration::from_millis(10));
    }
    child
}

#[cfg(unix)]
#[test]
fn sigint_and_sigterm_stop_cleanly_and_resume_byte_for_byte() {
    let t = tempfile::tempdir().unwrap();
    let scene = slow_scene(t.path());
    let full = t.path().join("full");
    let o = mesofrac_within(&run_args(scene.to_str().unwrap(), full.to_str().unwrap()), LIMIT);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let steps = summary(&full)["steps"].as_u64().unwrap();
    for (sig, code, name) in [(libc::SIGINT, 130, "SIGINT"), (libc::SIGTERM, 143, "SIGTERM")] {
        let out = t.path().join(name);
        let child = start_run(&scene, &out);
        std::thread::sleep(Duration::from_millis(300));
        // SAFETY: signalling our own child process by its pid.
        unsafe { libc::kill(child.id() as i32, sig) };
        let o = child.wait_with_output().unwrap();
        assert_eq!(o.status.code(), Some(code), "{name}: {}", stderr(&o));
        let s = summary(&out);
        let reason = s["stop_reason"].as_str().unwrap();
        assert!(reason.starts_with("interrupted") && reason.contains(name), "{reason}");
        let at = s["steps"].as_u64().unwrap();
        assert!(at > 0 && at < steps, "{name} at step {at} of {steps}: the run was not interrupted mid-way");
        assert!(out.join("replay/final.mfs").exists());
        let o = mesofrac_within(&["run", "--resume", out.to_str().unwrap(), "--quiet"], LIMIT);
        assert_eq!(o.status.code(), Some(0), "resume after {name}: {}", stderr(&o));
        same_records(&full, &out);
        assert_eq!(summary(&out)["final_state_hash"], summary(&full)["final_state_hash"]);
    }
}

#[test]
fn steps_then_resume_equals_an_uninterrupted_run() {
    let t = tempfile::tempdir().unwrap();
    let scene = write_scene(t.path(), "s.toml", &small_scene_text(7, 100.0));
    let s = scene.to_str().unwrap();
    let full = t.path().join("full");
    assert_eq!(mesofrac_within(&run_args(s, full.to_str().unwrap()), LIMIT).status.code(), Some(0));
    // 733 is on no cadence (every 20, hash_every 50, snapshot_every 500); 1000 is on all
    for n in ["733", "1000"] {
        let part = t.path().join(format!("part{n}"));
        let mut a = run_args(s, part.to_str().unwrap());
        a.extend(["--steps", n]);
        let o = mesofrac_within(&a, LIMIT);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        assert!(summary(&part)["stop_reason"].as_str().unwrap().contains("--steps"));
        let o = mesofrac_within(&["run", "--resume", part.to_str().unwrap(), "--quiet"], LIMIT);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        same_records(&full, &part);
    }
}

#[test]
fn a_second_run_into_a_busy_directory_is_refused_naming_the_holder() {
    let t = tempfile::tempdir().unwrap();
    let scene = slow_scene(t.path());
    let out = t.path().join("busy");
    let mut first = start_run(&scene, &out);
    for extra in [&[][..], &["--force"][..]] {
        let mut a = run_args(scene.to_str().unwrap(), out.to_str().unwrap());
        a.extend_from_slice(extra);
        let o = mesofrac_within(&a, LIMIT);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        if !extra.is_empty() {
            let e = stderr(&o);
            assert!(e.contains("in use by process") && e.contains(&first.id().to_string()), "{e}");
        }
    }
    let o = mesofrac_within(&["run", "--resume", out.to_str().unwrap(), "--quiet"], LIMIT);
    assert_eq!(o.status.code(), Some(2), "resume into a busy directory: {}", stderr(&o));
    let _ = first.kill();
    let _ = first.wait();
    // the lock dies with its process (kill -9): the directory can be resumed
    let o = mesofrac_within(&["run", "--resume", out.to_str().unwrap(), "--quiet", "--steps", "2000"], LIMIT);
    assert_eq!(o.status.code(), Some(0), "resume after kill: {}", stderr(&o));
}

#[test]
fn force_clears_the_old_outputs_before_an_unstable_run() {
    let t = tempfile::tempdir().unwrap();
    let text = small_scene_text(5, 200.0).replace("pictures = false", "pictures = true");
    let good = write_scene(t.path(), "good.toml", &text);
    let out = t.path().join("out");
    let o = mesofrac_within(&run_args(good.to_str().unwrap(), out.to_str().unwrap()), LIMIT);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(out.join("summary.json").exists() && out.join("stress_strain.png").exists());
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let old_curve = std::fs::read(out.join("curve.csv")).unwrap();
    let dt = mesofrac::run::Job::start(mesofrac::scene::Scene::parse(&text, "t").unwrap(), String::new()).unwrap().state.counters.dt;
    let bad = write_scene(t.path(), "bad.toml", &text.replace("[output]", &format!("[numerics]\ndt = {:e}\n[output]", 20.0 * dt)));
    let mut a = run_args(bad.to_str().unwrap(), out.to_str().unwrap());
    a.push("--force");
    let o = mesofrac_within(&a, LIMIT);
    assert_eq!(o.status.code(), Some(1), "unstable: {}", stderr(&o));
    for f in ["summary.json", "stress_strain.png", "cracks_final.png"] {
        assert!(!out.join(f).exists(), "{f} of the earlier run is left beside the new replay");
    }
    // curve.csv now holds the new run's rows up to its last snapshot
    assert_ne!(std::fs::read(out.join("curve.csv")).unwrap(), old_curve);
    assert_eq!(std::fs::read_to_string(out.join("notes.txt")).unwrap(), "mine", "--force removed a file it did not write");
}

#[test]
fn pack_does_not_overwrite_what_it_did_not_write() {
    let t = tempfile::tempdir().unwrap();
    let text = small_scene_text(5, 200.0).replace("pictures = false", "pictures = true");
    let scene = write_scene(t.path(), "s.toml", &text);
    let s = scene.to_str().unwrap();
    let run_dir = t.path().join("run");
    let mut a = run_args(s, run_dir.to_str().unwrap());
    a.extend(["--steps", "10"]);
    assert_eq!(mesofrac_within(&a, LIMIT).status.code(), Some(0));
    let before = std::fs::read(run_dir.join("specimen.png")).unwrap();
    for extra in [&[][..], &["--force"][..]] {
        let mut a = vec!["pack", s, "--out", run_dir.to_str().unwrap()];
        a.extend_from_slice(extra);
        let o = mesofrac_within(&a, LIMIT);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    }
    assert_eq!(std::fs::read(run_dir.join("specimen.png")).unwrap(), before);
    // a directory with someone's specimen.png: refused without --force
    let other = t.path().join("other");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join("specimen.png"), "not ours").unwrap();
    let o = mesofrac_within(&["pack", s, "--out", other.to_str().unwrap()], LIMIT);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(other.join("specimen.png")).unwrap(), "not ours");
    let o = mesofrac_within(&["pack", s, "--out", other.to_str().unwrap(), "--force"], LIMIT);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

/// A run killed (kill -9) before its step-0 snapshot leaves replay/scene.toml, run.json, the
/// lock and a temporary: nothing to resume. `run` does not advise --resume there, `--resume`
/// says how to start again, and `--force` starts again, leaving no temporary behind.
#[test]
fn a_run_killed_before_its_first_snapshot_is_started_again_not_resumed() {
    let t = tempfile::tempdir().unwrap();
    let scene = write_scene(t.path(), "s.toml", &small_scene_text(7, 100.0));
    let s = scene.to_str().unwrap();
    let out = t.path().join("early");
    let mut a = run_args(s, out.to_str().unwrap());
    a.extend(["--steps", "10"]);
    assert_eq!(mesofrac_within(&a, LIMIT).status.code(), Some(0));
    // what the kill leaves: the records of prepare_fresh, the lock file and a temporary
    for e in std::fs::read_dir(&out).unwrap().flatten() {
        if e.file_name() != "replay" {
            std::fs::remove_file(e.path()).unwrap();
        }
    }
    for e in std::fs::read_dir(out.join("replay")).unwrap().flatten() {
        if e.file_name() != "scene.toml" && e.file_name() != "run.json" {
            std::fs::remove_file(e.path()).unwrap();
        }
    }
    std::fs::write(out.join("mesofrac.lock"), "4242").unwrap();
    std::fs::write(out.join("replay/.snap_000000000.mfs.tmp4242"), "half").unwrap();
    std::fs::write(out.join(".specimen.png.tmp4242"), "half").unwrap();
    let o = mesofrac_within(&run_args(s, out.to_str().unwrap()), LIMIT);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--force") && !stderr(&o).contains("--resume"), "{}", stderr(&o));
    let o = mesofrac_within(&["run", "--resume", out.to_str().unwrap(), "--quiet"], LIMIT);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("before its first snapshot") && e.contains("--force") && e.contains(out.to_str().unwrap()), "{e}");
    // (--resume removed them; --force must too)
    std::fs::write(out.join("replay/.snap_000000000.mfs.tmp4242"), "half").unwrap();
    std::fs::write(out.join(".specimen.png.tmp4242"), "half").unwrap();
    let mut a = run_args(s, out.to_str().unwrap());
    a.extend(["--steps", "10", "--force"]);
    let o = mesofrac_within(&a, LIMIT);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(!out.join(".specimen.png.tmp4242").exists() && !out.join("replay/.snap_000000000.mfs.tmp4242").exists());
    // a directory with a snapshot is one --resume can continue: the advice stays
    let o = mesofrac_within(&run_args(s, out.to_str().unwrap()), LIMIT);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--resume"), "{}", stderr(&o));
}

/// The temporaries a killed writer leaves (`.<file>.tmp<pid>`) are removed by `--resume`, in
/// the run directory and replay/ only, and nothing else is touched.
#[test]
fn resume_removes_the_temporaries_of_a_killed_writer_and_nothing_else() {
    let t = tempfile::tempdir().unwrap();
    let scene = write_scene(t.path(), "s.toml", &small_scene_text(7, 100.0));
    let out = t.path().join("part");
    let mut a = run_args(scene.to_str().unwrap(), out.to_str().unwrap());
    a.extend(["--steps", "733"]);
    assert_eq!(mesofrac_within(&a, LIMIT).status.code(), Some(0));
    let leftovers = [
        "replay/.manifest.csv.tmp3693",
        "replay/.snap_000000350.mfs.tmp4749",
        ".curve.csv.tmp5041",
        ".specimen.png.tmp77",
        "vtk/.particles_000000500.vtu.tmp81",
    ];
    let kept = ["notes.tmp12", ".curve.csv.tmp12.bak", ".tmp99", "replay/keep.txt", "mine/.curve.csv.tmp5041", "vtk/particles_000000500.vtu"];
    std::fs::create_dir_all(out.join("mine")).unwrap();
    std::fs::create_dir_all(out.join("vtk")).unwrap();
    for f in leftovers.iter().chain(&kept) {
        std::fs::write(out.join(f), "x").unwrap();
    }
    let o = mesofrac_within(&["run", "--resume", out.to_str().unwrap(), "--quiet", "--steps", "1000"], LIMIT);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    for f in leftovers {
        assert!(!out.join(f).exists(), "{f} was left");
    }
    for f in kept {
        assert!(out.join(f).exists(), "{f} was removed");
    }
}
