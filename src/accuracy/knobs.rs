//! The knobs of the accuracy study, their default ladders, and how one value of one knob turns
//! the reference scene into a case scene.
//!
//! `--knobs` syntax: a comma-separated list of knob names, each optionally with its own ladder
//! after `=`, values separated by `:`; e.g. `dt_safety=0.3:0.9,pore_model,flow_interval=1:4`.

use crate::error::{Error, Result};
use crate::scene::{FluidModel, PoreModel, PressureSolver, Scene};

/// One numerics (or discretisation) choice varied by the study.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Knob {
    DtSafety,
    DensityScaling,
    AdaptiveDtGain,
    Resolution,
    PoreModel,
    FlowInterval,
    PressureTolerance,
    PressureSolver,
    RemeshDistance,
    RemeshCheckInterval,
}

impl Knob {
    /// Every knob, in the order of the tables.
    pub const ALL: [Knob; 10] = [
        Knob::DtSafety,
        Knob::DensityScaling,
        Knob::AdaptiveDtGain,
        Knob::Resolution,
        Knob::PoreModel,
        Knob::FlowInterval,
        Knob::PressureTolerance,
        Knob::PressureSolver,
        Knob::RemeshDistance,
        Knob::RemeshCheckInterval,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Knob::DtSafety => "dt_safety",
            Knob::DensityScaling => "density_scaling",
            Knob::AdaptiveDtGain => "adaptive_dt_gain",
            Knob::Resolution => "resolution",
            Knob::PoreModel => "pore_model",
            Knob::FlowInterval => "flow_interval",
            Knob::PressureTolerance => "pressure_tolerance",
            Knob::PressureSolver => "pressure_solver",
            Knob::RemeshDistance => "remesh_distance",
            Knob::RemeshCheckInterval => "remesh_check_interval",
        }
    }

    pub fn from_name(s: &str) -> Option<Knob> {
        Knob::ALL.into_iter().find(|k| k.name() == s)
    }

    /// Knobs of the pore fluid (skipped on dry scenes).
    pub fn fluid(self) -> bool {
        !matches!(self, Knob::DtSafety | Knob::DensityScaling | Knob::AdaptiveDtGain | Knob::Resolution)
    }

    /// The scene key the knob sets, and what it means.
    pub fn meaning(self) -> &'static str {
        match self {
            Knob::DtSafety => "numerics.dt_safety, in (0, 1]",
            Knob::DensityScaling => "numerics.density_scaling, in [1, 1e8]",
            Knob::AdaptiveDtGain => "numerics.adaptive_dt_gain, in [1, 4]",
            Knob::Resolution => "factor on specimen.radius_min and radius_max (and a given thickness), same pores and aggregates, > 0",
            Knob::PoreModel => "fluid.pore_model: merged | triangle",
            Knob::FlowInterval => "numerics.flow_interval, an integer in [1, 1000]",
            Knob::PressureTolerance => "numerics.pressure_tolerance with pressure_solver = cg, in [1e-16, 1e-2]",
            Knob::PressureSolver => "numerics.pressure_solver: cholesky | cg",
            Knob::RemeshDistance => "numerics.remesh_distance, fraction of radius_min in (0, 10]",
            Knob::RemeshCheckInterval => "numerics.remesh_check_interval, an integer in [1, 1000]",
        }
    }

    /// The default ladder (the reference value is added by the study).
    pub fn ladder(self) -> &'static [&'static str] {
        match self {
            Knob::DtSafety => &["0.1", "0.3", "0.5", "0.7", "0.9"],
            Knob::DensityScaling => &["10", "100", "1000", "10000"],
            Knob::AdaptiveDtGain => &["1.25", "1.5", "2", "3"],
            Knob::Resolution => &["0.5", "2"],
            Knob::PoreModel => &["merged", "triangle"],
            Knob::FlowInterval => &["2", "5", "10", "20"],
            Knob::PressureTolerance => &["1e-4", "1e-6", "1e-8", "1e-10", "1e-12"],
            Knob::PressureSolver => &["cholesky", "cg"],
            Knob::RemeshDistance => &["0.02", "0.1", "0.2", "0.5"],
            Knob::RemeshCheckInterval => &["5", "10", "20"],
        }
    }

    /// Canonical text of a value (also its place in ids and directory names); an error names
    /// the knob, the value and what is allowed.
    pub fn canonical(self, value: &str) -> Result<String> {
        let bad = |why: &str| Error::input(format!("--knobs {}={value}: {why}; allowed: {}", self.name(), self.meaning()));
        match self {
            Knob::PoreModel => match value {
                "merged" | "triangle" => Ok(value.to_string()),
                _ => Err(bad("not a pore model")),
            },
            Knob::PressureSolver => match value {
                "cholesky" | "cg" => Ok(value.to_string()),
                _ => Err(bad("not a pressure solver")),
            },
            Knob::FlowInterval | Knob::RemeshCheckInterval => match value.parse::<u32>() {
                Ok(v) if (1..=1000).contains(&v) => Ok(v.to_string()),
                _ => Err(bad("not a step count")),
            },
            _ => {
                let v: f64 = value.parse().map_err(|_| bad("not a number"))?;
                if !v.is_finite() || v <= 0.0 {
                    return Err(bad("not a finite positive number"));
                }
                Ok(format_value(v))
            }
        }
    }

    /// Sets the knob to a (canonical) value in a copy of the reference scene.
    pub fn apply(self, scene: &mut Scene, value: &str) -> Result<()> {
        let num = || value.parse::<f64>().map_err(|_| Error::input(format!("--knobs {}={value}: not a number", self.name())));
        let steps = || value.parse::<u32>().map_err(|_| Error::input(format!("--knobs {}={value}: not a step count", self.name())));
        let n = &mut scene.numerics;
        match self {
            Knob::DtSafety => n.dt_safety = num()?,
            Knob::DensityScaling => n.density_scaling = num()?,
            Knob::AdaptiveDtGain => n.adaptive_dt_gain = num()?,
            Knob::Resolution => {
                let f = num()?;
                let s = &mut scene.specimen;
                s.radius_min *= f;
                s.radius_max *= f;
                s.thickness *= f; // 0 (the mean diameter) stays 0 and follows the radii
            }
            Knob::PoreModel => scene.fluid.pore_model = if value == "triangle" { PoreModel::Triangle } else { PoreModel::Merged },
            Knob::FlowInterval => n.flow_interval = steps()?,
            Knob::PressureTolerance => {
                n.pressure_solver = PressureSolver::Cg;
                n.pressure_tolerance = num()?;
            }
            Knob::PressureSolver => n.pressure_solver = if value == "cg" { PressureSolver::Cg } else { PressureSolver::Cholesky },
            Knob::RemeshDistance => n.remesh_distance = num()?,
            Knob::RemeshCheckInterval => n.remesh_check_interval = steps()?,
        }
        Ok(())
    }
}

/// Shortest text of a number; exponent form below 1e-3 and from 1e5 on.
pub fn format_value(v: f64) -> String {
    if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e5) { format!("{v:e}") } else { format!("{v}") }
}

/// The knobs and values to run: (knob, canonical values, given explicitly).
pub type Plan = Vec<(Knob, Vec<String>, bool)>;

/// Parses `--knobs` (None = every knob with its default ladder). Fluid knobs are dropped for a
/// dry scene, with a note on stderr when they were asked for by name; the resolution knob
/// is refused for a CSV specimen (its particles are given, there is nothing to refine).
pub fn plan(spec: Option<&str>, scene: &Scene) -> Result<Plan> {
    let mut out: Plan = Vec::new();
    let items: Vec<(Knob, Option<Vec<String>>, bool)> = match spec {
        None => Knob::ALL.iter().map(|&k| (k, None, false)).collect(),
        Some(s) => {
            let mut v = Vec::new();
            for item in s.split(',').map(str::trim).filter(|i| !i.is_empty()) {
                let (name, values) = match item.split_once('=') {
                    Some((n, vals)) => (n.trim(), Some(vals.split(':').map(|x| x.trim().to_string()).collect::<Vec<_>>())),
                    None => (item, None),
                };
                let knob = Knob::from_name(name).ok_or_else(|| {
                    Error::input(format!("--knobs: unknown knob '{name}'; allowed: {}", Knob::ALL.iter().map(|k| k.name()).collect::<Vec<_>>().join(", ")))
                })?;
                if let Some(vals) = &values
                    && vals.iter().any(|x| x.is_empty())
                {
                    return Err(Error::input(format!("--knobs {item}: an empty value; give values as {name}=v1:v2")));
                }
                if v.iter().any(|(k, _, _): &(Knob, _, _)| *k == knob) {
                    return Err(Error::input(format!("--knobs: knob '{name}' is given twice")));
                }
                v.push((knob, values, true));
            }
            if v.is_empty() {
                return Err(Error::input("--knobs: no knob given"));
            }
            v
        }
    };
    let dry = scene.fluid.model == FluidModel::None;
    for (knob, values, explicit) in items {
        let values: Vec<String> = match values {
            Some(v) => v.iter().map(|x| knob.canonical(x)).collect::<Result<_>>()?,
            None => knob.ladder().iter().map(|x| knob.canonical(x)).collect::<Result<_>>()?,
        };
        if knob.fluid() && dry {
            if explicit {
                crate::warnln!("accuracy: the scene is dry; skipping the fluid knob {}", knob.name());
            }
            continue;
        }
        if knob == Knob::Resolution && scene.specimen.from_csv.is_some() {
            if explicit {
                return Err(Error::input("--knobs resolution: the particles come from specimen.from_csv; only a generated or image specimen can be refined"));
            }
            continue;
        }
        out.push((knob, values, explicit));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_names_values_and_names_bad_ones() {
        let wet = Scene::parse("[fluid]\nmodel = \"two-phase\"\n", "t").unwrap();
        let p = plan(Some("dt_safety=0.3:0.90, pore_model"), &wet).unwrap();
        assert_eq!(p[0], (Knob::DtSafety, vec!["0.3".to_string(), "0.9".to_string()], true));
        assert_eq!(p[1].1, vec!["merged", "triangle"]);
        let tol = plan(Some("pressure_tolerance=0.0001"), &wet).unwrap();
        assert_eq!(tol[0].1, vec!["1e-4"]);
        for (spec, word) in
            [("dt_safty", "dt_safty"), ("dt_safety=abc", "abc"), ("pore_model=cubes", "cubes"), ("flow_interval=0", "flow_interval=0"), ("dt_safety=", "empty")]
        {
            let e = plan(Some(spec), &wet).unwrap_err();
            assert_eq!(e.exit_code(), 2);
            assert!(e.to_string().contains(word), "{spec}: {e}");
        }
        let dry = Scene::default();
        let all = plan(None, &dry).unwrap();
        assert_eq!(all.iter().map(|p| p.0).collect::<Vec<_>>(), vec![Knob::DtSafety, Knob::DensityScaling, Knob::AdaptiveDtGain, Knob::Resolution]);
    }
}
