//! The run driver: scene -> specimen -> state -> steps, with the outputs and the replay record.
//!
//! One file per concern; this file only re-exports what the rest of the crate uses:
//! - `dir`: the run directory (layout, paths, lock, `replay/run.json`, `--force` clean-up);
//! - `job`: [`Job`], a scene's state and pipeline stepped to the end with its records and outputs;
//! - `drive`: `mesofrac run` from a scene and the loop a fresh and a resumed run share;
//! - `resume`: `mesofrac run --resume` (the last usable snapshot and the records up to it);
//! - [`verify`] (replay a stored run) and [`bisect`] (find where two runs diverge).

pub mod bisect;
mod dir;
mod drive;
mod job;
mod resume;
pub mod verify;

pub use dir::{RUN_OUTPUTS, RunDir, load_run_scene, recorded_threads};
pub use drive::{RunOptions, run, run_scene, stage_table};
pub use job::{Job, MAX_LOADING_STEPS, MIN_LOADING_STEPS, check_time_step, scene_hash, thread_pool, with_threads};
pub use resume::resume;
