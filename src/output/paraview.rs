//! ParaView output at `output.vtk_every`: `vtk/particles_<step>.vtu` (radius, velocity, phase,
//! aggregate id, damage), `vtk/bonds_<step>.vtu` (every bond as a line: class, state, normal
//! force), for fluid runs `vtk/cells_<step>.vtu` (pore cells at their centroids: gauge pressure,
//! water fraction, volume), and the time collections `particles.pvd`, `bonds.pvd`, `cells.pvd`.

use super::vtk::{self, PointData, PvdEntry};
use crate::error::{Error, Result};
use crate::state::{Kind, State};
use std::path::Path;

/// Writes one frame and rewrites the collections; `entries` accumulates the frames.
pub fn write_frame(dir: &Path, s: &State, normal: &[f64], entries: &mut Vec<(f64, u64)>) -> Result<()> {
    let vdir = dir.join("vtk");
    std::fs::create_dir_all(&vdir).map_err(|e| Error::io(&vdir, e))?;
    let p = &s.particles;
    let n = p.len();
    let step = s.counters.step;
    // per-particle damage: broken / (intact + broken) of its bonds
    let (mut intact, mut broken) = (vec![0u32; n], vec![0u32; n]);
    let c = &s.interactions;
    let mut lines: Vec<[u32; 2]> = Vec::new();
    let (mut class, mut state, mut force) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..c.len() {
        if c.kind[k] == Kind::Bond as u32 {
            intact[c.i[k] as usize] += 1;
            intact[c.j[k] as usize] += 1;
            lines.push([c.i[k], c.j[k]]);
            class.push(c.class[k] as f64);
            state.push(1.0);
            force.push(normal.get(k).copied().unwrap_or(0.0));
        }
    }
    let b = &s.broken_bonds;
    for e in 0..b.len() {
        broken[b.i[e] as usize] += 1;
        broken[b.j[e] as usize] += 1;
        lines.push([b.i[e], b.j[e]]);
        class.push(b.class[e] as f64);
        state.push(0.0);
        force.push(0.0);
    }
    let damage: Vec<f64> = (0..n)
        .map(|q| {
            let t = intact[q] + broken[q];
            if t > 0 { broken[q] as f64 / t as f64 } else { 0.0 }
        })
        .collect();
    let vel: Vec<f64> = (0..n).flat_map(|q| [p.vx[q], p.vy[q], 0.0]).collect();
    let phase: Vec<f64> = p.phase.iter().map(|&v| v as f64).collect();
    let agg: Vec<f64> = p.aggregate.iter().map(|&v| v as f64).collect();
    let pf = format!("particles_{step:09}.vtu");
    let bf = format!("bonds_{step:09}.vtu");
    let io = |path: &Path, e: std::io::Error| Error::io(path, e);
    let path = vdir.join(&pf);
    vtk::write_points_vtu(
        &path,
        &p.x,
        &p.y,
        &[
            PointData { name: "radius", components: 1, values: &p.radius },
            PointData { name: "velocity", components: 3, values: &vel },
            PointData { name: "phase", components: 1, values: &phase },
            PointData { name: "aggregate_id", components: 1, values: &agg },
            PointData { name: "damage", components: 1, values: &damage },
        ],
    )
    .map_err(|e| io(&path, e))?;
    let path = vdir.join(&bf);
    vtk::write_lines_vtu(
        &path,
        &p.x,
        &p.y,
        &lines,
        &[
            PointData { name: "class", components: 1, values: &class },
            PointData { name: "intact", components: 1, values: &state },
            PointData { name: "normal_force", components: 1, values: &force },
        ],
    )
    .map_err(|e| io(&path, e))?;
    let wet = !s.fluid.pressure.is_empty();
    if wet {
        let f = &s.fluid;
        let net = &f.network;
        let gauge: Vec<f64> = f.pressure.iter().map(|p| p - 1e5).collect();
        let eos = crate::fluid::Eos::default();
        let water: Vec<f64> = (0..net.n_cells())
            .map(|c| {
                let v = f.volume[c].max(f.volume_floor[c]);
                eos.fractions(f.water_mass[c], f.air_mass[c], v, f.pressure[c]).0
            })
            .collect();
        let path = vdir.join(format!("cells_{step:09}.vtu"));
        vtk::write_points_vtu(
            &path,
            &net.cell_centroid_x,
            &net.cell_centroid_y,
            &[
                PointData { name: "gauge_pressure_pa", components: 1, values: &gauge },
                PointData { name: "water_fraction", components: 1, values: &water },
                PointData { name: "volume_m3", components: 1, values: &f.volume },
            ],
        )
        .map_err(|e| io(&path, e))?;
    }
    entries.retain(|e| e.1 < step);
    entries.push((s.counters.time, step));
    let collections: &[(&str, &str)] = if wet {
        &[("particles.pvd", "particles"), ("bonds.pvd", "bonds"), ("cells.pvd", "cells")]
    } else {
        &[("particles.pvd", "particles"), ("bonds.pvd", "bonds")]
    };
    for &(name, prefix) in collections {
        let list: Vec<PvdEntry> = entries.iter().map(|&(t, st)| PvdEntry { time: t, file: format!("vtk/{prefix}_{st:09}.vtu"), part: 0 }).collect();
        let path = dir.join(name);
        vtk::write_pvd(&path, &list).map_err(|e| io(&path, e))?;
    }
    Ok(())
}
