//! The plan of a sweep: every case (one run directory) in a fixed order, with a stable id.
//!
//! Order (it is the Slurm array index): the product of the axis groups, the first group (by
//! key name) varying slowest, seeds fastest; then the reference cases that are not already
//! grid cases, in the same order over the groups the reference does not override. A case id
//! is `<values>-<hash>`: the effective axis values and seed, and the first 8 hex digits of the
//! blake3 hash of the case's exact scene text, so it depends on what is run, never on the
//! position in the list, and an edited base scene gives new ids (its old runs are not reused).

use super::spec::{Reference, SweepSpec, get_dotted, scene_from_table, set_dotted, show};
use crate::error::{Error, Result};
use crate::scene::Scene;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use toml::{Table, Value};

/// One case of the plan (stored in plan.json).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Case {
    /// Position in the plan (the `--case` / Slurm array index).
    pub index: usize,
    /// Stable id: the run directory is `cases/<id>/`.
    pub id: String,
    pub seed: u64,
    /// Effective value of every axis (short text, axis order of [`Plan::axes`]).
    pub values: Vec<String>,
    /// Keys the reference changes that are not axes, with their values (reference runs only).
    pub extra: Vec<(String, String)>,
    /// A point of the grid (false: run only as a reference).
    pub in_grid: bool,
    /// The quasi-static reference of some grid case.
    pub is_reference: bool,
    /// Index of this case's reference case (measured reference only).
    pub reference: Option<usize>,
}

impl Case {
    /// Key of the case's point: its values without the seed (cases of one point differ only
    /// in seed and are averaged).
    pub fn point_key(&self) -> String {
        let mut s = self.values.join("\u{1f}");
        for (k, v) in &self.extra {
            s.push_str(&format!("\u{1f}{k}={v}"));
        }
        s
    }
}

/// How the DIF reference is defined (plan.json).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ReferenceInfo {
    /// "none", "given" or "measured".
    pub kind: String,
    /// The given strength [MPa].
    pub strength_mpa: Option<f64>,
    /// The keys a measured reference changes (key, value).
    pub overrides: Vec<(String, String)>,
}

impl ReferenceInfo {
    /// One line naming the reference (for tables).
    pub fn describe(&self) -> String {
        match self.kind.as_str() {
            "given" => format!("given f_c = {} MPa", self.strength_mpa.unwrap_or(0.0)),
            "measured" => format!(
                "measured: a run of the same specimen (same seed) with {}",
                self.overrides.iter().map(|(k, v)| format!("{k} = {v}")).collect::<Vec<_>>().join(", ")
            ),
            _ => "none (no DIF)".into(),
        }
    }
}

/// Everything `sweep collect` needs (DIR/plan.json).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Plan {
    pub name: String,
    /// Absolute path of the sweep file.
    pub sweep_file: String,
    /// Exact text of the sweep file.
    pub sweep_text: String,
    pub base_scene: String,
    /// Axis keys (column order).
    pub axes: Vec<String>,
    pub seeds: Vec<u64>,
    pub reference: ReferenceInfo,
    pub cases: Vec<Case>,
}

/// A plan with the scene of every case (in plan order), ready to run.
pub struct Expanded {
    pub plan: Plan,
    /// Scene and exact text of each case.
    pub scenes: Vec<(Scene, String)>,
}

/// A case before numbering.
struct Draft {
    seed: u64,
    values: Vec<String>,
    extra: Vec<(String, String)>,
    scene: Scene,
    text: String,
    id: String,
}

/// All index combinations of the groups, the first group slowest.
fn combos(lens: &[usize]) -> Vec<Vec<usize>> {
    let mut out = vec![Vec::new()];
    for &n in lens {
        out = out.into_iter().flat_map(|c| (0..n).map(move |k| [c.clone(), vec![k]].concat())).collect();
    }
    out
}

/// Filesystem-safe short text.
fn slug_part(s: &str) -> String {
    s.chars().map(|c| if c.is_ascii_alphanumeric() || c == '.' || c == '-' || c == '+' { c } else { '_' }).collect()
}

fn leaf(key: &str) -> &str {
    key.rsplit('.').next().unwrap_or(key)
}

/// Builds one case from its table: parse, validate, name, text, id.
fn draft(spec: &SweepSpec, axes: &[String], mut t: Table, seed: u64, extra_keys: &[String], prefix: &str) -> Result<Draft> {
    set_dotted(&mut t, "seed", Value::Integer(seed as i64)).map_err(Error::input)?;
    let mut scene = scene_from_table(&t).map_err(|m| Error::input(format!("sweep file {}: case seed {seed}: {m}", spec.file.display())))?;
    let eff = Value::try_from(&scene).map_err(|e| Error::check(format!("scene as TOML: {e}")))?;
    let eff = eff.as_table().cloned().unwrap_or_default();
    let look = |k: &str| get_dotted(&eff, k).map(show).unwrap_or_else(|| "-".into());
    let values: Vec<String> = axes.iter().map(|k| look(k)).collect();
    let extra: Vec<(String, String)> = extra_keys.iter().map(|k| (k.clone(), look(k))).collect();
    let mut parts: Vec<String> = axes.iter().zip(&values).map(|(k, v)| format!("{}={v}", leaf(k))).collect();
    parts.extend(extra.iter().map(|(k, v)| format!("{}={v}", leaf(k))));
    parts.push(format!("seed={seed}"));
    scene.name = format!("{} | {}", spec.name, parts.join(", "));
    let text = scene.to_toml()?;
    // the stored text is what replay reads: it must give this very scene
    let back = Scene::parse(&text, "case")?;
    if back != scene {
        return Err(Error::check("a sweep case does not survive its own TOML text (scene round trip)"));
    }
    let mut slug: String = parts.iter().map(|p| slug_part(&p.replace('=', "-"))).collect::<Vec<_>>().join("_");
    slug.truncate(72);
    let hash = blake3::hash(text.as_bytes()).to_hex();
    let id = format!("{prefix}{slug}-{}", &hash[..8]);
    scene.base_dir = spec.base_dir.clone();
    Ok(Draft { seed, values, extra, scene, text, id })
}

/// The base table with the values of combination `c`, for the groups where `keep` is true.
fn table_for(spec: &SweepSpec, c: &[usize], keep: &[bool]) -> Result<Table> {
    let mut t = spec.base.clone();
    for ((g, &k), _) in spec.groups.iter().zip(c).zip(keep).filter(|(_, keep)| **keep) {
        for a in &g.axes {
            set_dotted(&mut t, &a.key, a.values[k].clone()).map_err(Error::input)?;
        }
    }
    Ok(t)
}

/// Adds the reference runs of a measured reference to `drafts` (unless a draft is the same
/// scene); returns the reference draft of each grid case (`combo_of[k]` = its combination).
fn add_references(spec: &SweepSpec, axes: &[String], over: &[(String, Value)], drafts: &mut Vec<Draft>, combo_of: &[Vec<usize>]) -> Result<Vec<Option<usize>>> {
    let over_keys: Vec<String> = over.iter().map(|(k, _)| k.clone()).collect();
    let extra: Vec<String> = over_keys.iter().filter(|k| !axes.contains(k)).cloned().collect();
    // the groups the reference keeps: none of their keys is overridden
    let kept: Vec<bool> = spec.groups.iter().map(|g| g.axes.iter().all(|a| !over_keys.contains(&a.key))).collect();
    let kept_lens: Vec<usize> = spec.groups.iter().zip(&kept).map(|(g, &k)| if k { g.len() } else { 1 }).collect();
    let mut by_key: BTreeMap<(Vec<usize>, u64), usize> = BTreeMap::new();
    for c in combos(&kept_lens) {
        let mut t = table_for(spec, &c, &kept)?;
        for (k, v) in over {
            set_dotted(&mut t, k, v.clone()).map_err(Error::input)?;
        }
        for &seed in &spec.seeds {
            let d = draft(spec, axes, t.clone(), seed, &extra, "ref_")?;
            let pos = drafts.iter().position(|x| x.text == d.text).unwrap_or_else(|| {
                drafts.push(d);
                drafts.len() - 1
            });
            by_key.insert((c.clone(), seed), pos);
        }
    }
    Ok(combo_of
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let key: Vec<usize> = c.iter().zip(&kept).map(|(&i, &keep)| if keep { i } else { 0 }).collect();
            by_key.get(&(key, drafts[k].seed)).copied()
        })
        .collect())
}

/// Expands a sweep into its cases, validating every one before anything runs.
pub fn expand(spec: &SweepSpec) -> Result<Expanded> {
    let axes = spec.axis_keys();
    let lens: Vec<usize> = spec.groups.iter().map(|g| g.len()).collect();
    let all = vec![true; lens.len()];
    let (mut drafts, mut combo_of) = (Vec::new(), Vec::new());
    for c in combos(&lens) {
        let t = table_for(spec, &c, &all)?;
        for &seed in &spec.seeds {
            drafts.push(draft(spec, &axes, t.clone(), seed, &[], "")?);
            combo_of.push(c.clone());
        }
    }
    let n_grid = drafts.len();
    let ref_of = match &spec.reference {
        Reference::Measured(over) => add_references(spec, &axes, over, &mut drafts, &combo_of)?,
        _ => vec![None; n_grid],
    };
    let mut cases = Vec::with_capacity(drafts.len());
    let mut scenes = Vec::with_capacity(drafts.len());
    for (k, d) in drafts.into_iter().enumerate() {
        if let Some(j) = cases.iter().position(|c: &Case| c.id == d.id) {
            return Err(Error::input(format!("sweep file {}: cases {j} and {k} are the same run ({})", spec.file.display(), d.id)));
        }
        cases.push(Case {
            index: k,
            id: d.id,
            seed: d.seed,
            values: d.values,
            extra: d.extra,
            in_grid: k < n_grid,
            is_reference: ref_of.contains(&Some(k)),
            reference: ref_of.get(k).copied().flatten(),
        });
        scenes.push((d.scene, d.text));
    }
    Ok(Expanded { plan: plan_of(spec, axes, cases), scenes })
}

fn plan_of(spec: &SweepSpec, axes: Vec<String>, cases: Vec<Case>) -> Plan {
    let reference = match &spec.reference {
        Reference::None => ReferenceInfo { kind: "none".into(), strength_mpa: None, overrides: Vec::new() },
        Reference::Given(f) => ReferenceInfo { kind: "given".into(), strength_mpa: Some(*f), overrides: Vec::new() },
        Reference::Measured(o) => {
            ReferenceInfo { kind: "measured".into(), strength_mpa: None, overrides: o.iter().map(|(k, v)| (k.clone(), show(v))).collect() }
        }
    };
    let abs = |p: &std::path::Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf()).display().to_string();
    Plan {
        name: spec.name.clone(),
        sweep_file: abs(&spec.file),
        sweep_text: spec.text.clone(),
        base_scene: abs(&spec.scene_path),
        axes,
        seeds: spec.seeds.clone(),
        reference,
        cases,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn expanded(text: &str) -> Expanded {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("base.toml"), crate::builders::small_scene_text(3, 100.0)).unwrap();
        let f = dir.path().join("s.toml");
        expand(&SweepSpec::parse(&f, &format!("scene = \"base.toml\"\n{text}")).unwrap()).unwrap()
    }

    #[test]
    fn product_order_seeds_fastest() {
        let e = expanded("\"loading.strain_rate\" = [10.0, 50.0]\n\"aggregate.strength_factor\" = [2, 5]\nseeds = [1, 2]\n");
        let p = &e.plan;
        assert_eq!(p.axes, vec!["aggregate.strength_factor", "loading.strain_rate"]);
        let v: Vec<(String, String, u64)> = p.cases.iter().map(|c| (c.values[0].clone(), c.values[1].clone(), c.seed)).collect();
        assert_eq!(v[0], ("2".into(), "10".into(), 1));
        assert_eq!(v[1], ("2".into(), "10".into(), 2));
        assert_eq!(v[2], ("2".into(), "50".into(), 1));
        assert_eq!(v[7], ("5".into(), "50".into(), 2));
        assert_eq!(e.scenes[7].0.seed, 2);
        assert_eq!(e.scenes[7].0.aggregate.strength_factor, 5.0);
        assert!(p.cases[0].id.starts_with("strength_factor-2_strain_rate-10_seed-1-"), "{}", p.cases[0].id);
    }

    #[test]
    fn ids_follow_values_not_positions() {
        let a = expanded("\"loading.strain_rate\" = [10.0, 50.0]\n");
        let b = expanded("\"loading.strain_rate\" = [50.0, 10.0, 100.0]\n");
        assert_eq!(a.plan.cases[0].id, b.plan.cases[1].id);
        assert_eq!(a.plan.cases[1].id, b.plan.cases[0].id);
        // same values, a changed base key: another run, another id
        let c = expanded("\"loading.strain_rate\" = [10.0, 50.0]\n[set]\n\"loading.max_steps\" = 7\n");
        assert_ne!(a.plan.cases[0].id, c.plan.cases[0].id);
    }

    #[test]
    fn a_preset_axis_sets_the_preset_keys_the_scene_does_not_give() {
        let e = expanded("\"numerics.preset\" = [\"fast\", \"reference\"]\n[set]\n\"numerics.flow_interval\" = 3\n");
        for (k, p) in [crate::presets::Preset::Fast, crate::presets::Preset::Reference].into_iter().enumerate() {
            let n = &e.scenes[k].0.numerics;
            assert_eq!((n.preset, n.dt_safety, n.remesh_distance), (p, p.values().dt_safety, p.values().remesh_distance));
            assert_eq!(n.flow_interval, 3, "an explicit key overrides the preset");
        }
    }

    #[test]
    fn zip_pairs_values() {
        let e = expanded(
            "\"aggregate.model\" = [\"rigid\", \"breakable\"]\n\"aggregate.strength_factor\" = [1.0, 2.0]\nzip = [[\"aggregate.model\", \"aggregate.strength_factor\"]]\n",
        );
        assert_eq!(e.plan.cases.len(), 2);
        assert_eq!(e.plan.cases[1].values, vec!["breakable", "2"]);
    }

    #[test]
    fn measured_reference_per_seed_and_kept_axis() {
        let e = expanded(
            "\"loading.strain_rate\" = [10.0, 50.0]\n\"aggregate.strength_factor\" = [2.0, 5.0]\nseeds = [1, 2]\n\
             [reference]\noverrides = { \"loading.strain_rate\" = 1.0, \"loading.max_strain\" = 0.01 }\n",
        );
        let c = &e.plan.cases;
        assert_eq!(c.len(), 8 + 4);
        for k in 0..8 {
            let r = &c[c[k].reference.unwrap()];
            assert!(!r.in_grid && r.is_reference && r.id.starts_with("ref_"));
            assert_eq!((r.seed, &r.values[0], r.values[1].as_str()), (c[k].seed, &c[k].values[0], "1"));
            assert_eq!(r.extra, vec![("loading.max_strain".to_string(), "0.01".to_string())]);
        }
    }

    #[test]
    fn reference_equal_to_a_grid_case_is_that_case() {
        let e = expanded("\"loading.strain_rate\" = [1.0, 50.0]\n[reference]\noverrides = { \"loading.strain_rate\" = 1.0 }\n");
        let c = &e.plan.cases;
        assert_eq!(c.len(), 2);
        assert!(c[0].in_grid && c[0].is_reference);
        assert_eq!(c[1].reference, Some(0));
    }
}
