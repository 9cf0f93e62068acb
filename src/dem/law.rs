//! Micro-parameters of the cohesive-frictional contact law per bond class (docs/model.md section 2).
//!
//! K_n = E_class * 2 r_i r_j / (r_i + r_j), K_s = nu_c K_n, tension limit T_class R^2 and shear
//! cohesion C_class R^2 with R = min(r_i, r_j). The class of a pair (mortar, ITZ, aggregate) is the
//! material of the interface it models: a later contact between an aggregate and a mortar particle
//! uses the ITZ stiffness, as its bond would have.

use crate::scene::Scene;
use crate::state::BondClass;

/// E_c, C and T of one class [Pa].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClassParams {
    pub young: f64,
    pub cohesion: f64,
    pub tensile: f64,
}

/// The contact law's parameters, derived from the scene (not state).
#[derive(Clone, Debug, PartialEq)]
pub struct ContactLaw {
    /// Indexed by `BondClass as usize`.
    pub classes: [ClassParams; 3],
    /// nu_c = K_s / K_n [-].
    pub stiffness_ratio: f64,
    /// tan(mu) [-].
    pub tan_friction: f64,
    /// Density of the particle masses [kg/m^3] (mortar density x `numerics.density_scaling`).
    pub density: f64,
    /// Plate stiffness modulus per phase (mortar, aggregate) [Pa]: K_wall = 2 E r.
    pub plate_young: [f64; 2],
}

impl ContactLaw {
    pub fn from_scene(scene: &Scene) -> ContactLaw {
        let m = &scene.materials.mortar;
        let itz = scene.materials.itz.ratio;
        let a = &scene.aggregate;
        let fe = a.young_factor.unwrap_or(a.strength_factor);
        let fc = a.cohesion_factor.unwrap_or(a.strength_factor);
        let ft = a.tensile_factor.unwrap_or(a.strength_factor);
        let mortar = ClassParams { young: m.young, cohesion: m.cohesion, tensile: m.tensile };
        ContactLaw {
            classes: [
                mortar,
                ClassParams { young: itz * m.young, cohesion: itz * m.cohesion, tensile: itz * m.tensile },
                ClassParams { young: fe * m.young, cohesion: fc * m.cohesion, tensile: ft * m.tensile },
            ],
            stiffness_ratio: m.stiffness_ratio,
            // libm for portability: this value reaches every shear force.
            tan_friction: libm::tan(m.friction_deg.to_radians()),
            density: scene.particle_density(),
            plate_young: [m.young, fe * m.young],
        }
    }

    /// (K_n [N/m], K_s [N/m], tension limit [N], shear cohesion [N]) of a pair.
    #[inline]
    pub fn pair(&self, class: BondClass, ri: f64, rj: f64) -> (f64, f64, f64, f64) {
        let c = &self.classes[class as usize];
        let kn = c.young * 2.0 * ri * rj / (ri + rj);
        let r = ri.min(rj);
        (kn, self.stiffness_ratio * kn, c.tensile * r * r, c.cohesion * r * r)
    }
}

/// Plate contact stiffness K_wall = 2 E r [N/m] of a particle of radius r [m] whose phase has
/// Young's modulus E [Pa] (the pair stiffness of the particle against its mirror image); the
/// plate force is K_wall times the overlap, compression only (`gather`), and the time step
/// counts it (`timestep::stable_step`).
#[inline]
pub fn plate_stiffness(young: f64, r: f64) -> f64 {
    2.0 * young * r
}
