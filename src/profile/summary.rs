//! `profile_summary.md` beside `profile.json`: the trace's span window as two tables, so the
//! load balance of a run can be read without a trace viewer.
//!
//! - Per stage: wall time per step, the time per step each worker spent inside the stage's
//!   marked chunks, and the rest of the workers' time in the stage: waiting for a chunk, the
//!   fork and join of the parallel loops, serial code, and loops that mark no chunks.
//! - Per parallel loop (the name its chunks carry, `crate::spans::chunk`): the stage it runs
//!   in, its chunks per step, the mean chunk, and each worker's time per step in it.
//!
//! A chunk belongs to the stage whose span (on the driving thread) contains its start. Only
//! the recorded spans are read: nothing here reaches the state.

use crate::spans::Span;
use std::collections::BTreeMap;
use std::fmt::Write;

/// One stage of the window.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StageRow {
    pub name: String,
    /// Times the stage ran in the window (once per step).
    pub runs: usize,
    /// Wall time of its spans [us].
    pub wall_us: f64,
    /// Per worker: time inside the stage's chunks [us].
    pub marked_us: Vec<f64>,
}

/// One parallel loop of the window.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoopRow {
    pub name: String,
    /// The stage its chunks ran in ("-" outside every stage span).
    pub stage: String,
    pub chunks: usize,
    /// Per worker: time in its chunks [us].
    pub busy_us: Vec<f64>,
}

/// The window's stages (in the order they first ran) and loops (by stage, then name).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Summary {
    /// Steps in the window (the most runs of any stage).
    pub steps: usize,
    pub workers: usize,
    pub stages: Vec<StageRow>,
    pub loops: Vec<LoopRow>,
}

/// The summary of `spans` (stage spans: `chunk` None; chunk spans: Some) for a pool of
/// `threads` workers.
pub fn summarize(spans: &[Span], threads: usize) -> Summary {
    let workers = threads.max(1).max(spans.iter().map(|s| s.worker as usize + 1).max().unwrap_or(1));
    let mut stage_spans: Vec<&Span> = spans.iter().filter(|s| s.chunk.is_none()).collect();
    stage_spans.sort_by(|a, b| a.start_us.total_cmp(&b.start_us));
    let mut stages: Vec<StageRow> = Vec::new();
    let mut stage_at: BTreeMap<&str, usize> = BTreeMap::new();
    for s in &stage_spans {
        let k = *stage_at.entry(s.name).or_insert_with(|| {
            stages.push(StageRow { name: s.name.to_string(), marked_us: vec![0.0; workers], ..Default::default() });
            stages.len() - 1
        });
        stages[k].runs += 1;
        stages[k].wall_us += s.dur_us;
    }
    let starts: Vec<f64> = stage_spans.iter().map(|s| s.start_us).collect();
    let mut loops: BTreeMap<(usize, &str), LoopRow> = BTreeMap::new();
    for c in spans.iter().filter(|s| s.chunk.is_some()) {
        // the last stage span starting at or before the chunk, if the chunk starts inside it
        let owner = starts.partition_point(|&t| t <= c.start_us).checked_sub(1).filter(|&q| c.start_us <= stage_spans[q].start_us + stage_spans[q].dur_us);
        let stage = owner.map(|q| stage_at[stage_spans[q].name]);
        let w = c.worker as usize;
        if let Some(k) = stage {
            stages[k].marked_us[w] += c.dur_us;
        }
        let row = loops.entry((stage.unwrap_or(usize::MAX), c.name)).or_insert_with(|| LoopRow {
            name: c.name.to_string(),
            stage: stage.map_or("-".to_string(), |k| stages[k].name.clone()),
            chunks: 0,
            busy_us: vec![0.0; workers],
        });
        row.chunks += 1;
        row.busy_us[w] += c.dur_us;
    }
    let steps = stages.iter().map(|s| s.runs).max().unwrap_or(0);
    Summary { steps, workers, stages, loops: loops.into_values().collect() }
}

impl Summary {
    /// The two tables as Markdown; `window` is the trace's [first, end) step window.
    pub fn markdown(&self, window: [u64; 2]) -> String {
        let per = |us: f64| if self.steps > 0 { us / self.steps as f64 } else { 0.0 };
        let workers = |v: &[f64]| v.iter().map(|&x| format!("{:.1}", per(x))).collect::<Vec<_>>().join(" / ");
        let mut o = String::new();
        let _ = writeln!(
            o,
            "# Profile summary\n\nSteps {}..{} ({} recorded), {} worker(s). Times in microseconds per step. \"Outside chunks\": the workers' time in the stage not spent in a marked chunk (waiting for one, the fork and join of the parallel loops, serial code, loops that mark no chunks), as a share of workers x wall.\n",
            window[0], window[1], self.steps, self.workers
        );
        let _ = writeln!(o, "| stage | wall | in chunks, per worker | outside chunks |\n|---|---|---|---|");
        for s in &self.stages {
            let marked: f64 = s.marked_us.iter().sum();
            let all = s.wall_us * self.workers as f64;
            let outside = if all > 0.0 { 100.0 * (all - marked).max(0.0) / all } else { 0.0 };
            let _ = writeln!(o, "| {} | {:.1} | {} | {:.0} % |", s.name, per(s.wall_us), workers(&s.marked_us), outside);
        }
        let _ = writeln!(o, "\n| loop | stage | chunks per step | mean chunk | per worker |\n|---|---|---|---|---|");
        for l in &self.loops {
            let busy: f64 = l.busy_us.iter().sum();
            let mean = if l.chunks > 0 { busy / l.chunks as f64 } else { 0.0 };
            let _ = writeln!(o, "| {} | {} | {:.1} | {:.1} | {} |", l.name, l.stage, per(l.chunks as f64), mean, workers(&l.busy_us));
        }
        o
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn span(name: &'static str, worker: u32, chunk: Option<u32>, start_us: f64, dur_us: f64) -> Span {
        Span { name, worker, chunk, start_us, dur_us }
    }

    /// Two steps of two stages on two workers: chunks go to the stage that contains their
    /// start, and the idle share is what the chunks leave of workers x wall.
    #[test]
    fn chunks_are_counted_in_the_stage_that_contains_them() {
        let spans = [
            span("contacts", 0, None, 0.0, 10.0),
            span("contacts", 0, Some(0), 0.5, 4.0),
            span("contacts", 1, Some(1), 0.5, 5.0),
            span("integrate", 0, None, 10.0, 10.0),
            span("integrate", 1, Some(0), 11.0, 8.0),
            span("contacts", 0, None, 20.0, 10.0),
            span("contacts", 0, Some(0), 20.5, 4.0),
            span("contacts", 1, Some(1), 20.5, 5.0),
            span("integrate", 0, None, 30.0, 10.0),
            span("integrate", 0, Some(0), 31.0, 8.0),
            // outside every stage
            span("contacts", 1, Some(9), 45.0, 1.0),
        ];
        let s = summarize(&spans, 2);
        assert_eq!((s.steps, s.workers), (2, 2));
        assert_eq!(s.stages.iter().map(|r| r.name.as_str()).collect::<Vec<_>>(), ["contacts", "integrate"]);
        assert_eq!(s.stages[0].marked_us, vec![8.0, 10.0]);
        assert_eq!(s.stages[1].marked_us, vec![8.0, 8.0]);
        assert_eq!(s.stages[0].wall_us, 20.0);
        let c = &s.loops[0];
        assert_eq!((c.name.as_str(), c.stage.as_str(), c.chunks), ("contacts", "contacts", 4));
        let outside = s.loops.iter().find(|l| l.stage == "-").unwrap();
        assert_eq!((outside.chunks, outside.busy_us[1]), (1, 1.0));
        let md = s.markdown([0, 2]);
        // contacts: 18 of 2 x 20 us in chunks, 55 % outside (per worker 4.0 / 5.0 a step);
        // integrate: 16 of 40 us, 60 %
        assert!(md.contains("| contacts | 10.0 | 4.0 / 5.0 | 55 % |"), "{md}");
        assert!(md.contains("| integrate | 10.0 | 4.0 / 4.0 | 60 % |"), "{md}");
        assert!(md.contains("| contacts | contacts | 2.0 | 4.5 | 4.0 / 5.0 |"), "{md}");
    }
}
