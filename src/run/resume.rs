//! `mesofrac run --resume DIR`: finding the last usable snapshot, loading it, and rebuilding
//! the records (manifest, curve, VTK series, peak positions) up to its step.

use super::dir::{RunDir, cadence_steps, decode_positions, load_run_scene, recorded_threads};
use super::drive::{RunOptions, drive};
use super::job::{Job, scene_hash, with_threads};
use crate::error::{Error, Result};
use crate::output::curve::{self, CurveRow};
use crate::output::summary::Summary;
use crate::replay::{manifest::Manifest, snapshot};
use crate::state::State;
use std::path::{Path, PathBuf};

/// `mesofrac run --resume DIR`: continues from the latest usable snapshot.
///
/// The records are checked before anything is written: a snapshot of another scene, a
/// manifest or curve that does not cover every step up to the snapshot, or a manifest whose
/// hash at the snapshot's step (or at an earlier snapshot's step, against that snapshot's
/// header) is not the snapshot's, is refused (exit 2, naming the file); rows between snapshots
/// are checked for form only (`replay` recomputes them). Temporaries a killed writer left are
/// removed first. A damaged snapshot (truncated, flipped bits) is skipped for the next earlier
/// one with a warning that names it. Rows of the manifest, curve and VTK series that were
/// written at a stop off their cadence (`--steps N`, a signal) are dropped, so the resumed
/// run's files are those of an uninterrupted run, byte for byte.
pub fn resume(out: &Path, opts: &RunOptions) -> Result<Summary> {
    let dir = RunDir::new(out);
    let (scene, text) = load_run_scene(&dir)?;
    let lock = dir.lock()?;
    // temporaries of a writer killed mid-write (kill -9) are never renamed into place
    dir.remove_temp_leftovers(&lock)?;
    let (path, header, state) = resume_point(&dir, &scene_hash(&text))?;
    let step = state.counters.step;
    let threads = if opts.threads > 0 { opts.threads } else { recorded_threads(&dir) };
    let mut job = Job::from_state(scene, text, state);
    job.manifest = resumed_manifest(&dir, job.scene.output.hash_every, step, &snapshot::hash_hex(&header), &path)?;
    job.curve = resumed_curve(&dir, job.scene.output.every, step)?;
    if let Some(pk) = std::fs::read(dir.peak_positions()).ok().and_then(|b| decode_positions(&b))
        && pk.0 == job.state.counters.peak_step
        && pk.1.len() == job.state.particles.len()
    {
        job.peak_positions = Some(pk);
    }
    let vtk_every = job.scene.output.vtk_every;
    if let Ok(list) = crate::output::vtk::read_pvd(&dir.root.join("particles.pvd")) {
        for e in list {
            let st = e.file.trim_start_matches("vtk/particles_").trim_end_matches(".vtu").parse::<u64>();
            if let Ok(st) = st
                && st <= step
                && vtk_every > 0
                && st % vtk_every == 0
            {
                job.vtk_frames.push((e.time, st));
            }
        }
    }
    job.dir = Some(dir);
    if opts.signals {
        crate::interrupt::install();
    }
    with_threads(threads, || drive(&mut job, opts))?
}

/// The snapshot to resume from: the latest usable one of `final.mfs` and `snap_*.mfs`.
/// A damaged file is passed over with a warning; a foreign one (another scene's) or a finished
/// run is an error.
fn resume_point(dir: &RunDir, scene_hash: &[u8; 32]) -> Result<(PathBuf, snapshot::Header, State)> {
    let mut damaged: Vec<String> = Vec::new();
    let mut take = |path: &Path| -> Result<Option<(snapshot::Header, State)>> {
        if !path.exists() {
            return Ok(None);
        }
        match snapshot::read(path) {
            Err(e) => {
                damaged.push(format!("{e}"));
                Ok(None)
            }
            Ok((h, st)) => {
                if &h.scene_hash != scene_hash {
                    return Err(Error::input(format!(
                        "{}: the snapshot belongs to another scene (its scene hash is not that of {}); refusing to resume from it",
                        path.display(),
                        dir.scene().display()
                    )));
                }
                if st.counters.finished != 0 {
                    return Err(Error::input(format!(
                        "--resume {}: the run already finished (step {}, {})",
                        dir.root.display(),
                        st.counters.step,
                        path.display()
                    )));
                }
                Ok(Some((h, st)))
            }
        }
    };
    let fin = take(&dir.final_snapshot())?.map(|(h, s)| (dir.final_snapshot(), h, s));
    let mut snap = None;
    for (_, p) in dir.snapshots().into_iter().rev() {
        if let Some((h, s)) = take(&p)? {
            snap = Some((p, h, s));
            break;
        }
    }
    let best = match (fin, snap) {
        (Some(f), Some(s)) => Some(if f.2.counters.step >= s.2.counters.step { f } else { s }),
        (f, s) => f.or(s),
    };
    let Some(best) = best else {
        if damaged.is_empty() {
            return Err(Error::input(format!(
                "--resume {0}: the run stopped before its first snapshot (replay/ holds none), so there is nothing to continue; start it again with `mesofrac run SCENE --out {0} --force` (SCENE: the scene it was started from; replay/scene.toml is a copy)",
                dir.root.display()
            )));
        }
        let why = damaged.join("; ");
        return Err(Error::input(format!("--resume {}: no usable snapshot to resume from ({why})", dir.root.display())));
    };
    for d in &damaged {
        crate::warnln!("mesofrac: warning: {d}; resuming from {} at step {} instead", best.0.display(), best.2.counters.step);
    }
    Ok(best)
}

/// The manifest of a run up to the resume step, checked against the cadence and the snapshot.
fn resumed_manifest(dir: &RunDir, hash_every: u64, step: u64, snap_hash: &str, snap: &Path) -> Result<Manifest> {
    let path = dir.manifest();
    let text = crate::files::read_to_string(&path).map_err(|e| Error::input(format!("--resume: {}: {e}", path.display())))?;
    let mut m = Manifest::parse(&text).map_err(|e| Error::input(format!("{}: {}", path.display(), e.message())))?;
    if let Some(h) = m.hash_at(step)
        && h != snap_hash
    {
        return Err(Error::input(format!(
            "{}: its hash at step {step} is not that of {} ({h} vs {snap_hash}); the manifest and the snapshot are not of the same run",
            path.display(),
            snap.display()
        )));
    }
    m.entries.retain(|e| e.0 <= step && hash_every > 0 && e.0 % hash_every == 0);
    // the rows carried into the resumed run, checked cheaply against the state hashes the
    // earlier snapshots claim (their headers only); rows between snapshots cannot be checked
    // without recomputing them, which is `replay`'s work
    for (at, p) in dir.snapshots() {
        if at >= step {
            continue;
        }
        let (Some(h), Ok(head)) = (m.hash_at(at), snapshot::read_header(&p)) else { continue };
        let theirs = snapshot::hash_hex(&head);
        if h != theirs {
            return Err(Error::input(format!(
                "{}: its hash at step {at} is not that of {} ({h} vs {theirs}); the manifest was edited or mixes runs (`mesofrac replay {}` checks every row)",
                path.display(),
                p.display(),
                dir.root.display()
            )));
        }
    }
    let have: Vec<u64> = m.entries.iter().map(|e| e.0).collect();
    let want = cadence_steps(hash_every, step);
    if have != want {
        let missing = want.iter().find(|s| !have.contains(s)).map_or("has rows out of order".to_string(), |s| format!("has no entry for step {s}"));
        return Err(Error::input(format!(
            "{}: damaged: it {missing}, but the snapshot {} is at step {step} (output.hash_every = {hash_every})",
            path.display(),
            snap.display()
        )));
    }
    Ok(m)
}

/// The curve rows of a run up to the resume step, checked against the cadence.
fn resumed_curve(dir: &RunDir, every: u64, step: u64) -> Result<Vec<CurveRow>> {
    let path = dir.curve();
    let text = crate::files::read_to_string(&path).map_err(|e| Error::input(format!("--resume: {}: {e}", path.display())))?;
    let mut rows = curve::parse(&text).map_err(|e| Error::input(format!("{}: {}", path.display(), e.message())))?;
    rows.retain(|r| r.step <= step && r.step % every == 0);
    let have: Vec<u64> = rows.iter().map(|r| r.step).collect();
    let want = cadence_steps(every, step);
    if have != want {
        let missing = want.iter().find(|s| !have.contains(s)).map_or("has rows out of order".to_string(), |s| format!("has no row for step {s}"));
        return Err(Error::input(format!("{}: damaged: it {missing}, but the run is resumed at step {step} (output.every = {every})", path.display())));
    }
    Ok(rows)
}
