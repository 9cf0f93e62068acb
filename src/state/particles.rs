//! Particle storage (SoA). Spheres whose centres stay in the plane z = 0.

/// Marks a particle that belongs to no rigid clump.
pub const NO_CLUMP: u32 = u32::MAX;

/// Material phase of a particle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum Phase {
    Mortar = 0,
    Aggregate = 1,
}

impl Phase {
    pub fn from_u32(v: u32) -> Phase {
        if v == 1 { Phase::Aggregate } else { Phase::Mortar }
    }
    /// Decodes a stored `Particles::phase` code by its lowest bit (1 = aggregate), as the plate
    /// force has always read it. Stored codes are 0 and 1 only, for which it equals
    /// [`Phase::from_u32`].
    #[inline(always)]
    pub fn of_code(code: u32) -> Phase {
        if code & 1 == 1 { Phase::Aggregate } else { Phase::Mortar }
    }
    /// Position in per-phase arrays (`ContactLaw::plate_young`): mortar 0, aggregate 1.
    #[inline(always)]
    pub const fn index(self) -> usize {
        self as usize
    }
}

/// Bits of `Particles::fixity`: the velocity component is prescribed (kept as stored).
pub mod fix {
    pub const X: u32 = 1;
    pub const Y: u32 = 2;
    pub const ROT: u32 = 4;
    pub const ALL: u32 = 7;
}

/// All particles. Index = particle id; the order is fixed at creation.
#[derive(rkyv::Archive, rkyv::Serialize, rkyv::Deserialize, Clone, Debug, Default, PartialEq)]
pub struct Particles {
    // hot: read or written every step
    /// Centre x [m].
    pub x: Vec<f64>,
    /// Centre y [m].
    pub y: Vec<f64>,
    /// Rotation [rad].
    pub theta: Vec<f64>,
    /// Velocity x at the last half step t - dt/2 [m/s] (leapfrog).
    pub vx: Vec<f64>,
    /// Velocity y at the last half step [m/s].
    pub vy: Vec<f64>,
    /// Angular velocity at the last half step [rad/s].
    pub omega: Vec<f64>,
    /// Radius [m].
    pub radius: Vec<f64>,
    /// Mass 4/3 pi r^3 rho [kg].
    pub mass: Vec<f64>,
    /// Moment of inertia 2/5 m r^2 [kg m^2].
    pub inertia: Vec<f64>,
    /// Prescribed velocity components (bits of [`fix`]); 0 = free.
    pub fixity: Vec<u32>,
    /// Rigid clump index, or [`NO_CLUMP`].
    pub clump: Vec<u32>,
    /// Position at the last contact-list rebuild [m] (Verlet criterion).
    pub x_ref: Vec<f64>,
    pub y_ref: Vec<f64>,
    // cold: labels and reference data
    /// `Phase as u32`.
    pub phase: Vec<u32>,
    /// Aggregate id (1-based); 0 = mortar.
    pub aggregate: Vec<u32>,
    /// Initial position [m] (displacement pictures).
    pub x0: Vec<f64>,
    pub y0: Vec<f64>,
}

impl Particles {
    pub fn len(&self) -> usize {
        self.x.len()
    }
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Appends a particle at rest; mass and inertia from radius and density (3D sphere).
    pub fn push(&mut self, x: f64, y: f64, r: f64, density: f64, phase: Phase, aggregate: u32) {
        let m = sphere_mass(r, density);
        self.x.push(x);
        self.y.push(y);
        self.theta.push(0.0);
        self.vx.push(0.0);
        self.vy.push(0.0);
        self.omega.push(0.0);
        self.radius.push(r);
        self.mass.push(m);
        self.inertia.push(0.4 * m * r * r);
        self.fixity.push(0);
        self.clump.push(NO_CLUMP);
        self.x_ref.push(x);
        self.y_ref.push(y);
        self.phase.push(phase as u32);
        self.aggregate.push(aggregate);
        self.x0.push(x);
        self.y0.push(y);
    }
}

/// Mass of a sphere of radius `r` [m] and density `density` [kg/m^3] [kg]: every particle's mass
/// before adaptive density scaling.
pub fn sphere_mass(r: f64, density: f64) -> f64 {
    4.0 / 3.0 * std::f64::consts::PI * r * r * r * density
}
