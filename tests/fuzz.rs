//! Property-based fuzzing (proptest) of the four readers of outside data: the scene parser,
//! the particle CSV reader, the image decoder and the snapshot loader. Each must return a
//! value or an error for any input, never panic; what it accepts must satisfy the documented
//! ranges. About 3,000 cases in all, a few seconds in release mode.

use mesofrac::builders::small_scene_text;
use mesofrac::replay::snapshot;
use mesofrac::run::Job;
use mesofrac::scene::{self, Scene};
use mesofrac::specimen::{csv, image};
use proptest::prelude::*;

/// Keys of the scene schema (a sample of every table), as `table.key`.
const KEYS: &[&str] = &[
    "specimen.width",
    "specimen.height",
    "specimen.thickness",
    "specimen.radius_min",
    "specimen.radius_max",
    "specimen.macroporosity",
    "specimen.macropore_diameter_min",
    "specimen.macropore_diameter_max",
    "specimen.interaction_factor",
    "specimen.from_csv",
    "specimen.image.pixel_size",
    "specimen.image.mortar",
    "aggregate.model",
    "aggregate.area_fraction",
    "aggregate.diameter_min",
    "aggregate.diameter_max",
    "aggregate.strength_factor",
    "aggregate.young_factor",
    "materials.mortar.young",
    "materials.mortar.density",
    "materials.mortar.stiffness_ratio",
    "materials.mortar.friction_deg",
    "materials.itz.ratio",
    "loading.strain_rate",
    "loading.max_strain",
    "loading.max_steps",
    "loading.ramp_time",
    "fluid.model",
    "fluid.saturation",
    "fluid.water_bulk_modulus",
    "fluid.cavitation_pressure",
    "numerics.dt_safety",
    "numerics.dt",
    "numerics.damping",
    "numerics.flow_interval",
    "output.every",
    "output.hash_every",
    "seed",
    "name",
    "bogus.key",
];

/// TOML values, ordinary and hostile.
fn value() -> impl Strategy<Value = String> {
    prop_oneof![
        prop::sample::select(vec![
            "0",
            "-0.0",
            "1",
            "-1",
            "1e300",
            "-1e300",
            "5e-324",
            "1e-300",
            "inf",
            "-inf",
            "nan",
            "0.05",
            "1e-3",
            "2.5e-4",
            "100.0",
            "1e15",
            "18446744073709551615",
            "9223372036854775807",
            "\"\"",
            "\"rigid\"",
            "\"two-phase\"",
            "\"/dev/zero\"",
            "true",
            "[]",
            "[1, 2]",
            "{}",
            "1979-05-27",
        ])
        .prop_map(str::to_string),
        any::<f64>().prop_map(|v| format!("{v:e}")),
        any::<i64>().prop_map(|v| v.to_string()),
        "[a-z0-9 ]{0,8}".prop_map(|s| format!("\"{s}\"")),
    ]
}

/// A scene of up to 8 assignments in their tables, sometimes with raw garbage mixed in.
fn scene_text() -> impl Strategy<Value = String> {
    (prop::collection::vec((prop::sample::select(KEYS.to_vec()), value()), 0..8), prop::option::of("[ -~\n]{0,40}")).prop_map(|(kv, junk)| {
        let mut t = String::new();
        for (k, v) in kv {
            match k.rsplit_once('.') {
                Some((table, key)) => t.push_str(&format!("[{table}]\n{key} = {v}\n")),
                None => t.push_str(&format!("{k} = {v}\n")),
            }
        }
        if let Some(j) = junk {
            t.push_str(&j);
        }
        t
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1200, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn scene_parser_never_panics_and_accepts_only_the_documented_ranges(text in scene_text()) {
        match Scene::parse(&text, "fuzz") {
            Err(e) => prop_assert_eq!(e.exit_code(), 2),
            Ok(s) => {
                let sp = &s.specimen;
                prop_assert!(sp.width > 0.0 && sp.width <= scene::MAX_SIDE && sp.height <= scene::MAX_SIDE);
                prop_assert!(sp.radius_min >= scene::MIN_RADIUS && sp.radius_max <= scene::MAX_RADIUS);
                let m = &s.materials.mortar;
                prop_assert!(m.young >= scene::YOUNG_RANGE.0 && m.young <= scene::YOUNG_RANGE.1);
                prop_assert!(m.density >= scene::DENSITY_RANGE.0 && m.density <= scene::DENSITY_RANGE.1);
                prop_assert!(s.loading.strain_rate.is_finite() && s.loading.strain_rate > 0.0);
            }
        }
    }
}

/// A CSV field: a number from a hostile set or any float, or garbage.
fn csv_number() -> impl Strategy<Value = String> {
    prop_oneof![
        prop::sample::select(vec!["0", "1e-4", "2e-4", "1e300", "-1e300", "5e-324", "nan", "inf", "", "x", "1e-3", "0.001"]).prop_map(str::to_string),
        (0.0f64..0.01).prop_map(|v| format!("{v:e}")),
        any::<f64>().prop_map(|v| format!("{v:e}")),
    ]
}

fn csv_text() -> impl Strategy<Value = String> {
    let row = (
        csv_number(),
        csv_number(),
        csv_number(),
        prop::sample::select(vec!["mortar", "aggregate", "0", "1", "2", ""]),
        prop::sample::select(vec!["0", "1", "7", "-1", "x"]),
    );
    (prop::collection::vec(row, 0..40), any::<bool>()).prop_map(|(rows, header)| {
        let mut t = if header { "x,y,r,phase,aggregate_id\n".to_string() } else { "x,y\n".to_string() };
        for (x, y, r, ph, id) in rows {
            t.push_str(&format!("{x},{y},{r},{ph},{id}\n"));
        }
        t
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn csv_reader_never_panics_and_accepts_only_resolvable_particles(text in csv_text()) {
        match csv::parse(&text, "fuzz.csv") {
            Err(e) => prop_assert_eq!(e.exit_code(), 2),
            Ok(sp) => {
                prop_assert!(sp.width <= scene::MAX_SIDE && sp.height <= scene::MAX_SIDE);
                for k in 0..sp.len() {
                    prop_assert!(sp.r[k] >= scene::MIN_RADIUS && sp.r[k] <= scene::MAX_RADIUS);
                    for j in k + 1..sp.len() {
                        let d = ((sp.x[k] - sp.x[j]).powi(2) + (sp.y[k] - sp.y[j]).powi(2)).sqrt();
                        prop_assert!(d >= (1.0 - csv::OVERLAP_TOLERANCE) * (sp.r[k] + sp.r[j]) * (1.0 - 1e-12));
                    }
                }
            }
        }
    }
}

/// Image bytes: a valid PGM or PNG with mutations, a random header, or random bytes.
fn image_bytes() -> impl Strategy<Value = Vec<u8>> {
    let png = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/slice_example.png")).unwrap();
    let pgm = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/hostile/slice.pgm")).unwrap();
    prop_oneof![
        (
            prop::sample::select(vec![png, pgm]),
            prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..6),
            any::<prop::sample::Index>(),
            any::<bool>()
        )
            .prop_map(|(mut b, edits, cut, truncate)| {
                for (i, v) in edits {
                    let k = i.index(b.len());
                    b[k] = v;
                }
                if truncate {
                    b.truncate(cut.index(b.len()));
                }
                b
            }),
        ("P[25]", 0u64..100_000, 0u64..100_000, 0u64..70_000, prop::collection::vec(any::<u8>(), 0..200)).prop_map(|(magic, w, h, max, tail)| {
            let mut b = format!("{magic}\n{w} {h}\n{max}\n").into_bytes();
            b.extend(tail);
            b
        }),
        prop::collection::vec(any::<u8>(), 0..300),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 500, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn image_decoder_never_panics(bytes in image_bytes()) {
        if let Ok((w, h, grey)) = image::decode_grey(&bytes) {
            prop_assert!(w > 0 && h > 0);
            prop_assert_eq!(grey.len(), w * h);
        }
    }
}

fn good_snapshot() -> Vec<u8> {
    let scene = Scene::parse(&small_scene_text(3, 100.0), "t").unwrap();
    let job = Job::start(scene, String::new()).unwrap();
    snapshot::encode(&job.state, &[1; 32])
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn snapshot_loader_never_panics_and_refuses_every_change(
        edits in prop::collection::vec((any::<prop::sample::Index>(), 1u8..=255), 0..4),
        cut in prop::option::of(any::<prop::sample::Index>()),
        header_only in any::<bool>(),
    ) {
        thread_local!(static GOOD: Vec<u8> = good_snapshot());
        let good = GOOD.with(|g| g.clone());
        let mut b = good.clone();
        let span = if header_only { snapshot::HEADER_LEN } else { b.len() };
        for (i, x) in &edits {
            let k = i.index(span);
            b[k] ^= x;
        }
        if let Some(c) = cut {
            b.truncate(c.index(b.len()));
        }
        let r = snapshot::decode(&b, "fuzz");
        if b == good {
            prop_assert!(r.is_ok());
        } else {
            prop_assert!(r.is_err(), "a changed snapshot was accepted");
        }
    }
}
