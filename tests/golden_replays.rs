//! The stored reference runs in replays/ recompute bit for bit (any thread count). When a change
//! alters results on purpose, run tools/regen_replays.sh and say why in the commit message.

mod common;
use common::*;

fn check(name: &str, threads: &str) {
    let dir = format!("{}/replays/{name}", env!("CARGO_MANIFEST_DIR"));
    let o = mesofrac(&["replay", &dir, "--threads", threads]);
    assert_eq!(o.status.code(), Some(0), "{name} with {threads} threads: {}{}", stdout(&o), stderr(&o));
    assert!(stdout(&o).contains("stored hashes match"));
}

#[test]
fn dry_mortar() {
    check("dry_mortar", "1");
    check("dry_mortar", "3");
}

#[test]
fn breakable_aggregate() {
    check("breakable", "2");
}

#[test]
fn rigid_aggregate() {
    check("rigid", "2");
}

#[test]
fn wet_two_phase() {
    check("wet", "1");
    check("wet", "2");
}

#[test]
fn wet_triangle_cells() {
    // the block preconditioner's path (triangle cells), which the merged-cell replays miss
    check("wet_triangle", "1");
    check("wet_triangle", "2");
}
