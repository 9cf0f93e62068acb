//! manifest.csv: `step,time_s,state_hash`, one row per hashed step.

use crate::error::{Error, Result};

/// Stored state hashes of a run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Manifest {
    /// (step, time [s], hex hash), ascending by step.
    pub entries: Vec<(u64, f64, String)>,
}

impl Manifest {
    pub fn push(&mut self, step: u64, time: f64, hash: String) {
        self.entries.push((step, time, hash));
    }
    pub fn last_step(&self) -> Option<u64> {
        self.entries.last().map(|e| e.0)
    }
    /// Hash stored for a step.
    pub fn hash_at(&self, step: u64) -> Option<&str> {
        self.entries.iter().find(|e| e.0 == step).map(|e| e.2.as_str())
    }
    pub fn render(&self) -> String {
        let mut s = String::from("step,time_s,state_hash\n");
        for (st, t, h) in &self.entries {
            s.push_str(&format!("{st},{},{h}\n", Self::time_text(*t)));
        }
        s
    }
    /// The data rows of a manifest's text as written: (line number from 1, `time_s` text), in
    /// the order of [`Manifest::parse`]'s entries (the writer's `{:e}`, to compare exactly).
    pub fn time_fields(text: &str) -> Vec<(usize, String)> {
        Self::rows(text).map(|(ln, l)| (ln, l.split(',').nth(1).unwrap_or("").to_string())).collect()
    }
    /// The data rows of a manifest's text: (line number from 1, line), past the header and
    /// without blank lines; [`Manifest::parse`] and [`Manifest::time_fields`] read the same rows.
    fn rows(text: &str) -> impl Iterator<Item = (usize, &str)> {
        text.lines().enumerate().skip(1).filter(|(_, l)| !l.trim().is_empty()).map(|(ln, l)| (ln + 1, l))
    }
    /// The `time_s` text the writer stores for a time.
    pub fn time_text(time: f64) -> String {
        format!("{time:e}")
    }
    pub fn parse(text: &str) -> Result<Manifest> {
        let mut m = Manifest::default();
        for (ln, line) in Self::rows(text) {
            let f: Vec<&str> = line.split(',').collect();
            let bad = || Error::input(format!("manifest.csv line {ln}: malformed row '{line}'"));
            if f.len() != 3 || f[2].len() != 64 || !f[2].bytes().all(|b| b.is_ascii_hexdigit()) {
                return Err(bad());
            }
            m.push(f[0].parse().map_err(|_| bad())?, f[1].parse().map_err(|_| bad())?, f[2].to_string());
        }
        Ok(m)
    }
}
