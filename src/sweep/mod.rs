//! `mesofrac sweep`: studies as commands. A sweep file names a base scene, axes by dotted
//! scene key, seeds, zip groups and the DIF reference; every case is an ordinary run
//! directory; cases run locally (`--jobs N`) or as a Slurm job array (`--emit slurm`), and
//! `sweep collect` builds the tables and charts. Format and examples: docs/sweeps.md.
//!
//! ```toml
//! scene = "../scenes/dry_100.toml"       # base scene, relative to this file
//! name = "rate x factor"                 # optional (default: the file stem)
//! seeds = [42, 7, 123]                   # optional (default: the base scene's seed)
//! "loading.strain_rate" = [10.0, 50.0, 100.0]   # an axis: any scene key, a list of values
//! "aggregate.model" = ["rigid", "breakable"]
//! "aggregate.strength_factor" = [1.0, 2.0]
//! zip = [["aggregate.model", "aggregate.strength_factor"]]   # values that go together
//! [set]                                  # single values applied to every case
//! "specimen.width" = 0.02
//! [reference]                            # DIF reference: a given f_c ...
//! strength_mpa = 36.0
//! # ... or a run per seed (and per value of the axes it keeps) with these keys changed:
//! # overrides = { "loading.strain_rate" = 1.0 }
//! ```
//!
//! Sweep directory: `plan.json` (the cases, in order), `cases/<id>/` (run directories),
//! `results.csv`, `points.csv`, `results.md`, charts (`strength_vs_<axis>.png`,
//! `dif_vs_rate.png`), and with `--emit slurm` `slurm.sh` and `slurm/` (task logs).

pub mod collect;
pub mod dif;
pub mod exec;
pub mod plan;
pub mod plots;
pub mod slurm;
pub mod spec;

use crate::error::{Error, Result};
use crate::output::atomic_write;
use crate::{outln, warnln};
use std::path::{Path, PathBuf};

/// Options of `mesofrac sweep FILE`.
#[derive(Clone, Debug)]
pub struct SweepOptions {
    pub out: PathBuf,
    pub exec: exec::ExecOptions,
    /// Run only this case (plan index; a Slurm array task).
    pub case: Option<usize>,
    /// Write a Slurm job-array script instead of running.
    pub slurm: Option<slurm::SlurmOptions>,
    /// Stop cleanly on SIGINT / SIGTERM (the `sweep` command; see [`crate::interrupt`]).
    pub signals: bool,
}

/// Checks the output directory and writes plan.json (only if it changed).
fn prepare_out(out: &Path, plan: &plan::Plan, force: bool) -> Result<()> {
    crate::files::refuse_non_directory(out)?;
    let plan_path = out.join("plan.json");
    // entries a sweep itself makes first (several `--case` tasks may start at once on a new
    // directory): the cases folder and plan.json or its temporary
    let ours = |n: &str| n == "cases" || n == "plan.json" || n.starts_with(".plan.json.tmp");
    let foreign = std::fs::read_dir(out).map(|r| r.flatten().any(|e| !ours(&e.file_name().to_string_lossy()))).unwrap_or(false);
    if foreign && !plan_path.exists() && !force {
        return Err(Error::input(format!(
            "--out {}: not empty and not a sweep directory (no plan.json); choose another directory or pass --force",
            out.display()
        )));
    }
    std::fs::create_dir_all(out.join("cases")).map_err(|e| Error::io(out, e))?;
    let json = serde_json::to_string_pretty(plan).map_err(|e| Error::check(e.to_string()))? + "\n";
    if std::fs::read_to_string(&plan_path).ok().as_deref() != Some(json.as_str()) {
        atomic_write(&plan_path, json.as_bytes())?;
    }
    Ok(())
}

/// Case directories under `out/cases/` that are not in the plan (kept, reported).
fn strays(out: &Path, plan: &plan::Plan) -> usize {
    let ids: std::collections::BTreeSet<&str> = plan.cases.iter().map(|c| c.id.as_str()).collect();
    std::fs::read_dir(out.join("cases")).map(|r| r.flatten().filter(|e| !ids.contains(e.file_name().to_string_lossy().as_ref())).count()).unwrap_or(0)
}

/// `mesofrac sweep FILE --out DIR ...`; returns the exit code (1 when a case failed or is
/// missing after the run) and, for a whole local sweep, the collected report. Every case is
/// validated before anything runs or is written.
pub fn sweep(file: &Path, o: &SweepOptions) -> Result<(i32, Option<collect::Report>)> {
    let spec = spec::SweepSpec::load(file)?;
    let ex = plan::expand(&spec)?;
    let n = ex.plan.cases.len();
    if let Some(k) = o.case
        && k >= n
    {
        return Err(Error::input(format!("--case {k}: allowed: a case index in 0..{n} (this sweep has {n} cases)")));
    }
    if let Some(s) = &o.slurm {
        // validate the settings before writing anything
        slurm::script(Path::new("/"), Path::new("/"), Path::new("/"), &ex.plan.name, n, s)?;
    }
    prepare_out(&o.out, &ex.plan, o.exec.force)?;
    if let Some(s) = &o.slurm {
        let path = slurm::emit(file, &o.out, &ex.plan.name, n, s)?;
        for c in &ex.plan.cases {
            outln!("{:>4}  {}", c.index, c.id);
        }
        outln!("{n} cases; job array written to {}\nsubmit: sbatch {}\nafterwards: mesofrac sweep collect {}", path.display(), path.display(), o.out.display());
        return Ok((0, None));
    }
    let which: Vec<usize> = match o.case {
        Some(k) => vec![k],
        None => (0..n).collect(),
    };
    if o.signals {
        crate::interrupt::install();
    }
    let outcomes = exec::run_cases(&o.out, &ex, &which, &o.exec)?;
    let failed = outcomes.iter().filter(|(_, r)| matches!(r, exec::Outcome::Failed(_))).count();
    // stopped by a signal: the shell convention 128 + its number, after the tables
    let code = |c: i32| crate::interrupt::pending().map_or(c, |sig| 128 + sig);
    if o.case.is_some() {
        return Ok((code(if failed > 0 { 1 } else { 0 }), None));
    }
    let stray = strays(&o.out, &ex.plan);
    if stray > 0 && !o.exec.quiet {
        warnln!("sweep: {stray} case directories in {} are not in this plan (kept)", o.out.join("cases").display());
    }
    let report = collect::collect_plan(&o.out, ex.plan)?;
    Ok((code(report_exit(&report)), Some(report)))
}

/// Exit code of a collected sweep: 1 when a case is missing or failed.
pub fn report_exit(r: &collect::Report) -> i32 {
    if r.missing().is_empty() && r.failed().is_empty() { 0 } else { 1 }
}
