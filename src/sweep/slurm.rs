//! `--emit slurm`: a job-array script, one task per case.
//!
//! Task K runs `mesofrac sweep FILE --out DIR --case K` with the absolute path of the
//! executable that wrote the script, so the cluster runs the same binary; `sweep collect DIR`
//! builds the tables afterwards. Slurm's own log of task K goes to `DIR/slurm/<job>_<K>.out`.

use crate::error::{Error, Result};
use crate::output::atomic_write;
use std::path::{Path, PathBuf};

/// `#SBATCH` settings.
#[derive(Clone, Debug, Default)]
pub struct SlurmOptions {
    /// `--partition` (the cluster's default when absent).
    pub partition: Option<String>,
    /// `--time`, e.g. `2:00:00` (the partition's default when absent).
    pub time: Option<String>,
    /// `--cpus-per-task`; each case runs with this many threads. Default 1.
    pub cpus: u32,
}

/// Single-quotes a string for the shell.
fn quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', "'\\''"))
}

fn check_word(flag: &str, v: &str) -> Result<()> {
    if v.is_empty() || !v.chars().all(|c| c.is_ascii_alphanumeric() || "_-:.,+".contains(c)) {
        return Err(Error::input(format!("{flag} {v:?}: allowed: letters, digits and _-:.,+ (no spaces)")));
    }
    Ok(())
}

/// Slurm's time limit forms: `M`, `M:S`, `H:M:S`, `D-H`, `D-H:M`, `D-H:M:S` (each a number),
/// or `UNLIMITED` / `INFINITE`; anything else would reach the cluster as a bad `#SBATCH` line.
fn check_time(t: &str) -> Result<()> {
    let num = |x: &str| !x.is_empty() && x.len() <= 9 && x.chars().all(|c| c.is_ascii_digit());
    // one to three numbers joined by ':'
    let clock = |x: &str| x.split(':').count() <= 3 && x.split(':').all(num);
    let ok = match t.split_once('-') {
        _ if t.eq_ignore_ascii_case("unlimited") || t.eq_ignore_ascii_case("infinite") => true,
        Some((d, rest)) => num(d) && clock(rest),
        None => clock(t),
    };
    if !ok {
        return Err(Error::input(format!("--time {t:?}: allowed: a Slurm time limit (M, M:S, H:M:S, D-H, D-H:M, D-H:M:S or UNLIMITED)")));
    }
    Ok(())
}

fn absolute(p: &Path) -> Result<PathBuf> {
    std::fs::canonicalize(p).map_err(|e| Error::io(p, e))
}

/// The script text for `cases` tasks.
pub fn script(exe: &Path, file: &Path, out: &Path, name: &str, cases: usize, o: &SlurmOptions) -> Result<String> {
    if let Some(p) = &o.partition {
        check_word("--partition", p)?;
    }
    if let Some(t) = &o.time {
        check_time(t)?;
    }
    if o.cpus == 0 {
        return Err(Error::input("--cpus 0: allowed: at least 1 CPU per task"));
    }
    if cases == 0 {
        return Err(Error::input("the sweep has no cases"));
    }
    let job: String = name.chars().map(|c| if c.is_ascii_alphanumeric() || "_-.".contains(c) { c } else { '_' }).collect();
    let logs = out.join("slurm");
    let mut s = String::from("#!/bin/bash\n");
    s.push_str(&format!("#SBATCH --job-name=mesofrac-{job}\n#SBATCH --array=0-{}\n", cases - 1));
    s.push_str(&format!("#SBATCH --ntasks=1\n#SBATCH --cpus-per-task={}\n", o.cpus));
    if let Some(p) = &o.partition {
        s.push_str(&format!("#SBATCH --partition={p}\n"));
    }
    if let Some(t) = &o.time {
        s.push_str(&format!("#SBATCH --time={t}\n"));
    }
    // #SBATCH lines are not shell: paths with spaces cannot be quoted there
    let log = logs.join("%A_%a.out").display().to_string();
    if log.contains(char::is_whitespace) {
        return Err(Error::input(format!("--out {}: Slurm log paths cannot contain spaces", out.display())));
    }
    s.push_str(&format!("#SBATCH --output={log}\n"));
    s.push_str(&format!(
        "# Written by `mesofrac sweep --emit slurm`: one task per case (case K = array index K, see\n\
         # {}/plan.json). Submit with `sbatch {}`, then run `{} sweep collect {}`.\n",
        out.display(),
        out.join("slurm.sh").display(),
        exe.display(),
        out.display()
    ));
    s.push_str("set -euo pipefail\n");
    s.push_str(&format!(
        "exec {} sweep {} --out {} --case \"$SLURM_ARRAY_TASK_ID\" --threads \"${{SLURM_CPUS_PER_TASK:-{}}}\" --quiet\n",
        quote(&exe.display().to_string()),
        quote(&file.display().to_string()),
        quote(&out.display().to_string()),
        o.cpus
    ));
    Ok(s)
}

/// Writes `out/slurm.sh` (and the log directory); returns the script path.
pub fn emit(file: &Path, out: &Path, name: &str, cases: usize, o: &SlurmOptions) -> Result<PathBuf> {
    let exe = std::env::current_exe().map_err(|e| Error::input(format!("cannot find the mesofrac executable: {e}")))?;
    let (file, out) = (absolute(file)?, absolute(out)?);
    let text = script(&exe, &file, &out, name, cases, o)?;
    std::fs::create_dir_all(out.join("slurm")).map_err(|e| Error::io(&out.join("slurm"), e))?;
    let path = out.join("slurm.sh");
    atomic_write(&path, text.as_bytes())?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).map_err(|e| Error::io(&path, e))?;
    }
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn script_has_the_array_and_the_task_command() {
        let o = SlurmOptions { partition: Some("short".into()), time: Some("0:30:00".into()), cpus: 2 };
        let s = script(Path::new("/opt/m f/mesofrac"), Path::new("/w/s.toml"), Path::new("/w/out"), "fig 3", 12, &o).unwrap();
        assert!(s.starts_with("#!/bin/bash\n"));
        for l in [
            "#SBATCH --array=0-11",
            "#SBATCH --cpus-per-task=2",
            "#SBATCH --partition=short",
            "#SBATCH --time=0:30:00",
            "#SBATCH --job-name=mesofrac-fig_3",
            "#SBATCH --output=/w/out/slurm/%A_%a.out",
        ] {
            assert!(s.lines().any(|x| x == l), "{l} missing in\n{s}");
        }
        assert!(s.contains("exec '/opt/m f/mesofrac' sweep '/w/s.toml' --out '/w/out' --case \"$SLURM_ARRAY_TASK_ID\""), "{s}");
    }

    #[test]
    fn bad_settings_are_refused() {
        let o = SlurmOptions { partition: Some("a b\n#SBATCH --x".into()), time: None, cpus: 1 };
        assert_eq!(script(Path::new("/e"), Path::new("/f"), Path::new("/o"), "n", 2, &o).unwrap_err().exit_code(), 2);
        let o = SlurmOptions { cpus: 0, ..Default::default() };
        assert!(script(Path::new("/e"), Path::new("/f"), Path::new("/o"), "n", 2, &o).is_err());
        for t in ["banana", "", "1:2:3:4", "1-", "-5", "2:00:x0", "1 h", "1-2:3:4:5"] {
            assert!(check_time(t).is_err(), "{t:?} taken");
        }
        for t in ["30", "30:00", "2:00:00", "1-12", "1-12:30", "1-12:30:00", "UNLIMITED"] {
            assert!(check_time(t).is_ok(), "{t:?} refused");
        }
    }
}
