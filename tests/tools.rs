//! The scripts of tools/ as a user runs them (python3 on PATH; .ci/run installs it when absent).

mod common;
use common::*;
use std::path::Path;
use std::process::Command;

/// `python3 tools/ab_runs.py ARGS` from the repository root.
fn ab_runs(args: &[&str]) -> std::process::Output {
    Command::new("python3").arg(concat!(env!("CARGO_MANIFEST_DIR"), "/tools/ab_runs.py")).args(args).output().expect("run python3")
}

/// A shell script at `path` that runs mesofrac with `extra` appended to its arguments: a
/// stand-in for another build.
#[cfg(unix)]
fn wrapper(path: &Path, extra: &str) {
    std::fs::write(path, format!("#!/bin/sh\nexec '{}' \"$@\" {extra}\n", exe().display())).unwrap();
    let mut perm = std::fs::metadata(path).unwrap().permissions();
    std::os::unix::fs::PermissionsExt::set_mode(&mut perm, 0o755);
    std::fs::set_permissions(path, perm).unwrap();
}

#[cfg(unix)]
#[test]
fn ab_runs_alternates_builds_and_checks_their_hashes() {
    let t = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/small_wet.toml")).unwrap();
    let scene = write_scene(t.path(), "s.toml", &text);
    let s = scene.to_str().unwrap();
    let runs = t.path().join("runs");
    let exe = exe();
    let (a, b) = (format!("before={}", exe.display()), format!("after={}", exe.display()));
    let o = ab_runs(&[s, "--build", &a, "--build", &b, "--rounds", "2", "--steps", "30", "--out", runs.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    for row in ["| stage | before | after |", "| fluid_flow | ", "| contacts | ", "| wall | ", "| fluid / DEM | "] {
        assert!(out.lines().any(|l| l.starts_with(row)), "{row} in\n{out}");
    }
    assert!(out.contains("same final hash in every run"), "{out}");
    for d in ["before_r0", "after_r0", "before_r1", "after_r1"] {
        assert!(runs.join(d).join("summary.json").exists(), "{d}");
    }
    // builds that end apart are reported: 30 against 31 steps
    let (wa, wb) = (t.path().join("a.sh"), t.path().join("b.sh"));
    wrapper(&wa, "--steps 30");
    wrapper(&wb, "--steps 31");
    let (a, b) = (format!("a={}", wa.display()), format!("b={}", wb.display()));
    let o = ab_runs(&[s, "--build", &a, "--build", &b, "--rounds", "1"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("different state hashes"), "{}", stderr(&o));
    // one build is not a comparison; a name is a file name, not a path
    let o = ab_runs(&[s, "--build", &a]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("at least two"), "{}", stderr(&o));
    let o = ab_runs(&[s, "--build", &format!("../x={}", wa.display()), "--build", &b]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    // a build whose run fails is not a hash difference
    let wc = t.path().join("c.sh");
    wrapper(&wc, "--no-such-option");
    let o = ab_runs(&[s, "--build", &format!("c={}", wc.display()), "--build", &b, "--rounds", "1"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
}

/// `python3 tools/fluid_reference_study.py ARGS`.
fn study(args: &[&str]) -> std::process::Output {
    Command::new("python3").arg(concat!(env!("CARGO_MANIFEST_DIR"), "/tools/fluid_reference_study.py")).args(args).output().expect("run python3")
}

/// A second study's realizations (another --dt-safety) pool into the first's statistics; the
/// same realizations twice, or another case, are refused.
#[cfg(unix)]
#[test]
fn reference_study_pools_the_realizations_of_another_study() {
    let t = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/small_wet.toml")).unwrap();
    let scene = write_scene(t.path(), "s.toml", &text);
    let s = scene.to_str().unwrap();
    // whole runs of the small wet scene (about a second each)
    let exe = format!("--exe={}", exe().display());
    let dir = |n: &str| t.path().join(n).to_str().unwrap().to_string();
    let (a, b, c, d) = (dir("a"), dir("b"), dir("c"), dir("d"));
    let cases = ["--case", "ref=flow_interval=1", "--case", "default="];
    fn common<'a>(s: &'a str, exe: &'a str, cases: &[&'a str], out: &'a str) -> Vec<&'a str> {
        [vec![s, "--out", out, "--realizations", "2", "--jobs", "2", "--drop-replays", "--no-pictures", exe], cases.to_vec()].concat()
    }
    let o = study(&common(s, &exe, &cases, &a));
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stdout(&o).contains(", 2 realizations per case"), "{}", stdout(&o));
    let o = study(&[common(s, &exe, &cases, &b), vec!["--dt-safety", "0.299985", "--pool", &a]].concat());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(out.contains(", 4 realizations per case") && out.contains(&format!("and those of {a}")), "{out}");
    assert!(out.lines().any(|l| l.starts_with("| default | defaults | ")), "{out}");
    // the same time steps again are the same realizations, not more of them
    let o = study(&[common(s, &exe, &cases, &c), vec!["--pool", &a]].concat());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("repeats the realization"), "{}", stderr(&o));
    assert!(!Path::new(&c).join("ref_0").join("summary.json").exists(), "a refused pool runs nothing");
    // a case of the same name with other keys does not pool
    let other = ["--case", "ref=flow_interval=1", "--case", "default=flow_interval=4"];
    let o = study(&[common(s, &exe, &other, &d), vec!["--dt-safety", "0.299985", "--pool", &a]].concat());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("default_0.toml is not case default"), "{}", stderr(&o));
}
