//! Scene files (TOML): every key, its unit and its default, declared once.
//!
//! The schema is docs/model.md section 6; key names are part of the interface (users' scenes and the
//! stored replays depend on them). Unknown keys are an error. Relative paths are relative to the
//! scene file. [`Scene::validate`] checks ranges and names the offending key.
//!
//! # One declaration per key
//!
//! A key is a field of the structs below. Its name is the field's, its default the `Default`
//! impl's (or the `d_*` function's), its unit, allowed values and meaning the field's doc comment.
//! docs/scene.md's key tables are generated from these two (`cargo test --release --test
//! scene_docs` fails when they drift, `MESOFRAC_BLESS=1` rewrites them), so a doc comment never
//! restates the default. Every key's doc comment has one of two forms:
//!
//! - a number: `[UNIT] RANGE: meaning`, e.g. `/// [m] (0, 10]: width of the generation box.`
//! - a flag, text, path or choice: `[UNIT] meaning`; the allowed values come from the type
//!   (`true`/`false`, the enum's names) and the meaning names every choice in backticks.
//!
//! UNIT is SI as the table prints it (`m`, `s`, `Pa`, `Pa s`, `kg/m^3`, `1/s`, `deg`), `steps`
//! for step counts and step numbers, `-` for fractions, factors, counts, names and paths. RANGE is
//! what `validate` allows, never containing ": ": an interval (`(0, 10]`, `[1e-6, 0.1]`) or a bound
//! (`>= 0`), then any limit that involves other keys after a comma; the default must lie in it.
//! The meaning is Markdown and runs to the end of the comment; a default that depends on other keys
//! is stated there as `0 = ...` or `unset = ...`. A table struct's doc comment starts with
//! `` `[table]`: `` and the rest introduces that table.

use crate::error::{Error, Result};
pub use crate::fluid::{Boundary, Distribution, Inflow, PoreModel};
pub use crate::presets::{Preset, PressureSolver};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Reference (atmospheric) pore pressure p0 [Pa] (docs/model.md section 5).
pub const P0: f64 = 1.0e5;

/// Physical ranges of lengths, checked before any work (a specimen outside them would be
/// unresolvable: the packing's round-off, memory or run time): specimen sides and CSV extents
/// at most [`MAX_SIDE`], particle radii in [[`MIN_RADIUS`], [`MAX_RADIUS`]], image pixels in
/// [[`MIN_PIXEL`], [`MAX_PIXEL`]], all in m.
pub const MAX_SIDE: f64 = 10.0;
pub const MIN_RADIUS: f64 = 1e-6;
pub const MAX_RADIUS: f64 = 0.1;
pub const MIN_PIXEL: f64 = 1e-7;
pub const MAX_PIXEL: f64 = 0.1;
/// Range of the contact modulus E_c [Pa] (of mortar, and after the aggregate and ITZ factors).
pub const YOUNG_RANGE: (f64, f64) = (1e3, 1e13);
/// Range of the particle density [kg/m^3].
pub const DENSITY_RANGE: (f64, f64) = (1.0, 1e5);
/// Largest aggregate factor (strength_factor and the per-parameter overrides) [-].
pub const MAX_AGGREGATE_FACTOR: f64 = 1e3;
/// Range of `fluid.water_viscosity` [Pa s]: water is 1e-3; from below any liquid to a very
/// viscous one (glycerol 1.4).
pub const WATER_VISCOSITY_RANGE: (f64, f64) = (1e-5, 10.0);
/// Range of `fluid.air_viscosity` [Pa s]: air is 1.8e-5, every gas near 1e-5; two decades
/// each way.
pub const AIR_VISCOSITY_RANGE: (f64, f64) = (1e-7, 1e-3);
/// Range of `fluid.water_bulk_modulus` [Pa]: water is 2.2e9; from water with entrained air
/// (about 1e6) to 45 x water (stiffer runs are bounded by [`FLUID_STIFFNESS_LIMIT`] first).
pub const WATER_BULK_MODULUS_RANGE: (f64, f64) = (1e6, 1e11);
/// Range of `fluid.residual_aperture` [m] (and at most 10 x `specimen.radius_min`): intact
/// contacts of concrete are about 1e-6 (the default 1.3e-6); 1e-9 is a few water molecules, 1e-3
/// an open crack (the largest value of the stability map; 0.1 went unstable at step 3).
pub const RESIDUAL_APERTURE_RANGE: (f64, f64) = (1e-9, 1e-3);
/// Bound of a wet scene's pore-water stiffness: K_w t_f <= FLUID_STIFFNESS_LIMIT / (dt_safety
/// adaptive_dt_gain)^2 x E_c r_min [-]. The time step is estimated from the contact stiffnesses
/// alone (E_c r_min for two of the smallest particles); the pore water pushes on the same masses
/// with a stiffness of about K_w t_f (t_f = `fluid_depth`), and an explicit step is stable only
/// while the sum stays below about 4 / safety^2 times the contacts'. Measured on the 10 mm wet
/// specimen: at dt_safety 0.3 stable for K_w t_f / (E_c r_min) = 15.6 (thickness 0.01 m), 21.6
/// (E_c 3e8), unstable at 23 (thickness 0.015 m), 31 and 65; at dt_safety 1 stable at 1.25,
/// unstable at 1.87.
pub const FLUID_STIFFNESS_LIMIT: f64 = 1.5;
/// Smallest macropore diameter of a generated porous specimen, in units of
/// `specimen.radius_max` [-]: one largest particle diameter (a pore is the particles whose
/// centre falls inside it; a smaller one is not represented), as for `aggregate.diameter_min`.
pub const MACROPORE_PARTICLE_DIAMETERS: f64 = 2.0;
/// Largest estimated macropore count ([`macropore_bound`]) [-]. The reference 50 mm specimen has
/// about 160; the particle loop of the generator tests every particle against every pore, so
/// 10,000 pores on a 5,000,000-particle specimen (the default particle limit) is already about
/// 5e10 tests. Not raised by `--max-particles`.
pub const MAX_MACROPORES: f64 = 1e4;

/// Upper estimate of the macropores of a generated specimen: macroporosity W H / (pi d_min^2 / 4),
/// every pore at its smallest diameter [-].
pub fn macropore_bound(width: f64, height: f64, macroporosity: f64, d_min: f64) -> f64 {
    macroporosity * width * height / (0.25 * std::f64::consts::PI * d_min * d_min)
}

/// A whole scene.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// [-] free text shown in outputs.
    #[serde(default = "d_name")]
    pub name: String,
    /// [-] [0, 9223372036854775807]: seed of the specimen generator; the same seed gives the same
    /// specimen bit for bit. The upper bound is 2^63 - 1, the largest integer TOML holds (a larger
    /// number is refused by the TOML reader as too large).
    #[serde(default = "d_seed")]
    pub seed: u64,
    #[serde(default)]
    pub specimen: Specimen,
    #[serde(default)]
    pub aggregate: Aggregate,
    #[serde(default)]
    pub materials: Materials,
    #[serde(default)]
    pub loading: Loading,
    #[serde(default)]
    pub fluid: Fluid,
    #[serde(default)]
    pub numerics: Numerics,
    #[serde(default)]
    pub output: Output,
    /// Directory of the scene file (for relative paths); not a key.
    #[serde(skip)]
    pub base_dir: PathBuf,
    /// Limit of the particle-count estimate (command line `--max-particles`); not a key.
    /// 0 = `specimen::DEFAULT_MAX_PARTICLES`.
    #[serde(skip)]
    pub max_particles: u64,
}

fn d_name() -> String {
    "unnamed".into()
}
fn d_seed() -> u64 {
    42
}

/// `[specimen]`: the geometry and particle sizes of the generated specimen, or the file it is read
/// from.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Specimen {
    /// [m] (0, 10]: width of the generation box.
    pub width: f64,
    /// [m] (0, 10]: height of the generation box, the loading direction.
    pub height: f64,
    /// [m] [0, 10], on a wet scene K_w t_f <= 1.5 E_c r_min / dt_safety^2: out-of-plane thickness t
    /// (stress = F / (width t)); 0 = the mean particle diameter r_min + r_max. On a wet scene the
    /// pore water pushes on the particles with a stiffness of about K_w t_f (t_f = `fluid.depth`,
    /// or t), which the time step (estimated from the contacts, E_c r_min) must resolve: measured
    /// stable at 15.6 x E_c r_min (t = 0.01 m on the 10 mm wet specimen), unstable at 23; the
    /// bound divides by (dt_safety x adaptive_dt_gain)^2 and is not checked with a fixed
    /// `numerics.dt`.
    pub thickness: f64,
    /// [m] [1e-6, 0.1]: smallest particle radius; the radii are uniform in [radius_min,
    /// radius_max].
    pub radius_min: f64,
    /// [m] [1e-6, 0.1], >= radius_min, at most 1/20 of the smaller side: largest particle radius.
    pub radius_max: f64,
    /// [-] [0, 0.5]: area fraction of circular macropores.
    pub macroporosity: f64,
    /// [m] > 0, >= 2 x radius_max and at most 10,000 pores when macroporosity > 0: smallest
    /// macropore diameter (1 mm and more by the model). A pore smaller than a particle cannot be
    /// represented (a pore is the particles whose centre falls inside it); the pore count estimate
    /// macroporosity W H / (pi d^2 / 4) is bounded because the generator tests every particle
    /// against every pore. Not checked for `from_csv` and `from_image` specimens (no pores made).
    pub macropore_diameter_min: f64,
    /// [m] >= macropore_diameter_min, below the smaller side: largest macropore diameter.
    pub macropore_diameter_max: f64,
    /// [-] [1, 1.5]: pairs with d <= factor (r_i + r_j) are bonded.
    pub interaction_factor: f64,
    /// [-] particles from a CSV file instead of generating, header `x,y,r,phase,aggregate_id`
    /// (phase `mortar` or `aggregate`, id 0 for mortar); unset = generate. Exclusive with
    /// `from_image`.
    pub from_csv: Option<PathBuf>,
    /// [-] the mesostructure from a segmented slice (8-bit grey PNG or PGM), filled with particles
    /// instead of generating; its aggregates are the 4-connected regions, the grey levels map to
    /// phases by `[specimen.image]`; unset = generate.
    pub from_image: Option<PathBuf>,
    /// Grey-level mapping of `from_image`.
    pub image: ImageMap,
}

impl Specimen {
    /// Checks the `[specimen]` keys (exit 2 naming the key and what is allowed).
    pub fn validate(&self) -> Result<()> {
        let s = self;
        for (k, v) in [("specimen.width", s.width), ("specimen.height", s.height)] {
            range_above(k, v, 0.0, MAX_SIDE, &format!("a length in (0, {MAX_SIDE}] m"))?;
        }
        // no side of the slab longer than the largest specimen side; a wet scene's thickness is
        // also bounded by the pore water's stiffness (Scene::validate)
        range("specimen.thickness", s.thickness, 0.0, MAX_SIDE, &format!("a thickness in [0, {MAX_SIDE}] m (0 = mean diameter)"))?;
        for (k, v) in [("specimen.radius_min", s.radius_min), ("specimen.radius_max", s.radius_max)] {
            range(k, v, MIN_RADIUS, MAX_RADIUS, &format!("a radius in [{MIN_RADIUS:e}, {MAX_RADIUS}] m"))?;
        }
        if s.radius_min > s.radius_max {
            return Err(Error::input(format!(
                "specimen.radius_min = {} is larger than specimen.radius_max = {}; allowed: radius_min <= radius_max",
                s.radius_min, s.radius_max
            )));
        }
        if 20.0 * s.radius_max > s.width.min(s.height) {
            return Err(Error::input(format!(
                "specimen.radius_max = {} m is too large for a {} x {} m specimen; allowed: at most 1/20 of the smaller side",
                s.radius_max, s.width, s.height
            )));
        }
        range("specimen.macroporosity", s.macroporosity, 0.0, 0.5, "a fraction in [0, 0.5]")?;
        // macropores are only made when the specimen is generated and porous
        let pores = s.macroporosity > 0.0 && s.from_csv.is_none() && s.from_image.is_none();
        if pores {
            // a pore is the particles whose centre falls inside it: one smaller than a particle
            // removes none or one and is not represented (and millions of them made the
            // placement and the particle loop run for minutes); the bound of aggregate.diameter_min
            let d = MACROPORE_PARTICLE_DIAMETERS * s.radius_max;
            if !(s.macropore_diameter_min.is_finite() && s.macropore_diameter_min >= d) {
                return Err(Error::input(format!(
                    "specimen.macropore_diameter_min = {} m is smaller than the largest particle diameter ({} m); allowed: >= 2 x specimen.radius_max (a pore smaller than a particle cannot be represented)",
                    show(s.macropore_diameter_min),
                    show(d)
                )));
            }
        } else {
            positive("specimen.macropore_diameter_min", s.macropore_diameter_min)?;
        }
        positive("specimen.macropore_diameter_max", s.macropore_diameter_max)?;
        if s.macropore_diameter_min > s.macropore_diameter_max {
            return Err(Error::input(format!(
                "specimen.macropore_diameter_min = {} m is larger than specimen.macropore_diameter_max = {} m; allowed: macropore_diameter_min <= macropore_diameter_max",
                show(s.macropore_diameter_min),
                show(s.macropore_diameter_max)
            )));
        }
        if s.macroporosity > 0.0 && s.macropore_diameter_max >= s.width.min(s.height) {
            return Err(Error::input(format!(
                "specimen.macropore_diameter_max = {} m does not fit in the specimen; allowed: smaller than the smaller side",
                s.macropore_diameter_max
            )));
        }
        if pores {
            // every pore has at least the area of a macropore_diameter_min circle, so this
            // bounds the count (within the one pore the placement overshoots by)
            let n = macropore_bound(s.width, s.height, s.macroporosity, s.macropore_diameter_min);
            if !(n <= MAX_MACROPORES) {
                return Err(Error::input(format!(
                    "specimen.macroporosity, specimen.macropore_diameter_min: {} of a {} x {} m specimen in pores of at least {} m is up to {} macropores (macroporosity W H / (pi d_min^2 / 4)); allowed: at most {} (raise macropore_diameter_min or lower macroporosity)",
                    s.macroporosity,
                    show(s.width),
                    show(s.height),
                    show(s.macropore_diameter_min),
                    show(n.round()),
                    MAX_MACROPORES
                )));
            }
        }
        range("specimen.interaction_factor", s.interaction_factor, 1.0, 1.5, "a factor in [1, 1.5]")?;
        if s.from_csv.is_some() && s.from_image.is_some() {
            return Err(Error::input("specimen.from_csv and specimen.from_image are exclusive; give one"));
        }
        range("specimen.image.pixel_size", s.image.pixel_size, MIN_PIXEL, MAX_PIXEL, &format!("a pixel size in [{MIN_PIXEL:e}, {MAX_PIXEL}] m"))?;
        for (k, v) in [("specimen.image.aggregate", s.image.aggregate), ("specimen.image.mortar", s.image.mortar), ("specimen.image.pore", s.image.pore)] {
            if v > 255 {
                return Err(Error::input(format!("{k} = {v}; allowed: a grey level in 0..=255")));
            }
        }
        Ok(())
    }
}

impl Default for Specimen {
    fn default() -> Self {
        Specimen {
            width: 0.05,
            height: 0.05,
            thickness: 0.0,
            radius_min: 0.125e-3,
            radius_max: 0.25e-3,
            macroporosity: 0.05,
            macropore_diameter_min: 1.0e-3,
            macropore_diameter_max: 3.0e-3,
            interaction_factor: 1.0,
            from_csv: None,
            from_image: None,
            image: ImageMap::default(),
        }
    }
}

/// `[specimen.image]`: how the grey levels of a segmented slice (`specimen.from_image`) map to
/// phases: each pixel takes the phase of the nearest level.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ImageMap {
    /// [m] [1e-7, 0.1]: size of one pixel.
    pub pixel_size: f64,
    /// [-] [0, 255]: grey level of aggregate pixels.
    pub aggregate: u32,
    /// [-] [0, 255]: grey level of mortar pixels.
    pub mortar: u32,
    /// [-] [0, 255]: grey level of pore pixels.
    pub pore: u32,
}

impl Default for ImageMap {
    fn default() -> Self {
        ImageMap { pixel_size: 0.1e-3, aggregate: 255, mortar: 128, pore: 0 }
    }
}

/// Aggregate model.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum AggregateModel {
    /// Mortar only.
    None,
    /// Each aggregate a rigid clump.
    Rigid,
    /// Aggregates are bonded clusters with factor x mortar parameters.
    Breakable,
}

/// Grading curve of aggregate sizes.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum Grading {
    /// Passing fraction sqrt(d / d_max).
    Fuller,
    /// Equal area in every size.
    Uniform,
}

/// `[aggregate]`: the aggregate phase: its model, sizes and bond strengths.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Aggregate {
    /// [-] how aggregates are modelled: `none` (mortar only), `rigid` (each aggregate one rigid
    /// clump) or `breakable` (bonded clusters with factor x mortar parameters).
    pub model: AggregateModel,
    /// [-] [0, 0.7]: target aggregate area fraction.
    pub area_fraction: f64,
    /// [m] > 0, >= 2 x specimen.radius_max: smallest aggregate size (diameter of the equal-area
    /// circle).
    pub diameter_min: f64,
    /// [m] >= diameter_min, below 0.8 x the smaller side: largest aggregate size (diameter of the
    /// equal-area circle).
    pub diameter_max: f64,
    /// [-] grading curve of the aggregate sizes: `fuller` (passing fraction sqrt(d / d_max)) or
    /// `uniform` (equal area in every size).
    pub grading: Grading,
    /// [-] (0, 1000]: aggregate bonds have E_c, C, T = factor x mortar.
    pub strength_factor: f64,
    /// [-] (0, 1000]: override of the factor on E_c alone; unset = `strength_factor`.
    pub young_factor: Option<f64>,
    /// [-] (0, 1000]: override of the factor on C alone; unset = `strength_factor`.
    pub cohesion_factor: Option<f64>,
    /// [-] (0, 1000]: override of the factor on T alone; unset = `strength_factor`.
    pub tensile_factor: Option<f64>,
}

impl Aggregate {
    /// Checks the `[aggregate]` keys (exit 2 naming the key and what is allowed).
    pub fn validate(&self, s: &Specimen) -> Result<()> {
        let a = self;
        range("aggregate.area_fraction", a.area_fraction, 0.0, 0.7, "a fraction in [0, 0.7]")?;
        positive("aggregate.diameter_min", a.diameter_min)?;
        positive("aggregate.diameter_max", a.diameter_max)?;
        if a.diameter_min > a.diameter_max {
            return Err(Error::input("aggregate.diameter_min is larger than aggregate.diameter_max"));
        }
        if a.model != AggregateModel::None && a.area_fraction > 0.0 && s.from_csv.is_none() && s.from_image.is_none() {
            if a.diameter_max >= 0.8 * s.width.min(s.height) {
                return Err(Error::input(format!(
                    "aggregate.diameter_max = {} m is too large for a {} x {} m specimen; allowed: below 0.8 x the smaller side",
                    a.diameter_max, s.width, s.height
                )));
            }
            // one largest particle diameter: the coarse variant of the accuracy study's
            // resolution knob (radii doubled, same aggregates) must stay a valid scene
            if a.diameter_min < 2.0 * s.radius_max {
                return Err(Error::input(format!(
                    "aggregate.diameter_min = {} m is smaller than the largest particle diameter ({} m); allowed: >= 2 x specimen.radius_max",
                    a.diameter_min,
                    2.0 * s.radius_max
                )));
            }
        }
        let factor_range = format!("a factor in (0, {MAX_AGGREGATE_FACTOR}]");
        range_above("aggregate.strength_factor", a.strength_factor, 0.0, MAX_AGGREGATE_FACTOR, &factor_range)?;
        for (k, v) in
            [("aggregate.young_factor", a.young_factor), ("aggregate.cohesion_factor", a.cohesion_factor), ("aggregate.tensile_factor", a.tensile_factor)]
        {
            if let Some(v) = v {
                range_above(k, v, 0.0, MAX_AGGREGATE_FACTOR, &factor_range)?;
            }
        }
        Ok(())
    }
}

impl Default for Aggregate {
    fn default() -> Self {
        Aggregate {
            model: AggregateModel::Breakable,
            area_fraction: 0.40,
            diameter_min: 1.0e-3,
            diameter_max: 8.0e-3,
            grading: Grading::Fuller,
            strength_factor: 2.0,
            young_factor: None,
            cohesion_factor: None,
            tensile_factor: None,
        }
    }
}

/// `[materials]`: the contact-law micro-parameters of the mortar and the ITZ (the aggregates' are
/// factors of the mortar's, in `[aggregate]`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Materials {
    pub mortar: Mortar,
    pub itz: Itz,
}

impl Materials {
    /// Checks the `[materials]` keys (exit 2 naming the key and what is allowed).
    pub fn validate(&self) -> Result<()> {
        let m = &self.mortar;
        range("materials.mortar.young", m.young, YOUNG_RANGE.0, YOUNG_RANGE.1, &format!("a modulus in [{:e}, {:e}] Pa", YOUNG_RANGE.0, YOUNG_RANGE.1))?;
        // the time-step estimate sums normal stiffnesses only; with K_s > K_n the rotational and
        // shear modes are faster than it assumes (measured: ratio 1.5 unstable at dt_safety 1)
        range("materials.mortar.stiffness_ratio", m.stiffness_ratio, 0.0, 1.0, "a ratio in [0, 1] (the time-step estimate assumes K_s <= K_n)")?;
        range("materials.mortar.friction_deg", m.friction_deg, 0.0, 89.0, "an angle in [0, 89] degrees")?;
        range("materials.mortar.cohesion", m.cohesion, 0.0, f64::MAX, "a stress >= 0 Pa")?;
        range("materials.mortar.tensile", m.tensile, 0.0, f64::MAX, "a stress >= 0 Pa")?;
        range(
            "materials.mortar.density",
            m.density,
            DENSITY_RANGE.0,
            DENSITY_RANGE.1,
            &format!("a density in [{}, {:e}] kg/m^3", DENSITY_RANGE.0, DENSITY_RANGE.1),
        )?;
        range("materials.itz.ratio", self.itz.ratio, 1e-6, 10.0, "a ratio in [1e-6, 10]")?;
        Ok(())
    }
}

/// `[materials.mortar]`: micro-parameters of the mortar contact law (docs/model.md section 2).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Mortar {
    /// [Pa] [1e3, 1e13]: contact modulus E_c: K_n = E_c 2 r_i r_j / (r_i + r_j).
    pub young: f64,
    /// [-] [0, 1]: nu_c = K_s / K_n (a stiffness ratio, not a Poisson ratio; the time-step estimate
    /// assumes K_s <= K_n).
    pub stiffness_ratio: f64,
    /// [deg] [0, 89]: inter-particle friction angle mu, Coulomb friction after a bond breaks.
    pub friction_deg: f64,
    /// [Pa] >= 0: bond cohesion C: shear strength C R^2 + F_n tan(mu), R = min(r_i, r_j).
    pub cohesion: f64,
    /// [Pa] >= 0: bond tensile strength T: tension limit T R^2.
    pub tensile: f64,
    /// [kg/m^3] [1, 1e5]: particle density rho (particle mass 4/3 pi r^3 rho).
    pub density: f64,
}

impl Default for Mortar {
    fn default() -> Self {
        Mortar { young: 11.3e9, stiffness_ratio: 0.13, friction_deg: 18.0, cohesion: 140e6, tensile: 25e6, density: 2600.0 }
    }
}

/// `[materials.itz]`: the interfacial transition zone between aggregate and mortar.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Itz {
    /// [-] [1e-6, 10]: ITZ bonds (aggregate-mortar, and between two aggregates) have E_c, C, T = ratio
    /// x mortar.
    pub ratio: f64,
}

impl Default for Itz {
    fn default() -> Self {
        Itz { ratio: 0.7 }
    }
}

/// `[loading]`: the top plate moves down at strain_rate x height; the bottom plate is fixed; both
/// are frictionless.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Loading {
    /// [1/s] (0, 1e5]: plate strain rate: top plate speed = rate x height.
    pub strain_rate: f64,
    /// [-] [1e-9, 0.5]: stop at this plate strain.
    pub max_strain: f64,
    /// [-] [0, 0.999]: stop once the (filtered) stress is below ratio x peak after the peak; 0 = never.
    pub stop_after_peak_ratio: f64,
    /// [steps] >= 0: step limit; 0 = none.
    pub max_steps: u64,
    /// [s] [0, 1]: linear ramp of the top plate's speed; 0 = instant start (with density scaling s
    /// the ramp used is ramp_time x sqrt(s)).
    pub ramp_time: f64,
}

impl Loading {
    /// Checks the `[loading]` keys (exit 2 naming the key and what is allowed).
    pub fn validate(&self) -> Result<()> {
        let l = self;
        range_above("loading.strain_rate", l.strain_rate, 0.0, 1e5, "a rate in (0, 1e5] 1/s")?;
        range("loading.max_strain", l.max_strain, 1e-9, 0.5, "a strain in [1e-9, 0.5]")?;
        range("loading.stop_after_peak_ratio", l.stop_after_peak_ratio, 0.0, 0.999, "a ratio in [0, 0.999] (0 = never)")?;
        range("loading.ramp_time", l.ramp_time, 0.0, 1.0, "a time in [0, 1] s")?;
        Ok(())
    }
}

impl Default for Loading {
    fn default() -> Self {
        Loading { strain_rate: 100.0, max_strain: 0.03, stop_after_peak_ratio: 0.7, max_steps: 0, ramp_time: 0.0 }
    }
}

/// Pore fluid model.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum FluidModel {
    None,
    Single,
    TwoPhase,
}

/// `[fluid]`: the pore fluid, used only when `model` is not `none` (a dry scene builds no pore
/// network and pays nothing for it), but its values are checked in every scene, so a dry scene
/// with a value out of range is refused too (switching `model` on never reveals a bad value).
/// Pressures are absolute; p0 is the atmospheric pressure.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Fluid {
    /// [-] the pore fluid: `none` (dry), `single` (water) or `two-phase` (water and air).
    pub model: FluidModel,
    /// [-] [0, 1]: alpha_q, the initial water fraction of the pore space.
    pub saturation: f64,
    /// [Pa s] [1e-5, 10]: mu_w, dynamic viscosity of water (1e-3 at 20 C; from below any liquid to
    /// a very viscous one, glycerol 1.4; 1e-20 went unstable).
    pub water_viscosity: f64,
    /// [Pa s] [1e-7, 1e-3]: mu_a, dynamic viscosity of air (1.8e-5; every gas is near 1e-5).
    pub air_viscosity: f64,
    /// [Pa] [1e6, 1e11], K_w t_f <= 1.5 E_c r_min / dt_safety^2 on a wet scene: K_w, bulk modulus
    /// of water (2.2e9; about 1e6 with entrained air). The second bound is that of
    /// `specimen.thickness`: the pore water must not be much stiffer than the contacts the time step
    /// is estimated from (2.2e12 went unstable at the default thickness).
    pub water_bulk_modulus: f64,
    /// [-] the specimen's outline: `drained` (held at p0) or `sealed` (no flow across it).
    pub boundary: Boundary,
    /// [-] the pore cells: `merged` (the connected fluid triangles between particles form one cell;
    /// cheaper) or `triangle` (each fluid triangle is a cell).
    pub pore_model: PoreModel,
    /// [m] [1e-9, 1e-3], at most 10 x specimen.radius_min: w0, the aperture of an intact contact
    /// (about 1e-6 in concrete; 1e-9 is a few water molecules, 1e-3 an open crack; 0.1 went
    /// unstable at step 3).
    pub residual_aperture: f64,
    /// [Pa] (p0 - K_w / 2, p0): the lowest (absolute) pressure water carries before it breaks; a
    /// broken (cavitated) cell holds vapour at 2.34e3 Pa until its water fills it again, and a cell
    /// holding air never goes below 2.34e3 Pa. The default is the tensile strength of water
    /// measured by Briggs (J. Appl. Phys. 21, 721, 1950); 2.34e3 (the vapour pressure) lets water
    /// cavitate as soon as it is pulled.
    pub cavitation_pressure: f64,
    /// [-] what a drained boundary supplies when fluid flows in: `water` (wet faces) or `air`
    /// (faces open to the atmosphere).
    pub boundary_fluid: Inflow,
    /// [-] how the initial water of a partial saturation is spread: `uniform` (every cell holds
    /// alpha_q) or `capillary` (the smallest pores fill first).
    pub saturation_distribution: Distribution,
    /// [-] squeeze-film (lubrication) forces between the particles of every water-filled contact
    /// slit, F = s_w 3 sqrt(2) pi mu_w t (R*/h)^(3/2) v_n (two parallel cylinders of length t, gap
    /// h >= w0; see `fluid::lubrication`). Left out, they are at most 0.3 % of a bond's strength on
    /// the 20 mm specimen (docs/results.md, issue 13).
    pub lubrication: bool,
    /// [-] [0, 100]: entrance and exit loss coefficient K of the channels: the pressure drop of a
    /// channel becomes 12 mu L u / w^2 + K rho u^2 / 2 (Forchheimer form, see `fluid::inertia`);
    /// 0 = the cubic law alone; about 2.2 for a slit between pores (developing flow 0.67,
    /// contraction 0.5, expansion 1).
    pub channel_loss: f64,
    /// [m] [0, 1], on a wet scene K_w t_f <= 1.5 E_c r_min / dt_safety^2 (see `specimen.thickness`):
    /// depth t_f of the fluid domain out of the plane: cell volumes, channel
    /// conductances and the pressure forces on particle walls are t_f times their per-depth values,
    /// while the particles keep the specimen thickness t; 0 = t (one grain thick, the fluid and the
    /// particles share the slab). Pressures do not depend on t_f (volumes and conductances both
    /// scale with it); the forces on the particles scale by t_f / t.
    pub depth: f64,
    /// [-] capillary bridge forces: a meniscus (zero contact angle) in each cell that holds
    /// water and gas pulls the two particles of every contact slit bordering it together,
    /// F = gamma t sin beta (1 + r / r_m) per meniscus (parallel cylinders of length t; see
    /// `fluid::capillary` and docs/results.md).
    pub capillary: bool,
    /// [N/m] (0, 1]: surface tension gamma of the water-gas interface (water at 20-25 C), used
    /// when `capillary` is on.
    pub surface_tension: f64,
}

impl Fluid {
    /// Checks the `[fluid]` keys (exit 2 naming the key and what is allowed).
    pub fn validate(&self) -> Result<()> {
        let f = self;
        range("fluid.saturation", f.saturation, 0.0, 1.0, "a fraction in [0, 1]")?;
        // a few decades around the real fluids (water 1e-3 Pa s, air 1.8e-5 Pa s, K_w 2.2e9 Pa);
        // beyond them the coupling went unstable within a few steps (measured: water and air
        // viscosity 1e-20, K_w 2.2e12 at the default thickness, residual_aperture 0.1 m)
        let (wv, av, kw) = (WATER_VISCOSITY_RANGE, AIR_VISCOSITY_RANGE, WATER_BULK_MODULUS_RANGE);
        range("fluid.water_viscosity", f.water_viscosity, wv.0, wv.1, &format!("a viscosity in [{:e}, {}] Pa s", wv.0, wv.1))?;
        range("fluid.air_viscosity", f.air_viscosity, av.0, av.1, &format!("a viscosity in [{:e}, {:e}] Pa s", av.0, av.1))?;
        range("fluid.water_bulk_modulus", f.water_bulk_modulus, kw.0, kw.1, &format!("a modulus in [{:e}, {:e}] Pa", kw.0, kw.1))?;
        let ap = RESIDUAL_APERTURE_RANGE;
        range(
            "fluid.residual_aperture",
            f.residual_aperture,
            ap.0,
            ap.1,
            &format!("an aperture in [{:e}, {:e}] m, at most 10 x specimen.radius_min", ap.0, ap.1),
        )?;
        range("fluid.channel_loss", f.channel_loss, 0.0, 100.0, "a loss coefficient in [0, 100] (0 = cubic law)")?;
        range("fluid.depth", f.depth, 0.0, 1.0, "a depth in [0, 1] m (0 = the specimen thickness)")?;
        range_above("fluid.surface_tension", f.surface_tension, 0.0, 1.0, "a surface tension in (0, 1] N/m")?;
        range(
            "fluid.cavitation_pressure",
            f.cavitation_pressure,
            P0 - 0.5 * f.water_bulk_modulus + 1.0,
            P0 - 1.0,
            &format!(
                "an absolute pressure in (p0 - K_w / 2, p0) Pa, here ({}, {}) Pa with fluid.water_bulk_modulus = {} Pa",
                show(P0 - 0.5 * f.water_bulk_modulus),
                show(P0),
                show(f.water_bulk_modulus)
            ),
        )?;
        Ok(())
    }
}

impl Default for Fluid {
    fn default() -> Self {
        Fluid {
            model: FluidModel::None,
            saturation: 1.0,
            water_viscosity: 1.0e-3,
            air_viscosity: 1.81e-5,
            water_bulk_modulus: 2.2e9,
            boundary: Boundary::Drained,
            pore_model: PoreModel::Merged,
            residual_aperture: 1.3e-6,
            cavitation_pressure: crate::fluid::eos::CAVITATION_PRESSURE,
            boundary_fluid: Inflow::Water,
            saturation_distribution: Distribution::Uniform,
            lubrication: false,
            channel_loss: 0.0,
            depth: 0.0,
            capillary: false,
            surface_tension: 0.072,
        }
    }
}

/// `[numerics]`: time step, damping, contact detection and the pore-network solver.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Numerics {
    /// [-] the numerics preset, `fast`, `standard` or `reference`: the values of `dt_safety`,
    /// `flow_interval`, `pressure_solver`, `pressure_tolerance`, `remesh_distance` and
    /// `remesh_check_interval` that the scene does not give explicitly (explicit keys override
    /// the preset; the table is `src/presets.rs`, the measured front behind it
    /// docs/accuracy.md). The defaults of those six keys are the default preset's values.
    pub preset: Preset,
    /// [-] [1, 1e8]: density (mass) scaling factor s: every particle mass and moment of inertia
    /// (and so every clump's) is s times the physical one, so the stable dt grows by sqrt(s) and a
    /// slow test needs sqrt(s) times fewer steps. The bond law has no rate in it, so a dry run at
    /// rate r with factor s is exactly the unscaled run at r sqrt(s) (the ramp and the after-peak
    /// rule's wave times scale with it): valid only where that rate is still quasi-static, which
    /// the inertial measure in summary.json (`stress_imbalance_pre_peak`) checks, with a warning
    /// above its limit (`output::inertia::IMBALANCE_LIMIT`). Pore water is not scaled and keeps
    /// physical time (right for drainage against loading; the fluid has no inertia in the model); a
    /// wet scaled run warns. See docs/accuracy.md.
    pub density_scaling: f64,
    /// [-] [1, 4]: adaptive (per-particle) density scaling, as the target gain g of the stable
    /// time step: every particle whose own bound sqrt(m_i / K_i) lies below g times the smallest
    /// one is made heavier (mass and moment of inertia by the same factor) until it reaches it,
    /// so dt grows by g while only the particles that limited it gain mass. Unlike
    /// `density_scaling` it is no similarity: the run stays at the physical loading rate, with
    /// the inertia of a specimen whose mass grew by `summary.json`'s `added_mass_fraction` (on
    /// the reference specimen 1.2 % of the mass for g = 1.5, 11 % for g = 2), concentrated in
    /// its smallest and stiffest particles. Applied after `density_scaling`; 1 = off; needs the
    /// estimated step (`dt` = 0). See docs/accuracy.md, section 3.
    pub adaptive_dt_gain: f64,
    /// [-] [1e-6, 1]: dt = safety x min_i sqrt(m_i / K_i).
    pub dt_safety: f64,
    /// [s] [0, 1]: fixed time step overriding the estimate; 0 = use the estimate.
    pub dt: f64,
    /// [-] [0, 0.99]: alpha_d, local non-viscous damping F (1 - alpha_d sign(F v)).
    pub damping: f64,
    /// [-] [1e-6, 10]: fluid remesh distance, a fraction of radius_min: the pore network is rebuilt
    /// when one of its contacts opened by more than this or a contact it does not know closed
    /// (checked every `remesh_check_interval` steps; a collapsed triangle also triggers it).
    pub remesh_distance: f64,
    /// [-] >= 0: fluid remesh after this many more broken bonds since the last mesh; 0 = broken
    /// bonds alone never remesh (the S2S apertures follow the DEM opening at every flow solve).
    pub remesh_broken_bonds: u64,
    /// [-] [1e-3, 2]: Verlet skin of the contact candidate list, a fraction of radius_min.
    pub verlet_skin: f64,
    /// [-] the pore-pressure solver: `cg` (conjugate gradients, block-Jacobi preconditioned over
    /// the triangle cells of one pore and Jacobi elsewhere, started from the last two pressure
    /// increments extrapolated, in fixed-order arithmetic, so wet runs give the same bits on any
    /// thread count and any x86-64 CPU) or
    /// `cholesky` (faer's sparse direct solver; it picks SIMD kernels by CPU features at run time,
    /// so its runs are tied to the machine type, recorded in replay/run.json).
    pub pressure_solver: PressureSolver,
    /// [-] [1e-16, 1e-2]: relative residual at which CG stops.
    pub pressure_tolerance: f64,
    /// [steps] [1, 1000]: DEM steps per pore-network flow solve: the walls and each cell's
    /// undrained pressure follow the particles every step, the exchange between cells (pressure
    /// solve and transport) runs every `flow_interval` steps over the time since the last one.
    /// 1 (the standard preset) keeps f_c and the strain at peak within 0.3 % of the reference
    /// setting on the 20 mm wet specimen at 100 1/s; 2 puts the strain at peak 1.1 % early for
    /// a sixth to a quarter less wet run time; 4 is the `fast` preset (docs/accuracy.md, section 2).
    pub flow_interval: u32,
    /// [steps] [1, 1000]: steps between two updates of the pore network's geometry (walls follow
    /// the particles) and checks of the remesh criterion (5, 10 and 20 give the same pre-peak
    /// curves within 1 % on the 20 mm wet specimen, but at 20 the energy guard stops the stability
    /// map's case with residual_aperture = 1 mm: tests/stability.rs). A preset key: 10 in
    /// `fast` and `standard`, 1 in `reference`. Between 1 and 10, with the exchange every step,
    /// no difference in f_c or the strain at peak that 320-640 realizations of the 20 mm wet
    /// specimen resolve (docs/accuracy.md, section 2).
    pub remesh_check_interval: u32,
    /// [steps] >= 0: also rebuild the pore network every this many steps whatever the criterion
    /// says; 0 = only when the criterion asks. For tests and for the accuracy study.
    pub remesh_every: u32,
    /// [steps] >= 0: fault injection for testing replay and bisect: after this step, particles.x[0]
    /// moves by one ulp; 0 = off (never set it in a study).
    pub debug_perturb_step: u64,
}

impl Numerics {
    /// Checks the `[numerics]` keys (exit 2 naming the key and what is allowed).
    pub fn validate(&self) -> Result<()> {
        let n = self;
        range("numerics.dt_safety", n.dt_safety, 1e-6, 1.0, "a factor in [1e-6, 1]")?;
        range("numerics.density_scaling", n.density_scaling, 1.0, 1e8, "a factor in [1, 1e8] (1 = physical masses)")?;
        range("numerics.dt", n.dt, 0.0, 1.0, "a step in [0, 1] s (0 = estimate)")?;
        range("numerics.adaptive_dt_gain", n.adaptive_dt_gain, 1.0, 4.0, "a gain of the stable time step in [1, 4] (1 = off)")?;
        if n.adaptive_dt_gain > 1.0 && n.dt > 0.0 {
            return Err(Error::input(format!(
                "numerics.adaptive_dt_gain = {} with numerics.dt = {:e} s: the gain applies to the estimated time step; give one of the two",
                n.adaptive_dt_gain, n.dt
            )));
        }
        range("numerics.damping", n.damping, 0.0, 0.99, "a coefficient in [0, 0.99]")?;
        range("numerics.remesh_distance", n.remesh_distance, 1e-6, 10.0, "a fraction of radius_min in [1e-6, 10]")?;
        range("numerics.verlet_skin", n.verlet_skin, 1e-3, 2.0, "a fraction of radius_min in [1e-3, 2]")?;
        range("numerics.pressure_tolerance", n.pressure_tolerance, 1e-16, 1e-2, "a tolerance in [1e-16, 1e-2]")?;
        if !(1..=1000).contains(&n.remesh_check_interval) {
            return Err(Error::input(format!("numerics.remesh_check_interval = {}; allowed: a step count in [1, 1000]", n.remesh_check_interval)));
        }
        if !(1..=1000).contains(&n.flow_interval) {
            return Err(Error::input(format!("numerics.flow_interval = {}; allowed: a step count in [1, 1000]", n.flow_interval)));
        }
        Ok(())
    }
}

impl Default for Numerics {
    /// The "standard" preset's values (`crate::presets::STANDARD`) and the other defaults.
    fn default() -> Self {
        let p = Preset::Standard.values();
        Numerics {
            preset: Preset::Standard,
            density_scaling: 1.0,
            adaptive_dt_gain: 1.0,
            dt_safety: p.dt_safety,
            dt: 0.0,
            damping: 0.05,
            remesh_distance: p.remesh_distance,
            remesh_broken_bonds: 0,
            verlet_skin: 0.2,
            pressure_solver: p.pressure_solver,
            pressure_tolerance: p.pressure_tolerance,
            flow_interval: p.flow_interval,
            remesh_check_interval: p.remesh_check_interval,
            remesh_every: 0,
            debug_perturb_step: 0,
        }
    }
}

impl Numerics {
    /// Sets every preset key not in `explicit` (the keys the scene file gives) to the value
    /// of `self.preset`.
    pub fn apply_preset(&mut self, explicit: &[&str]) {
        let v = self.preset.values();
        let given = |k: &str| explicit.contains(&k);
        if !given("dt_safety") {
            self.dt_safety = v.dt_safety;
        }
        if !given("flow_interval") {
            self.flow_interval = v.flow_interval;
        }
        if !given("pressure_solver") {
            self.pressure_solver = v.pressure_solver;
        }
        if !given("pressure_tolerance") {
            self.pressure_tolerance = v.pressure_tolerance;
        }
        if !given("remesh_distance") {
            self.remesh_distance = v.remesh_distance;
        }
        if !given("remesh_check_interval") {
            self.remesh_check_interval = v.remesh_check_interval;
        }
    }

    /// One line with the resolved values (what `mesofrac check` prints).
    pub fn describe(&self) -> String {
        format!(
            "preset {}: dt_safety {}, dt {}, density_scaling {}, adaptive_dt_gain {}, damping {}, flow_interval {}, pressure_solver {}, pressure_tolerance {:e}, remesh_distance {}, remesh_check_interval {}, remesh_every {}, verlet_skin {}",
            self.preset.name(),
            self.dt_safety,
            if self.dt > 0.0 { format!("{:e} s (fixed)", self.dt) } else { "estimated".into() },
            self.density_scaling,
            self.adaptive_dt_gain,
            self.damping,
            self.flow_interval,
            self.pressure_solver.name(),
            self.pressure_tolerance,
            self.remesh_distance,
            self.remesh_check_interval,
            self.remesh_every,
            self.verlet_skin
        )
    }
}

/// `[output]`: what a run writes and how often; cadences are in steps.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Output {
    /// [steps] >= 1: steps between curve.csv rows.
    pub every: u64,
    /// [steps] >= 0: steps between manifest entries (state hashes); 0 = only the final state.
    pub hash_every: u64,
    /// [steps] >= 0: steps between snapshots (resume points); 0 = only step 0 and the final one.
    pub snapshot_every: u64,
    /// [-] write the PNG pictures.
    pub pictures: bool,
    /// [steps] >= 0: steps between ParaView frames (`vtk/*.vtu`, `particles.pvd`, `bonds.pvd`); 0 =
    /// none.
    pub vtk_every: u64,
    /// [-] [0, 1e4]: displacement magnification of the crack pictures.
    pub crack_magnification: f64,
}

impl Output {
    /// Checks the `[output]` keys (exit 2 naming the key and what is allowed).
    pub fn validate(&self) -> Result<()> {
        let o = self;
        if o.every == 0 {
            return Err(Error::input("output.every = 0; allowed: a step count >= 1"));
        }
        range("output.crack_magnification", o.crack_magnification, 0.0, 1e4, "a factor in [0, 1e4]")?;
        Ok(())
    }
}

impl Default for Output {
    fn default() -> Self {
        Output { every: 100, hash_every: 100, snapshot_every: 2000, pictures: true, vtk_every: 0, crack_magnification: 5.0 }
    }
}

impl Default for Scene {
    fn default() -> Self {
        Scene {
            name: d_name(),
            seed: d_seed(),
            specimen: Specimen::default(),
            aggregate: Aggregate::default(),
            materials: Materials::default(),
            loading: Loading::default(),
            fluid: Fluid::default(),
            numerics: Numerics::default(),
            output: Output::default(),
            base_dir: PathBuf::from("."),
            max_particles: 0,
        }
    }
}

impl Scene {
    /// Reads, parses and validates a scene file.
    pub fn load(path: &Path) -> Result<Scene> {
        let text = crate::files::read_to_string(path).map_err(|e| Error::input(format!("scene file {}: {e}", path.display())))?;
        let mut scene = Scene::parse(&text, &path.display().to_string())?;
        scene.base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        if scene.base_dir.as_os_str().is_empty() {
            scene.base_dir = PathBuf::from(".");
        }
        Ok(scene)
    }

    /// Parses and validates scene text; `origin` names it in messages. The numerics preset
    /// fills in the preset keys the text does not give.
    pub fn parse(text: &str, origin: &str) -> Result<Scene> {
        let mut scene: Scene = toml::from_str(text).map_err(|e| Error::input(format!("scene {origin}: {e}")))?;
        let raw: toml::Table = toml::from_str(text).map_err(|e| Error::input(format!("scene {origin}: {e}")))?;
        scene.resolve_preset(&raw);
        scene.validate()?;
        Ok(scene)
    }

    /// Fills in the numerics preset's keys that `raw` (the scene as written, the table this
    /// scene was deserialized from) does not give. Every way of making a scene from text or a
    /// table goes through it (`parse`, the sweep cases).
    pub fn resolve_preset(&mut self, raw: &toml::Table) {
        let explicit: Vec<&str> = match raw.get("numerics").and_then(|v| v.as_table()) {
            Some(t) => t.keys().map(String::as_str).collect(),
            None => Vec::new(),
        };
        self.numerics.apply_preset(&explicit);
    }

    /// Density the particle masses and inertias are made with [kg/m^3]: the mortar density
    /// times `numerics.density_scaling` (the one rule every user of the mass goes through).
    pub fn particle_density(&self) -> f64 {
        self.materials.mortar.density * self.numerics.density_scaling
    }

    /// Warnings about a valid but questionable scene, for stderr.
    pub fn warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        if self.numerics.density_scaling > 1.0 && self.fluid.model != FluidModel::None {
            w.push(format!(
                "numerics.density_scaling = {} on a wet scene: the particles' inertia is scaled, the pore water and its pressure diffusion keep physical time; the result stands for the physical loading rate only while the inertial measure in summary.json stays below its limit (docs/accuracy.md)",
                self.numerics.density_scaling
            ));
        }
        w
    }

    /// Resolves a path of the scene relative to the scene file.
    pub fn resolve(&self, p: &Path) -> PathBuf {
        if p.is_absolute() { p.to_path_buf() } else { self.base_dir.join(p) }
    }

    /// Depth t_f [m] of the fluid domain: `fluid.depth`, or the specimen thickness when 0.
    pub fn fluid_depth(&self) -> f64 {
        if self.fluid.depth > 0.0 { self.fluid.depth } else { self.thickness() }
    }

    /// Out-of-plane thickness t [m] (default: mean particle diameter).
    pub fn thickness(&self) -> f64 {
        if self.specimen.thickness > 0.0 { self.specimen.thickness } else { self.specimen.radius_min + self.specimen.radius_max }
    }

    /// Top plate speed [m/s].
    pub fn plate_speed(&self) -> f64 {
        self.loading.strain_rate * self.specimen.height
    }

    /// Checks every value against its allowed range.
    pub fn validate(&self) -> Result<()> {
        self.specimen.validate()?;
        self.aggregate.validate(&self.specimen)?;
        self.materials.validate()?;
        self.loading.validate()?;
        self.fluid.validate()?;
        self.numerics.validate()?;
        if self.fluid.residual_aperture > 10.0 * self.specimen.radius_min {
            return Err(Error::input(format!(
                "fluid.residual_aperture = {} m is more than 10 x specimen.radius_min = {} m; allowed: an aperture of an intact contact at most 10 particle radii (0.1 m with 1.25e-4 m particles went unstable at step 3)",
                show(self.fluid.residual_aperture),
                show(self.specimen.radius_min)
            )));
        }
        self.validate_fluid_stiffness()?;
        self.output.validate()
    }

    /// Refuses a wet scene whose pore water is too stiff for the estimated time step
    /// ([`FLUID_STIFFNESS_LIMIT`]); a fixed `numerics.dt` is not checked.
    fn validate_fluid_stiffness(&self) -> Result<()> {
        if self.fluid.model == FluidModel::None || self.numerics.dt > 0.0 {
            return Ok(());
        }
        let (kw, tf) = (self.fluid.water_bulk_modulus, self.fluid_depth());
        let contact = self.materials.mortar.young * self.specimen.radius_min;
        let safety = self.numerics.dt_safety * self.numerics.adaptive_dt_gain;
        let ratio = kw * tf / contact;
        let limit = FLUID_STIFFNESS_LIMIT / (safety * safety);
        if !(ratio <= limit) {
            let depth = if self.fluid.depth > 0.0 {
                "fluid.depth"
            } else if self.specimen.thickness > 0.0 {
                "specimen.thickness"
            } else {
                "specimen.thickness (0 = r_min + r_max)"
            };
            return Err(Error::input(format!(
                "fluid.water_bulk_modulus, {depth}: the pore water's stiffness K_w t_f = {} Pa x {} m is {:.3} x the contact stiffness E_c r_min = {} Pa x {} m (materials.mortar.young, specimen.radius_min); allowed: at most {FLUID_STIFFNESS_LIMIT} / (numerics.dt_safety x numerics.adaptive_dt_gain)^2 = {:.3} x, as the time step is estimated from the contacts alone (lower K_w or the thickness, or lower numerics.dt_safety)",
                show(kw),
                show(tf),
                ratio,
                show(self.materials.mortar.young),
                show(self.specimen.radius_min),
                limit
            )));
        }
        Ok(())
    }

    /// Stable text of the scene as it was understood (defaults filled in).
    pub fn to_toml(&self) -> Result<String> {
        toml::to_string_pretty(self).map_err(|e| Error::check(format!("cannot write the scene as TOML: {e}")))
    }
}

/// A value as a user wrote it: plain for ordinary magnitudes, exponent form for extreme ones
/// (`1e300`, not three hundred digits).
pub fn show(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e7).contains(&v.abs()) { format!("{v:e}") } else { format!("{v}") }
}

fn positive(key: &str, v: f64) -> Result<()> {
    if !(v.is_finite() && v > 0.0) {
        return Err(Error::input(format!("{key} = {}; allowed: a finite value > 0", show(v))));
    }
    Ok(())
}

fn range(key: &str, v: f64, lo: f64, hi: f64, what: &str) -> Result<()> {
    if !(v.is_finite() && v >= lo && v <= hi) {
        return Err(Error::input(format!("{key} = {}; allowed: {what}", show(v))));
    }
    Ok(())
}

/// Like [`range`] with the lower bound excluded: v in (lo, hi]; `what` states that whole range,
/// so 0 and a value above hi are refused with the same words.
fn range_above(key: &str, v: f64, lo: f64, hi: f64, what: &str) -> Result<()> {
    if !(v.is_finite() && v > lo && v <= hi) {
        return Err(Error::input(format!("{key} = {}; allowed: {what}", show(v))));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_spec_values() {
        let s = Scene::parse("", "empty").unwrap();
        assert_eq!(s.materials.mortar.young, 11.3e9);
        assert_eq!(s.fluid.model, FluidModel::None);
        assert_eq!(s.aggregate.model, AggregateModel::Breakable);
    }

    #[test]
    fn unknown_key_names_it() {
        let e = Scene::parse("[loading]\nstrain_rat = 3\n", "t").unwrap_err();
        assert!(e.to_string().contains("strain_rat"), "{e}");
        assert_eq!(e.exit_code(), 2);
    }

    #[test]
    fn preset_fills_only_the_keys_not_given() {
        let std = Scene::parse("", "t").unwrap();
        assert_eq!(std.numerics, Numerics::default());
        let fast = Scene::parse("[numerics]\npreset = \"fast\"\ndt_safety = 0.3\n", "t").unwrap();
        let v = Preset::Fast.values();
        assert_eq!(fast.numerics.dt_safety, 0.3, "an explicit key overrides the preset");
        assert_eq!(fast.numerics.flow_interval, v.flow_interval);
        assert_eq!(fast.numerics.remesh_distance, v.remesh_distance);
        assert_eq!(fast.numerics.pressure_tolerance, v.pressure_tolerance);
        let r = Scene::parse("[numerics]\npreset = \"reference\"\n", "t").unwrap();
        assert_eq!(r.numerics.dt_safety, Preset::Reference.values().dt_safety);
        assert_eq!((r.numerics.flow_interval, r.numerics.remesh_check_interval), (1, 1), "the fluid reference setting of docs/accuracy.md");
        let r5 = Scene::parse("[numerics]\npreset = \"reference\"\nremesh_check_interval = 5\n", "t").unwrap();
        assert_eq!(r5.numerics.remesh_check_interval, 5, "an explicit key overrides the preset");
        // a resolved scene written out reads back the same
        assert_eq!(Scene::parse(&fast.to_toml().unwrap(), "t").unwrap().numerics, fast.numerics);
        let e = Scene::parse("[numerics]\npreset = \"quick\"\n", "t").unwrap_err();
        assert!(e.to_string().contains("preset"), "{e}");
        let e = Scene::parse("[numerics]\ndensity_scaling = 0.5\n", "t").unwrap_err();
        assert!(e.to_string().contains("numerics.density_scaling"), "{e}");
        for bad in ["adaptive_dt_gain = 0.5", "adaptive_dt_gain = 5", "adaptive_dt_gain = 1.5\ndt = 1e-9"] {
            let e = Scene::parse(&format!("[numerics]\n{bad}\n"), "t").unwrap_err();
            assert!(e.to_string().contains("numerics.adaptive_dt_gain") && e.exit_code() == 2, "{bad}: {e}");
        }
    }

    #[test]
    fn preset_keys_are_the_keys_apply_preset_fills() {
        // every field a preset sets holds a value no preset has (the solver: not the fast one's)
        let fast = Preset::Fast.values();
        let other = if fast.pressure_solver == PressureSolver::Cg { PressureSolver::Cholesky } else { PressureSolver::Cg };
        let start = Numerics {
            preset: Preset::Fast,
            dt_safety: 0.123,
            flow_interval: 77,
            pressure_solver: other,
            pressure_tolerance: 1.23e-5,
            remesh_distance: 0.0123,
            remesh_check_interval: 77,
            ..Numerics::default()
        };
        let table = |n: &Numerics| toml::Table::try_from(n).unwrap();
        let mut n = start.clone();
        n.apply_preset(&crate::presets::KEYS);
        assert_eq!(n, start, "apply_preset fills a key that presets::KEYS does not name");
        // each key of the list, left out of the explicit ones, fills the field of its name alone
        for k in crate::presets::KEYS {
            let explicit: Vec<&str> = crate::presets::KEYS.iter().copied().filter(|&q| q != k).collect();
            let mut n = start.clone();
            n.apply_preset(&explicit);
            let (a, b) = (table(&start), table(&n));
            let changed: Vec<&String> = a.keys().filter(|q| a[q.as_str()] != b[q.as_str()]).collect();
            assert_eq!(changed, vec![k], "presets::KEYS and apply_preset disagree on {k}");
        }
    }

    #[test]
    fn fluid_mechanism_keys_default_off_and_are_checked() {
        let s = Scene::parse("", "t").unwrap();
        assert!(!s.fluid.lubrication);
        assert_eq!(s.fluid.channel_loss, 0.0);
        assert_eq!(s.fluid.depth, 0.0);
        assert_eq!(s.fluid_depth(), s.thickness(), "depth 0 = the specimen thickness");
        let s = Scene::parse("[fluid]\nlubrication = true\nchannel_loss = 2.2\ndepth = 1.0\n", "t").unwrap();
        assert!(s.fluid.lubrication);
        assert_eq!(s.fluid.channel_loss, 2.2);
        assert_eq!(s.fluid_depth(), 1.0);
        let e = Scene::parse("[fluid]\nchannel_loss = -1\n", "t").unwrap_err();
        assert!(e.to_string().contains("fluid.channel_loss"), "{e}");
        let e = Scene::parse("[fluid]\ndepth = -0.1\n", "t").unwrap_err();
        assert!(e.to_string().contains("fluid.depth"), "{e}");
    }

    #[test]
    fn capillary_keys_default_off_and_are_checked() {
        let s = Scene::parse("", "t").unwrap();
        assert!(!s.fluid.capillary);
        assert_eq!(s.fluid.surface_tension, 0.072);
        let s = Scene::parse("[fluid]\ncapillary = true\nsurface_tension = 0.05\n", "t").unwrap();
        assert!(s.fluid.capillary && s.fluid.surface_tension == 0.05);
        for bad in ["0.0", "-0.072", "2.0"] {
            let e = Scene::parse(&format!("[fluid]\nsurface_tension = {bad}\n"), "t").unwrap_err();
            assert!(e.to_string().contains("fluid.surface_tension"), "{e}");
        }
    }

    #[test]
    fn negative_rate_names_key() {
        let e = Scene::parse("[loading]\nstrain_rate = -1.0\n", "t").unwrap_err();
        assert!(e.to_string().contains("loading.strain_rate"), "{e}");
    }
}
