//! `mesofrac replay DIR [--from STEP]`: recompute a stored run and verify every stored hash.

use super::dir::{RunDir, cadence_steps, load_run_scene, recorded_threads};
use super::job::{Job, with_threads};
use crate::error::{Error, Result};
use crate::replay::diff;
use crate::replay::manifest::Manifest;
use crate::replay::snapshot;
use std::path::{Path, PathBuf};

/// Result of a replay.
#[derive(Clone, Debug, PartialEq)]
pub struct ReplayOutcome {
    /// Stored hashes checked and equal.
    pub verified: usize,
    /// First mismatch: step and a report (field diff where a stored state was available), or
    /// the records found missing before recomputing (rows, snapshots), all of them listed. The
    /// step is [`NO_STEP`] for a damaged file whose step is not known (final.mfs,
    /// summary.json).
    pub mismatch: Option<(u64, String)>,
    /// What was not checked and why (no snapshots stored; the last snapshot of a killed run).
    pub warnings: Vec<String>,
}

/// The step of a [`ReplayOutcome::mismatch`] in a file whose step is not known.
pub const NO_STEP: u64 = u64::MAX;

/// What `summary.json` says: the run's last step and final state hash.
struct StoredSummary {
    steps: u64,
    hash: String,
}

/// Reads `summary.json` if it exists (None when absent); a file that does not parse, or lacks
/// `steps` or `final_state_hash`, is reported as damaged.
fn stored_summary(rd: &RunDir) -> std::result::Result<Option<StoredSummary>, (u64, String)> {
    let path = rd.root.join("summary.json");
    if !path.exists() {
        return Ok(None);
    }
    let damaged = |why: String| (NO_STEP, format!("{} is damaged: {why}", path.display()));
    let text = crate::files::read_to_string(&path).map_err(|e| damaged(e.to_string()))?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| damaged(e.to_string()))?;
    match (v["steps"].as_u64(), v["final_state_hash"].as_str()) {
        (Some(steps), Some(hash)) => Ok(Some(StoredSummary { steps, hash: hash.to_string() })),
        _ => Err(damaged("no steps or final_state_hash".to_string())),
    }
}

/// "step 150" or "step 150 (and 19 more: ... up to step 3000)" for a list of missing steps.
fn steps_list(missing: &[u64]) -> String {
    match missing {
        [one] => format!("step {one}"),
        [first, .., last] => format!("step {first} (and {} more, up to step {last})", missing.len() - 1),
        [] => String::new(),
    }
}

/// The records a run must hold, checked before recomputing: manifest rows ascending and
/// unique, a row at every `output.hash_every` step up to the last stored step (the latest of
/// the manifest's last row, the snapshots and summary.json's step), `snap_<step>.mfs` at step
/// 0 and every `output.snapshot_every` step up to it, and `final.mfs` when summary.json
/// exists. Returns the failures (step, message) and the warnings.
///
/// Two gaps are warnings, not failures, because a run leaves them legitimately: a directory
/// with no snapshot at all and no summary.json (a manifest-only record such as the reference
/// runs in replays/; only its hashes can be checked), and a missing snapshot at the manifest's
/// last row when nothing later is stored (a kill -9 after the manifest was written and before
/// the snapshot was renamed into place; `--resume` continues from the snapshot before it).
fn missing_records(
    rd: &RunDir,
    scene: &crate::scene::Scene,
    stored: &Manifest,
    lines: &[(usize, String)],
    snaps: &[StoredSnapshot],
    summary: Option<&StoredSummary>,
) -> (Vec<(u64, String)>, Vec<String>) {
    let (mut fail, mut warn) = (Vec::new(), Vec::new());
    let mpath = rd.manifest();
    for k in 1..stored.entries.len() {
        let (prev, step) = (stored.entries[k - 1].0, stored.entries[k].0);
        let (la, lb) = (lines[k - 1].0, lines[k].0);
        if step == prev {
            fail.push((step, format!("{}: duplicate rows for step {step} (lines {la} and {lb})", mpath.display())));
        } else if step < prev {
            fail.push((step, format!("{}: rows out of order: step {step} (line {lb}) after step {prev} (line {la})", mpath.display())));
        }
    }
    let manifest_last = stored.entries.iter().map(|e| e.0).max().unwrap_or(0);
    let snap_last = snaps.iter().map(|s| s.step).max();
    let summary_step = summary.map(|s| s.steps);
    let last = manifest_last.max(snap_last.unwrap_or(0)).max(summary_step.unwrap_or(0));
    let hash_every = scene.output.hash_every;
    let missing: Vec<u64> = cadence_steps(hash_every, last).into_iter().filter(|s| stored.hash_at(*s).is_none()).collect();
    if !missing.is_empty() {
        fail.push((
            missing[0],
            format!(
                "{}: no row for {} (output.hash_every = {hash_every}; the run's records reach step {last}): rows were deleted or the manifest was truncated",
                mpath.display(),
                steps_list(&missing)
            ),
        ));
    }
    if snaps.is_empty() && summary.is_none() {
        warn.push(format!(
            "{} holds no snapshot (a manifest-only record, like the reference runs in replays/): only the manifest's hashes were checked",
            rd.replay().display()
        ));
        return (fail, warn);
    }
    let named: Vec<u64> = rd.snapshots().into_iter().map(|(s, _)| s).collect();
    let snapshot_every = scene.output.snapshot_every;
    let mut want = cadence_steps(snapshot_every, last);
    if want.is_empty() {
        want.push(0);
    }
    // the run went on after writing the snapshot of `step`: a snap_*.mfs beyond it, or a
    // final.mfs or summary.json at or beyond it (both are written after the loop's snapshot)
    let fin = rd.final_snapshot();
    let later = |step: u64| snaps.iter().any(|s| if s.path == fin { s.step >= step } else { s.step > step }) || summary_step.is_some_and(|s| s >= step);
    let mut lost = Vec::new();
    for step in want.into_iter().filter(|s| !named.contains(s)) {
        if step == manifest_last && !later(step) {
            warn.push(format!(
                "{} is missing: the run was probably killed while writing it (the manifest ends at its step and nothing later is stored); its step was checked against the manifest only",
                rd.snapshot(step).display()
            ));
        } else {
            lost.push(step);
        }
    }
    if let Some(&first) = lost.first() {
        let names: Vec<String> = lost.iter().map(|s| format!("snap_{s:09}.mfs")).collect();
        fail.push((
            first,
            format!(
                "{}: missing snapshot{} {} (step 0 and every output.snapshot_every = {snapshot_every} steps up to step {last}, the last the run's records reach)",
                rd.replay().display(),
                if lost.len() > 1 { "s" } else { "" },
                names.join(", ")
            ),
        ));
    }
    if let Some(s) = summary
        && !rd.final_snapshot().exists()
    {
        fail.push((s.steps, format!("{} is missing, but summary.json says the run ended at step {}", rd.final_snapshot().display(), s.steps)));
    }
    (fail, warn)
}

/// Loads the snapshot of a run at or before `step` (the latest such), refusing one of another
/// scene.
pub fn snapshot_at_or_before(dir: &RunDir, step: u64, scene_hash: &[u8; 32]) -> Result<Option<(u64, crate::state::State)>> {
    let snaps = dir.snapshots();
    match snaps.iter().rev().find(|(s, _)| *s <= step) {
        Some((s, p)) => {
            let (h, st) = snapshot::read(p)?;
            if &h.scene_hash != scene_hash {
                return Err(Error::input(format!("{}: the snapshot belongs to another scene (its scene hash is not that of replay/scene.toml)", p.display())));
            }
            Ok(Some((*s, st)))
        }
        None => Ok(None),
    }
}

/// A stored snapshot to check: its step (from the state inside) and state hash (hex).
struct StoredSnapshot {
    step: u64,
    hash: String,
    path: PathBuf,
}

/// Reads every snapshot of the run (`snap_*.mfs` and `final.mfs`); the first one that is
/// damaged, of another scene, or not at the step its name says is reported as a mismatch.
fn stored_snapshots(rd: &RunDir, scene_hash: &[u8; 32]) -> std::result::Result<Vec<StoredSnapshot>, (u64, String)> {
    let mut files = rd.snapshots();
    if rd.final_snapshot().exists() {
        files.push((u64::MAX, rd.final_snapshot()));
    }
    let mut out = Vec::new();
    for (named, path) in files {
        let (h, st) = snapshot::read(&path).map_err(|e| (named, format!("stored snapshot {} is damaged: {}", path.display(), e.message())))?;
        if &h.scene_hash != scene_hash {
            return Err((
                st.counters.step,
                format!("stored snapshot {} is foreign: it belongs to another scene (its scene hash is not that of replay/scene.toml)", path.display()),
            ));
        }
        if named != u64::MAX && named != st.counters.step {
            return Err((named, format!("stored snapshot {} holds step {}, not the step its name says", path.display(), st.counters.step)));
        }
        out.push(StoredSnapshot { step: st.counters.step, hash: snapshot::hash_hex(&h), path });
    }
    out.sort_by(|a, b| a.step.cmp(&b.step).then(a.path.cmp(&b.path)));
    Ok(out)
}

/// Replays the run in `dir` from step 0 (regenerating the specimen) or from the snapshot at or
/// before `from`, on `threads` workers (0 = the thread count of the original run). Every stored
/// hash of the manifest and every stored snapshot (bit for bit, through its state hash, which
/// its header check covers) is compared with the recomputed state at its step; the first
/// difference is reported with the fields that differ, or the file that is damaged or foreign.
/// Before recomputing, the records that must exist are checked ([`missing_records`]); while
/// recomputing, each row's `time_s` (as written) and summary.json's final hash are compared too.
pub fn replay(dir: &Path, from: Option<u64>, threads: usize) -> Result<ReplayOutcome> {
    let rd = RunDir::new(dir);
    let (scene, text) = load_run_scene(&rd)?;
    let mtext = crate::files::read_to_string(&rd.manifest()).map_err(|e| Error::input(format!("{}: no manifest ({e})", rd.manifest().display())))?;
    let stored = Manifest::parse(&mtext).map_err(|e| Error::input(format!("{}: {}", rd.manifest().display(), e.message())))?;
    let lines = Manifest::time_fields(&mtext);
    if stored.entries.is_empty() {
        return Err(Error::input(format!("{}: the manifest is empty", rd.manifest().display())));
    }
    let own_hash = super::job::scene_hash(&text);
    let fail = |m: (u64, String), warnings: Vec<String>| Ok(ReplayOutcome { verified: 0, mismatch: Some(m), warnings });
    let snaps = match stored_snapshots(&rd, &own_hash) {
        Ok(s) => s,
        Err(m) => return fail(m, Vec::new()),
    };
    let summary = match stored_summary(&rd) {
        Ok(s) => s,
        Err(m) => return fail(m, Vec::new()),
    };
    let (missing, warnings) = missing_records(&rd, &scene, &stored, &lines, &snaps, summary.as_ref());
    if let Some(&(first, _)) = missing.first() {
        let report: Vec<String> = missing.into_iter().map(|m| m.1).collect();
        return fail((first, report.join("\n")), warnings);
    }
    let threads = if threads > 0 { threads } else { recorded_threads(&rd) };
    with_threads(threads, || -> Result<ReplayOutcome> {
        let mut job = match from {
            None | Some(0) => {
                let mut j = Job::start(scene, text)?;
                j.record_start()?;
                j
            }
            Some(step) => {
                let (_, state) =
                    snapshot_at_or_before(&rd, step, &own_hash)?.ok_or_else(|| Error::input(format!("--from {step}: no snapshot at or before that step")))?;
                Job::from_state(scene, text, state)
            }
        };
        /// What is stored at a step: a manifest row (its index), a snapshot, summary.json.
        enum Stored<'a> {
            Row(usize),
            Snap(&'a StoredSnapshot),
            Summary(&'a StoredSummary),
        }
        // check points in step order: rows, then snapshots, then the summary at a step
        let mut points: Vec<(u64, u8, Stored)> = stored.entries.iter().enumerate().map(|(k, e)| (e.0, 0, Stored::Row(k))).collect();
        points.extend(snaps.iter().map(|s| (s.step, 1, Stored::Snap(s))));
        points.extend(summary.iter().map(|s| (s.steps, 2, Stored::Summary(s))));
        points.sort_by_key(|p| (p.0, p.1));
        let mut verified = 0;
        let out = |verified, m: (u64, String)| Ok(ReplayOutcome { verified, mismatch: Some(m), warnings: warnings.clone() });
        for (step, _, what) in points {
            if step < job.state.counters.step {
                continue;
            }
            if step > job.state.counters.step {
                job.advance(Some(step), |_| {})?;
            }
            if job.state.counters.step != step {
                return out(verified, (step, format!("the recomputed run stopped at step {}, before stored step {step}", job.state.counters.step)));
            }
            let mine = match job.manifest.hash_at(step) {
                Some(h) => h.to_string(),
                None => job.record_hash()?,
            };
            match what {
                Stored::Row(k) => {
                    if mine != stored.entries[k].2 {
                        let report = explain(&mut job, step, &snaps)?;
                        return out(verified, (step, report));
                    }
                    let (line, written) = (&lines[k].0, &lines[k].1);
                    let time = Manifest::time_text(job.state.counters.time);
                    if *written != time {
                        return out(
                            verified,
                            (
                                step,
                                format!(
                                    "{} line {line}: time_s at step {step} is '{written}', but the recomputed state's time is '{time}' (its hash matches: the time column was edited)",
                                    rd.manifest().display()
                                ),
                            ),
                        );
                    }
                }
                Stored::Snap(s) => {
                    if mine != s.hash {
                        let (_, stored_state) = snapshot::read(&s.path)?;
                        let d = diff::diff_states(&stored_state, &job.state);
                        let report = format!(
                            "stored snapshot {} differs from the recomputed state at step {step}; fields of the snapshot (a) against the recomputed state (b):\n{}",
                            s.path.display(),
                            render_or_note(&d)
                        );
                        return out(verified, (step, report));
                    }
                }
                Stored::Summary(s) => {
                    if mine != s.hash {
                        let report = format!(
                            "{}: final_state_hash {} is not the hash of the recomputed state at its step {step} ({mine}): summary.json was edited or comes from another run",
                            rd.root.join("summary.json").display(),
                            s.hash
                        );
                        return out(verified, (step, report));
                    }
                }
            }
            verified += 1;
        }
        Ok(ReplayOutcome { verified, mismatch: None, warnings: warnings.clone() })
    })?
}

/// A field report, or a note saying why there is none.
fn render_or_note(d: &[diff::FieldDiff]) -> String {
    if d.is_empty() {
        "no field differs: the stored hash does not belong to this state (the manifest or snapshot was edited, or comes from another run)\n".to_string()
    } else {
        diff::render(d)
    }
}

/// After a manifest mismatch at `step`: advance to the first stored snapshot at or after it
/// and diff.
fn explain(job: &mut Job, step: u64, snaps: &[StoredSnapshot]) -> Result<String> {
    let Some(s) = snaps.iter().find(|s| s.step >= step) else {
        return Ok(format!("state hash differs at step {step}; no stored snapshot at or after it to compare fields"));
    };
    if s.step > job.state.counters.step {
        job.advance(Some(s.step), |_| {})?;
    }
    let (_, stored) = snapshot::read(&s.path)?;
    let d = diff::diff_states(&stored, &job.state);
    Ok(format!(
        "state hash differs at step {step}; fields of the stored snapshot {} (a) against the recomputed state (b) at step {}:\n{}",
        s.path.display(),
        s.step,
        render_or_note(&d)
    ))
}
