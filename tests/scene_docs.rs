//! The scene key table of docs/scene.md against the schema (`Scene::default()`): every key the
//! schema has is documented under its table, no documented key is unknown, and every default
//! the table states as a number, a boolean or a string equals the schema's. The defaults are
//! declared once, in `src/scene.rs`; this test fails when the docs drift from them.

use mesofrac::scene::Scene;
use std::collections::BTreeMap;

/// Every leaf of the default scene as "table.key" -> TOML value (absent options are absent).
fn schema() -> BTreeMap<String, toml::Value> {
    fn walk(prefix: &str, v: &toml::Value, out: &mut BTreeMap<String, toml::Value>) {
        match v {
            toml::Value::Table(t) => {
                for (k, x) in t {
                    let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                    walk(&key, x, out);
                }
            }
            other => {
                out.insert(prefix.to_string(), other.clone());
            }
        }
    }
    let v = toml::Value::try_from(Scene::default()).unwrap();
    let mut out = BTreeMap::new();
    walk("", &v, &mut out);
    out
}

/// The documented keys: "table.key" -> the default cell's text for that key.
fn documented() -> BTreeMap<String, String> {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/scene.md")).unwrap();
    let mut out = BTreeMap::new();
    let mut table = String::new();
    for line in text.lines().filter(|l| l.starts_with("| ")) {
        let cells: Vec<&str> = line.split(" | ").map(|c| c.trim_matches(|ch| ch == '|' || ch == ' ')).collect();
        if let Some(t) = cells[0].strip_prefix("**[").and_then(|c| c.strip_suffix("]**")) {
            table = t.to_string();
            continue;
        }
        if cells.len() < 3 || !cells[0].starts_with('`') {
            continue;
        }
        // `a`, `b` (or `name_min`, `_max`) with defaults "x, y"
        let mut keys: Vec<String> = Vec::new();
        for k in cells[0].split(", ").map(|k| k.trim_matches('`')) {
            let k = match (k.strip_prefix('_'), keys.last()) {
                (Some(suffix), Some(prev)) => format!("{}_{suffix}", prev.rsplit_once('_').map_or(prev.as_str(), |p| p.0)),
                _ => k.to_string(),
            };
            keys.push(k);
        }
        let defaults: Vec<&str> = cells[2].split(", ").collect();
        for (n, k) in keys.iter().enumerate() {
            let d = if defaults.len() == keys.len() { defaults[n] } else { cells[2] };
            let full = if table.is_empty() { k.clone() } else { format!("{table}.{k}") };
            out.insert(full, d.trim().to_string());
        }
    }
    out
}

/// The schema's value as the table would write it, if the cell is a plain value.
fn same(cell: &str, v: &toml::Value) -> Option<bool> {
    let cell = cell.trim();
    match v {
        toml::Value::String(s) => cell.starts_with('"').then(|| cell.trim_matches('"') == s),
        toml::Value::Boolean(b) => cell.parse::<bool>().ok().map(|c| c == *b),
        toml::Value::Integer(i) => cell.parse::<f64>().ok().map(|c| c == *i as f64),
        toml::Value::Float(f) => cell.parse::<f64>().ok().map(|c| c == *f || (c - f).abs() <= 1e-12 * f.abs()),
        _ => None,
    }
}

#[test]
fn scene_docs_list_every_key_with_the_schema_default() {
    let (s, d) = (schema(), documented());
    assert!(s.len() > 60 && d.len() > 60, "schema {} keys, docs {} keys", s.len(), d.len());
    let missing: Vec<&String> = s.keys().filter(|k| !d.contains_key(*k)).collect();
    let unknown: Vec<&String> = d.keys().filter(|k| !s.contains_key(*k) && !is_optional(k)).collect();
    let (mut wrong, mut compared) = (Vec::new(), 0);
    for (k, cell) in &d {
        if let Some(v) = s.get(k) {
            match same(cell, v) {
                Some(false) => wrong.push(format!("{k}: docs say {cell}, the schema {v}")),
                Some(true) => compared += 1,
                None => {}
            }
        }
    }
    assert!(compared > 50, "only {compared} defaults compared: the table's format changed?");
    assert!(
        missing.is_empty() && unknown.is_empty() && wrong.is_empty(),
        "docs/scene.md drifted from src/scene.rs:\nnot documented: {missing:?}\nnot in the schema: {unknown:?}\nwrong defaults:\n{}",
        wrong.join("\n")
    );
}

/// Keys whose default is "none" or another key's value (optional fields the default scene
/// does not write).
fn is_optional(k: &str) -> bool {
    ["specimen.from_csv", "specimen.from_image", "aggregate.young_factor", "aggregate.cohesion_factor", "aggregate.tensile_factor"].contains(&k)
}
