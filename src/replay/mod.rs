//! Deterministic replay formats: snapshot files, manifests and field diffs (the state hash is
//! `crate::state::hash`). Verification and bisect re-run a job, so they live in `crate::run`.

pub mod diff;
/// The state hash lives with the state (`crate::state::hash`); re-exported for the replay tools.
pub use crate::state::hash;
pub mod manifest;
pub mod snapshot;
