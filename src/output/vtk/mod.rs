//! ParaView output: VTK XML unstructured grids (`.vtu`, ASCII) and time
//! collections (`.pvd`).
//!
//! Geometry is 2D (z = 0). Numbers are written with `{:e}`, the shortest form that
//! reads back to the same `f64`; non-finite values are written as `nan`, `inf`,
//! `-inf`. Files are written atomically (temporary file, then rename), so ParaView
//! never reads a half-written frame.

use std::fmt::Write as _;
use std::fs;
use std::io::{self, Write};
use std::path::Path;

use super::raster::write_atomic;

mod read;
#[cfg(test)]
mod tests;

pub use read::{read_pvd, read_vtu_summary};

/// A named data array attached to points or cells: `values.len()` must be
/// `count * components` (count = number of points or cells), tuple after tuple.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointData<'a> {
    pub name: &'a str,
    /// 1 for scalars, 2 or 3 for vectors (ParaView shows 3-component vectors as glyphs).
    pub components: u32,
    pub values: &'a [f64],
}

/// One frame of a `.pvd` collection.
#[derive(Clone, Debug, PartialEq)]
pub struct PvdEntry {
    /// Simulated time, s.
    pub time: f64,
    /// Path of the `.vtu` file, relative to the `.pvd` file.
    pub file: String,
    /// Part number, for several datasets per time step (particles, bonds, ...).
    pub part: u32,
}

/// What [`read_vtu_summary`] finds in a `.vtu` file.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct VtuSummary {
    pub num_points: usize,
    pub num_cells: usize,
    /// Names of the point data arrays, in file order.
    pub point_arrays: Vec<String>,
    /// Names of the cell data arrays, in file order.
    pub cell_arrays: Vec<String>,
}

const VTK_VERTEX: u8 = 1;
const VTK_LINE: u8 = 3;
const VTK_POLYGON: u8 = 7;

/// Cell layouts of the writers.
enum Cells<'a> {
    /// One VTK_VERTEX per point.
    Vertices,
    Lines(&'a [[u32; 2]]),
    /// VTK convention: `offsets[i]` is one past the last entry of cell `i` in `points`.
    Polygons {
        offsets: &'a [u32],
        points: &'a [u32],
    },
}

impl Cells<'_> {
    fn count(&self, n_points: usize) -> usize {
        match self {
            Cells::Vertices => n_points,
            Cells::Lines(l) => l.len(),
            Cells::Polygons { offsets, .. } => offsets.len(),
        }
    }
}

/// Particles (or any point cloud) at `(x, y)` m as VTK_VERTEX cells, z = 0, with
/// `point_data` arrays per point.
pub fn write_points_vtu(path: &Path, x: &[f64], y: &[f64], point_data: &[PointData]) -> io::Result<()> {
    write_vtu(path, x, y, Cells::Vertices, point_data, &[])
}

/// Segments between the points `(x, y)` m (e.g. bonds between particle centres)
/// as VTK_LINE cells, with `cell_data` arrays per line.
pub fn write_lines_vtu(path: &Path, x: &[f64], y: &[f64], lines: &[[u32; 2]], cell_data: &[PointData]) -> io::Result<()> {
    write_vtu(path, x, y, Cells::Lines(lines), &[], cell_data)
}

/// Polygons over the points `(x, y)` m (e.g. pore cells) as VTK_POLYGON cells, with
/// `cell_data` arrays per polygon. Polygon `i` uses the point indices
/// `polys_points[polys_offsets[i-1]..polys_offsets[i]]` (VTK convention: offsets are
/// end positions, without a leading 0; the first polygon starts at 0); each polygon
/// needs at least 3 points.
pub fn write_polygons_vtu(path: &Path, x: &[f64], y: &[f64], polys_offsets: &[u32], polys_points: &[u32], cell_data: &[PointData]) -> io::Result<()> {
    let cells = Cells::Polygons { offsets: polys_offsets, points: polys_points };
    write_vtu(path, x, y, cells, &[], cell_data)
}

/// A `.pvd` collection listing `.vtu` files with their times, for ParaView's time
/// slider. Times must be finite.
pub fn write_pvd(path: &Path, entries: &[PvdEntry]) -> io::Result<()> {
    if let Some(e) = entries.iter().find(|e| !e.time.is_finite()) {
        return Err(invalid(format!("pvd entry {:?} has non-finite time {}", e.file, e.time)));
    }
    write_atomic(path, |w| {
        writeln!(w, "<?xml version=\"1.0\"?>")?;
        writeln!(w, "<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">")?;
        writeln!(w, "  <Collection>")?;
        for e in entries {
            writeln!(w, "    <DataSet timestep=\"{:e}\" group=\"\" part=\"{}\" file=\"{}\"/>", e.time, e.part, escape(&e.file))?;
        }
        writeln!(w, "  </Collection>")?;
        writeln!(w, "</VTKFile>")
    })
}

fn invalid(msg: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, msg)
}

/// Checks the inputs, so that a bad call fails before anything is written.
fn validate(x: &[f64], y: &[f64], cells: &Cells, point_data: &[PointData], cell_data: &[PointData]) -> io::Result<()> {
    if x.len() != y.len() {
        return Err(invalid(format!("x has {} values, y has {}", x.len(), y.len())));
    }
    let n = x.len();
    if n > u32::MAX as usize {
        return Err(invalid(format!("{n} points is more than u32 indices allow")));
    }
    validate_cells(cells, n)?;
    validate_arrays(point_data, cell_data, n, cells.count(n))
}

/// Every point index of every cell is below n, and the polygon offsets are consistent.
fn validate_cells(cells: &Cells, n: usize) -> io::Result<()> {
    let check_index = |i: u32, cell: usize| {
        if (i as usize) < n { Ok(()) } else { Err(invalid(format!("cell {cell} uses point {i}, but there are {n} points"))) }
    };
    match cells {
        Cells::Vertices => {}
        Cells::Lines(lines) => {
            for (c, l) in lines.iter().enumerate() {
                check_index(l[0], c)?;
                check_index(l[1], c)?;
            }
        }
        Cells::Polygons { offsets, points } => {
            let mut start = 0usize;
            for (c, &end) in offsets.iter().enumerate() {
                let end = end as usize;
                if end < start + 3 {
                    return Err(invalid(format!(
                        "polygon {c} spans offsets {start}..{end}: offsets must be increasing end positions \
                         (no leading 0) and every polygon needs at least 3 points"
                    )));
                }
                if end > points.len() {
                    return Err(invalid(format!("polygon {c} ends at {end}, past the {} point indices", points.len())));
                }
                start = end;
            }
            if start != points.len() {
                return Err(invalid(format!("offsets end at {start}, but there are {} point indices", points.len())));
            }
            for (c, w) in offsets.iter().enumerate() {
                let s = if c == 0 { 0 } else { offsets[c - 1] as usize };
                for &i in &points[s..*w as usize] {
                    check_index(i, c)?;
                }
            }
        }
    }
    Ok(())
}

/// Data arrays: named, names unique, count x components values each.
fn validate_arrays(point_data: &[PointData], cell_data: &[PointData], n: usize, nc: usize) -> io::Result<()> {
    for (what, arrays, count) in [("point", point_data, n), ("cell", cell_data, nc)] {
        for (i, a) in arrays.iter().enumerate() {
            if a.name.is_empty() {
                return Err(invalid(format!("{what} data array {i} has no name")));
            }
            if arrays[..i].iter().any(|b| b.name == a.name) {
                return Err(invalid(format!("{what} data array name {:?} is used twice", a.name)));
            }
            if a.components == 0 || a.values.len() != count * a.components as usize {
                return Err(invalid(format!("{what} data {:?}: {} values for {count} {what}s x {} components", a.name, a.values.len(), a.components)));
            }
        }
    }
    Ok(())
}

fn write_vtu(path: &Path, x: &[f64], y: &[f64], cells: Cells, point_data: &[PointData], cell_data: &[PointData]) -> io::Result<()> {
    validate(x, y, &cells, point_data, cell_data)?;
    let n = x.len();
    let nc = cells.count(n);
    write_atomic(path, |w| {
        writeln!(w, "<?xml version=\"1.0\"?>")?;
        writeln!(w, "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">")?;
        writeln!(w, "  <UnstructuredGrid>")?;
        writeln!(w, "    <Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{nc}\">")?;
        write_data_section(w, "PointData", point_data)?;
        write_data_section(w, "CellData", cell_data)?;

        writeln!(w, "      <Points>")?;
        writeln!(w, "        <DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">")?;
        let mut line = String::new();
        for (&xi, &yi) in x.iter().zip(y) {
            line.clear();
            line.push_str("          ");
            push_f64(&mut line, xi);
            line.push(' ');
            push_f64(&mut line, yi);
            line.push_str(" 0\n");
            w.write_all(line.as_bytes())?;
        }
        writeln!(w, "        </DataArray>")?;
        writeln!(w, "      </Points>")?;

        writeln!(w, "      <Cells>")?;
        writeln!(w, "        <DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">")?;
        match &cells {
            Cells::Vertices => write_ints(w, 0..n as u64)?,
            Cells::Lines(lines) => write_ints(w, lines.iter().flatten().map(|&i| i as u64))?,
            Cells::Polygons { points, .. } => write_ints(w, points.iter().map(|&i| i as u64))?,
        }
        writeln!(w, "        </DataArray>")?;
        writeln!(w, "        <DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">")?;
        let cell_type = match &cells {
            Cells::Vertices => {
                write_ints(w, 1..=n as u64)?;
                VTK_VERTEX
            }
            Cells::Lines(lines) => {
                write_ints(w, (1..=lines.len() as u64).map(|i| 2 * i))?;
                VTK_LINE
            }
            Cells::Polygons { offsets, .. } => {
                write_ints(w, offsets.iter().map(|&o| o as u64))?;
                VTK_POLYGON
            }
        };
        writeln!(w, "        </DataArray>")?;
        writeln!(w, "        <DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">")?;
        write_ints(w, std::iter::repeat_n(cell_type as u64, nc))?;
        writeln!(w, "        </DataArray>")?;
        writeln!(w, "      </Cells>")?;
        writeln!(w, "    </Piece>")?;
        writeln!(w, "  </UnstructuredGrid>")?;
        writeln!(w, "</VTKFile>")
    })
}

/// `<PointData>` or `<CellData>` with one ASCII Float64 array per entry, a tuple a line.
fn write_data_section(w: &mut impl Write, tag: &str, arrays: &[PointData]) -> io::Result<()> {
    if arrays.is_empty() {
        return writeln!(w, "      <{tag}/>");
    }
    writeln!(w, "      <{tag}>")?;
    let mut line = String::new();
    for a in arrays {
        writeln!(w, "        <DataArray type=\"Float64\" Name=\"{}\" NumberOfComponents=\"{}\" format=\"ascii\">", escape(a.name), a.components)?;
        for tuple in a.values.chunks_exact(a.components as usize) {
            line.clear();
            line.push_str("          ");
            for (i, &v) in tuple.iter().enumerate() {
                if i > 0 {
                    line.push(' ');
                }
                push_f64(&mut line, v);
            }
            line.push('\n');
            w.write_all(line.as_bytes())?;
        }
        writeln!(w, "        </DataArray>")?;
    }
    writeln!(w, "      </{tag}>")
}

/// Integers, 16 per line.
fn write_ints(w: &mut impl Write, values: impl Iterator<Item = u64>) -> io::Result<()> {
    let mut line = String::new();
    for (i, v) in values.enumerate() {
        if i % 16 == 0 {
            if i > 0 {
                line.push('\n');
                w.write_all(line.as_bytes())?;
                line.clear();
            }
            line.push_str("          ");
        } else {
            line.push(' ');
        }
        let _ = write!(line, "{v}");
    }
    if !line.is_empty() {
        line.push('\n');
        w.write_all(line.as_bytes())?;
    }
    Ok(())
}

/// Round-trip `{:e}` form; `nan`, `inf`, `-inf` for non-finite values.
fn push_f64(s: &mut String, v: f64) {
    if v.is_nan() {
        s.push_str("nan");
    } else if v.is_infinite() {
        s.push_str(if v > 0.0 { "inf" } else { "-inf" });
    } else {
        let _ = write!(s, "{v:e}");
    }
}

/// XML attribute escaping.
fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}
