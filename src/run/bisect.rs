//! `mesofrac bisect A B`: the first step (and stage) where two runs of the same scene diverge.
//!
//! 1. The stored manifests give the first common step whose hashes differ, and the last equal one.
//! 2. From A's latest snapshot at or before the last equal step, both runs are recomputed by
//!    `mesofrac trace` (B's with `--exe-b` if given, each with its own scene and thread count),
//!    printing a hash per step, or per stage with `--stages`.
//! 3. The first differing trace line names the step (and stage); both runs dump their state
//!    there and the states are compared field by field.

use super::dir::{RunDir, load_run_scene, recorded_threads};
use super::job::{Job, with_threads};
use crate::error::{Error, Result};
use crate::replay::diff;
use crate::replay::manifest::Manifest;
use crate::replay::snapshot;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Where two runs part.
#[derive(Clone, Debug, PartialEq)]
pub struct Divergence {
    /// First step whose state differs.
    pub step: u64,
    /// First stage of that step whose state differs (with --stages).
    pub stage: Option<String>,
    /// Field report at that point.
    pub report: String,
}

fn manifest(dir: &RunDir) -> Result<Manifest> {
    let text = crate::files::read_to_string(&dir.manifest()).map_err(|e| Error::input(format!("{}: no manifest ({e})", dir.manifest().display())))?;
    Manifest::parse(&text)
}

/// Runs bisect; `Ok(None)` when the stored hashes agree everywhere.
pub fn bisect(a: &Path, b: &Path, exe_b: Option<&Path>, stages: bool) -> Result<Option<Divergence>> {
    if let Some(p) = exe_b
        && !p.is_file()
    {
        return Err(Error::input(format!("--exe-b {}: no such executable", p.display())));
    }
    let (ra, rb) = (RunDir::new(a), RunDir::new(b));
    let (ma, mb) = (manifest(&ra)?, manifest(&rb)?);
    let mut last_equal: Option<u64> = None;
    let mut first_bad: Option<u64> = None;
    for (step, _, ha) in &ma.entries {
        if let Some(hb) = mb.hash_at(*step) {
            if hb == ha {
                last_equal = Some(*step);
            } else {
                first_bad = Some(*step);
                break;
            }
        }
    }
    let Some(bad) = first_bad else {
        return Ok(None);
    };
    let start = match last_equal.and_then(|g| ra.snapshots().into_iter().rev().find(|(s, _)| *s <= g)) {
        Some(s) => s,
        None => {
            // they differ from the start: compare the step-0 snapshots
            let (_, sa) = snapshot::read(&ra.snapshot(0))?;
            let (_, sb) = snapshot::read(&rb.snapshot(0))?;
            return Ok(Some(Divergence { step: 0, stage: None, report: diff::render(&diff::diff_states(&sa, &sb)) }));
        }
    };
    let me = std::env::current_exe().map_err(|e| Error::input(format!("cannot find this executable: {e}")))?;
    let exe_b = exe_b.map(Path::to_path_buf).unwrap_or_else(|| me.clone());
    let ta = trace_cmd(&me, &ra, &start.1, bad, stages, None)?;
    let tb = trace_cmd(&exe_b, &rb, &start.1, bad, stages, None)?;
    let Some((line_a, _)) = ta.iter().zip(&tb).find(|(x, y)| x != y) else {
        return Err(Error::check(format!(
            "stored hashes differ at step {bad} but the recomputed traces agree; a run is not reproducible on its own (replay each)"
        )));
    };
    let f: Vec<&str> = line_a.split(',').collect();
    let step: u64 = f.first().and_then(|v| v.parse().ok()).unwrap_or(bad);
    let stage = if stages { Some(f.get(1).ok_or_else(|| Error::check(format!("malformed trace line '{line_a}'")))?.to_string()) } else { None };
    let tmp = std::env::temp_dir().join(format!("mesofrac-bisect-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).map_err(|e| Error::io(&tmp, e))?;
    let (da, db) = (tmp.join("a.mfs"), tmp.join("b.mfs"));
    trace_cmd(&me, &ra, &start.1, step, stages, Some((&da, stage.as_deref())))?;
    trace_cmd(&exe_b, &rb, &start.1, step, stages, Some((&db, stage.as_deref())))?;
    let (_, sa) = snapshot::read(&da)?;
    let (_, sb) = snapshot::read(&db)?;
    let report = diff::render(&diff::diff_states(&sa, &sb));
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(Some(Divergence { step, stage, report }))
}

fn trace_cmd(exe: &Path, dir: &RunDir, snap: &Path, to: u64, stages: bool, dump: Option<(&Path, Option<&str>)>) -> Result<Vec<String>> {
    let mut c = Command::new(exe);
    c.arg("trace").arg(&dir.root).arg("--snapshot").arg(snap).arg("--to").arg(to.to_string());
    if stages {
        c.arg("--stages");
    }
    if let Some((path, stage)) = dump {
        c.arg("--dump").arg(path);
        if let Some(st) = stage {
            c.arg("--dump-stage").arg(st);
        }
    }
    let out = c.output().map_err(|e| Error::input(format!("cannot run {}: {e}", exe.display())))?;
    if !out.status.success() {
        return Err(Error::check(format!("{} trace failed: {}", exe.display(), String::from_utf8_lossy(&out.stderr).trim())));
    }
    Ok(String::from_utf8_lossy(&out.stdout).lines().map(str::to_string).collect())
}

/// `mesofrac trace DIR --snapshot S --to STEP`: recompute from a snapshot with the scene and
/// thread count of run DIR, printing `step,stage,hash` per step (stage `step`) or per stage.
/// With `dump`, stops at step `to` (after stage `dump_stage` if given) and writes the state.
pub fn trace(dir: &Path, snap: &Path, to: u64, stages: bool, dump: Option<PathBuf>, dump_stage: Option<String>, threads: usize) -> Result<Vec<String>> {
    let rd = RunDir::new(dir);
    let (scene, text) = load_run_scene(&rd)?;
    let (_, state) = snapshot::read(snap)?;
    let threads = if threads > 0 { threads } else { recorded_threads(&rd) };
    with_threads(threads, || -> Result<Vec<String>> {
        let mut job = Job::from_state(scene, text, state);
        if stages {
            job.pipeline.stage_hashes = Some(Vec::new());
        }
        let mut lines = Vec::new();
        while job.state.counters.step < to {
            let next = job.state.counters.step + 1;
            if dump.is_some() && next == to && dump_stage.is_some() {
                // stop inside the step, right after the named stage
                let want = dump_stage.clone().unwrap();
                let stages_list = job.pipeline.stages.clone();
                for st in stages_list {
                    job.pipeline.run_single_stage(st, &mut job.state);
                    if st.name() == want {
                        break;
                    }
                }
                break;
            }
            let stop = job.advance(Some(next), |_| {})?;
            let step = job.state.counters.step;
            match &job.pipeline.stage_hashes {
                Some(h) => {
                    for (st, hash) in h {
                        lines.push(format!("{step},{},{hash}", st.name()));
                    }
                }
                None => lines.push(format!("{step},step,{}", crate::replay::hash::state_hash(&job.state))),
            }
            if stop.is_some() {
                break;
            }
        }
        if let Some(path) = dump {
            snapshot::write(&path, &job.state, &job.scene_hash)?;
        }
        Ok(lines)
    })?
}
