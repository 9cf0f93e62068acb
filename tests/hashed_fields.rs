//! Every hashed state field is visible to diff and bisect: the field list that `diff`,
//! `bisect --stages` and canonicalisation walk (`State::visit_mut`) must cover the whole
//! archive the state hash is taken of.
//!
//! Byte accounting: the archive (rkyv, `state::hash::state_bytes`) holds each field's data plus
//! a fixed amount of metadata (a relative pointer and length per vector, padding). So the
//! archive's size less the bytes the field list visits is the same for two states of different
//! sizes (up to alignment padding, at most 8 bytes per field). A field that is hashed but not
//! in the list adds its length times its element size to that difference, which then grows
//! with the state; a per-particle or per-cell field left out fails this test.

mod common;
use mesofrac::builders::small_scene_text;
use mesofrac::replay::hash::state_bytes;
use mesofrac::state::{FieldMut, State};

/// (bytes visited, number of fields) of the field list.
fn visited(s: &mut State) -> (usize, usize) {
    let (mut bytes, mut fields) = (0usize, 0usize);
    s.visit_mut(&mut |_, v| {
        fields += 1;
        bytes += match v {
            FieldMut::F64(x) => 8 * x.len(),
            FieldMut::U32(x) => 4 * x.len(),
            FieldMut::U64(x) => 8 * x.len(),
        };
    });
    (bytes, fields)
}

/// A wet state of a `side` m square specimen after `steps` steps (every field populated:
/// broken bonds, pore network, walls, cells).
fn wet_state(side: f64, steps: u64) -> State {
    let text = small_scene_text(5, 1000.0)
        .replace("width = 0.01\nheight = 0.01", &format!("width = {side}\nheight = {side}"))
        .replace("[output]", "[fluid]\nmodel = \"two-phase\"\nsaturation = 0.7\n[output]");
    let mut j = common::job(&text);
    j.advance(Some(steps), |_| {}).unwrap();
    j.state
}

#[test]
fn the_field_list_covers_every_hashed_byte() {
    let mut small = wet_state(0.006, 300);
    let mut large = wet_state(0.010, 300);
    let (a_small, a_large) = (state_bytes(&small).len(), state_bytes(&large).len());
    let ((v_small, n), (v_large, n2)) = (visited(&mut small), visited(&mut large));
    assert_eq!(n, n2);
    assert!(!small.broken_bonds.is_empty() && small.fluid.network.n_cells() > 10, "the states must populate every part");
    assert!(a_large > a_small + 10_000, "archives of {a_small} and {a_large} bytes: the states differ too little");
    let (o_small, o_large) = (a_small as i64 - v_small as i64, a_large as i64 - v_large as i64);
    eprintln!("archive {a_small} / {a_large} bytes, visited {v_small} / {v_large} in {n} fields, metadata {o_small} / {o_large}");
    assert!(o_small >= 0 && o_large >= 0, "the field list visits more than the archive holds");
    assert!(
        (o_large - o_small).abs() <= 8 * n as i64,
        "archive bytes outside the field list grow with the state ({o_small} -> {o_large}): a hashed field is missing from State::visit_mut"
    );
    assert!(o_large <= 24 * n as i64 + 256, "{o_large} archive bytes outside {n} fields: more than their metadata");
}
