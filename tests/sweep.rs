//! `mesofrac sweep`: bad sweep files stop before any run, `--jobs` does not change a bit,
//! an interrupted sweep resumes (killed, stopped by `--steps`, SIGINT, SIGTERM), `collect`
//! reports what is missing, a run without a strength is no number, a full stdout exits 2,
//! `--emit slurm` writes the job array.

mod common;

use common::{mesofrac, stderr, stdout};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A directory with a tiny base scene (10 mm, a few hundred steps).
fn setup(steps: u64) -> tempfile::TempDir {
    setup_rates("[100.0, 300.0]", steps, "")
}

/// A tiny base scene and a sweep `s.toml` over these strain rates with `loading.max_steps`
/// (0 = none) and `extra` lines at the end.
fn setup_rates(rates: &str, steps: u64, extra: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let base = mesofrac::builders::small_scene_text(5, 100.0).replace("snapshot_every = 500", "snapshot_every = 200");
    std::fs::write(dir.path().join("base.toml"), base).unwrap();
    std::fs::write(
        dir.path().join("s.toml"),
        format!("scene = \"base.toml\"\nname = \"tiny\"\n\"loading.strain_rate\" = {rates}\n[set]\n\"loading.max_steps\" = {steps}\n{extra}"),
    )
    .unwrap();
    dir
}

fn sweep(dir: &Path, out: &str, extra: &[&str]) -> std::process::Output {
    let (f, o) = (dir.join("s.toml"), dir.join(out));
    let mut args = vec!["sweep", f.to_str().unwrap(), "--out", o.to_str().unwrap()];
    args.extend_from_slice(extra);
    mesofrac(&args)
}

/// (id, status, final_state_hash) per row of results.csv.
fn hashes(out: &Path) -> Vec<(String, String, String)> {
    let text = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let (i, s, h) = (col("id"), col("status"), col("final_state_hash"));
    lines.map(|l| l.split(',').collect::<Vec<_>>()).map(|f| (f[i].to_string(), f[s].to_string(), f[h].to_string())).collect()
}

fn case_ids(out: &Path) -> Vec<String> {
    let plan: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("plan.json")).unwrap()).unwrap();
    plan["cases"].as_array().unwrap().iter().map(|c| c["id"].as_str().unwrap().to_string()).collect()
}

fn case_dir(out: &Path, id: &str) -> PathBuf {
    out.join("cases").join(id)
}

fn summary(run: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap()
}

/// Rows of a CSV file as maps from column name to field (fields may be quoted).
fn csv_rows(path: &Path) -> Vec<std::collections::BTreeMap<String, String>> {
    fn fields(line: &str) -> Vec<String> {
        let (mut out, mut cur, mut quoted, mut chars) = (Vec::new(), String::new(), false, line.chars().peekable());
        while let Some(c) = chars.next() {
            match (c, quoted) {
                ('"', true) if chars.peek() == Some(&'"') => {
                    cur.push('"');
                    chars.next();
                }
                ('"', _) => quoted = !quoted,
                (',', false) => out.push(std::mem::take(&mut cur)),
                _ => cur.push(c),
            }
        }
        out.push(cur);
        out
    }
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head = fields(lines.next().unwrap());
    lines.map(|l| head.iter().cloned().zip(fields(l)).collect()).collect()
}

/// The records of case `id` that must be those of an uninterrupted run.
fn same_case_records(a: &Path, b: &Path, id: &str) {
    for f in ["replay/manifest.csv", "curve.csv"] {
        let r = |o: &Path| std::fs::read(case_dir(o, id).join(f)).unwrap();
        assert!(r(a) == r(b), "{id}: {f} of {} and {} differ", a.display(), b.display());
    }
}

/// Starts `mesofrac sweep` and waits until one of its cases is stepping (its step-0 snapshot
/// exists); returns the process and that case's id.
fn start_sweep(dir: &Path, out: &Path, extra: &[&str]) -> (std::process::Child, String) {
    let mut child = Command::new(common::exe())
        .args(["sweep", dir.join("s.toml").to_str().unwrap(), "--out", out.to_str().unwrap()])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    loop {
        if t0.elapsed() > Duration::from_secs(120) || child.try_wait().unwrap().is_some() {
            let _ = child.kill();
            let o = child.wait_with_output().unwrap();
            panic!("the sweep ended or hung before a case started stepping: {:?} {}", o.status, stderr(&o));
        }
        if out.join("plan.json").exists()
            && let Some(id) = case_ids(out).into_iter().find(|id| case_dir(out, id).join("replay/snap_000000000.mfs").exists())
        {
            return (child, id);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[cfg(unix)]
fn signal(child: &std::process::Child, sig: i32) {
    // SAFETY: signalling our own child process by its pid.
    unsafe { libc::kill(child.id() as i32, sig) };
}

#[test]
fn bad_sweep_files_exit_2_naming_the_key_before_any_run() {
    let d = setup(100);
    for (axis, needles) in [
        ("\"loading.strain_rat\" = [1.0]", vec!["loading.strain_rat", "unknown field", "strain_rate"]),
        ("\"loading.strain_rate\" = [\"fast\"]", vec!["loading.strain_rate", "expected f64"]),
        ("\"loading.max_steps\" = [10, 2.5]", vec!["loading.max_steps", "expected u64"]),
        ("\"loading.strain_rate\" = [10.0, -1.0]", vec!["loading.strain_rate", "allowed"]),
    ] {
        std::fs::write(d.path().join("bad.toml"), format!("scene = \"base.toml\"\n\"fluid.saturation\" = [0.5, 1.0]\n{axis}\n")).unwrap();
        let out = d.path().join("out_bad");
        let o = mesofrac(&["sweep", d.path().join("bad.toml").to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{axis}: {}", stderr(&o));
        for n in needles {
            assert!(stderr(&o).contains(n), "{axis}: {n:?} not in {}", stderr(&o));
        }
        assert!(!out.exists(), "{axis}: nothing may be written before the sweep is valid");
    }
}

#[test]
fn jobs_1_and_jobs_2_give_the_same_hashes() {
    let d = setup(300);
    let a = sweep(d.path(), "a", &["--jobs", "1", "--threads", "2"]);
    assert_eq!(a.status.code(), Some(0), "{}", stderr(&a));
    let b = sweep(d.path(), "b", &["--jobs", "2", "--threads", "2"]);
    assert_eq!(b.status.code(), Some(0), "{}", stderr(&b));
    let (ha, hb) = (hashes(&d.path().join("a")), hashes(&d.path().join("b")));
    assert_eq!(ha.len(), 2);
    assert!(ha.iter().all(|h| h.1 == "done" && h.2.len() == 64), "{ha:?}");
    assert_ne!(ha[0].2, ha[1].2, "the two cases differ");
    assert_eq!(ha, hb, "--jobs changed a result");
    for id in case_ids(&d.path().join("a")) {
        let m = |o: &str| std::fs::read_to_string(case_dir(&d.path().join(o), &id).join("replay/manifest.csv")).unwrap();
        assert_eq!(m("a"), m("b"), "{id}: manifests differ");
    }
    // each case is an ordinary, replayable run directory
    let id = &case_ids(&d.path().join("b"))[1];
    let r = mesofrac(&["replay", case_dir(&d.path().join("b"), id).to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(0), "{}{}", stdout(&r), stderr(&r));
}

#[test]
fn an_interrupted_sweep_resumes_and_collect_reports_what_is_missing() {
    let d = setup(600);
    let full = sweep(d.path(), "full", &["--jobs", "2"]);
    assert_eq!(full.status.code(), Some(0), "{}", stderr(&full));
    // the interrupted sweep: case 1 finished, case 0 stopped after step 300 (killed: its last
    // snapshot is at step 200, no final state)
    let part = d.path().join("part");
    let one = sweep(d.path(), "part", &["--case", "1"]);
    assert_eq!(one.status.code(), Some(0), "{}", stderr(&one));
    let c = mesofrac(&["sweep", "collect", part.to_str().unwrap()]);
    assert_eq!(c.status.code(), Some(1), "a missing case is reported: {}", stderr(&c));
    let ids = case_ids(&part);
    assert!(stderr(&c).contains(&ids[0]), "{}", stderr(&c));
    assert!(std::fs::read_to_string(part.join("results.md")).unwrap().contains("Not finished"));
    let c0 = case_dir(&part, &ids[0]);
    let scene = case_dir(&d.path().join("full"), &ids[0]).join("replay/scene.toml");
    let r = mesofrac(&["run", scene.to_str().unwrap(), "--out", c0.to_str().unwrap(), "--steps", "300", "-q"]);
    assert_eq!(r.status.code(), Some(0), "{}", stderr(&r));
    std::fs::remove_file(c0.join("replay/final.mfs")).unwrap();
    std::fs::remove_file(c0.join("summary.json")).unwrap();
    let before = std::fs::metadata(case_dir(&part, &ids[1]).join("summary.json")).unwrap().modified().unwrap();
    let again = sweep(d.path(), "part", &["--jobs", "2"]);
    assert_eq!(again.status.code(), Some(0), "{}", stderr(&again));
    let e = stderr(&again);
    assert!(e.contains("1 of 2 cases already finished"), "{e}");
    assert!(e.contains(&format!("case 0 of 2 ({}): resumed from step 200", ids[0])), "{e}");
    let after = std::fs::metadata(case_dir(&part, &ids[1]).join("summary.json")).unwrap().modified().unwrap();
    assert_eq!(before, after, "a finished case is not redone");
    assert_eq!(hashes(&part), hashes(&d.path().join("full")));
    let m = |o: &Path| std::fs::read_to_string(case_dir(o, &ids[0]).join("replay/manifest.csv")).unwrap();
    assert_eq!(m(&part), m(&d.path().join("full")), "the resumed case's manifest equals an uninterrupted run's");
}

#[test]
fn emit_slurm_writes_a_job_array_and_runs_nothing() {
    let d = setup(100);
    let o = sweep(d.path(), "sl", &["--emit", "slurm", "--partition", "short", "--time", "0:10:00", "--cpus", "2"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = d.path().join("sl");
    let script = std::fs::read_to_string(out.join("slurm.sh")).unwrap();
    for l in ["#SBATCH --array=0-1", "#SBATCH --partition=short", "#SBATCH --time=0:10:00", "#SBATCH --cpus-per-task=2"] {
        assert!(script.lines().any(|x| x == l), "{l} not in\n{script}");
    }
    let exe = std::fs::canonicalize(common::exe()).unwrap();
    assert!(script.contains(&format!("'{}' sweep", exe.display())), "{script}");
    assert!(script.contains("--case \"$SLURM_ARRAY_TASK_ID\""), "{script}");
    assert!(out.join("plan.json").exists() && out.join("slurm").is_dir());
    assert_eq!(std::fs::read_dir(out.join("cases")).unwrap().count(), 0, "nothing ran");
    let bad = sweep(d.path(), "sl2", &["--emit", "slurm", "--partition", "a b"]);
    assert_eq!(bad.status.code(), Some(2), "{}", stderr(&bad));
    let bad = sweep(d.path(), "sl3", &["--case", "2"]);
    assert_eq!(bad.status.code(), Some(2), "{}", stderr(&bad));
    assert!(stderr(&bad).contains("--case 2"), "{}", stderr(&bad));
}

#[test]
fn case_tasks_started_together_share_a_new_directory() {
    // array tasks may start at the same moment on a directory nobody prepared
    let d = setup(100);
    for round in 0..3 {
        let out = d.path().join(format!("together{round}"));
        let spawn = |k: &str| {
            std::process::Command::new(common::exe())
                .args(["sweep", d.path().join("s.toml").to_str().unwrap(), "--out", out.to_str().unwrap(), "--case", k, "-q"])
                .output()
        };
        let (a, b) = std::thread::scope(|s| {
            let a = s.spawn(|| spawn("0").unwrap());
            let b = s.spawn(|| spawn("1").unwrap());
            (a.join().unwrap(), b.join().unwrap())
        });
        assert_eq!(a.status.code(), Some(0), "{}", stderr(&a));
        assert_eq!(b.status.code(), Some(0), "{}", stderr(&b));
        let c = mesofrac(&["sweep", "collect", out.to_str().unwrap()]);
        assert_eq!(c.status.code(), Some(0), "{}", stderr(&c));
    }
}

#[test]
fn a_case_stopped_by_steps_is_resumed_not_skipped() {
    // `run --steps N` writes final.mfs and summary.json too, unfinished: not a finished case
    let d = setup(600);
    let full = d.path().join("full");
    assert_eq!(sweep(d.path(), "full", &["--jobs", "2"]).status.code(), Some(0));
    let part = d.path().join("part");
    assert_eq!(sweep(d.path(), "part", &["--case", "1"]).status.code(), Some(0));
    let ids = case_ids(&part);
    let c0 = case_dir(&part, &ids[0]);
    let scene = case_dir(&full, &ids[0]).join("replay/scene.toml");
    let r = mesofrac(&["run", scene.to_str().unwrap(), "--out", c0.to_str().unwrap(), "--steps", "300", "-q"]);
    assert_eq!(r.status.code(), Some(0), "{}", stderr(&r));
    assert!(summary(&c0)["stop_reason"].as_str().unwrap().contains("--steps"));
    let c = mesofrac(&["sweep", "collect", part.to_str().unwrap()]);
    assert_eq!(c.status.code(), Some(1), "a stopped case is not finished: {}", stdout(&c));
    let md = std::fs::read_to_string(part.join("results.md")).unwrap();
    assert!(md.contains(&format!("- case 0 `{}`: stopped at step 300 (step limit (--steps))", ids[0])), "{md}");
    let again = sweep(d.path(), "part", &["--jobs", "2"]);
    assert_eq!(again.status.code(), Some(0), "{}", stderr(&again));
    let e = stderr(&again);
    assert!(e.contains(&format!("case 0 of 2 ({}): resumed from step 300", ids[0])), "{e}");
    assert_eq!(hashes(&part), hashes(&full));
    same_case_records(&full, &part, &ids[0]);
}

#[cfg(unix)]
#[test]
fn sigint_and_sigterm_stop_a_sweep_cleanly_and_a_rerun_resumes_to_the_same_hashes() {
    // rate 10 1/s: the first case (the longest, started first) takes about 20k steps
    let d = setup_rates("[10.0, 30.0]", 30000, "");
    let full = d.path().join("full");
    let o = sweep(d.path(), "full", &["--jobs", "1"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let ids = case_ids(&full);
    let part = d.path().join("part");
    let (child, id) = start_sweep(d.path(), &part, &["--jobs", "1"]);
    signal(&child, libc::SIGINT);
    let o = child.wait_with_output().unwrap();
    assert_eq!(id, ids[0], "the longest case starts first");
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert!(stderr(&o).contains(&format!("case 0 of 2 ({id}): interrupted by SIGINT at step")), "{}", stderr(&o));
    let s = summary(&case_dir(&part, &id));
    assert!(s["stop_reason"].as_str().unwrap().starts_with("interrupted by SIGINT"), "{s}");
    let at = s["steps"].as_u64().unwrap();
    assert!(at > 0 && at < summary(&case_dir(&full, &id))["steps"].as_u64().unwrap(), "stopped at step {at}: not mid-way");
    assert!(!case_dir(&part, &ids[1]).exists(), "no case starts after the signal");
    let again = sweep(d.path(), "part", &["--jobs", "2"]);
    assert_eq!(again.status.code(), Some(0), "{}", stderr(&again));
    assert!(stderr(&again).contains(&format!("case 0 of 2 ({id}): resumed from step {at}")), "{}", stderr(&again));
    assert_eq!(hashes(&part), hashes(&full));
    same_case_records(&full, &part, &id);
    // SIGTERM (what Slurm sends at the time limit) to an array task
    let task = d.path().join("task");
    let (child, _) = start_sweep(d.path(), &task, &["--case", "0", "-q"]);
    signal(&child, libc::SIGTERM);
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(143), "{}", stderr(&o));
    assert!(summary(&case_dir(&task, &id))["stop_reason"].as_str().unwrap().starts_with("interrupted by SIGTERM"));
    let o = sweep(d.path(), "task", &["--case", "0", "-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(summary(&case_dir(&task, &id))["final_state_hash"], summary(&case_dir(&full, &id))["final_state_hash"]);
    same_case_records(&full, &task, &id);
}

#[test]
fn a_run_without_a_strength_is_no_number_and_is_counted() {
    // 5000 1/s on the 10 mm specimen: no step at dynamic balance, summary.json has null
    let d = setup_rates("[100.0, 5000.0]", 0, "[reference]\nstrength_mpa = 3.0\n");
    let out = d.path().join("o");
    let o = sweep(d.path(), "o", &["--jobs", "2"]);
    assert_eq!(o.status.code(), Some(0), "a run without a strength is finished: {}", stderr(&o));
    let ids = case_ids(&out);
    assert!(summary(&case_dir(&out, &ids[1]))["strength_mpa"].is_null());
    assert!(summary(&case_dir(&out, &ids[0]))["strength_mpa"].as_f64().unwrap() > 0.0);
    let rows = csv_rows(&out.join("results.csv"));
    let (fast, slow) = (&rows[1], &rows[0]);
    assert_eq!(fast["status"], "done");
    for k in ["strength_mpa", "strain_at_peak", "dif", "reference_strength_mpa"] {
        assert_eq!(fast[k], "", "{k}: empty, not a number: {fast:?}");
    }
    assert!(fast["strength_reason"].contains("dynamic balance"), "{fast:?}");
    assert!(slow["strength_mpa"].parse::<f64>().unwrap() > 0.0 && slow["strength_reason"].is_empty() && !slow["dif"].is_empty(), "{slow:?}");
    let pts = csv_rows(&out.join("points.csv"));
    assert_eq!(
        (pts[1]["done"].as_str(), pts[1]["with_strength"].as_str(), pts[1]["strength_mpa_mean"].as_str(), pts[1]["dif_mean"].as_str()),
        ("1", "0", "", "")
    );
    let md = std::fs::read_to_string(out.join("results.md")).unwrap();
    assert!(md.contains("| 5000 | grid | 1/1 | n/a |"), "{md}");
    assert!(md.contains(&format!("- case 1 `{}`: no strength: no step reached dynamic balance", ids[1])), "{md}");
    assert!(stdout(&o).contains("2 finished (1 without a strength"), "{}", stdout(&o));
    let c = mesofrac(&["sweep", "collect", out.to_str().unwrap()]);
    assert_eq!(c.status.code(), Some(0), "{}", stderr(&c));
    assert!(stdout(&c).contains("1 without a strength"), "{}", stdout(&c));
}

#[cfg(unix)]
#[test]
fn a_full_stdout_or_stderr_exits_2_without_a_panic() {
    let d = setup(100);
    let full = || std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
    let run = |args: &[&str], out: bool| {
        let mut c = Command::new(common::exe());
        c.args(args);
        if out {
            c.stdout(full()).stderr(Stdio::piped());
        } else {
            c.stdout(Stdio::piped()).stderr(full());
        }
        c.output().unwrap()
    };
    let (f, o) = (d.path().join("s.toml"), d.path().join("o"));
    let (f, o) = (f.to_str().unwrap(), o.to_str().unwrap());
    let r = run(&["sweep", f, "--out", o], true);
    assert_eq!(r.status.code(), Some(2), "{}", stderr(&r));
    assert!(stderr(&r).contains("stdout") && !stderr(&r).contains("panicked"), "{}", stderr(&r));
    assert!(d.path().join("o/results.csv").exists(), "the sweep itself ran");
    for args in [&["sweep", "collect", o][..], &["sweep", f, "--out", o, "--emit", "slurm"][..]] {
        let r = run(args, true);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {}", stderr(&r));
        assert!(!stderr(&r).contains("panicked"), "{}", stderr(&r));
    }
    // the per-case lines go to stderr
    let r = run(&["sweep", f, "--out", d.path().join("o2").to_str().unwrap()], false);
    assert_eq!(r.status.code(), Some(2));
}
