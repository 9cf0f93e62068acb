//! Field-by-field comparison of two states (bitwise: a field differs where any bit differs).

use crate::state::{FieldMut, State};
use serde::Serialize;

/// How one field differs between state A and state B.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct FieldDiff {
    /// Field name, e.g. `particles.x`.
    pub field: String,
    pub len_a: usize,
    pub len_b: usize,
    /// Entries that differ (a length difference counts the missing entries).
    pub differing: usize,
    /// Largest absolute difference over common entries.
    pub max_abs: f64,
    /// Largest relative difference |a - b| / max(|a|, |b|) over common entries.
    pub max_rel: f64,
    /// First differing index.
    pub first_index: usize,
    /// Values at the first differing index (NaN where missing).
    pub a: f64,
    pub b: f64,
}

fn flatten(s: &mut State) -> Vec<(String, Vec<u64>, bool)> {
    let mut out = Vec::new();
    s.visit_mut(&mut |name, f| {
        let (bits, float) = match f {
            FieldMut::F64(v) => (v.iter().map(|x| x.to_bits()).collect(), true),
            FieldMut::U32(v) => (v.iter().map(|&x| x as u64).collect(), false),
            FieldMut::U64(v) => (v.to_vec(), false),
        };
        out.push((name.to_string(), bits, float));
    });
    out
}

/// All fields that differ, in state order.
pub fn diff_states(a: &State, b: &State) -> Vec<FieldDiff> {
    let (mut a, mut b) = (a.clone(), b.clone());
    let (fa, fb) = (flatten(&mut a), flatten(&mut b));
    let mut out = Vec::new();
    for ((name, va, float), (_, vb, _)) in fa.into_iter().zip(fb) {
        let val = |bits: u64| if float { f64::from_bits(bits) } else { bits as f64 };
        let common = va.len().min(vb.len());
        let mut d = FieldDiff {
            field: name,
            len_a: va.len(),
            len_b: vb.len(),
            differing: va.len().max(vb.len()) - common,
            max_abs: 0.0,
            max_rel: 0.0,
            first_index: usize::MAX,
            a: f64::NAN,
            b: f64::NAN,
        };
        for k in 0..common {
            if va[k] != vb[k] {
                let (x, y) = (val(va[k]), val(vb[k]));
                if d.first_index == usize::MAX {
                    d.first_index = k;
                    d.a = x;
                    d.b = y;
                }
                d.differing += 1;
                let abs = (x - y).abs();
                d.max_abs = d.max_abs.max(abs);
                let scale = x.abs().max(y.abs());
                if scale > 0.0 {
                    d.max_rel = d.max_rel.max(abs / scale);
                }
            }
        }
        if d.differing > 0 {
            if d.first_index == usize::MAX {
                d.first_index = common;
                d.a = va.get(common).map_or(f64::NAN, |&v| val(v));
                d.b = vb.get(common).map_or(f64::NAN, |&v| val(v));
            }
            out.push(d);
        }
    }
    out
}

/// Human-readable lines of a diff.
pub fn render(diffs: &[FieldDiff]) -> String {
    let mut s = String::new();
    for d in diffs {
        let common = d.len_a.min(d.len_b);
        if d.first_index == common && d.len_a != d.len_b {
            // only the lengths differ: no common entry to compare
            s.push_str(&format!("{}: lengths differ ({} vs {}); the {common} common entries are the same\n", d.field, d.len_a, d.len_b));
            continue;
        }
        s.push_str(&format!(
            "{}: {} of {} entries differ (len {} vs {}); max abs {:.3e}, max rel {:.3e}; first at index {} (a = {:e}, b = {:e})\n",
            d.field,
            d.differing,
            d.len_a.max(d.len_b),
            d.len_a,
            d.len_b,
            d.max_abs,
            d.max_rel,
            d.first_index,
            d.a,
            d.b
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_field_whose_lengths_alone_differ_is_rendered_as_such() {
        let d = |len_b, first_index, a, b| FieldDiff { field: "f".into(), len_a: 0, len_b, differing: len_b, max_abs: 0.0, max_rel: 0.0, first_index, a, b };
        assert_eq!(render(&[d(702, 0, f64::NAN, 1.0)]), "f: lengths differ (0 vs 702); the 0 common entries are the same\n");
        let both = FieldDiff { len_a: 3, len_b: 4, differing: 2, max_abs: 1.0, max_rel: 0.5, first_index: 1, a: 1.0, b: 2.0, ..d(4, 1, 1.0, 2.0) };
        assert!(render(&[both]).starts_with("f: 2 of 4 entries differ (len 3 vs 4); max abs 1.000e0"));
    }
}
