use super::super::forces::volume_rates;
use super::super::mesh::{BOUNDARY_LEFT, BOUNDARY_OUTLINE, BOUNDARY_RIGHT, fluid_area};
use super::super::testutil::*;
use super::*;

pub(crate) fn params(p: &TestPacking, model: PoreModel) -> NetworkParams {
    let rmean = p.r.iter().sum::<f64>() / p.r.len() as f64;
    NetworkParams { mesh: MeshParams { alpha: rmean, plates: None, open_sides: 0 }, thickness: 2.0 * rmean, residual_aperture: 1.3e-6, pore_model: model }
}

/// Cell volumes of the network's topology at positions x, y (t * summed algebraic fluid area).
pub(crate) fn volumes_at(net: &Network, x: &[f64], y: &[f64], r: &[f64], plates: [f64; 2]) -> Vec<f64> {
    let mut v = vec![0.0; net.n_cells()];
    for t in 0..net.tri_vertex.len() {
        let c = net.triangle(t, x, y, r, plates);
        let rr = net.tri_vertex[t].map(|q| net.vertex(q, x, y, r, plates).1);
        v[net.tri_cell[t] as usize] += net.thickness * fluid_area(&c, rr);
    }
    v
}

#[test]
fn square_lattice_cells_and_channels() {
    let (nx, ny) = (6, 5);
    let p = square_lattice(nx, ny, 0.2e-3);
    let net = build_network(&p.packing(), &params(&p, PoreModel::Merged)).unwrap();
    // every square pore is one cell; the outline contacts lead nowhere (no open side)
    let interior = (nx - 1) * (ny - 1);
    assert_eq!(net.n_cells(), interior, "cells");
    let inner_contacts = p.pairs.len() - 2 * (nx - 1) - 2 * (ny - 1);
    assert_eq!(net.n_channels(), inner_contacts);
    assert!(net.channel_kind.iter().all(|&k| k == CHANNEL_S2S));
    let r = 0.2e-3;
    let pore = (4.0 - geom::PI) * r * r * net.thickness;
    for c in 0..net.n_cells() {
        assert!((net.cell_volume[c] - pore).abs() < 1e-12 * pore, "pore volume {} vs {}", net.cell_volume[c], pore);
    }
    // the same with the left and right sides open: two reservoirs, joined to the outline cells
    let mut np = params(&p, PoreModel::Merged);
    np.mesh.open_sides = BOUNDARY_LEFT | BOUNDARY_RIGHT;
    let open = build_network(&p.packing(), &np).unwrap();
    let res: Vec<usize> = (0..open.n_cells()).filter(|&c| open.is_reservoir(c)).collect();
    assert_eq!(res.len(), 2);
    assert_eq!(open.cell_boundary[res[0]] & BOUNDARY_OUTLINE, BOUNDARY_LEFT);
    assert_eq!(open.n_channels(), inner_contacts + 2 * (ny - 1));
    // the triangle model splits every square in two along a free diagonal
    let tri = build_network(&p.packing(), &params(&p, PoreModel::Triangle)).unwrap();
    assert_eq!(tri.n_cells(), 2 * interior);
    assert_eq!(tri.channel_kind.iter().filter(|&&k| k == CHANNEL_T2T).count(), interior);
    assert!((tri.total_volume() - net.total_volume()).abs() < 1e-12 * net.total_volume());
}

#[test]
fn volume_rates_are_the_derivative_of_the_cell_volumes() {
    let p = hex_packing(3e-3, 3e-3, 0.4e-3, 0.125e-3, 0.25e-3, 0.03e-3, 1.05, &[(1.5e-3, 1.5e-3, 0.5e-3)], 5);
    let n = p.x.len();
    let mut rng = Rng(9);
    let vx: Vec<f64> = (0..n).map(|_| 2.0 * rng.f64() - 1.0).collect();
    let vy: Vec<f64> = (0..n).map(|_| 2.0 * rng.f64() - 1.0).collect();
    for model in [PoreModel::Merged, PoreModel::Triangle] {
        let net = build_network(&p.packing(), &params(&p, model)).unwrap();
        let rates = volume_rates(&net, &vx, &vy, [0.0, 0.0]);
        let h = 1e-9; // s: displacements of 1 nm against radii of 0.1 mm
        let step = |s: f64| -> Vec<f64> {
            let x: Vec<f64> = (0..n).map(|i| p.x[i] + s * h * vx[i]).collect();
            let y: Vec<f64> = (0..n).map(|i| p.y[i] + s * h * vy[i]).collect();
            volumes_at(&net, &x, &y, &p.r, [0.0, 0.0])
        };
        let (vp, vm) = (step(1.0), step(-1.0));
        let scale = rates.iter().fold(0.0f64, |m, r| m.max(r.abs()));
        for c in 0..net.n_cells() {
            let fd = (vp[c] - vm[c]) / (2.0 * h);
            assert!((fd - rates[c]).abs() < 1e-6 * scale, "{model:?} cell {c}: rate {} vs finite difference {fd}", rates[c]);
        }
    }
}

#[test]
fn network_is_bit_identical_across_threads() {
    let p = hex_packing(5e-3, 5e-3, 0.4e-3, 0.125e-3, 0.25e-3, 0.03e-3, 1.05, &[], 3);
    for model in [PoreModel::Merged, PoreModel::Triangle] {
        let np = params(&p, model);
        let run = |th: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(th).build().unwrap();
            pool.install(|| build_network(&p.packing(), &np).unwrap())
        };
        let a = run(1);
        let b = run(3);
        let ba = rkyv::to_bytes::<rkyv::rancor::Error>(&a).unwrap();
        let bb = rkyv::to_bytes::<rkyv::rancor::Error>(&b).unwrap();
        assert_eq!(ba.as_slice(), bb.as_slice());
        let back: Network = rkyv::from_bytes::<Network, rkyv::rancor::Error>(&ba).unwrap();
        assert_eq!(back, a);
        assert!(a.validate(p.x.len()).is_ok());
    }
}

#[test]
fn shapes_are_the_values_of_one_triangle_at_a_time() {
    // more triangles than one chunk of `chunks::FLUID`, and a block that ends short; once
    // between plates (plate vertices: their items hold plate edges)
    let p = hex_packing(20e-3, 20e-3, 0.4e-3, 0.125e-3, 0.25e-3, 0.03e-3, 1.05, &[], 11);
    let (lo, hi) = (0..p.x.len()).fold((f64::MAX, f64::MIN), |(lo, hi), i| (lo.min(p.y[i] - p.r[i]), hi.max(p.y[i] + p.r[i])));
    for plates in [None, Some([lo, hi])] {
        let mut np = params(&p, PoreModel::Merged);
        np.mesh.plates = plates;
        if plates.is_some() {
            // the projections on a plate sit a particle spacing apart: with the default alpha
            // the exterior flood takes every triangle along the plates of this loose packing
            np.mesh.alpha *= 4.0;
        }
        let net = build_network(&p.packing(), &np).unwrap();
        let nt = net.tri_vertex.len();
        assert!(nt > crate::chunks::FLUID && !nt.is_multiple_of(TRI_BLOCK), "{nt} triangles");
        // moved particles, one of them onto a neighbour: an edge of zero length
        let mut rng = Rng(4);
        let mut x: Vec<f64> = p.x.iter().map(|&v| v + 1e-6 * (2.0 * rng.f64() - 1.0)).collect();
        let mut y: Vec<f64> = p.y.iter().map(|&v| v + 1e-6 * (2.0 * rng.f64() - 1.0)).collect();
        let n = net.n_particles;
        let t_mid = (nt / 2..nt).find(|&t| net.tri_vertex[t].iter().all(|&v| v < n)).unwrap();
        let [a, b, _] = net.tri_vertex[t_mid];
        (x[b as usize], y[b as usize]) = (x[a as usize], y[a as usize]);
        let ys = plates.unwrap_or([0.0, 0.0]);
        let th = net.thickness;
        let one_by_one = |t: usize| {
            let v = net.tri_vertex[t];
            let c: [([f64; 2], f64); 3] = std::array::from_fn(|k| net.vertex(v[k], &x, &y, &p.r, ys));
            let (mut u, mut d) = ([[0.0; 2]; 3], [0.0; 3]);
            for k in 0..3 {
                let (ex, ey) = (c[(k + 1) % 3].0[0] - c[k].0[0], c[(k + 1) % 3].0[1] - c[k].0[1]);
                d[k] = (ex * ex + ey * ey).sqrt();
                if d[k] > 0.0 {
                    u[k] = [ex / d[k], ey / d[k]];
                }
            }
            let member: [[f64; 2]; 3] = std::array::from_fn(|k| {
                if v[k] < n {
                    let (uk, up, r) = (u[k], u[(k + 2) % 3], c[k].1);
                    [th * r * (uk[1] + up[1]), -th * r * (uk[0] + up[0])]
                } else {
                    [th * d[k] * u[k][1], -th * d[k] * u[k][0]]
                }
            });
            (u, d, c.map(|q| q.1), member, geom::tri_area_signed(&c.map(|q| q.0)))
        };
        for threads in [1, 3] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let mut s = Shapes::default();
            let collapsed = pool.install(|| s.compute(&net, &x, &y, &p.r, ys, th));
            let (mut degenerate, mut plate_items, mut flat) = (0, 0, 0);
            for t in 0..nt {
                let (_, d, _, member, area) = one_by_one(t);
                let bits = |v: &[f64]| v.iter().map(|q| q.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(s.member[t].as_flattened()), bits(member.as_flattened()), "triangle {t}");
                flat += usize::from(!(area > COLLAPSE * net.tri_area0[t].abs()));
                degenerate += d.iter().filter(|&&q| q == 0.0).count();
                plate_items += net.tri_vertex[t].iter().filter(|&&v| v >= n).count();
            }
            assert!(degenerate > 0, "the test moved no edge to zero length");
            assert_eq!(collapsed, flat);
            assert!(collapsed > 0, "the triangles of the zero-length edge have collapsed");
            assert_eq!(plate_items > 0, plates.is_some(), "plate vertices only between plates");
            assert_eq!(s.sweep.len(), net.sweep_item.len());
            for (q, &it) in net.sweep_item.iter().enumerate() {
                let (t, k) = ((it / 3) as usize, (it % 3) as usize);
                let (u, d, r, _, _) = one_by_one(t);
                let len = th * (d[k] - r[k] - r[(k + 1) % 3]);
                let wb = if d[k] > 0.0 { (r[k] + d[k] - r[(k + 1) % 3]) / (2.0 * d[k]) } else { 0.5 };
                let ([sx, sy], w) = s.sweep[q];
                assert_eq!([sx.to_bits(), sy.to_bits(), w.to_bits()], [(len * u[k][1]).to_bits(), (-len * u[k][0]).to_bits(), wb.to_bits()], "sweep {q}");
            }
        }
    }
}
