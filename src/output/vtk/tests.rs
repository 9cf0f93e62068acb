//! Tests of the VTK writers, through the readers.

use super::read::*;
use super::*;
use std::path::PathBuf;

struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> TempDir {
        let d = std::env::temp_dir().join(format!("vtk_test_{tag}_{}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        TempDir(d)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

/// Numbers of the `<Points>` array, in file order.
fn point_coords(text: &str) -> Vec<f64> {
    let start = text.find("<Points>").unwrap();
    let body = &text[start..];
    let body = &body[body.find("ascii\">").unwrap() + 7..body.find("</DataArray>").unwrap()];
    body.split_whitespace().map(|t| t.parse().unwrap()).collect()
}

#[test]
fn points_round_trip() {
    let dir = TempDir::new("points");
    let path = dir.0.join("particles_0001.vtu");
    let x = [0.1, 1.0 / 3.0, -2.5e-300, 7.0];
    let y = [0.0, 1e-3, f64::MAX, -0.0];
    let r = [1e-3, 2e-3, 3e-3, 4e-3];
    let v = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0];
    let data = [PointData { name: "radius", components: 1, values: &r }, PointData { name: "velocity <m/s>", components: 2, values: &v }];
    write_points_vtu(&path, &x, &y, &data).unwrap();
    let names: Vec<_> = fs::read_dir(&dir.0).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names, ["particles_0001.vtu"], "no temporary left");
    let s = read_vtu_summary(&path).unwrap();
    assert_eq!(s.num_points, 4);
    assert_eq!(s.num_cells, 4);
    assert_eq!(s.point_arrays, ["radius", "velocity <m/s>"]);
    assert!(s.cell_arrays.is_empty());
    // Coordinates read back bit for bit.
    let coords = point_coords(&fs::read_to_string(&path).unwrap());
    assert_eq!(coords.len(), 12);
    for i in 0..4 {
        assert_eq!(coords[3 * i].to_bits(), x[i].to_bits());
        assert_eq!(coords[3 * i + 1].to_bits(), y[i].to_bits());
        assert_eq!(coords[3 * i + 2], 0.0);
    }
    // Empty point set is valid too.
    write_points_vtu(&path, &[], &[], &[]).unwrap();
    let s = read_vtu_summary(&path).unwrap();
    assert_eq!((s.num_points, s.num_cells), (0, 0));
}

#[test]
fn lines_and_polygons_round_trip() {
    let dir = TempDir::new("cells");
    let x = [0.0, 1.0, 1.0, 0.0, 2.0];
    let y = [0.0, 0.0, 1.0, 1.0, 0.5];
    let lines = [[0, 1], [1, 2], [2, 3], [3, 0], [1, 4]];
    let state = [0.0, 1.0, 0.0, f64::NAN, 2.0];
    let force = [0.0; 10];
    let path = dir.0.join("bonds.vtu");
    let data = [PointData { name: "broken", components: 1, values: &state }, PointData { name: "force", components: 2, values: &force }];
    write_lines_vtu(&path, &x, &y, &lines, &data).unwrap();
    let s = read_vtu_summary(&path).unwrap();
    assert_eq!((s.num_points, s.num_cells), (5, 5));
    assert!(s.point_arrays.is_empty());
    assert_eq!(s.cell_arrays, ["broken", "force"]);
    let text = fs::read_to_string(&path).unwrap();
    assert!(text.contains("\n          3 3 3 3 3\n"), "five VTK_LINE types");
    assert!(text.contains("\n          2 4 6 8 10\n"), "offsets");

    let path = dir.0.join("pores.vtu");
    let offsets = [4, 7];
    let points = [0, 1, 2, 3, 1, 4, 2];
    let p = [1e5, 2e5];
    let data = [PointData { name: "pressure", components: 1, values: &p }];
    write_polygons_vtu(&path, &x, &y, &offsets, &points, &data).unwrap();
    let s = read_vtu_summary(&path).unwrap();
    assert_eq!((s.num_points, s.num_cells), (5, 2));
    assert_eq!(s.cell_arrays, ["pressure"]);
    assert!(fs::read_to_string(&path).unwrap().contains("\n          7 7\n"));
}

#[test]
fn bad_input_is_rejected_and_nothing_written() {
    let dir = TempDir::new("bad");
    let path = dir.0.join("bad.vtu");
    let x = [0.0, 1.0, 2.0];
    let y = [0.0, 1.0, 2.0];
    let two = [1.0, 2.0];
    let short = [PointData { name: "a", components: 1, values: &two }];
    assert!(write_points_vtu(&path, &x, &y[..2], &[]).is_err());
    assert!(write_points_vtu(&path, &x, &y, &short).is_err());
    let dup = [PointData { name: "a", components: 1, values: &x }, PointData { name: "a", components: 1, values: &y }];
    assert!(write_points_vtu(&path, &x, &y, &dup).is_err());
    assert!(write_lines_vtu(&path, &x, &y, &[[0, 3]], &[]).is_err());
    // Leading-0 (CSR style) offsets, too-small polygon, offsets not covering all points.
    assert!(write_polygons_vtu(&path, &x, &y, &[0, 3], &[0, 1, 2], &[]).is_err());
    assert!(write_polygons_vtu(&path, &x, &y, &[2], &[0, 1], &[]).is_err());
    assert!(write_polygons_vtu(&path, &x, &y, &[3], &[0, 1, 2, 0], &[]).is_err());
    assert!(write_polygons_vtu(&path, &x, &y, &[3], &[0, 1, 5], &[]).is_err());
    assert!(!path.exists());
    assert!(fs::read_dir(&dir.0).unwrap().next().is_none(), "no temporary left");
    assert!(read_vtu_summary(&path).is_err());
}

#[test]
fn pvd_lists_the_files() {
    let dir = TempDir::new("pvd");
    let entries: Vec<PvdEntry> = (0..3)
        .flat_map(|i| {
            let t = i as f64 * 1e-5;
            [PvdEntry { time: t, file: format!("particles_{i:04}.vtu"), part: 0 }, PvdEntry { time: t, file: format!("bonds_{i:04}.vtu"), part: 1 }]
        })
        .collect();
    let path = dir.0.join("run.pvd");
    write_pvd(&path, &entries).unwrap();
    let text = fs::read_to_string(&path).unwrap();
    for e in &entries {
        assert!(text.contains(&format!("file=\"{}\"", e.file)));
    }
    assert_eq!(read_pvd(&path).unwrap(), entries);
    let bad = [PvdEntry { time: f64::NAN, file: "x.vtu".into(), part: 0 }];
    assert!(write_pvd(&dir.0.join("bad.pvd"), &bad).is_err());
}
