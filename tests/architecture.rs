//! The module graph has no cycles: between the top-level modules of `src/`, and between the
//! files of each directory module (for example `fluid::pressure` and `fluid::state`). A module
//! depends on another when its code (comments and unit-test modules excluded) names it through
//! `crate::`, or, inside a directory module, through `super::`. ARCHITECTURE.md draws the
//! graph this test keeps honest.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Identifiers that follow `prefix` in `code` (the first path segment after it), including the
/// members of a brace group `prefix{a, b::c, d}`.
fn names_after(code: &str, prefix: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let mut rest = code;
    while let Some(i) = rest.find(prefix) {
        let before = rest[..i].chars().last();
        rest = &rest[i + prefix.len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue;
        }
        if let Some(group) = rest.strip_prefix('{') {
            let end = group.find('}').unwrap_or(group.len());
            for item in group[..end].split(',') {
                let head: String = item.trim().chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
                if !head.is_empty() && head != "self" {
                    out.insert(head);
                }
            }
        } else {
            let head: String = rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
            if !head.is_empty() {
                out.insert(head);
            }
        }
    }
    out
}

/// The code of a file without its comments and without its unit tests (from a line
/// `#[cfg(test)]` followed by `mod`): a test may use any helper of the crate.
fn code_of(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let end = (0..lines.len())
        .find(|&i| lines[i].trim() == "#[cfg(test)]" && lines.get(i + 1).is_some_and(|l| l.trim_start().starts_with("mod ")))
        .unwrap_or(lines.len());
    lines[..end].iter().map(|l| l.find("//").map_or(*l, |i| &l[..i])).collect::<Vec<_>>().join("\n")
}

/// Every .rs file under `dir`, sorted.
fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut entries: Vec<_> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            out.extend(rust_files(&p));
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
    out
}

/// The cycles of a graph: its strongly connected components with more than one node.
fn cycles(graph: &BTreeMap<String, BTreeSet<String>>) -> Vec<Vec<String>> {
    let nodes: Vec<&String> = graph.keys().collect();
    let reach = |from: &String| {
        let mut seen = BTreeSet::new();
        let mut todo = vec![from.clone()];
        while let Some(n) = todo.pop() {
            for m in graph.get(&n).into_iter().flatten() {
                if seen.insert(m.clone()) {
                    todo.push(m.clone());
                }
            }
        }
        seen
    };
    let reaches: BTreeMap<&String, BTreeSet<String>> = nodes.iter().map(|n| (*n, reach(n))).collect();
    let mut done = BTreeSet::new();
    let mut out = Vec::new();
    for n in &nodes {
        if done.contains(*n) {
            continue;
        }
        let comp: Vec<String> = nodes.iter().filter(|m| reaches[n].contains(**m) && reaches[**m].contains(*n)).map(|m| (*m).clone()).collect();
        for m in &comp {
            done.insert(m.clone());
        }
        if comp.len() > 1 {
            out.push(comp);
        }
    }
    out
}

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// Top-level module of a file: `src/fluid/x.rs` -> fluid, `src/run.rs` -> run.
fn top_module(path: &Path) -> String {
    let rel = path.strip_prefix(src()).unwrap();
    let first = rel.components().next().unwrap().as_os_str().to_string_lossy().to_string();
    first.trim_end_matches(".rs").to_string()
}

fn top_level_graph() -> BTreeMap<String, BTreeSet<String>> {
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in rust_files(&src()) {
        let m = top_module(&f);
        if m == "lib" || m == "main" {
            continue;
        }
        let deps = names_after(&code_of(&f), "crate::");
        let e = g.entry(m.clone()).or_default();
        e.extend(deps.into_iter().filter(|d| *d != m));
    }
    let known: BTreeSet<String> = g.keys().cloned().collect();
    for deps in g.values_mut() {
        deps.retain(|d| known.contains(d));
    }
    g
}

/// The graph between the files of directory module `dir` (`src/<dir>/*.rs`, and a
/// sub-directory counted as its parent file).
fn submodule_graph(dir: &str) -> BTreeMap<String, BTreeSet<String>> {
    let root = src().join(dir);
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in rust_files(&root) {
        let rel = f.strip_prefix(&root).unwrap();
        let m = rel.components().next().unwrap().as_os_str().to_string_lossy().trim_end_matches(".rs").to_string();
        if m == "mod" {
            continue;
        }
        let code = code_of(&f);
        let mut deps = names_after(&code, &format!("crate::{dir}::"));
        // `super::` names a sibling in a file directly under the directory; one level deeper
        // (src/dir/m/x.rs) it names m itself
        if rel.components().count() == 1 {
            deps.extend(names_after(&code, "super::"));
        }
        g.entry(m.clone()).or_default().extend(deps.into_iter().filter(|d| *d != m));
    }
    let known: BTreeSet<String> = g.keys().cloned().collect();
    for deps in g.values_mut() {
        deps.retain(|d| known.contains(d));
    }
    g
}

#[test]
fn the_finder_sees_groups_and_ignores_comments() {
    let s = names_after("use crate::{output::write, replay, self}; let x = crate::fluid::Eos; notcrate::no", "crate::");
    assert_eq!(s.into_iter().collect::<Vec<_>>(), ["fluid", "output", "replay"]);
    let mut g = BTreeMap::new();
    g.insert("a".to_string(), BTreeSet::from(["b".to_string()]));
    g.insert("b".to_string(), BTreeSet::from(["c".to_string()]));
    g.insert("c".to_string(), BTreeSet::from(["a".to_string()]));
    g.insert("d".to_string(), BTreeSet::from(["a".to_string()]));
    assert_eq!(cycles(&g), vec![vec!["a".to_string(), "b".to_string(), "c".to_string()]]);
}

#[test]
fn no_import_cycle_between_top_level_modules() {
    let g = top_level_graph();
    assert!(g.len() > 10 && g["run"].contains("pipeline"), "the scan found the modules: {g:?}");
    let c = cycles(&g);
    assert!(c.is_empty(), "import cycles between top-level modules: {c:?}");
}

#[test]
fn no_import_cycle_inside_a_directory_module() {
    let mut dirs: Vec<String> = std::fs::read_dir(src())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_dir())
        .map(|p| p.file_name().unwrap().to_string_lossy().to_string())
        .collect();
    dirs.sort();
    assert!(dirs.contains(&"fluid".to_string()));
    let mut found = Vec::new();
    for d in &dirs {
        for c in cycles(&submodule_graph(d)) {
            found.push(format!("{d}: {c:?}"));
        }
    }
    assert!(found.is_empty(), "import cycles inside directory modules:\n{}", found.join("\n"));
}
