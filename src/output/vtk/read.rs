//! Readers of the files written here: `read_pvd` (the resume of a run reads its frame
//! list) and `read_vtu_summary` (point and cell counts and array names, for tests and tools).
//! Enough for these files, not a general VTK parser.

use super::*;

pub(super) fn unescape(s: &str) -> String {
    s.replace("&lt;", "<").replace("&gt;", ">").replace("&quot;", "\"").replace("&apos;", "'").replace("&amp;", "&")
}

/// The XML tags of `text` (contents between `<` and `>`), skipping the `<?xml ?>`
/// declaration and comments. Enough for the files written here, not a full parser.
pub(super) fn tags(text: &str) -> impl Iterator<Item = &str> {
    text.split('<').skip(1).filter_map(|t| t.split_once('>').map(|(tag, _)| tag)).filter(|t| !t.starts_with('?') && !t.starts_with('!'))
}

/// Value of attribute `key` in the tag contents `tag`.
pub(super) fn attr<'a>(tag: &'a str, key: &str) -> Option<&'a str> {
    let mut rest = tag;
    while let Some(pos) = rest.find(key) {
        let before_ok = rest[..pos].ends_with(char::is_whitespace);
        let after = &rest[pos + key.len()..];
        if before_ok && let Some(value) = after.strip_prefix("=\"") {
            return value.split_once('"').map(|(v, _)| v);
        }
        rest = after;
    }
    None
}

pub(super) fn bad_data(msg: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, msg)
}

/// Minimal reader for tests: numbers of points and cells (summed over pieces) and
/// the names of the point and cell data arrays.
pub fn read_vtu_summary(path: &Path) -> io::Result<VtuSummary> {
    let text = fs::read_to_string(path)?;
    let mut summary = VtuSummary::default();
    let mut pieces = 0;
    #[derive(PartialEq)]
    enum Section {
        None,
        Point,
        Cell,
    }
    let mut section = Section::None;
    for tag in tags(&text) {
        let name = tag.split(|c: char| c.is_whitespace() || c == '/').next().unwrap_or("");
        let self_closing = tag.trim_end().ends_with('/');
        let count = |key: &str| -> io::Result<usize> {
            let v = attr(tag, key).ok_or_else(|| bad_data(format!("<Piece> without {key}")))?;
            v.parse().map_err(|_| bad_data(format!("{key}=\"{v}\" is not a count")))
        };
        match name {
            "Piece" => {
                pieces += 1;
                summary.num_points += count("NumberOfPoints")?;
                summary.num_cells += count("NumberOfCells")?;
            }
            "PointData" if !self_closing => section = Section::Point,
            "CellData" if !self_closing => section = Section::Cell,
            "" if tag == "/PointData" || tag == "/CellData" => section = Section::None,
            "DataArray" => {
                let array = attr(tag, "Name").map(unescape).unwrap_or_default();
                match section {
                    Section::Point => summary.point_arrays.push(array),
                    Section::Cell => summary.cell_arrays.push(array),
                    Section::None => {}
                }
            }
            _ => {}
        }
    }
    if pieces == 0 {
        return Err(bad_data(format!("{}: no <Piece> found", path.display())));
    }
    Ok(summary)
}

/// Minimal reader for tests: the entries of a `.pvd` collection.
pub fn read_pvd(path: &Path) -> io::Result<Vec<PvdEntry>> {
    let text = fs::read_to_string(path)?;
    let mut entries = Vec::new();
    for tag in tags(&text).filter(|t| t.starts_with("DataSet")) {
        let get = |key: &str| attr(tag, key).ok_or_else(|| bad_data(format!("<DataSet> without {key}")));
        let time = get("timestep")?;
        let part = get("part").unwrap_or("0");
        entries.push(PvdEntry {
            time: time.parse().map_err(|_| bad_data(format!("timestep=\"{time}\" is not a number")))?,
            file: unescape(get("file")?),
            part: part.parse().map_err(|_| bad_data(format!("part=\"{part}\" is not a number")))?,
        });
    }
    Ok(entries)
}
