//! Macropores: circles placed by random sequential addition until the target porosity.

use super::*;

/// A circular macropore: centre `(x, y)` and radius `r`, in m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Macropore {
    pub x: f64,
    pub y: f64,
    pub r: f64,
}

/// Non-overlapping circles, diameter uniform in [d_min, d_max], fully inside the box, added until
/// total area / box area >= porosity (within one pore's area). porosity 0 -> empty.
/// Pores may touch but never overlap. Err if the inputs are invalid (`porosity` outside [0, 1),
/// `d_max` larger than the box) or if the target cannot be reached by random sequential addition.
pub fn place_macropores(width: f64, height: f64, porosity: f64, d_min: f64, d_max: f64, rng: &mut Pcg64) -> Result<Vec<Macropore>, String> {
    const WHAT: &str = "macropores";
    check_box(WHAT, width, height)?;
    if !(porosity.is_finite() && (0.0..1.0).contains(&porosity)) {
        return Err(format!("{WHAT}: macroporosity must be in [0, 1), got {porosity}"));
    }
    if porosity == 0.0 {
        return Ok(Vec::new());
    }
    check_sizes(WHAT, "macropore_diameter", width, height, d_min, d_max)?;
    let target = porosity * width * height;
    let mut grid = BoxGrid::new(width, height, d_max);
    let mut pores: Vec<Macropore> = Vec::new();
    let mut area = 0.0;
    let mut failed = 0usize;
    while area < target {
        let r = 0.5 * uniform(rng, d_min, d_max);
        let mut placed = false;
        for _ in 0..MAX_TRIES {
            let x = uniform(rng, r, width - r);
            let y = uniform(rng, r, height - r);
            let hit = grid.any_near(x, y, r, |j| {
                let p = &pores[j];
                let s = p.r + r;
                (p.x - x) * (p.x - x) + (p.y - y) * (p.y - y) < s * s
            });
            if !hit {
                grid.insert(pores.len(), x, y, r);
                pores.push(Macropore { x, y, r });
                area += PI * r * r;
                placed = true;
                break;
            }
        }
        if !placed {
            failed += 1;
            if failed > MAX_FAILED_PORES {
                return Err(format!(
                    "{WHAT}: reached porosity {:.4} of target {porosity:.4} with {} pores; {failed} pores of \
                     diameter {:.2}-{:.2} mm found no free place in {MAX_TRIES} random positions each; \
                     lower macroporosity or the pore diameters",
                    area / (width * height),
                    pores.len(),
                    d_min * 1e3,
                    d_max * 1e3
                ));
            }
        }
    }
    Ok(pores)
}
