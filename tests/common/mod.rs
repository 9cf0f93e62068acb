//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The mesofrac binary built for these tests.
pub fn exe() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_mesofrac"))
}

/// Runs the binary with arguments.
pub fn mesofrac(args: &[&str]) -> Output {
    Command::new(exe()).args(args).output().expect("run mesofrac")
}

/// Writes a scene file into `dir` and returns its path.
pub fn write_scene(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

pub fn manifest(run: &Path) -> String {
    std::fs::read_to_string(run.join("replay/manifest.csv")).expect("manifest")
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Runs the binary with a wall-clock limit; a run still going at the limit is killed and the
/// test fails as a hang (the limits are generous: these are hang detectors, not speed bars).
pub fn mesofrac_within(args: &[&str], limit: std::time::Duration) -> Output {
    use std::process::Stdio;
    let mut child = Command::new(exe()).args(args).stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().expect("run mesofrac");
    let t0 = std::time::Instant::now();
    loop {
        if child.try_wait().expect("wait").is_some() {
            return child.wait_with_output().expect("output");
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            let o = child.wait_with_output().expect("output");
            panic!("mesofrac {args:?} hung: killed after {limit:?}; stderr: {}", stderr(&o));
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// Asserts that a process ended with 0 or 2 and no panic (101) or signal.
pub fn assert_clean_exit(o: &Output, what: &str) {
    let code = o.status.code();
    assert!(matches!(code, Some(0) | Some(2)), "{what}: exit {:?}; stderr: {}", o.status, stderr(o));
    assert!(!stderr(o).contains("panicked"), "{what} panicked: {}", stderr(o));
}

/// A job started from scene text (the text is kept as the run's scene source).
pub fn job(text: &str) -> mesofrac::run::Job {
    mesofrac::run::Job::start(mesofrac::scene::Scene::parse(text, "test").unwrap(), text.to_string()).unwrap()
}

/// A scene value parsed from text, to be changed field by field before [`job_of`].
pub fn scene(text: &str) -> mesofrac::scene::Scene {
    mesofrac::scene::Scene::parse(text, "test").unwrap()
}

/// A job started from a scene value.
pub fn job_of(scene: mesofrac::scene::Scene) -> mesofrac::run::Job {
    mesofrac::run::Job::start(scene, String::new()).unwrap()
}
