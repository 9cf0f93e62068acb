//! Profiling as a feature: `run --profile` writes a Chrome trace (stage spans per step over the
//! window, per-worker chunk spans of the DEM and fluid loops, counters per output interval, and
//! their summary table) without changing any state hash; `mesofrac bench` prints per-stage rates, the machine and a JSON line.

mod common;
use common::*;

/// The small wet scene (pore fluid: remesh and solver counters), cut to 300 steps, two threads.
fn scene(dir: &std::path::Path) -> std::path::PathBuf {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/small_wet.toml")).unwrap();
    let text = text.replace("max_strain = 0.03", "max_strain = 0.03\nmax_steps = 300");
    assert!(text.contains("max_steps = 300"));
    write_scene(dir, "s.toml", &text)
}

/// Exit 0, or the test fails with stderr.
fn ok(o: &std::process::Output, what: &str) {
    assert_eq!(o.status.code(), Some(0), "{what}: {}", stderr(o));
}

#[test]
fn profiled_run_has_the_hashes_of_a_plain_run_and_a_valid_trace() {
    let t = tempfile::tempdir().unwrap();
    let s = scene(t.path());
    let (plain, prof) = (t.path().join("plain"), t.path().join("prof"));
    let o = mesofrac(&["run", s.to_str().unwrap(), "--out", plain.to_str().unwrap(), "--quiet", "--threads", "2"]);
    ok(&o, "plain run");
    let o = mesofrac(&[
        "run",
        s.to_str().unwrap(),
        "--out",
        prof.to_str().unwrap(),
        "--quiet",
        "--threads",
        "2",
        "--profile",
        "--profile-steps",
        "20",
        "--profile-from",
        "100",
    ]);
    ok(&o, "profiled run");
    assert_eq!(manifest(&plain), manifest(&prof), "profiling changed a state hash");
    assert!(!plain.join("profile.json").exists());
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(prof.join("profile.json")).unwrap()).unwrap();
    let ev = v["traceEvents"].as_array().expect("traceEvents");
    let spans: Vec<_> = ev.iter().filter(|e| e["ph"] == "X").collect();
    for stage in ["collide", "contacts", "integrate"] {
        let n = spans.iter().filter(|e| e["name"] == stage && e["args"]["chunk"].is_null()).count();
        assert_eq!(n, 20, "{stage}: one span per step of the 20-step window");
    }
    assert!(spans.iter().any(|e| !e["args"]["chunk"].is_null()), "per-chunk worker spans");
    // the pore fluid's loops mark their chunks too, named by the loop
    for l in ["fluid_local", "fluid_forces", "fluid_assembly", "cg_product"] {
        assert!(spans.iter().any(|e| e["name"] == l && !e["args"]["chunk"].is_null()), "chunk spans of {l}");
    }
    let table = std::fs::read_to_string(prof.join("profile_summary.md")).expect("profile_summary.md");
    assert!(table.contains("Steps 100..120 (20 recorded), 2 worker(s)"), "{table}");
    for row in ["| fluid_flow | ", "| contacts | contacts | ", "| fluid_local | fluid_flow | ", "| cg_product | fluid_flow | "] {
        assert!(table.lines().any(|l| l.starts_with(row)), "{row} in\n{table}");
    }
    assert!(!plain.join("profile_summary.md").exists());
    // a later run into the same directory without --profile leaves neither file behind
    let o = mesofrac(&["run", s.to_str().unwrap(), "--out", prof.to_str().unwrap(), "--quiet", "--force", "--threads", "2"]);
    ok(&o, "forced plain run");
    assert!(!prof.join("profile.json").exists() && !prof.join("profile_summary.md").exists(), "--force left the profile of the earlier run");
    for e in &spans {
        assert!(e["ts"].as_f64().is_some() && e["dur"].as_f64().unwrap() >= 0.0, "{e}");
    }
    let counters: Vec<_> = ev.iter().filter(|e| e["ph"] == "C").collect();
    // 300 steps at output.every = 50
    assert!(counters.len() >= 6, "{} counter events", counters.len());
    let names: std::collections::BTreeSet<_> = counters.iter().map(|e| e["name"].as_str().unwrap().to_string()).collect();
    assert!(names.len() >= 3, "counters: {names:?}");
    // a window past the run's end is said to be empty
    let late = t.path().join("late");
    let o = mesofrac(&["run", s.to_str().unwrap(), "--out", late.to_str().unwrap(), "--quiet", "--steps", "60", "--profile", "--profile-from", "100"]);
    ok(&o, "profile past the end");
    assert!(stderr(&o).contains("the profile's window starts at step 100 and the run ended at step 60"), "{}", stderr(&o));
}

#[test]
fn bench_prints_stage_rates_machine_and_a_json_line() {
    let o = mesofrac(&["bench", "--size", "1000", "--steps", "20", "--warmup", "5", "--dry-only"]);
    ok(&o, "bench");
    let out = stdout(&o);
    assert!(out.contains("contacts") && out.contains("integrate") && out.contains("total"), "{out}");
    let line = out.lines().find(|l| l.starts_with('{')).expect("JSON line");
    let v: serde_json::Value = serde_json::from_str(line).unwrap();
    assert!(v["machine"]["cores"].as_u64().unwrap() >= 1);
    let s = &v["scenes"][0];
    assert_eq!((s["kind"].as_str(), s["steps"].as_u64()), (Some("dry"), Some(20)));
    assert!(s["particles"].as_u64().unwrap() >= 500);
    assert!(s["mps"].as_f64().unwrap() > 0.0);
    let share: f64 = s["stages"].as_array().unwrap().iter().map(|x| x["share"].as_f64().unwrap()).sum();
    assert!((share - 1.0).abs() < 1e-9, "stage shares sum to {share}");
}

#[test]
fn bench_on_two_thread_counts_takes_turns_and_compares_their_rates() {
    let o = mesofrac(&["bench", "--size", "1000", "--steps", "30", "--warmup", "5", "--dry-only", "--threads", "1,2"]);
    ok(&o, "bench on 1 and 2 threads");
    let out = stdout(&o);
    assert!(out.contains("2 threads run") && out.contains("the same state hash at the end"), "{out}");
    let line = out.lines().find(|l| l.starts_with('{')).expect("JSON line");
    let v: serde_json::Value = serde_json::from_str(line).unwrap();
    let scenes = v["scenes"].as_array().unwrap();
    assert_eq!(
        scenes.iter().map(|s| (s["kind"].as_str().unwrap(), s["threads"].as_u64().unwrap(), s["steps"].as_u64().unwrap())).collect::<Vec<_>>(),
        [("dry", 1, 30), ("dry", 2, 30)]
    );
    let s = &v["scaling"][0];
    assert_eq!((s["base_threads"].as_u64(), s["threads"].as_u64(), s["rounds"].as_u64()), (Some(1), Some(2), Some(10)));
    let r = ["round_min", "round_median", "round_max", "speedup"].map(|k| s[k].as_f64().unwrap());
    assert!(r[0] > 0.0 && r[0] <= r[1] && r[1] <= r[2] && r[3] > 0.0, "{s}");
    // the turns time the same steps as one block does: the one-count bench's step count
    let one = mesofrac(&["bench", "--size", "1000", "--steps", "30", "--warmup", "5", "--dry-only", "--threads", "2"]);
    ok(&one, "bench on 2 threads");
    let w: serde_json::Value = serde_json::from_str(stdout(&one).lines().find(|l| l.starts_with('{')).unwrap()).unwrap();
    let hash = |s: &serde_json::Value| s["state_hash"].as_str().unwrap().to_string();
    assert!(hash(&scenes[0]).len() == 64 && hash(&scenes[0]) == hash(&scenes[1]));
    assert_eq!(hash(&w["scenes"][0]), hash(&scenes[1]));
    assert_eq!(w["scaling"].as_array().map(Vec::len), Some(0));
    // the loading ends before the steps asked for: the rounds after the stop are left out
    let o = mesofrac(&["bench", "--size", "1000", "--steps", "100000000", "--warmup", "5", "--dry-only", "--threads", "1,2"]);
    ok(&o, "bench past the end of the loading");
    let v: serde_json::Value = serde_json::from_str(stdout(&o).lines().find(|l| l.starts_with('{')).unwrap()).unwrap();
    let (steps, s) = (v["scenes"][0]["steps"].as_u64().unwrap(), &v["scaling"][0]);
    assert!(steps < 100_000_000 && v["scenes"][1]["steps"].as_u64() == Some(steps), "{v}");
    assert!(s["rounds"].as_u64().unwrap() >= 1 && s["round_min"].as_f64().unwrap() > 0.0, "{s}");
    // a count given twice, or not a count, is refused with exit 2
    for bad in ["1,1", "1,x", "2,0"] {
        let o = mesofrac(&["bench", "--size", "1000", "--steps", "5", "--dry-only", "--threads", bad]);
        assert_eq!(o.status.code(), Some(2), "--threads {bad}: {}", stderr(&o));
        assert!(stderr(&o).contains("--threads"), "{}", stderr(&o));
    }
}
