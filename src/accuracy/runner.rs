//! Runs one case as a child `mesofrac run` process, so that its wall time and peak resident
//! memory (`ru_maxrss` of that child alone, from `wait4`) are its own, and records them in
//! `case.json` beside the run directory. A case with a `case.json` is finished and not redone.

use crate::error::{Error, Result};
use crate::output::atomic_write;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

/// What running a case gave (`case.json`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CaseRecord {
    pub id: String,
    /// "ok", or "failed (exit N): <last line of stderr>".
    pub status: String,
    /// Wall time of the child process, specimen generation included [s].
    pub wall_seconds: f64,
    /// Peak resident set of the child [KiB] (Linux `ru_maxrss`).
    pub max_rss_kib: u64,
    /// `--threads` of the child.
    pub threads: usize,
}

/// Files of one case under `DIR/cases/`.
#[derive(Clone, Debug)]
pub struct CasePaths {
    /// The case's scene (the exact input of its run).
    pub scene: PathBuf,
    /// The run directory.
    pub run: PathBuf,
    /// `case.json`.
    pub record: PathBuf,
    /// Standard error of the child.
    pub stderr: PathBuf,
}

impl CasePaths {
    pub fn new(cases: &Path, dir_name: &str) -> CasePaths {
        CasePaths {
            scene: cases.join(format!("{dir_name}.toml")),
            run: cases.join(dir_name),
            record: cases.join(format!("{dir_name}.case.json")),
            stderr: cases.join(format!("{dir_name}.stderr")),
        }
    }

    /// The record of a finished case.
    pub fn finished(&self) -> Option<CaseRecord> {
        let text = std::fs::read_to_string(&self.record).ok()?;
        serde_json::from_str(&text).ok()
    }
}

/// Runs `exe run SCENE --out RUN --force --quiet --threads N` and writes `case.json`.
pub fn run_case(exe: &Path, id: &str, p: &CasePaths, threads: usize) -> Result<CaseRecord> {
    let err_file = std::fs::File::create(&p.stderr).map_err(|e| Error::io(&p.stderr, e))?;
    let t0 = Instant::now();
    let child = Command::new(exe)
        .arg("run")
        .arg(&p.scene)
        .arg("--out")
        .arg(&p.run)
        .args(["--force", "--quiet", "--threads", &threads.to_string()])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(err_file)
        .spawn()
        .map_err(|e| Error::input(format!("cannot start {}: {e}", exe.display())))?;
    let (code, max_rss_kib) = wait_with_rusage(child.id()).map_err(|e| Error::io(exe, e))?;
    let wall_seconds = t0.elapsed().as_secs_f64();
    // 130 / 143: the run stopped at a SIGINT / SIGTERM with its records written; that is not a
    // result, so no case.json (the next study runs the case again)
    if code == 130 || code == 143 {
        return Err(Error::check(format!("case {id}: its run was interrupted (exit {code}); run the study again to redo it")));
    }
    let status = if code == 0 {
        "ok".to_string()
    } else {
        let text = std::fs::read_to_string(&p.stderr).unwrap_or_default();
        let last = text.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("").to_string();
        format!("failed (exit {code}): {last}")
    };
    let rec = CaseRecord { id: id.to_string(), status, wall_seconds, max_rss_kib, threads };
    let json = serde_json::to_string_pretty(&rec).map_err(|e| Error::check(e.to_string()))?;
    atomic_write(&p.record, json.as_bytes())?;
    Ok(rec)
}

/// Waits for child `pid` and returns (exit code, its own peak resident set [KiB]). Exit code
/// 128 + N for a child killed by signal N.
fn wait_with_rusage(pid: u32) -> std::io::Result<(i32, u64)> {
    let mut status: libc::c_int = 0;
    // SAFETY: rusage is plain data, zero is a valid value for every field.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    loop {
        // SAFETY: `pid` is our own child, not yet reaped (std's Child never waited on it);
        // `status` and `ru` are valid for writes.
        let r = unsafe { libc::wait4(pid as libc::pid_t, &mut status, 0, &mut ru) };
        if r == pid as libc::pid_t {
            break;
        }
        let e = std::io::Error::last_os_error();
        if e.kind() != std::io::ErrorKind::Interrupted {
            return Err(e);
        }
    }
    let code = if libc::WIFEXITED(status) {
        libc::WEXITSTATUS(status)
    } else if libc::WIFSIGNALED(status) {
        128 + libc::WTERMSIG(status)
    } else {
        -1
    };
    Ok((code, ru.ru_maxrss.max(0) as u64))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A child stopped by SIGINT / SIGTERM (exit 130 / 143) leaves no record, so the case is
    /// run again; any other failure is a finished case with its status.
    #[cfg(unix)]
    #[test]
    fn an_interrupted_case_is_not_recorded_a_failed_one_is() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        for (code, recorded) in [(130, false), (143, false), (1, true)] {
            let exe = dir.path().join(format!("fake{code}"));
            std::fs::write(&exe, format!("#!/bin/sh\necho stopped >&2\nexit {code}\n")).unwrap();
            std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755)).unwrap();
            let p = CasePaths::new(dir.path(), &format!("c{code}"));
            let r = run_case(&exe, "c", &p, 1);
            assert_eq!(r.is_ok(), recorded, "exit {code}");
            assert_eq!(p.finished().is_some(), recorded, "exit {code}");
            if recorded {
                assert_eq!(p.finished().unwrap().status, format!("failed (exit {code}): stopped"));
            }
        }
    }
}
