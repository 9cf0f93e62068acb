//! File-system helpers: inputs are read only from regular files, outputs are written
//! atomically (a temporary in the same directory, synced, renamed over the target).
//!
//! A FIFO, a character device (`/dev/zero`, `/dev/stdin`), a socket or a directory given as a
//! scene, `specimen.from_csv`, `specimen.from_image` or a snapshot is refused before it is
//! opened, so nothing blocks forever waiting for a writer or reads without end.

use crate::error::{Error, Result};
use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// The error for a path that exists but is not a regular file.
fn not_regular(kind: &str) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, format!("not a regular file ({kind}); give a regular file"))
}

/// Checks that `path` names a regular file (symbolic links are followed).
pub fn check_regular(path: &Path) -> io::Result<()> {
    let m = std::fs::metadata(path)?;
    if m.is_file() {
        return Ok(());
    }
    let kind = if m.is_dir() {
        "a directory"
    } else {
        #[cfg(unix)]
        {
            use std::os::unix::fs::FileTypeExt;
            let t = m.file_type();
            if t.is_fifo() {
                "a FIFO"
            } else if t.is_char_device() || t.is_block_device() {
                "a device"
            } else if t.is_socket() {
                "a socket"
            } else {
                "not a file"
            }
        }
        #[cfg(not(unix))]
        {
            "not a file"
        }
    };
    Err(not_regular(kind))
}

/// `std::fs::read` for regular files only.
pub fn read(path: &Path) -> io::Result<Vec<u8>> {
    check_regular(path)?;
    std::fs::read(path)
}

/// `std::fs::read_to_string` for regular files only.
pub fn read_to_string(path: &Path) -> io::Result<String> {
    check_regular(path)?;
    std::fs::read_to_string(path)
}

/// Writes a file atomically: the bytes go to `.<file name>.tmp<pid>` in the same directory,
/// which is synced and renamed over `path`, so no reader ever sees a half-written file.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic(path, |w| w.write_all(bytes)).map_err(|e| Error::io(path, e))
}

/// Writes a file atomically: `write` streams into `.<file name>.tmp<pid>` in the same
/// directory, which is synced and then renamed over `path`, so readers never see a
/// half-written file. The temporary is removed
/// on error.
pub fn write_atomic(path: &Path, write: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>) -> io::Result<()> {
    let tmp = temp_path(path)?;
    let result = (|| {
        let mut w = BufWriter::new(File::create(&tmp)?);
        write(&mut w)?;
        w.flush()?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        drop(file);
        fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// Refuses an output directory (`--out`) that exists as something else than a directory: exit
/// 2 naming it.
pub fn refuse_non_directory(out: &Path) -> Result<()> {
    if out.exists() && !out.is_dir() {
        return Err(Error::input(format!("--out {}: exists and is not a directory", out.display())));
    }
    Ok(())
}

/// True for a name of the temporaries [`write_atomic`] makes: `.<file name>.tmp<pid>` (a
/// leading dot, a non-empty file name, `.tmp`, then the writer's process id in decimal).
pub fn is_temp_name(name: &str) -> bool {
    let Some((file, pid)) = name.strip_prefix('.').and_then(|n| n.rsplit_once(".tmp")) else { return false };
    !file.is_empty() && !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit())
}

/// Removes the temporaries of [`write_atomic`] left in `dir` (not below it) by a process that
/// was killed while writing (kill -9, a crash): regular files whose name is
/// [`is_temp_name`]. The caller holds the directory's lock, so no live writer owns them.
/// Returns the paths removed; a missing `dir` removes nothing.
pub fn remove_temp_leftovers(dir: &Path) -> Result<Vec<PathBuf>> {
    let Ok(entries) = fs::read_dir(dir) else { return Ok(Vec::new()) };
    let mut removed = Vec::new();
    for e in entries.flatten() {
        let name = e.file_name();
        let is_file = e.file_type().map(|t| t.is_file()).unwrap_or(false);
        if is_file && name.to_str().is_some_and(is_temp_name) {
            let p = e.path();
            fs::remove_file(&p).map_err(|err| Error::io(&p, err))?;
            removed.push(p);
        }
    }
    removed.sort();
    Ok(removed)
}

fn temp_path(path: &Path) -> io::Result<PathBuf> {
    let name = path.file_name().ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "path has no file name"))?;
    let mut tmp = std::ffi::OsString::from(".");
    tmp.push(name);
    tmp.push(format!(".tmp{}", std::process::id()));
    Ok(path.with_file_name(tmp))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temp_names_are_exactly_those_write_atomic_makes() {
        let made = temp_path(Path::new("/x/manifest.csv")).unwrap();
        assert!(is_temp_name(made.file_name().unwrap().to_str().unwrap()));
        for ok in [".manifest.csv.tmp3693", ".snap_000000350.mfs.tmp4749", ".curve.csv.tmp5041", ".specimen.png.tmp1"] {
            assert!(is_temp_name(ok), "{ok}");
        }
        for no in [
            "manifest.csv.tmp3693",
            ".tmp3693",
            "..tmp12",
            ".curve.csv.tmp",
            ".curve.csv.tmp12a",
            ".curve.csv.tmpx",
            "notes.tmp12",
            ".hidden",
            ".curve.csv.tmp12.bak",
        ] {
            assert!(!is_temp_name(no), "{no}");
        }
    }
}
