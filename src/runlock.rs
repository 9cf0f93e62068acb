//! One writer per run directory: `DIR/mesofrac.lock`, held with `flock` for the whole run.
//!
//! The file holds the pid of the process that took the lock (for the message a second run
//! gets). The lock is the `flock` itself, not the file's existence: it is released by the
//! kernel when the process ends in any way (kill -9 included), so a stale file never blocks a
//! later run. The file stays in the directory and is not an output (`--force` keeps it,
//! emptiness checks ignore it).

use crate::error::{Error, Result};
use std::fs::File;
use std::io::{Read, Seek, Write};
use std::path::Path;

/// Name of the lock file in a run directory.
pub const LOCK_FILE: &str = "mesofrac.lock";

/// A held lock; released when dropped (or when the process ends).
#[derive(Debug)]
pub struct RunLock {
    _file: File,
}

/// Takes the lock of run directory `dir` (which must exist), or fails naming the holder.
pub fn acquire(dir: &Path) -> Result<RunLock> {
    let path = dir.join(LOCK_FILE);
    let mut f = std::fs::OpenOptions::new().read(true).write(true).create(true).truncate(false).open(&path).map_err(|e| Error::io(&path, e))?;
    #[cfg(unix)]
    {
        use std::os::unix::io::AsRawFd;
        // SAFETY: flock on a descriptor we own; no memory is involved.
        let rc = unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
        if rc != 0 {
            let err = std::io::Error::last_os_error();
            if err.raw_os_error() == Some(libc::EWOULDBLOCK) {
                let mut holder = String::new();
                let _ = f.read_to_string(&mut holder);
                let holder = holder.trim();
                let who = if holder.is_empty() { "another process".to_string() } else { format!("process {holder}") };
                return Err(Error::input(format!(
                    "{}: the run directory is in use by {who} (lock {}); wait for it to end or choose another --out",
                    dir.display(),
                    path.display()
                )));
            }
            return Err(Error::io(&path, err));
        }
    }
    f.set_len(0).and_then(|_| f.rewind()).and_then(|_| writeln!(f, "{}", std::process::id())).map_err(|e| Error::io(&path, e))?;
    Ok(RunLock { _file: f })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_held_lock_refuses_a_second_holder_and_is_released_on_drop() {
        let d = tempfile::tempdir().unwrap();
        let first = acquire(d.path()).unwrap();
        let e = acquire(d.path()).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(e.to_string().contains(&format!("process {}", std::process::id())), "{e}");
        drop(first);
        assert!(acquire(d.path()).is_ok());
    }
}
