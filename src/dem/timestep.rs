//! Stable time step: dt = safety * min_i sqrt(m_i / K_i), K_i the sum of the normal stiffnesses
//! of the particle's bonds and touching contacts (YADE's global-stiffness estimate, docs/model.md section 2).
//! Clump members use their own mass: conservative.
//!
//! Adaptive density scaling (`numerics.adaptive_dt_gain` = g, [`scale_slow_particles`]) raises
//! the mass of every particle whose bound lies below g times the smallest to m_i = K_i T^2,
//! T = g min_j sqrt(m_j / K_j), so the bound becomes T for the particles that limited it and
//! stays as it was for the rest.

use super::law::{ContactLaw, plate_stiffness};
use crate::state::{Interactions, Kind, Particles, Phase, State};

/// Per particle: the sum of the normal stiffnesses of its stiff interactions (bonds and
/// contacts, not candidates) plus `extra(i)` (plates) [N/m].
pub fn stiffness_sums(p: &Particles, c: &Interactions, extra: impl Fn(usize) -> f64) -> Vec<f64> {
    let mut k: Vec<f64> = (0..p.len()).map(&extra).collect();
    for e in 0..c.len() {
        if c.kind[e] != Kind::Candidate as u32 {
            k[c.i[e] as usize] += c.kn[e];
            k[c.j[e] as usize] += c.kn[e];
        }
    }
    k
}

/// sqrt(m_i / k_i) minimised over particles with k_i > 0 [s]; `None` when none has.
fn smallest_bound(mass: &[f64], k: &[f64]) -> Option<f64> {
    let mut best: Option<f64> = None;
    for (&m, &k) in mass.iter().zip(k) {
        if k > 0.0 {
            let t = (m / k).sqrt();
            best = Some(best.map_or(t, |b: f64| b.min(t)));
        }
    }
    best
}

/// sqrt(m_i / K_i) minimised over particles with at least one stiff interaction [s];
/// `None` when nothing touches.
/// `extra(i)` adds stiffness not in the list (plates) [N/m].
pub fn critical_step(p: &Particles, c: &Interactions, extra: impl Fn(usize) -> f64) -> Option<f64> {
    smallest_bound(&p.mass, &stiffness_sums(p, c, extra))
}

/// Per particle: the stiffness [`stable_step`] counts, its interactions' and, for a particle
/// on a plate, the plate's [N/m].
fn particle_stiffness(state: &State, law: &ContactLaw) -> Vec<f64> {
    let p = &state.particles;
    let pl = &state.plates;
    let tol = 1e-9 * pl.height0().abs().max(1e-3);
    let extra = |q: usize| {
        let (y, r) = (p.y[q], p.radius[q]);
        let on = pl.active != 0 && (y + r >= pl.top_y - tol || y - r <= pl.bottom_y + tol);
        if on { plate_stiffness(law.plate_young[Phase::of_code(p.phase[q]).index()], r) } else { 0.0 }
    };
    stiffness_sums(p, &state.interactions, extra)
}

/// sqrt(m/K) minimised over particles, with plate stiffness for particles on a plate [s].
/// The time step of a run is `numerics.dt_safety` times this (`specimen::initial_state` sets it once;
/// the pore fluid adds no bound: its exchange is implicit).
pub fn stable_step(state: &State, law: &ContactLaw) -> f64 {
    let p = &state.particles;
    smallest_bound(&p.mass, &particle_stiffness(state, law)).unwrap_or_else(|| {
        // nothing touches: a particle against one neighbour of its own size
        (0..p.len()).map(|q| (p.mass[q] / (law.classes[0].young * p.radius[q])).sqrt()).fold(f64::MAX, f64::min)
    })
}

/// Adaptive density scaling with time-step gain `gain` (>= 1): with T = gain times the smallest
/// bound sqrt(m_j / K_j) ([`stable_step`]'s stiffness), every particle with sqrt(m_i / K_i) < T
/// gets mass and moment of inertia multiplied by K_i T^2 / m_i; the others keep theirs bit for
/// bit. The caller rebuilds rigid clumps from the new member masses; what was added is read back
/// from the masses (`specimen::added_mass`). Nothing happens when no particle touches anything.
pub fn scale_slow_particles(state: &mut State, law: &ContactLaw, gain: f64) {
    let k = particle_stiffness(state, law);
    let p = &mut state.particles;
    let Some(tmin) = smallest_bound(&p.mass, &k) else { return };
    let t = gain * tmin;
    for q in 0..p.len() {
        let need = k[q] * t * t;
        if k[q] > 0.0 && need > p.mass[q] {
            let f = need / p.mass[q];
            p.mass[q] *= f;
            p.inertia[q] *= f;
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::scene::{AggregateModel, Scene};
    use crate::specimen;

    fn scene(scaling: f64, gain: f64, model: AggregateModel) -> Scene {
        let mut scene = Scene::parse(&crate::builders::small_scene_text(3, 100.0), "t").unwrap();
        scene.aggregate.model = model;
        scene.numerics.density_scaling = scaling;
        scene.numerics.adaptive_dt_gain = gain;
        scene
    }

    fn state_of(scene: &Scene) -> crate::state::State {
        let sp = specimen::build(scene).unwrap();
        specimen::initial_state(scene, &sp).unwrap()
    }

    fn state(scaling: f64, model: AggregateModel) -> crate::state::State {
        state_of(&scene(scaling, 1.0, model))
    }

    /// Adaptive density scaling with gain g: dt grows by g (to round-off); the particles whose
    /// own bound sqrt(m / K) was at least T = g min sqrt(m / K) keep their masses bit for bit,
    /// the others reach T with mass and inertia raised by one factor; rigid clumps carry their
    /// members' new masses; the summary's added mass is what was added. Gain 1 is the
    /// unscaled state bit for bit.
    #[test]
    fn adaptive_scaling_raises_only_the_particles_below_the_target_step() {
        for model in [AggregateModel::Rigid, AggregateModel::Breakable] {
            let (one, sc) = (state(1.0, model), scene(1.0, 1.5, model));
            let g = state_of(&sc);
            assert_eq!(state_of(&scene(1.0, 1.0, model)).hash(), one.hash());
            let r = g.counters.dt / one.counters.dt;
            assert!((r - 1.5).abs() < 1e-12, "dt ratio {r}");
            let law = super::ContactLaw::from_scene(&sc);
            let k = super::particle_stiffness(&one, &law);
            assert_eq!(k, super::particle_stiffness(&g, &law), "the scaling changes masses only");
            let t = 1.5 * super::smallest_bound(&one.particles.mass, &k).unwrap();
            let (p0, p1) = (&one.particles, &g.particles);
            let (mut scaled, mut added) = (0, 0.0);
            for q in 0..p0.len() {
                if p1.mass[q] == p0.mass[q] {
                    assert_eq!(p1.inertia[q], p0.inertia[q]);
                    assert!(k[q] == 0.0 || (p0.mass[q] / k[q]).sqrt() >= t, "particle {q} below the target step, not scaled");
                } else {
                    let f = p1.mass[q] / p0.mass[q];
                    assert!(f > 1.0 && (p1.inertia[q] / p0.inertia[q] / f - 1.0).abs() < 1e-14, "particle {q}");
                    assert!(((p1.mass[q] / k[q]).sqrt() / t - 1.0).abs() < 1e-14, "particle {q} does not reach the target step");
                    scaled += 1;
                    added += p1.mass[q] - p0.mass[q];
                }
            }
            assert!(scaled > 0 && scaled < p0.len() / 2, "{scaled} of {}", p0.len());
            let (frac, n) = specimen::added_mass(&sc, p1);
            assert_eq!(n, scaled as u64);
            assert!((frac / (added / p0.mass.iter().sum::<f64>()) - 1.0).abs() < 1e-12, "{frac}");
            for c in 0..g.clumps.len() {
                let members = &g.clumps.members[g.clumps.member_start[c] as usize..g.clumps.member_start[c + 1] as usize];
                let m: f64 = members.iter().map(|&q| p1.mass[q as usize]).sum();
                assert_eq!(g.clumps.mass[c], m, "clump {c}");
            }
            assert_eq!(model == AggregateModel::Rigid, !g.clumps.is_empty());
        }
    }

    /// Density scaling s multiplies every mass and inertia by s, so dt = safety sqrt(m / K)
    /// grows by sqrt(s): exactly 2 for s = 4 (scaling by a power of 4 is exact in binary), to
    /// round-off for s = 100; the P-wave speed of the after-peak rule falls by the same factor.
    #[test]
    fn density_scaling_multiplies_dt_by_sqrt_of_the_factor() {
        let one = state(1.0, AggregateModel::Rigid);
        let four = state(4.0, AggregateModel::Rigid);
        assert_eq!(four.counters.dt, 2.0 * one.counters.dt);
        for (a, b) in one.particles.mass.iter().zip(&four.particles.mass) {
            assert_eq!(*b, 4.0 * a);
        }
        for (a, b) in one.particles.inertia.iter().zip(&four.particles.inertia) {
            assert_eq!(*b, 4.0 * a);
        }
        assert!(!one.clumps.is_empty());
        for k in 0..one.clumps.len() {
            assert_eq!(four.clumps.mass[k], 4.0 * one.clumps.mass[k]);
            assert_eq!(four.clumps.inertia[k], 4.0 * one.clumps.inertia[k]);
        }
        let hundred = state(100.0, AggregateModel::Breakable);
        let one_b = state(1.0, AggregateModel::Breakable);
        let r = hundred.counters.dt / one_b.counters.dt;
        assert!((r - 10.0).abs() <= 8.0 * f64::EPSILON * 10.0, "dt ratio {r}");
        let mut s = Scene::default();
        let c1 = crate::pipeline::wave_speed(&s);
        s.numerics.density_scaling = 16.0;
        assert_eq!(crate::pipeline::wave_speed(&s), 0.25 * c1);
    }
}
