//! Snapshot integrity: the header is covered by a check, `replay DIR` checks every stored
//! snapshot, `--resume` refuses damaged or foreign records or falls back with a warning.

mod common;
use common::*;
use mesofrac::builders::small_scene_text;
use mesofrac::replay::{hash, snapshot};
use mesofrac::run::Job;
use mesofrac::scene::Scene;
use std::path::{Path, PathBuf};
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(120);

fn run(dir: &Path, name: &str, seed: u64, args: &[&str]) -> PathBuf {
    let scene = write_scene(dir, &format!("{name}.toml"), &small_scene_text(seed, 100.0));
    let out = dir.join(name);
    let mut a = vec!["run", scene.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"];
    a.extend_from_slice(args);
    let o = mesofrac_within(&a, LIMIT);
    assert_eq!(o.status.code(), Some(0), "run {name}: {}", stderr(&o));
    out
}

fn flip(path: &Path, at: usize) {
    let mut b = std::fs::read(path).unwrap();
    b[at] ^= 0x01;
    std::fs::write(path, b).unwrap();
}

/// Rewrites each data row of a run's manifest.csv through `f` (an empty result drops the row).
fn edit_manifest(run: &Path, f: impl Fn(&str) -> String) {
    let p = run.join("replay/manifest.csv");
    let m = std::fs::read_to_string(&p).unwrap();
    let mut lines = m.lines();
    let mut out = format!("{}\n", lines.next().unwrap());
    for l in lines {
        let r = f(l);
        if !r.is_empty() {
            out.push_str(&r);
            out.push('\n');
        }
    }
    std::fs::write(p, out).unwrap();
}

/// A manifest row with another (well-formed) hash.
fn flip_hash(row: &str) -> String {
    let (head, h) = row.rsplit_once(',').unwrap();
    let first = if h.starts_with('0') { '1' } else { '0' };
    format!("{head},{first}{}", &h[1..])
}

/// Copies a run directory (its top-level files and replay/).
fn copy_run(from: &Path, to: &Path) {
    for sub in ["", "replay"] {
        std::fs::create_dir_all(to.join(sub)).unwrap();
        for e in std::fs::read_dir(from.join(sub)).unwrap().flatten() {
            if e.file_type().unwrap().is_file() {
                std::fs::copy(e.path(), to.join(sub).join(e.file_name())).unwrap();
            }
        }
    }
}

#[test]
fn every_header_byte_is_covered_and_the_state_hash_is_unchanged() {
    let job = Job::start(Scene::parse(&small_scene_text(2, 100.0), "t").unwrap(), String::new()).unwrap();
    let good = snapshot::encode(&job.state, &[7; 32]);
    let (h, _) = snapshot::decode(&good, "good").unwrap();
    // the state hash of the header is the blake3 of the archived state alone (what manifests store)
    assert_eq!(snapshot::hash_hex(&h), hash::state_hash(&job.state));
    for k in 0..snapshot::HEADER_LEN {
        let mut b = good.clone();
        b[k] ^= 0x40;
        assert!(snapshot::decode(&b, "flipped").is_err(), "a flip of header byte {k} was accepted");
    }
    // a version 1 file (88-byte header, no check) is still read
    let mut v1 = good[..88].to_vec();
    v1[8..12].copy_from_slice(&1u32.to_le_bytes());
    v1.extend_from_slice(&good[snapshot::HEADER_LEN..]);
    let (h1, s1) = snapshot::decode(&v1, "v1").unwrap();
    assert_eq!((h1.format, h1.state_hash), (1, h.state_hash));
    assert_eq!(s1, job.state);
}

#[test]
fn scene_hash_flips_are_refused_by_hash_diff_and_replay_from() {
    let t = tempfile::tempdir().unwrap();
    let out = run(t.path(), "a", 4, &["--steps", "600"]);
    let snap = out.join("replay/snap_000000500.mfs");
    let copy = t.path().join("copy.mfs");
    std::fs::copy(&snap, &copy).unwrap();
    flip(&snap, 20);
    let (s, c) = (snap.to_str().unwrap(), copy.to_str().unwrap());
    // hash and diff: bad input (2); replay: a failed check naming the damaged file (1)
    for (args, code) in [(vec!["hash", s], 2), (vec!["diff", s, c], 2), (vec!["replay", out.to_str().unwrap(), "--from", "550"], 1)] {
        let o = mesofrac_within(&args, LIMIT);
        assert_eq!(o.status.code(), Some(code), "{args:?}: {}{}", stdout(&o), stderr(&o));
        let all = format!("{}{}", stdout(&o), stderr(&o));
        assert!(all.contains("header") && all.contains("snap_000000500.mfs"), "{args:?}: {all}");
    }
}

#[test]
fn replay_checks_every_stored_snapshot_and_names_the_bad_one() {
    let t = tempfile::tempdir().unwrap();
    let out = run(t.path(), "a", 4, &["--steps", "1100"]);
    let o = mesofrac_within(&["replay", out.to_str().unwrap()], LIMIT);
    assert_eq!(o.status.code(), Some(0), "{}", stdout(&o));
    // truncated
    let snap = out.join("replay/snap_000000500.mfs");
    let good = std::fs::read(&snap).unwrap();
    std::fs::write(&snap, &good[..good.len() - 7]).unwrap();
    let o = mesofrac_within(&["replay", out.to_str().unwrap()], LIMIT);
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
    assert!(stdout(&o).contains("snap_000000500.mfs") && stdout(&o).contains("damaged"), "{}", stdout(&o));
    assert!(!stdout(&o).contains("bad input"), "an error quoted with its prefix: {}", stdout(&o));
    std::fs::write(&snap, &good).unwrap();
    // a damaged final.mfs: its step is not known, so no step is named (it said "at step 0")
    let fin = out.join("replay/final.mfs");
    let fin_good = std::fs::read(&fin).unwrap();
    flip(&fin, 100);
    let o = mesofrac_within(&["replay", out.to_str().unwrap()], LIMIT);
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
    assert!(stdout(&o).contains("MISMATCH in the stored records") && stdout(&o).contains("final.mfs is damaged"), "{}", stdout(&o));
    std::fs::write(&fin, &fin_good).unwrap();
    // a malformed manifest row is quoted once, not as "bad input: ...: bad input: ..."
    let m = out.join("replay/manifest.csv");
    let m_good = std::fs::read_to_string(&m).unwrap();
    std::fs::write(&m, m_good.replacen("\n100,", "\n100x,", 1)).unwrap();
    let o = mesofrac_within(&["replay", out.to_str().unwrap()], LIMIT);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("malformed row") && stderr(&o).matches("bad input").count() == 1, "{}", stderr(&o));
    std::fs::write(&m, &m_good).unwrap();
    // a well-formed snapshot of this scene at another step, renamed
    std::fs::copy(out.join("replay/snap_000001000.mfs"), &snap).unwrap();
    let o = mesofrac_within(&["replay", out.to_str().unwrap()], LIMIT);
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
    assert!(stdout(&o).contains("snap_000000500.mfs"), "{}", stdout(&o));
    std::fs::write(&snap, &good).unwrap();
    // a foreign final.mfs (another scene's)
    let other = run(t.path(), "b", 9, &["--steps", "1100"]);
    std::fs::copy(other.join("replay/final.mfs"), out.join("replay/final.mfs")).unwrap();
    let o = mesofrac_within(&["replay", out.to_str().unwrap()], LIMIT);
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
    assert!(stdout(&o).contains("final.mfs") && stdout(&o).contains("foreign"), "{}", stdout(&o));
    // replay --from a foreign snapshot names it instead of an empty field list
    std::fs::copy(other.join("replay/snap_000000500.mfs"), &snap).unwrap();
    let o = mesofrac_within(&["replay", out.to_str().unwrap(), "--from", "600"], LIMIT);
    assert_ne!(o.status.code(), Some(0));
    let all = format!("{}{}", stdout(&o), stderr(&o));
    assert!(all.contains("snap_000000500.mfs") && (all.contains("another scene") || all.contains("foreign")), "{all}");
}

#[test]
fn resume_falls_back_from_a_damaged_final_snapshot_with_a_warning() {
    let t = tempfile::tempdir().unwrap();
    let full = run(t.path(), "full", 6, &[]);
    let part = run(t.path(), "part", 6, &["--steps", "733"]);
    flip(&part.join("replay/final.mfs"), 300);
    let o = mesofrac_within(&["run", "--resume", part.to_str().unwrap(), "--quiet"], LIMIT);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("final.mfs") && e.contains("resuming from") && e.contains("snap_000000500.mfs"), "{e}");
    for f in ["curve.csv", "replay/manifest.csv"] {
        assert_eq!(std::fs::read(full.join(f)).unwrap(), std::fs::read(part.join(f)).unwrap(), "{f}");
    }
}

#[test]
fn resume_refuses_foreign_snapshots_and_damaged_records_naming_the_file() {
    let t = tempfile::tempdir().unwrap();
    let other = run(t.path(), "other", 8, &["--steps", "733"]);
    type Damage<'a> = Box<dyn Fn(&Path) + 'a>;
    let cases: Vec<(&str, Damage, &str)> = vec![
        (
            "foreign final",
            Box::new(|p: &Path| {
                std::fs::copy(other.join("replay/final.mfs"), p.join("replay/final.mfs")).unwrap();
            }),
            "final.mfs",
        ),
        ("emptied manifest", Box::new(|p: &Path| std::fs::write(p.join("replay/manifest.csv"), "").unwrap()), "manifest.csv"),
        (
            "manifest without a row",
            Box::new(|p: &Path| {
                let m = std::fs::read_to_string(p.join("replay/manifest.csv")).unwrap();
                let kept: Vec<&str> = m.lines().enumerate().filter(|(k, _)| *k != 3).map(|(_, l)| l).collect();
                std::fs::write(p.join("replay/manifest.csv"), kept.join("\n") + "\n").unwrap();
            }),
            "manifest.csv",
        ),
        (
            "manifest of another run",
            Box::new(|p: &Path| {
                std::fs::copy(other.join("replay/manifest.csv"), p.join("replay/manifest.csv")).unwrap();
            }),
            "manifest.csv",
        ),
        ("emptied curve", Box::new(|p: &Path| std::fs::write(p.join("curve.csv"), "").unwrap()), "curve.csv"),
        // an earlier row edited where a snapshot holds the step: checked against its header
        (
            "manifest edited at an earlier snapshot",
            Box::new(|p: &Path| edit_manifest(p, |r| if r.starts_with("500,") { flip_hash(r) } else { r.to_string() })),
            "snap_000000500.mfs",
        ),
    ];
    for (k, (what, damage, needle)) in cases.iter().enumerate() {
        let part = run(t.path(), &format!("p{k}"), 6, &["--steps", "733"]);
        damage(&part);
        let o = mesofrac_within(&["run", "--resume", part.to_str().unwrap(), "--quiet"], LIMIT);
        assert_eq!(o.status.code(), Some(2), "{what}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{what}: '{}' does not name {needle}", stderr(&o));
    }
}

/// Snapshots written behind the run: the records land before the snapshot, the snapshot file
/// is byte for byte what `encode` makes, the returned hash is the state hash, and a write that
/// fails is reported (naming the file) at the next call instead of being lost.
#[test]
fn snapshots_written_behind_the_run_are_complete_and_errors_surface() {
    let job = Job::start(Scene::parse(&small_scene_text(2, 100.0), "t").unwrap(), String::new()).unwrap();
    let t = tempfile::tempdir().unwrap();
    let dir = t.path();
    let mut w = snapshot::WriteBehind::default();
    let (record, snap) = (dir.join("manifest.csv"), dir.join("snap.mfs"));
    let h = w
        .submit(&job.state, &[7; 32], |h| snapshot::SnapshotBatch { records: vec![(record.clone(), h.to_hex().as_bytes().to_vec())], path: snap.clone() })
        .unwrap();
    w.wait().unwrap();
    assert_eq!(h.to_hex().to_string(), hash::state_hash(&job.state));
    assert_eq!(std::fs::read(&snap).unwrap(), snapshot::encode(&job.state, &[7; 32]));
    assert_eq!(std::fs::read_to_string(&record).unwrap(), hash::state_hash(&job.state));
    let missing = dir.join("no_such_dir").join("snap.mfs");
    w.submit(&job.state, &[7; 32], |_| snapshot::SnapshotBatch { records: Vec::new(), path: missing.clone() }).unwrap();
    let e = w.wait().unwrap_err().to_string();
    assert!(e.contains("no_such_dir"), "{e}");
    w.wait().unwrap();
}

/// `replay` fails on records that are missing or edited, not only on those present and wrong:
/// a deleted, duplicated or truncated-away manifest row, an edited time_s, a deleted snapshot
/// or final.mfs, an edited summary.json hash; it warns (exit 0) on the one gap a kill -9
/// leaves, the last snapshot after its manifest rows.
#[test]
fn replay_fails_on_missing_duplicated_and_edited_records() {
    let t = tempfile::tempdir().unwrap();
    let good = run(t.path(), "a", 4, &["--steps", "1100"]);
    let o = mesofrac_within(&["replay", good.to_str().unwrap()], LIMIT);
    assert_eq!(o.status.code(), Some(0), "{}{}", stdout(&o), stderr(&o));
    assert!(!stderr(&o).contains("warning"), "{}", stderr(&o));
    let time_at_200 = manifest(&good).lines().find(|l| l.starts_with("200,")).unwrap().split(',').nth(1).unwrap().to_string();
    let doubled = format!("{:e}", 2.0 * time_at_200.parse::<f64>().unwrap());
    type Damage<'a> = Box<dyn Fn(&Path) + 'a>;
    let cases: Vec<(&str, Damage, &[&str])> = vec![
        (
            "deleted row",
            Box::new(|p: &Path| edit_manifest(p, |r| if r.starts_with("150,") { String::new() } else { r.to_string() })),
            &["manifest.csv", "step 150"],
        ),
        (
            "truncated manifest",
            Box::new(|p: &Path| edit_manifest(p, |r| if r.split(',').next().unwrap().parse::<u64>().unwrap() > 600 { String::new() } else { r.to_string() })),
            &["manifest.csv", "step 650", "up to step 1100"],
        ),
        (
            "duplicated row",
            Box::new(|p: &Path| edit_manifest(p, |r| if r.starts_with("300,") { format!("{r}\n{r}") } else { r.to_string() })),
            &["manifest.csv", "duplicate", "step 300"],
        ),
        (
            "edited time_s",
            Box::new(|p: &Path| edit_manifest(p, |r| if r.starts_with("200,") { r.replace(&time_at_200, &doubled) } else { r.to_string() })),
            &["manifest.csv", "time_s", "step 200"],
        ),
        (
            "time_s spelled otherwise",
            Box::new(|p: &Path| {
                edit_manifest(p, |r| if r.starts_with("200,") { r.replace(&time_at_200, &time_at_200.replace('e', "0e")) } else { r.to_string() })
            }),
            &["manifest.csv", "time_s", "step 200"],
        ),
        ("deleted snapshot", Box::new(|p: &Path| std::fs::remove_file(p.join("replay/snap_000000500.mfs")).unwrap()), &["missing", "snap_000000500.mfs"]),
        ("deleted final.mfs", Box::new(|p: &Path| std::fs::remove_file(p.join("replay/final.mfs")).unwrap()), &["missing", "final.mfs", "1100"]),
        (
            "edited summary hash",
            Box::new(|p: &Path| {
                let s = std::fs::read_to_string(p.join("summary.json")).unwrap();
                let h = serde_json::from_str::<serde_json::Value>(&s).unwrap()["final_state_hash"].as_str().unwrap().to_string();
                std::fs::write(p.join("summary.json"), s.replace(&h, &flip_hash(&format!(",{h}"))[1..])).unwrap();
            }),
            &["summary.json", "final_state_hash", "step 1100"],
        ),
    ];
    for (k, (what, damage, needles)) in cases.iter().enumerate() {
        let copy = t.path().join(format!("c{k}"));
        copy_run(&good, &copy);
        damage(&copy);
        let o = mesofrac_within(&["replay", copy.to_str().unwrap()], LIMIT);
        assert_eq!(o.status.code(), Some(1), "{what}: {}{}", stdout(&o), stderr(&o));
        for n in *needles {
            assert!(stdout(&o).contains(n), "{what}: the report does not say '{n}': {}", stdout(&o));
        }
    }
    // what a kill -9 leaves after the manifest of step 1000 and before its snapshot: a warning
    let killed = t.path().join("killed");
    copy_run(&good, &killed);
    for f in ["summary.json", "replay/final.mfs", "replay/snap_000001000.mfs"] {
        std::fs::remove_file(killed.join(f)).unwrap();
    }
    edit_manifest(&killed, |r| if r.split(',').next().unwrap().parse::<u64>().unwrap() > 1000 { String::new() } else { r.to_string() });
    let o = mesofrac_within(&["replay", killed.to_str().unwrap()], LIMIT);
    assert_eq!(o.status.code(), Some(0), "{}{}", stdout(&o), stderr(&o));
    assert!(stderr(&o).contains("warning") && stderr(&o).contains("snap_000001000.mfs") && stderr(&o).contains("killed"), "{}", stderr(&o));
}
