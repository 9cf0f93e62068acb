//! The run directory: its layout, the paths in it, its lock, and the small records beside
//! the snapshots (`replay/run.json`, `replay/peak_positions.bin`).
//!
//! Layout:
//! - `summary.json`, `curve.csv`, pictures (`*.png`), VTK (`*.pvd`, `vtk/`), `profile.json` and
//!   `profile_summary.md`;
//! - `replay/scene.toml` (the exact input), `replay/run.json` (threads), `replay/manifest.csv`
//!   (step, time_s, state_hash at `output.hash_every`), `replay/snap_<step>.mfs` snapshots at
//!   `output.snapshot_every` (and step 0), `replay/final.mfs`, `replay/peak_positions.bin`;
//! - `mesofrac.lock` while a process writes into it ([`crate::runlock`]).

use crate::error::{Error, Result};
use crate::output::atomic_write;
use crate::runlock::RunLock;
use crate::scene::Scene;
use std::path::{Path, PathBuf};

/// Paths of a run directory.
#[derive(Clone, Debug)]
pub struct RunDir {
    pub root: PathBuf,
}

impl RunDir {
    pub fn new(root: &Path) -> RunDir {
        RunDir { root: root.to_path_buf() }
    }
    pub fn replay(&self) -> PathBuf {
        self.root.join("replay")
    }
    pub fn scene(&self) -> PathBuf {
        self.replay().join("scene.toml")
    }
    pub fn manifest(&self) -> PathBuf {
        self.replay().join("manifest.csv")
    }
    pub fn snapshot(&self, step: u64) -> PathBuf {
        self.replay().join(format!("snap_{step:09}.mfs"))
    }
    pub fn final_snapshot(&self) -> PathBuf {
        self.replay().join("final.mfs")
    }
    pub fn curve(&self) -> PathBuf {
        self.root.join("curve.csv")
    }
    /// The run's thread count, version, scene directory, particle limit and pressure solver.
    pub fn run_json(&self) -> PathBuf {
        self.replay().join("run.json")
    }
    /// Particle positions at the latest peak (format: `encode_positions`).
    pub fn peak_positions(&self) -> PathBuf {
        self.replay().join("peak_positions.bin")
    }
    /// Snapshots present (step, path), ascending by step; `final.mfs` is included by its step.
    pub fn snapshots(&self) -> Vec<(u64, PathBuf)> {
        let mut v = Vec::new();
        if let Ok(rd) = std::fs::read_dir(self.replay()) {
            for e in rd.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                if let Some(num) = name.strip_prefix("snap_").and_then(|s| s.strip_suffix(".mfs"))
                    && let Ok(step) = num.parse::<u64>()
                {
                    v.push((step, e.path()));
                }
            }
        }
        v.sort();
        v
    }

    /// True when `replay/` holds a snapshot file (`snap_*.mfs` or `final.mfs`), usable or not:
    /// the directory is one `--resume` may continue.
    pub fn has_snapshot(&self) -> bool {
        !self.snapshots().is_empty() || self.final_snapshot().exists()
    }

    /// Removes the temporaries a killed writer left in the directory, in `replay/` and in
    /// `vtk/` (the folders a run writes into; `.<file>.tmp<pid>`,
    /// [`crate::files::is_temp_name`]); only under the directory's lock.
    pub fn remove_temp_leftovers(&self, _lock: &RunLock) -> Result<Vec<PathBuf>> {
        let mut removed = crate::files::remove_temp_leftovers(&self.root)?;
        removed.extend(crate::files::remove_temp_leftovers(&self.replay())?);
        removed.extend(crate::files::remove_temp_leftovers(&self.root.join("vtk"))?);
        Ok(removed)
    }

    /// Takes the directory's lock for a resume (held until the returned value is dropped; a
    /// second process writing into it stops here, naming the first).
    pub fn lock(&self) -> Result<RunLock> {
        crate::runlock::acquire(&self.root)
    }

    /// Makes the directory ready for a fresh run and returns its lock: creates it, takes the
    /// lock, checks it again under the lock (`check_out_dir`), with `force` removes the
    /// outputs of an earlier run and the temporaries a killed writer left, then writes
    /// `replay/scene.toml` (the exact `text`) and `replay/run.json`.
    pub fn prepare_fresh(&self, force: bool, text: &str, threads: usize, scene: &Scene) -> Result<RunLock> {
        std::fs::create_dir_all(&self.root).map_err(|e| Error::io(&self.root, e))?;
        let lock = self.lock()?;
        check_out_dir(&self.root, force)?;
        if force {
            clear_outputs(&self.root)?;
            self.remove_temp_leftovers(&lock)?;
        }
        std::fs::create_dir_all(self.replay()).map_err(|e| Error::io(&self.replay(), e))?;
        atomic_write(&self.scene(), text.as_bytes())?;
        write_run_info(self, threads, scene)?;
        Ok(lock)
    }
}

/// Particle positions at the peak (for the crack picture), kept beside the snapshots so that a
/// resumed run draws the same picture: step (u64), n (u64), x[n], y[n] (f64), little-endian.
pub(super) fn encode_positions(step: u64, x: &[f64], y: &[f64]) -> Vec<u8> {
    let mut b = Vec::with_capacity(16 + 16 * x.len());
    b.extend_from_slice(&step.to_le_bytes());
    b.extend_from_slice(&(x.len() as u64).to_le_bytes());
    for v in x.iter().chain(y) {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b
}

/// The inverse of [`encode_positions`]; None for a damaged file.
pub(super) fn decode_positions(b: &[u8]) -> Option<(u64, Vec<f64>, Vec<f64>)> {
    let word = |k: usize| b.get(8 * k..8 * k + 8).map(|s| u64::from_le_bytes(s.try_into().unwrap()));
    let (step, n) = (word(0)?, word(1)?);
    // checked: a damaged file with a huge count must not overflow into a match
    if n.checked_mul(16).and_then(|v| v.checked_add(16)) != Some(b.len() as u64) {
        return None;
    }
    let n = n as usize;
    let vals: Vec<f64> = (0..2 * n).map(|k| f64::from_bits(word(2 + k).unwrap())).collect();
    Some((step, vals[..n].to_vec(), vals[n..].to_vec()))
}

/// True when `dir` holds anything but its lock file.
fn non_empty(dir: &Path) -> bool {
    std::fs::read_dir(dir).map(|r| r.flatten().any(|e| e.file_name() != crate::runlock::LOCK_FILE)).unwrap_or(false)
}

/// Files and folders a run writes at the top of its directory (besides `replay/`); `--force`
/// removes exactly these, so nothing of an earlier run is left beside the new one and nothing
/// else the directory holds is touched.
pub const RUN_OUTPUTS: &[&str] = &[
    "summary.json",
    "curve.csv",
    "specimen.png",
    "stress_strain.png",
    "cracks_peak.png",
    "cracks_final.png",
    "displacement.png",
    "pore_pressure.png",
    "profile.json",
    "profile_summary.md",
    "particles.pvd",
    "bonds.pvd",
    "cells.pvd",
    "vtk",
    "replay",
];

/// Removes the outputs of an earlier run from `dir` (`--force`).
fn clear_outputs(dir: &Path) -> Result<()> {
    for name in RUN_OUTPUTS {
        let p = dir.join(name);
        let r = match std::fs::symlink_metadata(&p) {
            Err(_) => continue,
            Ok(m) if m.is_dir() => std::fs::remove_dir_all(&p),
            Ok(_) => std::fs::remove_file(&p),
        };
        r.map_err(|e| Error::io(&p, e))?;
    }
    Ok(())
}

/// Refuses an output directory that holds something unless `--force`.
pub(super) fn check_out_dir(out: &Path, force: bool) -> Result<()> {
    crate::files::refuse_non_directory(out)?;
    if non_empty(out) && !force {
        // --resume is advice only where it can work: a snapshot to continue from
        let resume = if RunDir::new(out).has_snapshot() { ", or --resume to continue it" } else { "" };
        return Err(Error::input(format!("--out {}: directory is not empty; pass --force to overwrite it{resume}", out.display())));
    }
    Ok(())
}

/// Writes `replay/run.json`: what a replay needs besides the scene (threads, the scene's
/// directory for relative paths, the particle limit) and the pressure solver.
fn write_run_info(dir: &RunDir, threads: usize, scene: &Scene) -> Result<()> {
    let scene_dir = std::fs::canonicalize(&scene.base_dir).unwrap_or_else(|_| scene.base_dir.clone());
    let mut info = serde_json::json!({
        "threads": threads,
        "version": env!("CARGO_PKG_VERSION"),
        "scene_dir": scene_dir.display().to_string(),
        "max_particles": scene.max_particles,
    });
    if let Some(c) = crate::coupling::Coupling::from_scene(scene) {
        // the pressure solver, and whether its bits may depend on the CPU type (faer's
        // Cholesky picks SIMD kernels at run time; the default CG does not)
        info["pressure_solver"] = c.fluid.solver.name().into();
        info["tied_to_cpu_type"] = c.fluid.solver.cpu_dependent().into();
    }
    atomic_write(&dir.run_json(), info.to_string().as_bytes())
}

/// `replay/run.json` parsed (null when absent or unreadable).
fn run_info(dir: &RunDir) -> serde_json::Value {
    crate::files::read_to_string(&dir.run_json()).ok().and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok()).unwrap_or_default()
}

/// The steps of a record cadence up to `step`: 0, every, 2 every, ... (none for every = 0):
/// where a run writes its manifest rows, curve rows or snapshots.
pub(super) fn cadence_steps(every: u64, step: u64) -> Vec<u64> {
    step.checked_div(every).map_or(Vec::new(), |n| (0..=n).map(|k| k * every).collect())
}

/// Thread count recorded in a run directory (0 = all cores).
pub fn recorded_threads(dir: &RunDir) -> usize {
    // a run from a larger machine: as many as this one takes (the results do not depend on it)
    (run_info(dir)["threads"].as_u64().unwrap_or(0) as usize).min(crate::awake::max_threads())
}

/// The scene of a run directory (exact text) with relative paths resolved as in the original
/// run, and the particle limit the run was started with.
pub fn load_run_scene(dir: &RunDir) -> Result<(Scene, String)> {
    let text = crate::files::read_to_string(&dir.scene())
        .map_err(|e| Error::input(format!("{}: not a run directory (no replay/scene.toml: {e})", dir.root.display())))?;
    let mut scene = Scene::parse(&text, &dir.scene().display().to_string())?;
    let info = run_info(dir);
    scene.base_dir = info["scene_dir"].as_str().map(PathBuf::from).unwrap_or_else(|| dir.replay());
    scene.max_particles = info["max_particles"].as_u64().unwrap_or(0);
    Ok((scene, text))
}
