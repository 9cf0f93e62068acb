//! Tests of the macropores, aggregate shapes and placement.

use super::placement::*;
use super::shapes::*;
use super::*;
use rand::SeedableRng;
use std::time::Instant;

fn rng(seed: u64) -> Pcg64 {
    Pcg64::seed_from_u64(seed)
}

fn pore_fraction(p: &[Macropore], w: f64, h: f64) -> f64 {
    p.iter().map(|p| PI * p.r * p.r).sum::<f64>() / (w * h)
}

fn agg_fraction(a: &[Aggregate], w: f64, h: f64) -> f64 {
    a.iter().map(|a| a.area()).sum::<f64>() / (w * h)
}

/// Checks containment in the box and the absence of overlaps by dense boundary sampling;
/// aggregates must also keep most of the gap (radial clearance >= 0.9 gap).
fn check_layout(pores: &[Macropore], aggs: &[Aggregate], w: f64, h: f64) {
    for (i, p) in pores.iter().enumerate() {
        assert!(p.x - p.r >= 0.0 && p.x + p.r <= w && p.y - p.r >= 0.0 && p.y + p.r <= h, "pore {i} outside");
        for q in &pores[i + 1..] {
            let d = ((p.x - q.x).powi(2) + (p.y - q.y).powi(2)).sqrt();
            assert!(d >= p.r + q.r, "pores overlap");
        }
    }
    let outlines: Vec<Vec<(f64, f64)>> = aggs.iter().map(|a| a.outline(720)).collect();
    for (i, a) in aggs.iter().enumerate() {
        for &(x, y) in &outlines[i] {
            assert!(x >= 0.0 && x <= w && y >= 0.0 && y <= h, "aggregate {i} outside the box");
        }
        let rb = a.bounding_radius();
        for (j, b) in aggs.iter().enumerate().skip(i + 1) {
            let g = GAP_FRACTION * a.diameter().min(b.diameter());
            let c = ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt();
            if c >= rb + b.bounding_radius() + g {
                continue;
            }
            for (t, pts) in [(b, &outlines[i]), (a, &outlines[j])] {
                for &(x, y) in pts {
                    let rho = ((x - t.x).powi(2) + (y - t.y).powi(2)).sqrt();
                    let rt = t.radius_at(libm::atan2(y - t.y, x - t.x));
                    assert!(rho >= rt + 0.9 * g, "aggregates {i} and {j} too close: {} vs {}", rho - rt, g);
                    assert!(!t.contains(x, y));
                }
            }
        }
        for (k, p) in pores.iter().enumerate() {
            let c = ((a.x - p.x).powi(2) + (a.y - p.y).powi(2)).sqrt();
            if c >= rb + p.r + 0.1e-3 {
                continue;
            }
            for &(x, y) in &outlines[i] {
                assert!(((x - p.x).powi(2) + (y - p.y).powi(2)).sqrt() >= p.r, "aggregate {i} enters pore {k}");
            }
            for m in 0..500 {
                let t = TAU * m as f64 / 500.0;
                assert!(!a.contains(p.x + p.r * libm::cos(t), p.y + p.r * libm::sin(t)), "pore {k} enters aggregate {i}");
            }
            assert!(!a.contains(p.x, p.y));
        }
    }
}

#[test]
fn reference_specimen() {
    let (w, h) = (0.05, 0.05);
    let mut r = rng(42);
    let t = Instant::now();
    let pores = place_macropores(w, h, 0.05, 1e-3, 3e-3, &mut r).unwrap();
    let tp = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let aggs = place_aggregates(w, h, 0.40, 1e-3, 8e-3, Grading::Fuller, &pores, &mut r).unwrap();
    let ta = t.elapsed().as_secs_f64();
    let (phi_p, phi_a) = (pore_fraction(&pores, w, h), agg_fraction(&aggs, w, h));
    println!(
        "reference: {} pores, porosity {phi_p:.4} ({:.1} ms); {} aggregates, area fraction {phi_a:.4} ({:.1} ms)",
        pores.len(),
        tp * 1e3,
        aggs.len(),
        ta * 1e3
    );
    assert!((phi_p - 0.05).abs() < 0.01 && phi_p >= 0.05);
    assert!((phi_a - 0.40).abs() < 0.01 && phi_a >= 0.40);
    // within one pore / one small aggregate of the target
    assert!(phi_p - 0.05 <= PI * 1.5e-3 * 1.5e-3 / (w * h));
    assert!(phi_a - 0.40 <= 1.2 * PI * 0.6e-3 * 0.6e-3 / (w * h));
    // largest first
    assert!(aggs.windows(2).filter(|p| p[1].diameter() > p[0].diameter() * 1.2).count() == 0);
    check_layout(&pores, &aggs, w, h);
    // Fuller: share of aggregate area below 4 mm = (sqrt(4/8) - sqrt(1/8)) / (1 - sqrt(1/8)) = 0.547
    let below: f64 = aggs.iter().filter(|a| a.diameter() <= 4e-3).map(|a| a.area()).sum();
    let share = below / (phi_a * w * h);
    println!("area share below 4 mm: {share:.3} (Fuller 0.547)");
    assert!((share - 0.547).abs() < 0.06, "grading share {share}");
}

#[test]
fn small_box_aggregates() {
    let (w, h) = (0.01, 0.01);
    for seed in [1, 2, 3] {
        let t = Instant::now();
        let aggs = place_aggregates(w, h, 0.35, 1e-3, 3e-3, Grading::Fuller, &[], &mut rng(seed)).unwrap();
        let phi = agg_fraction(&aggs, w, h);
        println!("10 mm box, seed {seed}: {} aggregates, area fraction {phi:.4}, {:.1} ms", aggs.len(), t.elapsed().as_secs_f64() * 1e3);
        assert!((phi - 0.35).abs() < 0.01 && phi >= 0.35);
        check_layout(&[], &aggs, w, h);
    }
    let aggs = place_aggregates(w, h, 0.30, 1e-3, 3e-3, Grading::Uniform, &[], &mut rng(4)).unwrap();
    assert!((agg_fraction(&aggs, w, h) - 0.30).abs() < 0.01);
}

#[test]
fn small_box_with_pores() {
    let (w, h) = (0.01, 0.01);
    let mut r = rng(8);
    let pores = place_macropores(w, h, 0.05, 1e-3, 2e-3, &mut r).unwrap();
    let aggs = place_aggregates(w, h, 0.35, 1e-3, 3e-3, Grading::Fuller, &pores, &mut r).unwrap();
    assert!((pore_fraction(&pores, w, h) - 0.05).abs() < 0.01);
    assert!((agg_fraction(&aggs, w, h) - 0.35).abs() < 0.01);
    check_layout(&pores, &aggs, w, h);
}

#[test]
fn shape_functions() {
    let mut r = rng(5);
    for _ in 0..20 {
        let mut a = Aggregate::random(2e-3, &mut r);
        a.x = 0.3e-3;
        a.y = -0.2e-3;
        assert!((a.diameter() / 2e-3 - 1.0).abs() < 1e-12);
        // bounding radius is the max of R, R > 0.5 r0
        let rb = a.bounding_radius();
        let samples: Vec<f64> = (0..20_000).map(|i| a.radius_at(TAU * i as f64 / 20_000.0)).collect();
        let smax = samples.iter().copied().fold(0.0, f64::max);
        let smin = samples.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(rb >= smax && rb - smax < 1e-6 * a.r0, "{rb} vs {smax}");
        assert!(smin > 0.5 * a.r0);
        // area = 0.5 * integral R^2 (trapezoid on a periodic function is spectrally exact)
        let quad = 0.5 * samples.iter().map(|r| r * r).sum::<f64>() * TAU / 20_000.0;
        assert!((quad / a.area() - 1.0).abs() < 1e-12);
        // contains() by point counting on a lattice over the bounding square
        let n = 400;
        let step = 2.0 * rb / n as f64;
        let mut inside = 0usize;
        for j in 0..n {
            for i in 0..n {
                let x = a.x - rb + (i as f64 + 0.5) * step;
                let y = a.y - rb + (j as f64 + 0.5) * step;
                inside += a.contains(x, y) as usize;
            }
        }
        let counted = inside as f64 * step * step;
        assert!((counted / a.area() - 1.0).abs() < 0.005, "point count {counted} vs {}", a.area());
        // outline points lie on the boundary
        for (x, y) in a.outline(64) {
            let rho = ((x - a.x).powi(2) + (y - a.y).powi(2)).sqrt();
            assert!((rho - a.radius_at(libm::atan2(y - a.y, x - a.x))).abs() < 1e-12 * a.r0);
        }
    }
}

#[test]
fn deterministic_by_seed() {
    let run = |seed| {
        let mut r = rng(seed);
        let p = place_macropores(0.02, 0.02, 0.05, 1e-3, 2e-3, &mut r).unwrap();
        let a = place_aggregates(0.02, 0.02, 0.35, 1e-3, 4e-3, Grading::Fuller, &p, &mut r).unwrap();
        let mut bits: Vec<u64> = p.iter().flat_map(|p| [p.x, p.y, p.r]).map(f64::to_bits).collect();
        for a in &a {
            bits.extend([a.x, a.y, a.r0].iter().chain(&a.amp).chain(&a.phase).map(|v| v.to_bits()));
        }
        bits
    };
    assert_eq!(run(7), run(7));
    assert_ne!(run(7), run(8));
}

#[test]
fn zero_targets_give_nothing() {
    assert!(place_macropores(0.05, 0.05, 0.0, 1e-3, 3e-3, &mut rng(1)).unwrap().is_empty());
    assert!(place_aggregates(0.05, 0.05, 0.0, 1e-3, 8e-3, Grading::Fuller, &[], &mut rng(1)).unwrap().is_empty());
}

#[test]
fn clear_errors() {
    let e = place_aggregates(0.01, 0.01, 0.3, 1e-3, 12e-3, Grading::Fuller, &[], &mut rng(1)).unwrap_err();
    assert!(e.contains("diameter_max") && e.contains("exceeds the box"), "{e}");
    let e = place_macropores(0.01, 0.005, 0.05, 1e-3, 6e-3, &mut rng(1)).unwrap_err();
    assert!(e.contains("macropore_diameter_max") && e.contains("exceeds the box"), "{e}");
    let e = place_aggregates(0.01, 0.01, 0.3, 2e-3, 1e-3, Grading::Fuller, &[], &mut rng(1)).unwrap_err();
    assert!(e.contains("diameter_min"), "{e}");
    assert!(place_macropores(0.01, 0.01, 1.5, 1e-3, 2e-3, &mut rng(1)).is_err());
    // unreachable target: names what could not be placed
    let e = place_aggregates(0.01, 0.01, 0.85, 2e-3, 3e-3, Grading::Uniform, &[], &mut rng(1)).unwrap_err();
    assert!(e.contains("found no free place") && e.contains("reached area fraction"), "{e}");
    println!("{e}");
}
