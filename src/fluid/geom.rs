//! Portable geometry kernels: trigonometry from basic IEEE arithmetic only (no platform libm,
//! no fused multiply-add), exact disk/triangle and disk/segment intersection measures, and
//! convex polygon clipping. Every function is a pure function of its arguments.

/// pi (f64 nearest).
pub const PI: f64 = std::f64::consts::PI;

/// sin and cos of `a` (rad) from a Taylor series after quadrant reduction; portable (only
/// +, -, *, /), accurate to a few ulp for |a| <= 2 pi.
pub fn sin_cos(a: f64) -> (f64, f64) {
    let half_pi = PI * 0.5;
    let q = (a / half_pi).round();
    let r = a - q * half_pi;
    let r2 = r * r;
    // sin r = r (1 - r^2/6 (1 - r^2/20 (1 - ...)))  Horner in the nested form
    let mut s = 1.0;
    let mut c = 1.0;
    let mut k = 10.0_f64;
    while k >= 1.0 {
        // sin: terms 2k(2k+1); cos: terms (2k-1)2k
        s = 1.0 - r2 / ((2.0 * k) * (2.0 * k + 1.0)) * s;
        c = 1.0 - r2 / ((2.0 * k - 1.0) * (2.0 * k)) * c;
        k -= 1.0;
    }
    let s = r * s;
    let qi = (q as i64).rem_euclid(4);
    match qi {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// atan(z) for z in [0, 1], portable.
fn atan_unit(z: f64) -> f64 {
    // reduce: z > tan(pi/8) -> pi/4 + atan((z-1)/(z+1))
    let (base, u) = if z > 0.414_213_562_373_095_1 { (PI * 0.25, (z - 1.0) / (z + 1.0)) } else { (0.0, z) };
    // halve the argument once more: atan(u) = 2 atan(u / (1 + sqrt(1 + u^2)))
    let v = u / (1.0 + (1.0 + u * u).sqrt());
    let v2 = v * v;
    // series atan v = v - v^3/3 + ... , |v| <= 0.2, 16 terms
    let mut acc = 0.0;
    let mut k = 16.0_f64;
    while k >= 0.0 {
        let term = 1.0 / (2.0 * k + 1.0);
        acc = term - v2 * acc;
        k -= 1.0;
    }
    base + 2.0 * v * acc
}

/// Portable atan2(y, x) in (-pi, pi]. atan2(0, 0) = 0.
pub fn atan2(y: f64, x: f64) -> f64 {
    if x == 0.0 && y == 0.0 {
        return 0.0;
    }
    let ax = x.abs();
    let ay = y.abs();
    let a = if ay <= ax { atan_unit(ay / ax) } else { PI * 0.5 - atan_unit(ax / ay) };
    let a = if x < 0.0 { PI - a } else { a };
    if y < 0.0 { -a } else { a }
}

#[inline]
pub fn cross(ax: f64, ay: f64, bx: f64, by: f64) -> f64 {
    ax * by - ay * bx
}

/// Signed area (m^2) of a triangle, positive when counter-clockwise.
#[inline]
pub fn tri_area_signed(p: &[[f64; 2]; 3]) -> f64 {
    0.5 * cross(p[1][0] - p[0][0], p[1][1] - p[0][1], p[2][0] - p[0][0], p[2][1] - p[0][1])
}

/// Signed area of disk(0, r) intersected with triangle (0, a, b).
fn disk_wedge_area(a: [f64; 2], b: [f64; 2], r: f64) -> f64 {
    let r2 = r * r;
    let sector = |u: [f64; 2], v: [f64; 2]| 0.5 * r2 * atan2(cross(u[0], u[1], v[0], v[1]), u[0] * v[0] + u[1] * v[1]);
    let d = [b[0] - a[0], b[1] - a[1]];
    let aa = d[0] * d[0] + d[1] * d[1];
    if aa <= 0.0 {
        return 0.0;
    }
    let bb = a[0] * d[0] + a[1] * d[1];
    let cc = a[0] * a[0] + a[1] * a[1] - r2;
    let disc = bb * bb - aa * cc;
    if disc <= 0.0 {
        return sector(a, b);
    }
    let s = disc.sqrt();
    let t1 = (-bb - s) / aa;
    let t2 = (-bb + s) / aa;
    if t2 <= 0.0 || t1 >= 1.0 {
        return sector(a, b);
    }
    let t1c = t1.max(0.0);
    let t2c = t2.min(1.0);
    let p1 = [a[0] + t1c * d[0], a[1] + t1c * d[1]];
    let p2 = [a[0] + t2c * d[0], a[1] + t2c * d[1]];
    let mut area = 0.5 * cross(p1[0], p1[1], p2[0], p2[1]);
    if t1 > 0.0 {
        area += sector(a, p1);
    }
    if t2 < 1.0 {
        area += sector(p2, b);
    }
    area
}

/// Exact area (m^2) of the intersection of a triangle with the disk (c, r).
pub fn tri_disk_area(p: &[[f64; 2]; 3], c: [f64; 2], r: f64) -> f64 {
    // quick rejection by bounding box
    let (mut xmin, mut xmax, mut ymin, mut ymax) = (p[0][0], p[0][0], p[0][1], p[0][1]);
    for q in &p[1..] {
        xmin = xmin.min(q[0]);
        xmax = xmax.max(q[0]);
        ymin = ymin.min(q[1]);
        ymax = ymax.max(q[1]);
    }
    if c[0] + r <= xmin || c[0] - r >= xmax || c[1] + r <= ymin || c[1] - r >= ymax {
        return 0.0;
    }
    let rel = |q: [f64; 2]| [q[0] - c[0], q[1] - c[1]];
    let a = rel(p[0]);
    let b = rel(p[1]);
    let d = rel(p[2]);
    let s = disk_wedge_area(a, b, r) + disk_wedge_area(b, d, r) + disk_wedge_area(d, a, r);
    s.abs()
}

/// Parameter interval [t0, t1] within [0, 1] of segment a->b inside disk (c, r), if any.
pub fn segment_disk_interval(a: [f64; 2], b: [f64; 2], c: [f64; 2], r: f64) -> Option<(f64, f64)> {
    let d = [b[0] - a[0], b[1] - a[1]];
    let f = [a[0] - c[0], a[1] - c[1]];
    let aa = d[0] * d[0] + d[1] * d[1];
    if aa <= 0.0 {
        return None;
    }
    let bb = f[0] * d[0] + f[1] * d[1];
    let cc = f[0] * f[0] + f[1] * f[1] - r * r;
    let disc = bb * bb - aa * cc;
    if disc <= 0.0 {
        return None;
    }
    let s = disc.sqrt();
    let t0 = ((-bb - s) / aa).max(0.0);
    let t1 = ((-bb + s) / aa).min(1.0);
    if t1 > t0 { Some((t0, t1)) } else { None }
}

/// Length (m) of segment a->b outside all the given disks.
pub fn segment_free_length(a: [f64; 2], b: [f64; 2], disks: &[([f64; 2], f64)]) -> f64 {
    let len = ((b[0] - a[0]) * (b[0] - a[0]) + (b[1] - a[1]) * (b[1] - a[1])).sqrt();
    let mut iv: [(f64, f64); 8] = [(0.0, 0.0); 8];
    let mut n = 0;
    for &(c, r) in disks {
        if let Some(t) = segment_disk_interval(a, b, c, r)
            && n < 8
        {
            iv[n] = t;
            n += 1;
        }
    }
    let iv = &mut iv[..n];
    // insertion sort by start (total order on (t0, t1))
    for i in 1..iv.len() {
        let mut j = i;
        while j > 0 && (iv[j - 1].0 > iv[j].0 || (iv[j - 1].0 == iv[j].0 && iv[j - 1].1 > iv[j].1)) {
            iv.swap(j - 1, j);
            j -= 1;
        }
    }
    let mut covered = 0.0;
    let mut cur: Option<(f64, f64)> = None;
    for &(s, e) in iv.iter() {
        match cur {
            None => cur = Some((s, e)),
            Some((cs, ce)) => {
                if s <= ce {
                    cur = Some((cs, ce.max(e)));
                } else {
                    covered += ce - cs;
                    cur = Some((s, e));
                }
            }
        }
    }
    if let Some((cs, ce)) = cur {
        covered += ce - cs;
    }
    (len * (1.0 - covered)).max(0.0)
}

/// Area (m^2) of the intersection of two triangles (Sutherland-Hodgman; any orientation).
pub fn tri_tri_overlap(a: &[[f64; 2]; 3], b: &[[f64; 2]; 3]) -> f64 {
    let mut poly: [[f64; 2]; 9] = [[0.0; 2]; 9];
    let mut tmp: [[f64; 2]; 9] = [[0.0; 2]; 9];
    let mut n = 3;
    poly[..3].copy_from_slice(a);
    // orient the clipper counter-clockwise
    let clip = if tri_area_signed(b) >= 0.0 { *b } else { [b[0], b[2], b[1]] };
    for k in 0..3 {
        let p = clip[k];
        let q = clip[(k + 1) % 3];
        let ex = q[0] - p[0];
        let ey = q[1] - p[1];
        let side = |v: [f64; 2]| cross(ex, ey, v[0] - p[0], v[1] - p[1]);
        let mut m = 0;
        for i in 0..n {
            let cur = poly[i];
            let nxt = poly[(i + 1) % n];
            let sc = side(cur);
            let sn = side(nxt);
            if sc >= 0.0 {
                tmp[m] = cur;
                m += 1;
            }
            if (sc >= 0.0) != (sn >= 0.0) {
                let t = sc / (sc - sn);
                tmp[m] = [cur[0] + t * (nxt[0] - cur[0]), cur[1] + t * (nxt[1] - cur[1])];
                m += 1;
            }
            if m >= 9 {
                break;
            }
        }
        n = m;
        poly[..n].copy_from_slice(&tmp[..n]);
        if n < 3 {
            return 0.0;
        }
    }
    let mut s = 0.0;
    for i in 0..n {
        let u = poly[i];
        let v = poly[(i + 1) % n];
        s += cross(u[0], u[1], v[0], v[1]);
    }
    (0.5 * s).abs()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trig_matches_std() {
        for k in -700..=700 {
            let a = k as f64 * 0.00897;
            let (s, c) = sin_cos(a);
            assert!((s - a.sin()).abs() < 4e-16, "sin {a}");
            assert!((c - a.cos()).abs() < 4e-16, "cos {a}");
        }
        for i in -50..=50 {
            for j in -50..=50 {
                let (y, x) = (i as f64 * 0.37, j as f64 * 0.41);
                assert!((atan2(y, x) - y.atan2(x)).abs() < 8e-16, "atan2 {y} {x}");
            }
        }
    }

    #[test]
    fn disk_triangle_areas() {
        // triangle containing the whole disk
        let t = [[-10.0, -10.0], [10.0, -10.0], [0.0, 10.0]];
        assert!((tri_disk_area(&t, [0.0, -2.0], 1.0) - PI).abs() < 1e-13);
        // quarter disk: right triangle with the right angle at the centre, legs >> r
        let t = [[0.0, 0.0], [5.0, 0.0], [0.0, 5.0]];
        assert!((tri_disk_area(&t, [0.0, 0.0], 1.0) - PI / 4.0).abs() < 1e-14);
        // triangle inside the disk
        let t = [[0.1, 0.1], [0.3, 0.1], [0.1, 0.2]];
        assert!((tri_disk_area(&t, [0.0, 0.0], 1.0) - 0.01).abs() < 1e-15);
        // half plane: large triangle with one edge through the centre
        let t = [[-50.0, 0.0], [50.0, 0.0], [0.0, 50.0]];
        assert!((tri_disk_area(&t, [0.0, 0.0], 1.0) - PI / 2.0).abs() < 1e-13);
        // disjoint
        let t = [[3.0, 3.0], [4.0, 3.0], [3.0, 4.0]];
        assert_eq!(tri_disk_area(&t, [0.0, 0.0], 1.0), 0.0);
    }

    #[test]
    fn segment_lengths_and_overlap() {
        let l = segment_free_length([-2.0, 0.0], [2.0, 0.0], &[([-1.0, 0.0], 0.5), ([1.0, 0.0], 0.5)]);
        assert!((l - 2.0).abs() < 1e-15);
        let l = segment_free_length([-2.0, 0.0], [2.0, 0.0], &[([-0.5, 0.0], 1.0), ([0.5, 0.0], 1.0)]);
        assert!((l - 1.0).abs() < 1e-15);
        let a = [[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]];
        let b = [[0.0, 0.0], [0.0, 2.0], [2.0, 0.0]];
        assert!((tri_tri_overlap(&a, &b) - 2.0).abs() < 1e-15);
        let c = [[1.0, 0.0], [3.0, 0.0], [1.0, 2.0]];
        assert!((tri_tri_overlap(&a, &c) - 0.5).abs() < 1e-15);
    }
}
