//! The accuracy table: per case the results, their relative errors against the reference, and
//! the cost (wall time, steps, peak memory); written as `accuracy.csv`, `accuracy.md` and
//! `pareto.png`.
//!
//! Errors are signed relative differences (case - reference) / |reference|. Pore pressures are
//! compared as gauge pressures p - p0 (absolute pressures differ from p0 = 0.1 MPa by a few
//! per mille in a drained specimen, so a relative error of the absolute value says nothing).

use super::runner::{CasePaths, CaseRecord};
use super::{Case, NOISE};
use crate::error::{Error, Result};
use crate::output::atomic_write;
use crate::output::plot::{self, PlotSpec, Series, Style};
use crate::scene::{P0, Scene};
use std::path::Path;

/// One row of the table.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub id: String,
    /// Knob name, "reference" or "noise".
    pub knob: String,
    pub value: String,
    pub status: String,
    /// This case is the reference run (the reference itself or a knob value equal to it).
    pub is_reference: bool,
    /// Realizations averaged.
    pub repeats: usize,
    /// Mean over the realizations.
    pub strength_mpa: f64,
    /// Standard deviation of one realization's f_c (NaN with one realization) [MPa].
    pub strength_std_mpa: f64,
    pub strain_at_peak: f64,
    pub modulus_gpa: f64,
    /// NaN for dry runs.
    pub max_pore_pressure_mpa: f64,
    pub mean_pore_pressure_mpa: f64,
    /// Signed relative errors against the reference (NaN where undefined).
    pub err_strength: f64,
    pub err_strain_at_peak: f64,
    pub err_modulus: f64,
    pub err_max_pore_pressure: f64,
    pub err_mean_pore_pressure: f64,
    /// Wall time of the case's process [s].
    pub wall_seconds: f64,
    pub steps: u64,
    pub dt: f64,
    pub particles: u64,
    pub max_rss_mib: f64,
    pub threads: usize,
    /// Inertial measure (`output::inertia`), mean over the realizations.
    pub stress_imbalance: f64,
}

/// One finished run: its record and summary (Null when it failed).
fn read_run(p: &CasePaths) -> Result<(CaseRecord, serde_json::Value)> {
    let rec: CaseRecord = p.finished().ok_or_else(|| Error::check(format!("run {} has no record {}", p.run.display(), p.record.display())))?;
    let sum_path = p.run.join("summary.json");
    let s = if rec.status == "ok" {
        let t = std::fs::read_to_string(&sum_path).map_err(|e| Error::io(&sum_path, e))?;
        serde_json::from_str(&t).map_err(|e| Error::check(format!("{}: {e}", sum_path.display())))?
    } else {
        serde_json::Value::Null
    };
    Ok((rec, s))
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// Sample standard deviation (NaN for fewer than two values).
fn std_dev(v: &[f64]) -> f64 {
    if v.len() < 2 {
        return f64::NAN;
    }
    let m = mean(v);
    (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

/// Results of one finished case: means over its realizations (NaN when one failed), the
/// mean wall time of one realization, the largest memory.
fn read_case(c: &Case, dir: &Path) -> Result<Row> {
    let runs: Vec<(CaseRecord, serde_json::Value)> = c.runs.iter().map(|(name, _)| read_run(&CasePaths::new(dir, name))).collect::<Result<_>>()?;
    let f = |k: &str| -> Vec<f64> { runs.iter().map(|(_, s)| s[k].as_f64().unwrap_or(f64::NAN)).collect() };
    let status = runs.iter().map(|(r, _)| r.status.clone()).find(|s| s != "ok").unwrap_or_else(|| "ok".into());
    let walls: Vec<f64> = runs.iter().map(|(r, _)| r.wall_seconds).collect();
    Ok(Row {
        id: c.id.clone(),
        knob: label(c),
        value: c.value.clone(),
        status,
        is_reference: c.is_reference,
        repeats: runs.len(),
        strength_mpa: mean(&f("strength_mpa")),
        strength_std_mpa: std_dev(&f("strength_mpa")),
        strain_at_peak: mean(&f("strain_at_peak")),
        modulus_gpa: mean(&f("modulus_gpa")),
        max_pore_pressure_mpa: mean(&f("max_pore_pressure_mpa")),
        mean_pore_pressure_mpa: mean(&f("mean_pore_pressure_mpa")),
        err_strength: f64::NAN,
        err_strain_at_peak: f64::NAN,
        err_modulus: f64::NAN,
        err_max_pore_pressure: f64::NAN,
        err_mean_pore_pressure: f64::NAN,
        wall_seconds: mean(&walls),
        steps: runs[0].1["steps"].as_u64().unwrap_or(0),
        dt: runs[0].1["dt"].as_f64().unwrap_or(f64::NAN),
        particles: runs[0].1["particles"].as_u64().unwrap_or(0),
        max_rss_mib: runs.iter().map(|(r, _)| r.max_rss_kib).max().unwrap_or(0) as f64 / 1024.0,
        threads: runs[0].0.threads,
        stress_imbalance: mean(&f("stress_imbalance_pre_peak")),
    })
}

/// Knob name, or the id of the reference and noise cases.
fn label(c: &Case) -> String {
    c.knob.map_or(c.id.clone(), |k| k.name().to_string())
}

fn rel(x: f64, r: f64) -> f64 {
    if r != 0.0 {
        (x - r) / r.abs()
    } else if x == r {
        0.0
    } else {
        f64::NAN
    }
}

/// Rows of every case (knob values equal to the reference take the reference's results),
/// with their errors.
pub fn collect(cases: &[Case], dir: &Path) -> Result<Vec<Row>> {
    let reference = read_case(&cases[0], dir)?;
    let mut rows = Vec::new();
    for c in cases {
        let mut r = if c.is_reference { Row { id: c.id.clone(), knob: label(c), value: c.value.clone(), ..reference.clone() } } else { read_case(c, dir)? };
        let gauge = |p: f64| p - P0 * 1e-6;
        r.err_strength = rel(r.strength_mpa, reference.strength_mpa);
        r.err_strain_at_peak = rel(r.strain_at_peak, reference.strain_at_peak);
        r.err_modulus = rel(r.modulus_gpa, reference.modulus_gpa);
        r.err_max_pore_pressure = rel(gauge(r.max_pore_pressure_mpa), gauge(reference.max_pore_pressure_mpa));
        r.err_mean_pore_pressure = rel(gauge(r.mean_pore_pressure_mpa), gauge(reference.mean_pore_pressure_mpa));
        rows.push(r);
    }
    Ok(rows)
}

/// accuracy.csv, accuracy.md and pareto.png in `out`.
pub fn write(out: &Path, base: &Scene, rows: &[Row], repeats: u64) -> Result<()> {
    let mut csv = String::from(
        "id,knob,value,status,repeats,strength_mpa,strength_std_mpa,strain_at_peak,modulus_gpa,max_pore_pressure_mpa,mean_pore_pressure_mpa,err_strength,err_strain_at_peak,err_modulus,err_max_pore_pressure,err_mean_pore_pressure,wall_seconds,steps,dt_s,particles,max_rss_mib,threads,stress_imbalance_pre_peak\n",
    );
    for r in rows {
        csv.push_str(&format!(
            "{},{},{},\"{}\",{},{},{},{},{},{},{},{},{},{},{},{},{:.3},{},{:e},{},{:.1},{},{}\n",
            r.id,
            r.knob,
            r.value,
            r.status.replace('"', "'"),
            r.repeats,
            r.strength_mpa,
            r.strength_std_mpa,
            r.strain_at_peak,
            r.modulus_gpa,
            r.max_pore_pressure_mpa,
            r.mean_pore_pressure_mpa,
            r.err_strength,
            r.err_strain_at_peak,
            r.err_modulus,
            r.err_max_pore_pressure,
            r.err_mean_pore_pressure,
            r.wall_seconds,
            r.steps,
            r.dt,
            r.particles,
            r.max_rss_mib,
            r.threads,
            r.stress_imbalance
        ));
    }
    atomic_write(&out.join("accuracy.csv"), csv.as_bytes())?;
    atomic_write(&out.join("accuracy.md"), markdown(base, rows, repeats).as_bytes())?;
    let p = out.join("pareto.png");
    pareto_plot(rows, &format!("accuracy against cost: {}", base.name)).save_png(&p).map_err(|e| Error::io(&p, e))
}

/// Percentage text of a signed relative error ("-" where undefined).
fn pct(e: f64) -> String {
    if e.is_finite() { format!("{:+.2}", 100.0 * e) } else { "-".into() }
}

fn markdown(base: &Scene, rows: &[Row], repeats: u64) -> String {
    let r = crate::presets::REFERENCE;
    let wet = rows.iter().any(|r| r.max_pore_pressure_mpa.is_finite());
    let mut md = format!(
        "# Accuracy against cost: {}\n\nReference setting: dt_safety {}, flow_interval {}, pressure_solver {}, pressure_tolerance {:e}, remesh_distance {}, remesh_check_interval {}, density_scaling 1, adaptive_dt_gain 1 (the \"reference\" preset); one knob at a time moves away from it. Errors are signed, in % of the reference{}. Wall time is the case's whole process (specimen generation included) on the threads given, on whatever else the machine was running; peak memory is the process's resident set.\n\n",
        base.name,
        r.dt_safety,
        r.flow_interval,
        r.pressure_solver.name(),
        r.pressure_tolerance,
        r.remesh_distance,
        r.remesh_check_interval,
        if wet { "; pore pressures as gauge pressure p - p0" } else { "" }
    );
    if repeats > 1 {
        // pooled over the cases that ran: the scatter of one run, relative to its case's mean
        let rel: Vec<f64> = rows
            .iter()
            .filter(|r| (!r.is_reference || r.knob == "reference") && r.strength_std_mpa.is_finite() && r.strength_mpa > 0.0)
            .map(|r| (r.strength_std_mpa / r.strength_mpa).powi(2))
            .collect();
        let pooled = (rel.iter().sum::<f64>() / rel.len().max(1) as f64).sqrt();
        md.push_str(&format!(
            "Every case is the mean of {repeats} realizations (realization j has dt_safety x (1 - j {step:e}); fracture is chaotic). Scatter of one run's f_c (standard deviation, pooled over the cases): {:.2} %; the standard error of a difference of two {repeats}-run means is then {:.2} %. Knob errors of that size are not effects of the knob.\n\n",
            100.0 * pooled,
            100.0 * pooled * (2.0 / repeats as f64).sqrt(),
            step = super::REALIZATION_STEP
        ));
    }
    if let Some(n) = rows.iter().find(|r| r.knob == NOISE) {
        md.push_str(&format!(
            "Noise floor (the reference with dt_safety x (1 - {step:e}); fracture is chaotic): f_c {} %, strain at peak {} %, modulus {} %. Knob errors of that size are not effects of the knob.\n\n",
            pct(n.err_strength),
            pct(n.err_strain_at_peak),
            pct(n.err_modulus),
            step = super::REALIZATION_STEP
        ));
    }
    md.push_str(&format!(
        "pareto.png: |error in f_c| against wall time, both logarithmic; errors below {ERROR_FLOOR:e} (the reference's zero) are drawn at {ERROR_FLOOR:e}.\n\n"
    ));
    let sd = repeats > 1;
    md.push_str("| knob | value | f_c MPa |");
    if sd {
        md.push_str(" sd of one run % |");
    }
    md.push_str(" err f_c % | err strain at peak % | err modulus % |");
    if wet {
        md.push_str(" err p_max % | err p_mean % |");
    }
    md.push_str(" imbalance | wall s | steps | particles | memory MiB | status |\n");
    let columns = 12 + sd as usize + 2 * wet as usize;
    md.push_str(&format!("|{}\n", "---|".repeat(columns)));
    for x in rows {
        md.push_str(&format!(
            "| {} | {} | {:.3} |",
            x.knob,
            if x.is_reference && x.knob != "reference" { format!("{} (= reference)", x.value) } else { x.value.clone() },
            x.strength_mpa
        ));
        if sd {
            md.push_str(&format!(" {:.2} |", 100.0 * x.strength_std_mpa / x.strength_mpa));
        }
        md.push_str(&format!(" {} | {} | {} |", pct(x.err_strength), pct(x.err_strain_at_peak), pct(x.err_modulus)));
        if wet {
            md.push_str(&format!(" {} | {} |", pct(x.err_max_pore_pressure), pct(x.err_mean_pore_pressure)));
        }
        md.push_str(&format!(" {:.4} | {:.1} | {} | {} | {:.0} | {} |\n", x.stress_imbalance, x.wall_seconds, x.steps, x.particles, x.max_rss_mib, x.status));
    }
    md
}

/// Smallest error drawn: errors below it (the reference's zero among them) sit on this line
/// (said in accuracy.md).
const ERROR_FLOOR: f64 = 1e-4;

/// The Pareto plot: |error in f_c| against wall time, both logarithmic (the y axis shows
/// log10 of the error: the plot module has a log x axis only), one series per knob, the
/// noise floor and the reference as series of their own. Kept in one function so that a new plotting back end replaces only it.
pub fn pareto_plot(rows: &[Row], title: &str) -> crate::output::raster::Canvas {
    let y = |e: f64| e.abs().max(ERROR_FLOOR).log10();
    let mut knobs: Vec<&str> = Vec::new();
    for r in rows.iter().filter(|r| r.knob != "reference" && r.knob != NOISE) {
        if !knobs.contains(&r.knob.as_str()) {
            knobs.push(&r.knob);
        }
    }
    let mut series: Vec<Series> = knobs
        .iter()
        .enumerate()
        .map(|(k, name)| Series {
            label: name.to_string(),
            points: rows
                .iter()
                .filter(|r| r.knob == *name && !r.is_reference && r.err_strength.is_finite())
                .map(|r| (r.wall_seconds, y(r.err_strength)))
                .collect(),
            color: plot::PALETTE[k % plot::PALETTE.len()],
            style: Style::Points,
        })
        .collect();
    // the noise floor and the reference as legend entries: the legend is placed where it
    // hides the fewest series points, and a labelled marker's text could hide a knob's point
    for (name, label, color) in [(NOISE, "noise floor", [188, 189, 34]), ("reference", "reference", [0, 0, 0])] {
        let points: Vec<(f64, f64)> =
            rows.iter().filter(|r| r.knob == name && r.err_strength.is_finite()).map(|r| (r.wall_seconds, y(r.err_strength))).collect();
        if !points.is_empty() {
            series.push(Series { label: label.into(), points, color, style: Style::Points });
        }
    }
    let spec = PlotSpec {
        title: title.to_string(),
        x_label: "wall time of the case [s]".into(),
        y_label: "log10 |relative error in f_c| [-]".into(),
        series,
        markers: Vec::new(),
        log_x: true,
        y_min_zero: false,
    };
    plot::line_plot(&spec, 1000, 700)
}
