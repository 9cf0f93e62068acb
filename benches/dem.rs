//! Criterion benchmarks of the dry DEM step and its stages, of snapshot + hash, and of the
//! coupled (wet, merged pore model) step for both pressure solvers.
//!
//! Scenes come from the shared builders: the reference specimen (scenes/dry_100.toml, ~17k
//! particles) and square specimens of other sizes for the per-particle cost scaling.
//! Run: `cargo bench --bench dem` (add `-- --quick` for a fast pass). Numbers go in the notes,
//! never in asserts.

use criterion::{BatchSize, BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use mesofrac::dem::collide::{self, CollideScratch};
use mesofrac::dem::law::ContactLaw;
use mesofrac::dem::{bodies, contacts};
use mesofrac::replay::{hash, snapshot};
use mesofrac::run::Job;
use mesofrac::scene::Scene;
use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

/// A pool whose workers `awake::during` keeps awake, as `mesofrac run` builds it.
fn pool(threads: usize) -> rayon::ThreadPool {
    mesofrac::awake::pool(threads).unwrap()
}

fn reference() -> Scene {
    Scene::load(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/dry_100.toml"))).unwrap()
}

/// A started job advanced into the loading (contacts, some broken bonds).
fn loaded_job(scene: &Scene, steps: u64) -> Job {
    let mut j = Job::start(scene.clone(), String::new()).unwrap();
    j.advance(Some(steps), |_| {}).unwrap();
    j
}

/// `iters` steps of `job` in `pool`, timed, with the pool's other workers waiting actively
/// as in a run (`Job::advance`, `mesofrac::awake`).
fn timed_steps(pool: &rayon::ThreadPool, job: &mut Job, iters: u64) -> Duration {
    pool.install(|| {
        mesofrac::awake::during(|| {
            let t0 = std::time::Instant::now();
            for _ in 0..iters {
                job.pipeline.step(&mut job.state);
            }
            t0.elapsed()
        })
    })
}

fn bench_step(c: &mut Criterion) {
    let scene = reference();
    let mut g = c.benchmark_group("dry_step_reference");
    g.sample_size(10).measurement_time(Duration::from_secs(4)).warm_up_time(Duration::from_millis(500));
    for threads in [1usize, 2] {
        let pool = pool(threads);
        let mut job = pool.install(|| loaded_job(&scene, 200));
        let n = job.state.particles.len() as u64;
        g.throughput(Throughput::Elements(n));
        g.bench_function(BenchmarkId::new("threads", threads), |b| b.iter_custom(|iters| timed_steps(&pool, &mut job, iters)));
    }
    g.finish();
}

/// The coupled step on the reference specimen with pore water (scenes/wet_100.toml: merged
/// cells, alpha_q = 1): one benchmark iteration is one full step (DEM + fluid stages; the flow
/// solve runs every `flow_interval` steps, so the mean is the amortised cost). The fluid
/// stages' cost is this minus `dry_step_reference`.
fn bench_wet_step(c: &mut Criterion) {
    let wet = Scene::load(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/wet_100.toml"))).unwrap();
    let mut g = c.benchmark_group("wet_step_reference_merged");
    g.sample_size(10).measurement_time(Duration::from_secs(6)).warm_up_time(Duration::from_millis(500));
    for solver in ["cholesky", "cg"] {
        let mut scene = wet.clone();
        scene.numerics.pressure_solver = if solver == "cg" { mesofrac::scene::PressureSolver::Cg } else { mesofrac::scene::PressureSolver::Cholesky };
        for threads in [1usize, 2] {
            let pool = pool(threads);
            let mut job = pool.install(|| loaded_job(&scene, 200));
            g.throughput(Throughput::Elements(job.state.particles.len() as u64));
            g.bench_function(BenchmarkId::new(format!("{solver}_threads"), threads), |b| b.iter_custom(|iters| timed_steps(&pool, &mut job, iters)));
        }
    }
    g.finish();
}

fn bench_stages(c: &mut Criterion) {
    let scene = reference();
    let one = pool(1);
    let job = one.install(|| loaded_job(&scene, 200));
    let law = ContactLaw::from_scene(&scene);
    let skin = scene.numerics.verlet_skin * scene.specimen.radius_min;
    let mut g = c.benchmark_group("stages_reference_1thread");
    g.sample_size(10).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_millis(300));
    g.throughput(Throughput::Elements(job.state.particles.len() as u64));
    g.bench_function("collide_rebuild", |b| {
        let mut scratch = CollideScratch::default();
        b.iter_batched(
            || (job.state.particles.clone(), job.state.interactions.clone()),
            |(mut p, mut i)| {
                one.install(|| collide::rebuild(&mut p, &mut i, &law, skin, &mut scratch));
                black_box(i.len())
            },
            BatchSize::LargeInput,
        )
    });
    g.bench_function("contact_kernel", |b| {
        let mut body = Vec::new();
        bodies::pack(&job.state.particles, &mut body);
        let (mut out, mut fixed) = (Vec::new(), Vec::new());
        let mut inter = job.state.interactions.clone();
        contacts::pack_constants(&inter, &mut fixed);
        b.iter(|| one.install(|| black_box(contacts::compute(&body, &fixed, &mut inter, law.tan_friction, 0.0, &mut out).len())))
    });
    g.bench_function("snapshot_archive_and_hash", |b| b.iter(|| black_box(hash::state_hash(&job.state))));
    let mut canonical = job.state.clone();
    g.bench_function("canonicalize", |b| b.iter(|| black_box(canonical.canonicalize().is_ok())));
    // one snapshot file as a run writes it: archive, digest, header, write, fsync, rename
    let dir = std::env::temp_dir().join(format!("mesofrac_bench_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("snap.mfs");
    g.bench_function("snapshot_file", |b| b.iter(|| black_box(snapshot::write(&file, &job.state, &[0; 32]).unwrap())));
    let _ = std::fs::remove_dir_all(&dir);
    g.finish();
}

fn bench_scaling(c: &mut Criterion) {
    let one = pool(1);
    let mut g = c.benchmark_group("dry_step_scaling_1thread");
    g.sample_size(10).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_millis(300));
    for side_mm in [27.0f64, 54.0, 108.0, 270.0] {
        let mut scene = reference();
        scene.specimen.width = side_mm * 1e-3;
        scene.specimen.height = side_mm * 1e-3;
        let mut job = one.install(|| loaded_job(&scene, 50));
        let n = job.state.particles.len() as u64;
        g.throughput(Throughput::Elements(n));
        g.bench_function(BenchmarkId::new("particles", n), |b| b.iter_custom(|iters| timed_steps(&one, &mut job, iters)));
    }
    g.finish();
}

// criterion's own charts ask plotters for a system "sans-serif" font, which the bundled-font
// plotters build of this crate does not have (the chart panics); the numbers are printed and
// kept in target/criterion/*/new/estimates.json either way.
criterion_group! {
    name = benches;
    config = Criterion::default().without_plots();
    targets = bench_step, bench_wet_step, bench_stages, bench_scaling
}
criterion_main!(benches);
