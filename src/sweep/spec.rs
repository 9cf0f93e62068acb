//! The sweep file: a base scene, axes by dotted scene key, seeds, zip groups, fixed keys and
//! the quasi-static reference (format in the module doc of [`crate::sweep`]).
//!
//! Values are applied to the base scene as a TOML table and the result goes through the
//! scene's own parser and validator, so every scene key is an axis and an unknown key or a
//! wrong type is reported exactly as the scene would report it, with the sweep key named.

use crate::error::{Error, Result};
use crate::scene::Scene;
use std::path::{Path, PathBuf};
use toml::{Table, Value};

/// Top-level keys of a sweep file that are not axes.
const RESERVED: [&str; 6] = ["scene", "name", "seeds", "zip", "set", "reference"];

/// One axis: a dotted scene key and its values (at least one).
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    pub key: String,
    pub values: Vec<Value>,
}

/// Axes whose values go together (a `zip` group); an axis alone is a group of one.
/// Invariant: every axis of a group has the same number of values.
#[derive(Clone, Debug, PartialEq)]
pub struct Group {
    pub axes: Vec<Axis>,
}

impl Group {
    /// Number of value sets of the group.
    pub fn len(&self) -> usize {
        self.axes[0].values.len()
    }

    /// True when the group has no value set.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The quasi-static reference of the DIF.
#[derive(Clone, Debug, PartialEq)]
pub enum Reference {
    /// No reference: no DIF column.
    None,
    /// A given strength [MPa].
    Given(f64),
    /// A run of the base scene with these keys changed, per seed and per value of the axes it
    /// does not override.
    Measured(Vec<(String, Value)>),
}

/// A parsed and validated sweep file.
#[derive(Clone, Debug)]
pub struct SweepSpec {
    /// The sweep file (as given).
    pub file: PathBuf,
    /// Exact text of the sweep file.
    pub text: String,
    /// Name shown in tables and case names (default: the file stem).
    pub name: String,
    /// Base scene path (resolved against the sweep file's directory).
    pub scene_path: PathBuf,
    /// Base scene with the `[set]` keys applied.
    pub base: Table,
    /// Directory of the base scene: relative paths inside the scene resolve against it.
    pub base_dir: PathBuf,
    /// Axis groups, sorted by their first key.
    pub groups: Vec<Group>,
    pub seeds: Vec<u64>,
    pub reference: Reference,
}

fn bad(file: &Path, msg: impl std::fmt::Display) -> Error {
    Error::input(format!("sweep file {}: {msg}", file.display()))
}

/// Flattens nested tables into dotted keys; anything that is not a table is a leaf.
fn flatten(prefix: &str, t: &Table, out: &mut Vec<(String, Value)>) {
    for (k, v) in t {
        let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
        match v {
            Value::Table(sub) => flatten(&key, sub, out),
            _ => out.push((key, v.clone())),
        }
    }
}

/// Sets a dotted key in a table, creating the tables on the way.
pub fn set_dotted(table: &mut Table, key: &str, value: Value) -> std::result::Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(format!("\"{key}\" is not a dotted scene key (empty part)"));
    }
    let mut t = table;
    for (k, p) in parts[..parts.len() - 1].iter().enumerate() {
        t = match t.entry(p.to_string()).or_insert_with(|| Value::Table(Table::new())) {
            Value::Table(x) => x,
            _ => return Err(format!("\"{key}\": \"{}\" is a value, not a table", parts[..=k].join("."))),
        };
    }
    t.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

/// Looks up a dotted key.
pub fn get_dotted<'a>(table: &'a Table, key: &str) -> Option<&'a Value> {
    let mut parts = key.split('.').peekable();
    let mut t = table;
    while let Some(p) = parts.next() {
        let v = t.get(p)?;
        if parts.peek().is_none() {
            return Some(v);
        }
        t = v.as_table()?;
    }
    None
}

/// A value as short text: numbers in Rust's shortest form, strings without quotes.
pub fn show(v: &Value) -> String {
    match v {
        Value::Float(f) => format!("{f}"),
        Value::Integer(i) => format!("{i}"),
        Value::String(s) => s.clone(),
        Value::Boolean(b) => format!("{b}"),
        other => other.to_string(),
    }
}

/// Parses and validates a scene given as a table; the error message is the scene's own
/// (without the "bad input" prefix).
pub fn scene_from_table(t: &Table) -> std::result::Result<Scene, String> {
    let mut scene: Scene = Value::Table(t.clone()).try_into().map_err(|e: toml::de::Error| e.message().to_string())?;
    scene.resolve_preset(t);
    scene.validate().map_err(|e| match e {
        Error::Input(m) | Error::Check(m) | Error::Io(m) => m,
    })?;
    Ok(scene)
}

impl SweepSpec {
    /// Reads and validates a sweep file: every axis value, the reference and the seeds are
    /// checked against the scene schema here, before anything runs.
    pub fn load(file: &Path) -> Result<SweepSpec> {
        let text = std::fs::read_to_string(file).map_err(|e| bad(file, e))?;
        SweepSpec::parse(file, &text)
    }

    /// Like [`SweepSpec::load`] with the text given; relative paths resolve against `file`'s
    /// directory.
    pub fn parse(file: &Path, text: &str) -> Result<SweepSpec> {
        let top: Table = toml::from_str(text).map_err(|e| bad(file, e.message()))?;
        let dir = file.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let scene_rel = match top.get("scene") {
            Some(Value::String(s)) => PathBuf::from(s),
            Some(v) => return Err(bad(file, format!("scene = {v}; allowed: the path of the base scene (a string)"))),
            None => return Err(bad(file, "missing key \"scene\" (the path of the base scene, relative to the sweep file)")),
        };
        let scene_path = if scene_rel.is_absolute() { scene_rel } else { dir.join(scene_rel) };
        let scene_text = std::fs::read_to_string(&scene_path).map_err(|e| bad(file, format!("scene = \"{}\": {e}", scene_path.display())))?;
        // the base scene must be valid on its own (its own error names its key)
        Scene::parse(&scene_text, &scene_path.display().to_string())?;
        let mut base: Table = toml::from_str(&scene_text).map_err(|e| bad(file, e.message()))?;
        let name = match top.get("name") {
            Some(Value::String(s)) => s.clone(),
            Some(v) => return Err(bad(file, format!("name = {v}; allowed: a string"))),
            None => file.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "sweep".into()),
        };
        let set = parse_set(file, &top)?;
        for (k, v) in &set {
            check_key_allowed(file, k)?;
            apply_checked(file, &base, k, v, "set")?;
            set_dotted(&mut base, k, v.clone()).map_err(|m| bad(file, m))?;
        }
        let axes = parse_axes(file, &top, &base)?;
        let groups = group_axes(file, &top, axes)?;
        let seeds = parse_seeds(file, &top, &base)?;
        let reference = parse_reference(file, &top, &base)?;
        let base_dir = scene_path.parent().filter(|p| !p.as_os_str().is_empty()).map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("."));
        Ok(SweepSpec { file: file.to_path_buf(), text: text.to_string(), name, scene_path, base, base_dir, groups, seeds, reference })
    }

    /// Axis keys in column order (groups in order, keys of a group in zip order).
    pub fn axis_keys(&self) -> Vec<String> {
        self.groups.iter().flat_map(|g| g.axes.iter().map(|a| a.key.clone())).collect()
    }
}

/// Keys a sweep may not set: `name` is made per case, `seed` is the `seeds` list.
fn check_key_allowed(file: &Path, key: &str) -> Result<()> {
    match key {
        "seed" => Err(bad(file, "\"seed\": give the seeds as seeds = [...] (a list of integers)")),
        "name" => Err(bad(file, "\"name\" cannot be set: every case is named after its values")),
        _ => Ok(()),
    }
}

/// Applies one key to the base and validates the scene, naming the key on error.
fn apply_checked(file: &Path, base: &Table, key: &str, v: &Value, what: &str) -> Result<Scene> {
    let mut t = base.clone();
    set_dotted(&mut t, key, v.clone()).map_err(|m| bad(file, m))?;
    scene_from_table(&t).map_err(|m| bad(file, format!("{what} \"{key}\" = {v}: {m}")))
}

fn parse_set(file: &Path, top: &Table) -> Result<Vec<(String, Value)>> {
    let mut out = Vec::new();
    match top.get("set") {
        None => {}
        Some(Value::Table(t)) => flatten("", t, &mut out),
        Some(v) => return Err(bad(file, format!("set = {v}; allowed: a table of scene keys and single values"))),
    }
    Ok(out)
}

/// Every top-level key that is not reserved is an axis (nested tables flatten to dotted keys).
fn parse_axes(file: &Path, top: &Table, base: &Table) -> Result<Vec<Axis>> {
    let mut rest = Table::new();
    for (k, v) in top {
        if !RESERVED.contains(&k.as_str()) {
            rest.insert(k.clone(), v.clone());
        }
    }
    let mut leaves = Vec::new();
    flatten("", &rest, &mut leaves);
    let mut axes = Vec::new();
    for (key, v) in leaves {
        check_key_allowed(file, &key)?;
        let values = match v {
            Value::Array(a) if !a.is_empty() => a,
            other => {
                return Err(bad(file, format!("axis \"{key}\" = {other}: allowed: a non-empty list of values (a single value goes in [set])")));
            }
        };
        for (k, x) in values.iter().enumerate() {
            if values[..k].contains(x) {
                return Err(bad(file, format!("axis \"{key}\": value {x} is listed twice")));
            }
            apply_checked(file, base, &key, x, "axis")?;
        }
        axes.push(Axis { key, values });
    }
    Ok(axes)
}

/// Forms the zip groups (`zip = [["a.b", "c.d"], ...]`) and sorts the groups by first key.
fn group_axes(file: &Path, top: &Table, mut axes: Vec<Axis>) -> Result<Vec<Group>> {
    let mut groups = Vec::new();
    let zips = match top.get("zip") {
        None => Vec::new(),
        Some(Value::Array(a)) => a.clone(),
        Some(v) => {
            return Err(bad(file, format!("zip = {v}; allowed: a list of lists of axis keys, e.g. [[\"aggregate.model\", \"aggregate.strength_factor\"]]")));
        }
    };
    for z in zips {
        let keys: Vec<String> = match &z {
            Value::Array(a) if !a.is_empty() && a.iter().all(|k| k.is_str()) => a.iter().map(|k| k.as_str().unwrap().to_string()).collect(),
            other => return Err(bad(file, format!("zip group {other}: allowed: a non-empty list of axis keys (strings)"))),
        };
        let mut g = Vec::new();
        for k in &keys {
            let pos = axes
                .iter()
                .position(|a| &a.key == k)
                .ok_or_else(|| bad(file, format!("zip group {z}: \"{k}\" is not an axis of this sweep (or is in two zip groups)")))?;
            g.push(axes.remove(pos));
        }
        if let Some(a) = g.iter().find(|a| a.values.len() != g[0].values.len()) {
            return Err(bad(
                file,
                format!(
                    "zip group {z}: \"{}\" has {} values and \"{}\" has {}; allowed: lists of equal length",
                    g[0].key,
                    g[0].values.len(),
                    a.key,
                    a.values.len()
                ),
            ));
        }
        groups.push(Group { axes: g });
    }
    groups.extend(axes.into_iter().map(|a| Group { axes: vec![a] }));
    groups.sort_by(|a, b| a.axes[0].key.cmp(&b.axes[0].key));
    Ok(groups)
}

fn parse_seeds(file: &Path, top: &Table, base: &Table) -> Result<Vec<u64>> {
    let list = match top.get("seeds") {
        None => {
            let s = match base.get("seed") {
                Some(Value::Integer(i)) => *i as u64,
                _ => Scene::default().seed,
            };
            return Ok(vec![s]);
        }
        Some(Value::Array(a)) if !a.is_empty() => a,
        Some(v) => return Err(bad(file, format!("seeds = {v}; allowed: a non-empty list of integers >= 0"))),
    };
    let mut seeds = Vec::new();
    for v in list {
        match v {
            Value::Integer(i) if *i >= 0 && !seeds.contains(&(*i as u64)) => seeds.push(*i as u64),
            Value::Integer(i) if *i >= 0 => return Err(bad(file, format!("seeds: {i} is listed twice"))),
            other => return Err(bad(file, format!("seeds: {other}; allowed: integers >= 0"))),
        }
    }
    Ok(seeds)
}

fn parse_reference(file: &Path, top: &Table, base: &Table) -> Result<Reference> {
    let t = match top.get("reference") {
        None => return Ok(Reference::None),
        Some(Value::Table(t)) => t,
        Some(v) => return Err(bad(file, format!("reference = {v}; allowed: a table with strength_mpa = <MPa> or overrides = {{ ... }}"))),
    };
    if let Some(k) = t.keys().find(|k| !["strength_mpa", "overrides"].contains(&k.as_str())) {
        return Err(bad(
            file,
            format!("reference.{k}: unknown key; allowed: strength_mpa (a given f_c in MPa) or overrides (scene keys of the reference run)"),
        ));
    }
    match (t.get("strength_mpa"), t.get("overrides")) {
        (Some(v), None) => match v.as_float().or_else(|| v.as_integer().map(|i| i as f64)) {
            Some(f) if f.is_finite() && f > 0.0 => Ok(Reference::Given(f)),
            _ => Err(bad(file, format!("reference.strength_mpa = {v}; allowed: a strength > 0 MPa"))),
        },
        (None, Some(Value::Table(o))) if !o.is_empty() => {
            let mut list = Vec::new();
            flatten("", o, &mut list);
            let mut t = base.clone();
            for (k, v) in &list {
                check_key_allowed(file, k)?;
                apply_checked(file, base, k, v, "reference.overrides")?;
                set_dotted(&mut t, k, v.clone()).map_err(|m| bad(file, m))?;
            }
            scene_from_table(&t).map_err(|m| bad(file, format!("reference.overrides: {m}")))?;
            Ok(Reference::Measured(list))
        }
        (None, Some(v)) => {
            Err(bad(file, format!("reference.overrides = {v}; allowed: a non-empty table of scene keys, e.g. {{ \"loading.strain_rate\" = 1.0 }}")))
        }
        (Some(_), Some(_)) => Err(bad(file, "reference: give strength_mpa or overrides, not both")),
        (None, None) => Err(bad(file, "reference: give strength_mpa = <MPa> or overrides = { ... }")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(text: &str) -> Result<SweepSpec> {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("base.toml"), crate::builders::small_scene_text(3, 100.0)).unwrap();
        let f = dir.path().join("s.toml");
        SweepSpec::parse(&f, &format!("scene = \"base.toml\"\n{text}"))
    }

    #[test]
    fn quoted_and_nested_axes_are_the_same() {
        let a = spec("\"loading.strain_rate\" = [10.0, 50.0]\n").unwrap();
        let b = spec("[loading]\nstrain_rate = [10.0, 50.0]\n").unwrap();
        assert_eq!(a.groups, b.groups);
        assert_eq!(a.axis_keys(), vec!["loading.strain_rate"]);
    }

    #[test]
    fn groups_sorted_and_zipped() {
        let s = spec(
            "\"loading.strain_rate\" = [10.0, 50.0]\n\"aggregate.model\" = [\"rigid\", \"breakable\"]\n\
             \"aggregate.strength_factor\" = [1.0, 2.0]\nzip = [[\"aggregate.strength_factor\", \"aggregate.model\"]]\n",
        )
        .unwrap();
        assert_eq!(s.groups.len(), 2);
        assert_eq!(s.axis_keys(), vec!["aggregate.strength_factor", "aggregate.model", "loading.strain_rate"]);
    }

    #[test]
    fn unknown_key_and_wrong_type_name_the_key() {
        let e = spec("\"loading.strain_rat\" = [1.0]\n").unwrap_err();
        let m = e.to_string();
        assert!(m.contains("loading.strain_rat") && m.contains("unknown field"), "{m}");
        assert_eq!(e.exit_code(), 2);
        let m = spec("\"loading.strain_rate\" = [\"fast\"]\n").unwrap_err().to_string();
        assert!(m.contains("loading.strain_rate") && m.contains("f64"), "{m}");
        let m = spec("\"loading.max_steps\" = [1.5]\n").unwrap_err().to_string();
        assert!(m.contains("loading.max_steps") && m.contains("u64"), "{m}");
        let m = spec("\"aggregate.model\" = [\"rigd\"]\n").unwrap_err().to_string();
        assert!(m.contains("aggregate.model") && m.contains("rigid"), "{m}");
        let m = spec("\"loading.strain_rate\" = [-1.0]\n").unwrap_err().to_string();
        assert!(m.contains("loading.strain_rate") && m.contains("allowed"), "{m}");
    }

    #[test]
    fn malformed_sweeps_are_refused() {
        for (text, needle) in [
            ("\"loading.strain_rate\" = 10.0\n", "non-empty list"),
            ("\"loading.strain_rate\" = [10.0, 10.0]\n", "twice"),
            ("\"seed\" = [1, 2]\n", "seeds = [...]"),
            ("seeds = [1, -2]\n", "seeds"),
            ("\"loading.strain_rate\" = [1.0, 2.0]\n\"fluid.saturation\" = [0.5]\nzip = [[\"loading.strain_rate\", \"fluid.saturation\"]]\n", "equal length"),
            ("zip = [[\"loading.strain_rate\"]]\n", "not an axis"),
            ("[reference]\nstrength_mpa = -3.0\n", "strength_mpa"),
            ("[reference]\nstrength_mpa = 3.0\noverrides = { \"loading.strain_rate\" = 1.0 }\n", "not both"),
            ("[reference]\noverrides = { \"loading.rate\" = 1.0 }\n", "loading.rate"),
            ("[set]\n\"specimen.widht\" = 0.02\n", "specimen.widht"),
        ] {
            let m = spec(text).unwrap_err().to_string();
            assert!(m.contains(needle), "{text:?}: {m}");
        }
    }

    #[test]
    fn set_and_reference_apply_to_the_base() {
        let s = spec("[set]\n\"loading.max_steps\" = 300\n[reference]\noverrides = { \"loading.strain_rate\" = 1.0 }\n").unwrap();
        assert_eq!(get_dotted(&s.base, "loading.max_steps"), Some(&Value::Integer(300)));
        assert_eq!(s.reference, Reference::Measured(vec![("loading.strain_rate".into(), Value::Float(1.0))]));
        assert_eq!(s.seeds, vec![3]);
    }
}
