//! The command line (clap). Exit codes: 0 success, 1 a difference or failed check, 2 bad input.

use crate::error::{Error, Result};
use crate::pipeline::Pipeline;
use crate::run::{self, RunOptions};
use crate::scene::Scene;
use crate::specimen;
use crate::state::BondClass;
use crate::{outln, outp, warnln};
use clap::{Parser, Subcommand};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

#[derive(Parser, Debug)]
#[command(name = "mesofrac", version, about = "2D mesoscale DEM of concrete in dynamic compression, bit-reproducible")]
pub struct Cli {
    #[command(subcommand)]
    pub cmd: Cmd,
}

#[derive(Subcommand, Debug)]
pub enum Cmd {
    /// Simulate a scene: summary.json, curve.csv, pictures, replay/ (manifest, snapshots).
    Run(RunArgs),
    /// Time the standard scene (the reference specimen's make-up at about N particles), dry
    /// and wet: M particle-steps/s per stage and in total, the machine, and a JSON line.
    Bench {
        /// Particles of the standard scene (about; at least 1000).
        #[arg(long, value_name = "N", default_value_t = 17_120)]
        size: usize,
        /// Worker threads (0 = all cores); a comma-separated list (e.g. 1,2) times each count
        /// in turns and reports each one's rate over the first's.
        #[arg(long, default_value = "1")]
        threads: String,
        /// Timed steps (default: about 2e7 particle-steps, at least 20).
        #[arg(long)]
        steps: Option<u64>,
        /// Steps into the loading before timing.
        #[arg(long, default_value_t = 200)]
        warmup: u64,
        /// Only the dry scene.
        #[arg(long, conflicts_with = "wet_only")]
        dry_only: bool,
        /// Only the wet scene.
        #[arg(long)]
        wet_only: bool,
    },
    /// Validate a scene, print the stages it activates and its expected size.
    Check {
        scene: PathBuf,
        /// Refuse specimens whose particle estimate exceeds N (default, and with 0: 5,000,000).
        #[arg(long, value_name = "N", default_value_t = crate::specimen::DEFAULT_MAX_PARTICLES)]
        max_particles: u64,
    },
    /// Recompute a stored run and verify every stored hash (exit 1 at the first mismatch).
    Replay {
        dir: PathBuf,
        /// Start from the snapshot at or before this step instead of regenerating.
        #[arg(long)]
        from: Option<u64>,
        /// Worker threads (0 = those of the original run).
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// Compare two snapshots field by field (exit 0 identical, 1 different).
    Diff {
        a: PathBuf,
        b: PathBuf,
        /// Machine-readable output.
        #[arg(long)]
        json: bool,
    },
    /// Find the first step (and stage) where two runs of the same scene diverge.
    Bisect {
        a: PathBuf,
        b: PathBuf,
        /// Executable that produced run B (default: this one).
        #[arg(long, value_name = "PATH")]
        exe_b: Option<PathBuf>,
        /// Locate the first differing stage within the step.
        #[arg(long)]
        stages: bool,
    },
    /// A study: cases over any scene keys (axes), seeds and zip groups, run locally or as a
    /// Slurm job array; `sweep collect DIR` builds the tables and charts.
    Sweep(SweepArgs),
    /// Steady flow through the fixed specimen's pore network: kappa = Q mu L / (A dp).
    Permeability {
        scene: PathBuf,
        /// Write permeability.json and network.png here.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Pressure drop between the left (inlet) and right (outlet) faces [Pa].
        #[arg(long, default_value_t = 1.0e5)]
        dp: f64,
        /// Find the residual aperture w0 that gives this permeability [m^2].
        #[arg(long, value_name = "KAPPA")]
        calibrate: Option<f64>,
        /// Overwrite what an earlier permeability run wrote in --out.
        #[arg(long)]
        force: bool,
    },
    /// Print the state hash of a snapshot (after validating it).
    Hash { snapshot: PathBuf },
    /// Recompute from a snapshot printing a hash per step or stage (used by bisect).
    #[command(hide = true)]
    Trace {
        dir: PathBuf,
        #[arg(long)]
        snapshot: PathBuf,
        #[arg(long)]
        to: u64,
        #[arg(long)]
        stages: bool,
        #[arg(long)]
        dump: Option<PathBuf>,
        #[arg(long)]
        dump_stage: Option<String>,
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// What accuracy costs: one numerics knob at a time against a fine reference of the same
    /// scene (accuracy.csv, accuracy.md, pareto.png); or with --scaling, ns per particle-step
    /// of the standard scene from 5k to 500k particles (scaling.csv, scaling.md, scaling.png).
    Accuracy(AccuracyArgs),
    /// Build only the specimen: counts per phase, porosity, picture.
    Pack {
        scene: PathBuf,
        /// Output directory (pack.json, specimen.png; never a run directory).
        #[arg(long)]
        out: PathBuf,
        /// Overwrite what an earlier pack wrote in --out.
        #[arg(long)]
        force: bool,
        /// Also write the mesostructure as a segmented grey image (labels.png, pixel size and
        /// grey levels from [specimen.image]) usable as specimen.from_image.
        #[arg(long)]
        label_image: bool,
        /// Refuse specimens whose particle estimate exceeds N (default, and with 0: 5,000,000).
        #[arg(long, value_name = "N", default_value_t = crate::specimen::DEFAULT_MAX_PARTICLES)]
        max_particles: u64,
    },
}

// `mesofrac run` (no doc comment here: the subcommand's help is that of `Cmd::Run`).
#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Scene file (TOML); not needed with --resume.
    pub scene: Option<PathBuf>,
    /// Output directory.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker threads (0 = all cores; at most 4 per core, and at least 16 are allowed);
    /// results do not depend on it. While the run steps, the threads wait actively for work,
    /// so it keeps that many cores busy.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Stop after this many steps in total (profiling).
    #[arg(long)]
    pub steps: Option<u64>,
    /// Overwrite a non-empty output directory.
    #[arg(long)]
    pub force: bool,
    /// Continue the interrupted run in DIR from its last snapshot.
    #[arg(long, value_name = "DIR")]
    pub resume: Option<PathBuf>,
    /// No progress bar and no stage table.
    #[arg(long, short)]
    pub quiet: bool,
    /// Refuse specimens whose particle estimate exceeds N (default, and with 0: 5,000,000).
    #[arg(long, value_name = "N", default_value_t = crate::specimen::DEFAULT_MAX_PARTICLES)]
    pub max_particles: u64,
    /// Write DIR/profile.json (Chrome trace event format: Perfetto, chrome://tracing): a
    /// span per stage per step and per parallel chunk for a window of steps, counters at
    /// every output interval; and DIR/profile_summary.md, the window's stages and loops per
    /// worker as tables. Does not change any result.
    #[arg(long)]
    pub profile: bool,
    /// Steps in the profile's span window.
    #[arg(long, value_name = "K", default_value_t = 100, requires = "profile")]
    pub profile_steps: u64,
    /// First step of the span window (default: the first step the run takes).
    #[arg(long, value_name = "STEP", requires = "profile")]
    pub profile_from: Option<u64>,
}

// `mesofrac accuracy` (the subcommand's help is that of `Cmd::Accuracy`).
#[derive(clap::Args, Debug)]
pub struct AccuracyArgs {
    /// Scene file (TOML); not needed with --scaling.
    pub scene: Option<PathBuf>,
    /// Output directory (finished cases in it are not redone).
    #[arg(long)]
    pub out: PathBuf,
    /// Knobs and optional ladders, e.g. `dt_safety=0.3:0.9,pore_model` (default: all:
    /// dt_safety, density_scaling, adaptive_dt_gain, resolution, pore_model, flow_interval,
    /// pressure_tolerance, pressure_solver, remesh_distance, remesh_check_interval; dry scenes
    /// skip the fluid ones).
    #[arg(long)]
    pub knobs: Option<String>,
    /// Cases run side by side.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Threads of each case (0 = cores / jobs); with --scaling a list, default 1,2.
    #[arg(long)]
    pub threads: Option<String>,
    /// Realizations per case, compared by their means (1 = one run each plus one
    /// noise-floor run of the reference).
    #[arg(long, default_value_t = 1)]
    pub repeats: u64,
    /// Redo finished cases.
    #[arg(long)]
    pub force: bool,
    /// Measure the scaling curve instead of the accuracy ladder.
    #[arg(long)]
    pub scaling: bool,
    /// Dry particle counts of the scaling curve (default 5000,20000,50000,100000,200000,500000).
    #[arg(long, value_name = "LIST")]
    pub sizes: Option<String>,
    /// Wet particle counts of the scaling curve (default: the dry sizes).
    #[arg(long, value_name = "LIST")]
    pub wet_sizes: Option<String>,
    /// Particle-steps timed per scaling point.
    #[arg(long, default_value_t = 2.0e7)]
    pub work: f64,
}

/// `mesofrac sweep FILE --out DIR ...` or `mesofrac sweep collect DIR`.
#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct SweepArgs {
    #[command(subcommand)]
    pub action: Option<SweepAction>,
    /// Sweep file (TOML): base scene, axes, seeds, zip groups, reference (docs/sweeps.md).
    pub file: Option<PathBuf>,
    /// Sweep directory: plan.json, cases/<id>/ run directories, tables, charts.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Cases run at once; the threads are split between them. Results do not depend on it.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Threads in total (0 = all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Run only case K (its index in plan.json; what a Slurm array task runs).
    #[arg(long, value_name = "K")]
    pub case: Option<usize>,
    /// Redo finished cases.
    #[arg(long)]
    pub force: bool,
    /// Write a job-array script (DIR/slurm.sh) instead of running.
    #[arg(long, value_enum, value_name = "ENGINE")]
    pub emit: Option<EmitEngine>,
    /// Slurm partition (#SBATCH --partition).
    #[arg(long, requires = "emit")]
    pub partition: Option<String>,
    /// Slurm time limit per task, e.g. 2:00:00 (#SBATCH --time).
    #[arg(long, requires = "emit")]
    pub time: Option<String>,
    /// CPUs per Slurm task; each case runs on that many threads.
    #[arg(long, requires = "emit", default_value_t = 1)]
    pub cpus: u32,
    /// No progress bar and no per-case lines.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Cluster engines for `--emit`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum EmitEngine {
    Slurm,
}

#[derive(Subcommand, Debug)]
pub enum SweepAction {
    /// Tables (results.csv, points.csv, results.md) and charts from the finished cases of DIR;
    /// exit 1 if some are missing or failed (after writing what it can).
    Collect { dir: PathBuf },
}

/// Parses argv, runs the command, prints errors; returns the exit code.
pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return code;
        }
    };
    let code = match dispatch(cli) {
        Ok(code) => code,
        Err(e) => {
            warnln!("mesofrac: {e}");
            e.exit_code()
        }
    };
    // a warning or the error message itself could not be written: the user did not see it
    if code == 0 && crate::console::stderr_failed() { 2 } else { code }
}

/// Runs one subcommand; Ok is its exit code.
fn dispatch(cli: Cli) -> Result<i32> {
    match cli.cmd {
        Cmd::Run(a) => run_or_resume(a),
        Cmd::Bench { size, threads, steps, warmup, dry_only, wet_only } => {
            if steps == Some(0) {
                return Err(Error::input("--steps 0; allowed: at least 1 timed step"));
            }
            let threads = thread_counts("--threads", &threads)?;
            let o = crate::bench::BenchOptions { size, threads, steps, warmup, dry: !wet_only, wet: !dry_only, ..Default::default() };
            bench(&o)
        }
        Cmd::Check { scene, max_particles } => check(&scene, max_particles),
        Cmd::Replay { dir, from, threads } => replay(&dir, from, threads),
        Cmd::Diff { a, b, json } => diff(&a, &b, json),
        Cmd::Bisect { a, b, exe_b, stages } => bisect(&a, &b, exe_b.as_deref(), stages),
        Cmd::Sweep(a) => sweep(a),
        Cmd::Permeability { scene, out, dp, calibrate, force } => permeability(&scene, out.as_deref(), dp, calibrate, force),
        Cmd::Hash { snapshot } => {
            let (h, _) = crate::replay::snapshot::read(&snapshot)?;
            outln!("{}", crate::replay::snapshot::hash_hex(&h));
            Ok(0)
        }
        Cmd::Trace { dir, snapshot, to, stages, dump, dump_stage, threads } => {
            for l in crate::run::bisect::trace(&dir, &snapshot, to, stages, dump, dump_stage, threads)? {
                outln!("{l}");
            }
            Ok(0)
        }
        Cmd::Pack { scene, out, force, label_image, max_particles } => pack(&scene, &out, force, label_image, max_particles),
        Cmd::Accuracy(a) if a.scaling => scaling(a),
        Cmd::Accuracy(a) => accuracy(a),
    }
}

/// `mesofrac run SCENE --out DIR` or `mesofrac run --resume DIR`; the exit code is 128 + the
/// signal that stopped the run, if one did (the shell's convention).
fn run_or_resume(a: RunArgs) -> Result<i32> {
    let progress = !a.quiet && std::io::stderr().is_terminal();
    if a.profile && a.profile_steps == 0 {
        return Err(Error::input("--profile-steps 0; allowed: at least 1 step"));
    }
    let profile = a.profile.then_some(crate::profile::trace::TraceOptions { steps: a.profile_steps, from: a.profile_from });
    let mut opts = RunOptions {
        threads: a.threads,
        steps: a.steps,
        force: a.force,
        progress,
        verbose: !a.quiet,
        signals: true,
        max_particles: a.max_particles,
        profile,
        ..Default::default()
    };
    let (s, dir) = if let Some(dir) = a.resume {
        if a.scene.is_some() || a.out.is_some() {
            return Err(Error::input("run --resume DIR continues DIR with its own scene; do not give SCENE or --out"));
        }
        opts.out = dir.clone();
        (run::resume(&dir, &opts)?, dir)
    } else {
        let scene = a.scene.ok_or_else(|| Error::input("run: give a SCENE file (or --resume DIR)"))?;
        let out = a.out.ok_or_else(|| Error::input("run: --out DIR is required"))?;
        for w in Scene::load(&scene)?.warnings() {
            warnln!("mesofrac: warning: {w}");
        }
        opts.out = out.clone();
        (run::run(&scene, &opts)?, out)
    };
    report_run(&s, &dir, a.quiet)?;
    Ok(s.signal.map_or(0, |sig| 128 + sig))
}

/// `mesofrac replay DIR`: exit 1 at the first stored hash that does not match.
fn replay(dir: &Path, from: Option<u64>, threads: usize) -> Result<i32> {
    let o = crate::run::verify::replay(dir, from, threads)?;
    for w in &o.warnings {
        crate::warnln!("mesofrac: warning: {w}");
    }
    match o.mismatch {
        None => {
            outln!("replay {}: all {} stored hashes match", dir.display(), o.verified);
            Ok(0)
        }
        Some((step, report)) => {
            let at = if step == crate::run::verify::NO_STEP { "in the stored records".to_string() } else { format!("at step {step}") };
            outln!("replay {}: MISMATCH {at} (after {} matching hashes)\n{report}", dir.display(), o.verified);
            Ok(1)
        }
    }
}

/// `mesofrac diff A B`: exit 0 identical, 1 different.
fn diff(a: &Path, b: &Path, json: bool) -> Result<i32> {
    let (ha, sa) = crate::replay::snapshot::read(a)?;
    let (hb, sb) = crate::replay::snapshot::read(b)?;
    let d = crate::replay::diff::diff_states(&sa, &sb);
    let same_scene = ha.scene_hash == hb.scene_hash;
    if !same_scene && !json {
        outln!("note: the snapshots belong to different scenes (their scene hashes differ)");
    }
    if json {
        let v = serde_json::json!({ "identical": d.is_empty(), "same_scene": same_scene, "fields": d });
        outln!("{}", serde_json::to_string_pretty(&v).unwrap_or_default());
    } else if d.is_empty() {
        outln!("identical");
    } else {
        outp!("{}", crate::replay::diff::render(&d));
    }
    Ok(if d.is_empty() { 0 } else { 1 })
}

/// `mesofrac bisect A B`: exit 1 when the runs diverge, naming the first step (and stage).
fn bisect(a: &Path, b: &Path, exe_b: Option<&Path>, stages: bool) -> Result<i32> {
    match crate::run::bisect::bisect(a, b, exe_b, stages)? {
        None => {
            outln!("no divergence: every common stored hash agrees");
            Ok(0)
        }
        Some(d) => {
            match &d.stage {
                Some(st) => outln!("first divergence at step {}, stage {st}", d.step),
                None => outln!("first divergence at step {}", d.step),
            }
            outp!("{}", d.report);
            Ok(1)
        }
    }
}

/// `mesofrac permeability SCENE`: the permeability and the network it was measured on.
fn permeability(scene: &Path, out: Option<&Path>, dp: f64, calibrate: Option<f64>, force: bool) -> Result<i32> {
    let r = crate::permeameter::run(scene, out, dp, calibrate, force)?;
    outln!(
        "kappa = {:.4e} m^2 ({} cells, {} channels, {} model, w0 = {:.4e} m, dp = {} Pa)",
        r.kappa_m2,
        r.cells,
        r.channels,
        r.pore_model,
        r.residual_aperture,
        r.pressure_drop_pa
    );
    Ok(0)
}

/// `mesofrac accuracy --scaling --out DIR`: the scaling curve of the standard scene.
fn scaling(a: AccuracyArgs) -> Result<i32> {
    if a.scene.is_some() || a.knobs.is_some() {
        return Err(Error::input("accuracy --scaling uses the standard scene; do not give SCENE or --knobs"));
    }
    let sizes = list("--sizes", a.sizes.as_deref(), &crate::accuracy::scaling::SIZES)?;
    let wet_sizes = list("--wet-sizes", a.wet_sizes.as_deref(), &sizes)?;
    // the standard scene's smallest make-up, as in bench --size
    let min = crate::bench::MIN_SIZE;
    for (flag, v) in [("--sizes", &sizes), ("--wet-sizes", &wet_sizes)] {
        if let Some(n) = v.iter().find(|&&n| n < min) {
            return Err(Error::input(format!("{flag}: {n}; allowed: particle counts of at least {min}")));
        }
    }
    let threads = list("--threads", a.threads.as_deref(), &[1, 2])?;
    if !(a.work.is_finite() && a.work > 0.0) {
        return Err(Error::input(format!("--work {}; allowed: a particle-step count > 0", a.work)));
    }
    let o = crate::accuracy::scaling::Options { out: a.out.clone(), sizes, wet_sizes, threads, work: a.work };
    crate::accuracy::scaling::scaling(&o)?;
    outp!("{}", std::fs::read_to_string(a.out.join("scaling.md")).unwrap_or_default());
    Ok(0)
}

/// `mesofrac accuracy SCENE --out DIR`: one numerics knob at a time against a fine reference.
fn accuracy(a: AccuracyArgs) -> Result<i32> {
    let scene = a.scene.ok_or_else(|| Error::input("accuracy: give a SCENE file (or --scaling)"))?;
    let threads = match a.threads.as_deref() {
        None => 0,
        Some(t) => t.parse::<usize>().map_err(|_| Error::input(format!("--threads {t}; allowed: a thread count (0 = cores / jobs)")))?,
    };
    let exe = std::env::current_exe().map_err(|e| Error::input(format!("cannot find the mesofrac executable: {e}")))?;
    let out = a.out;
    let opts = crate::accuracy::Options { out: out.clone(), knobs: a.knobs, jobs: a.jobs, threads, repeats: a.repeats, force: a.force, exe };
    let rows = crate::accuracy::accuracy(&scene, &opts)?;
    outp!("{}", std::fs::read_to_string(out.join("accuracy.md")).unwrap_or_default());
    outln!("{} cases; results in {}", rows.len(), out.display());
    Ok(0)
}

/// A comma-separated list of counts (`default` when absent); exit 2 naming the option.
fn list(opt: &str, text: Option<&str>, default: &[usize]) -> Result<Vec<usize>> {
    let Some(t) = text else { return Ok(default.to_vec()) };
    let v: Vec<usize> = t
        .split(',')
        .map(|x| x.trim().parse::<usize>().ok().filter(|&n| n > 0))
        .collect::<Option<_>>()
        .ok_or_else(|| Error::input(format!("{opt} {t}; allowed: a comma-separated list of counts > 0")))?;
    Ok(v)
}

/// `--threads` of bench: one count (0 = all cores), or a comma-separated list of counts > 0
/// without repeats; exit 2 naming the option.
fn thread_counts(opt: &str, text: &str) -> Result<Vec<usize>> {
    if let Ok(t) = text.trim().parse::<usize>() {
        return Ok(vec![t]);
    }
    let v = list(opt, Some(text), &[])?;
    if (1..v.len()).any(|k| v[..k].contains(&v[k])) {
        return Err(Error::input(format!("{opt} {text}; allowed: each count once")));
    }
    Ok(v)
}

fn bench(o: &crate::bench::BenchOptions) -> Result<i32> {
    let m = crate::profile::Machine::detect();
    outln!("machine: {} ({} cores, load average {:.2})", m.cpu_model, m.cores, m.load_average);
    let report = crate::bench::bench(o, |r, s| {
        for r in r {
            outp!("{}", crate::bench::render_scene(r));
        }
        for s in s {
            outln!("{}", crate::bench::render_scaling(s));
        }
        Ok(())
    })?;
    outln!("{}", serde_json::to_string(&report).map_err(|e| Error::check(e.to_string()))?);
    Ok(0)
}

fn sweep(a: SweepArgs) -> Result<i32> {
    if let Some(SweepAction::Collect { dir }) = a.action {
        let r = crate::sweep::collect::collect(&dir)?;
        print_sweep_report(&r, &dir)?;
        return Ok(crate::sweep::report_exit(&r));
    }
    let file = a.file.ok_or_else(|| Error::input("sweep: give a sweep FILE (or: sweep collect DIR)"))?;
    let out = a.out.ok_or_else(|| Error::input("sweep: --out DIR is required"))?;
    if a.jobs == 0 {
        return Err(Error::input("--jobs 0: allowed: at least 1 case at a time"));
    }
    if a.case.is_some() && a.emit.is_some() {
        return Err(Error::input("--case and --emit exclude each other"));
    }
    let progress = !a.quiet && a.case.is_none() && std::io::stderr().is_terminal();
    let opts = crate::sweep::SweepOptions {
        out: out.clone(),
        exec: crate::sweep::exec::ExecOptions { jobs: a.jobs, threads: a.threads, force: a.force, quiet: a.quiet, progress },
        case: a.case,
        slurm: a.emit.map(|_| crate::sweep::slurm::SlurmOptions { partition: a.partition, time: a.time, cpus: a.cpus }),
        signals: true,
    };
    let (code, report) = crate::sweep::sweep(&file, &opts)?;
    if let (Some(r), false) = (report, a.quiet) {
        print_sweep_report(&r, &out)?;
    }
    Ok(code)
}

/// The points table of results.md and a count of the cases on stdout; the unfinished cases on
/// stderr.
fn print_sweep_report(r: &crate::sweep::collect::Report, dir: &Path) -> Result<()> {
    let md = std::fs::read_to_string(dir.join("results.md")).unwrap_or_default();
    // the points table (the per-case table is in results.md)
    outp!("{}", md.split("\n## Cases").next().unwrap_or(""));
    let (miss, fail) = (r.missing(), r.failed());
    let finished = r.plan.cases.len() - miss.len() - fail.len();
    let (ns, nm) = (r.no_strength().len(), r.no_modulus().len());
    let without = match (ns, nm) {
        (0, 0) => String::new(),
        _ => format!(" ({ns} without a strength, {nm} without a modulus: see results.md)"),
    };
    outln!("\n{} cases: {finished} finished{without}, {} missing, {} failed; results in {}", r.plan.cases.len(), miss.len(), fail.len(), dir.display());
    for k in miss.iter().chain(&fail) {
        warnln!("sweep: case {k} ({}) is not finished", r.plan.cases[*k].id);
    }
    Ok(())
}

fn report_run(s: &crate::output::summary::Summary, out: &Path, quiet: bool) -> Result<()> {
    if let Some(w) = crate::output::inertia::warning(s.density_scaling, s.stress_imbalance_pre_peak) {
        warnln!("mesofrac: warning: {w}");
    }
    if let Some(w) = crate::output::inertia::added_mass_warning(s.adaptive_dt_gain, s.added_mass_fraction) {
        warnln!("mesofrac: warning: {w}");
    }
    if quiet {
        return Ok(());
    }
    let strength = match (s.strength_mpa, s.strain_at_peak) {
        (Some(f), Some(e)) => format!("strength {f:.2} MPa at strain {e:.4}"),
        _ => "no strength (no step at dynamic balance)".to_string(),
    };
    let modulus = s.modulus_gpa.map_or("modulus not measured".to_string(), |m| format!("modulus {m:.2} GPa"));
    outln!("{}: {strength}, {modulus}; {} steps of {:.3e} s; {}; {:.1} s wall", s.name, s.steps, s.dt, s.stop_reason, s.wall_seconds);
    outln!(
        "broken bonds: ITZ {} / {}, mortar {} / {}, aggregate {} / {}",
        s.broken_itz,
        s.bonds_itz,
        s.broken_mortar,
        s.bonds_mortar,
        s.broken_aggregate,
        s.bonds_aggregate
    );
    outln!("results in {}", out.display());
    Ok(())
}

fn check(path: &Path, max_particles: u64) -> Result<i32> {
    let mut scene = Scene::load(path)?;
    scene.max_particles = max_particles;
    let sp = specimen::build(&scene)?;
    let job = crate::run::Job::start_with(scene.clone(), String::new(), &sp)?;
    let state = &job.state;
    let stages = Pipeline::stages_for(&scene, state);
    outln!("scene {} is valid: {}", path.display(), scene.name);
    outln!("stages: {}", stages.iter().map(|s| s.name()).collect::<Vec<_>>().join(" -> "));
    let rep = sp.report();
    let c = &state.counters;
    let h = state.plates.height0();
    let steps_max = (scene.loading.max_strain * h / (scene.loading.strain_rate * h * c.dt)).ceil();
    outln!(
        "specimen: {} particles ({} mortar, {} aggregate), {} aggregates, {} macropores; bonds {} (mortar {}, ITZ {}, aggregate {})",
        rep.particles,
        rep.mortar_particles,
        rep.aggregate_particles,
        rep.aggregates,
        rep.macropores,
        c.bonds_initial.iter().sum::<u64>(),
        c.bonds_initial(BondClass::Mortar),
        c.bonds_initial(BondClass::Itz),
        c.bonds_initial(BondClass::Aggregate)
    );
    outln!(
        "interaction list: {} entries ({} bonds, {} candidates within the Verlet skin)",
        state.interactions.len(),
        state.interactions.intact_bonds(),
        state.interactions.len() - state.interactions.intact_bonds()
    );
    outln!("dt = {:.3e} s; at most {} steps to max_strain {}; thickness {:.3e} m", c.dt, steps_max, scene.loading.max_strain, state.thickness);
    if scene.numerics.adaptive_dt_gain > 1.0 {
        let (added, n) = crate::specimen::added_mass(&scene, &state.particles);
        outln!("adaptive density scaling: dt gain {}, {n} particles made heavier, particle mass +{:.2} %", scene.numerics.adaptive_dt_gain, 100.0 * added);
    }
    outln!("numerics: {}", scene.numerics.describe());
    for w in scene.warnings() {
        outln!("warning: {w}");
    }
    if job.wet() {
        let net = &state.fluid.network;
        outln!(
            "pore network: {} cells, {} channels ({:.2} / {:.2} per particle), fluid volume {:.3e} m^3",
            net.n_cells(),
            net.n_channels(),
            net.n_cells() as f64 / state.particles.len() as f64,
            net.n_channels() as f64 / state.particles.len() as f64,
            net.total_volume()
        );
    }
    Ok(0)
}

/// Refuses a `pack --out` directory where pack would overwrite what it did not write: a run
/// directory (its specimen.png belongs to the run, even with --force), or, without --force,
/// any of the files pack writes.
fn check_pack_dir(out: &Path, force: bool, label_image: bool) -> Result<()> {
    crate::files::refuse_non_directory(out)?;
    if out.join("replay").join("scene.toml").exists() {
        return Err(Error::input(format!(
            "--out {}: is a run directory; pack does not overwrite a run's files (not even with --force); choose another directory",
            out.display()
        )));
    }
    let mut names = vec!["pack.json", "specimen.png"];
    if label_image {
        names.push("labels.png");
    }
    if let Some(n) = names.iter().find(|n| out.join(n).exists())
        && !force
    {
        return Err(Error::input(format!("{} exists; pass --force to overwrite", out.join(n).display())));
    }
    Ok(())
}

fn pack(path: &Path, out: &Path, force: bool, label_image: bool, max_particles: u64) -> Result<i32> {
    let mut scene = Scene::load(path)?;
    scene.max_particles = max_particles;
    check_pack_dir(out, force, label_image)?;
    let sp = specimen::build(&scene)?;
    let rep = sp.report();
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let _lock = crate::runlock::acquire(out)?;
    check_pack_dir(out, force, label_image)?;
    let json = serde_json::to_string_pretty(&rep).map_err(|e| Error::check(e.to_string()))?;
    crate::output::atomic_write(&out.join("pack.json"), json.as_bytes())?;
    crate::output::pictures::specimen_picture(&out.join("specimen.png"), &sp)?;
    if label_image {
        let img = specimen::label_image(&sp, scene.specimen.image.pixel_size)?;
        let p = out.join("labels.png");
        img.write_png(&p, specimen::levels(&scene)).map_err(|e| Error::io(&p, e))?;
        let f = img.fractions();
        warnln!("labels.png: {} x {} px, pore {:.4}, mortar {:.4}, aggregate {:.4}", img.width, img.height, f[0], f[1], f[2]);
    }
    outln!("{json}");
    Ok(0)
}
