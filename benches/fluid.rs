//! Criterion benchmarks of the coupled (wet) step on the reference specimen, per stage:
//! scenes/wet_100.toml (17k particles, 16.8k merged cells) with both pore models, both
//! pressure solvers, on 1 and 2 threads. One iteration is one whole pipeline step; each
//! benchmark reports the time one stage took in it (from the pipeline's own stage timers), so
//! `fluid_flow` is the amortised cost of the flow (the exchange runs every `flow_interval`
//! steps), and `dem` is collide + contacts + integrate + plates + monitor of the same steps. The steps run
//! as in a run: the pool's other workers wait actively (`mesofrac::awake`).
//!
//! Run: `cargo bench --bench fluid` (`-- --quick` for a fast pass, or a filter such as
//! `-- merged/cg`). Numbers go in the notes and docs/performance.md, never in asserts.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use mesofrac::pipeline::Stage;
use mesofrac::run::Job;
use mesofrac::scene::Scene;
use std::time::Duration;

/// The reference wet scene with a pore model and a solver, advanced `steps` into the loading.
fn job(model: &str, solver: &str, steps: u64) -> Job {
    let base = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/wet_100.toml")).unwrap();
    let text = base.replace("pore_model = \"merged\"", &format!("pore_model = \"{model}\"")) + &format!("\n[numerics]\npressure_solver = \"{solver}\"\n");
    let scene = Scene::parse(&text, "bench").unwrap();
    let mut j = Job::start(scene, text).unwrap();
    j.advance(Some(steps), |_| {}).unwrap();
    j
}

/// Seconds of the given stages so far.
fn seconds(j: &Job, stages: &[Stage]) -> f64 {
    j.pipeline.timers.seconds.iter().filter(|e| stages.contains(&e.0)).map(|e| e.1).sum()
}

const DEM: &[Stage] = &[Stage::Collide, Stage::Contacts, Stage::Integrate, Stage::Clumps, Stage::Plates, Stage::Monitor];

fn bench_wet_stages(c: &mut Criterion) {
    let mut g = c.benchmark_group("wet_step");
    g.sample_size(10).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_millis(300));
    for model in ["merged", "triangle"] {
        for solver in ["cg", "cholesky"] {
            for threads in [1usize, 2] {
                let pool = mesofrac::awake::pool(threads).unwrap();
                let mut j = pool.install(|| job(model, solver, 200));
                let parts: [(&str, &[Stage]); 5] = [
                    ("fluid_flow", &[Stage::FluidFlow]),
                    ("fluid_forces", &[Stage::FluidForces]),
                    ("fluid_geometry", &[Stage::FluidGeometry]),
                    ("fluid_remesh", &[Stage::FluidRemesh]),
                    ("dem", DEM),
                ];
                for (name, stages) in parts {
                    let id = BenchmarkId::new(format!("{model}/{solver}/{name}"), format!("threads{threads}"));
                    g.bench_function(id, |b| {
                        b.iter_custom(|iters| {
                            pool.install(|| {
                                let t0 = seconds(&j, stages);
                                // the other workers wait actively, as in a run (`Job::advance`)
                                mesofrac::awake::during(|| {
                                    for _ in 0..iters {
                                        j.pipeline.step(&mut j.state);
                                    }
                                });
                                Duration::from_secs_f64(seconds(&j, stages) - t0)
                            })
                        })
                    });
                }
            }
        }
    }
    g.finish();
}

// criterion's own charts ask plotters for a system "sans-serif" font, which the bundled-font
// plotters build of this crate does not have (the chart panics); the numbers are printed and
// kept in target/criterion/*/new/estimates.json either way.
criterion_group! {
    name = benches;
    config = Criterion::default().without_plots();
    targets = bench_wet_stages
}
criterion_main!(benches);
