//! The source tree keeps the layering of `docs/architecture.md`: every file
//! imports only from its own folder or from layers below it, and the files
//! of one folder import each other without cycles.
//!
//! Layers, bottom to top: `error` -> `io` -> `data` -> `fit` -> `output` ->
//! `report`, `analysis`, `batch` -> `cli` (the binary, which reaches the library
//! only as `ratbrdf::`). The evaluator crate sits below all of them (Cargo
//! enforces that: it does not depend on `ratbrdf`).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Rank of each top-level module of `src/`: a file may import a module of
/// strictly lower rank, or its own folder.
fn rank(module: &str) -> Option<u32> {
    Some(match module {
        "error" => 0,
        "io" => 1,
        "data" => 2,
        "fit" => 3,
        "output" => 4,
        "report" | "analysis" | "batch" => 5,
        "cli" => 6,
        _ => return None,
    })
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// Code lines of a file before its test module, without comments.
fn code_lines(text: &str) -> Vec<String> {
    text.lines()
        .take_while(|l| !l.trim_start().starts_with("#[cfg(test)]"))
        .map(|l| l.trim())
        .filter(|l| !l.starts_with("//"))
        .map(|l| l.split("//").next().unwrap_or("").to_string())
        .collect()
}

/// Identifiers following `prefix` (`crate::`, `super::`) in a line, where
/// the prefix starts a path (`super::super::x` and `foo_crate::x` are not
/// matches, and neither is the `super` a `super::super::` path names).
fn after(line: &str, prefix: &str) -> Vec<String> {
    let mut out = vec![];
    let bytes = line.as_bytes();
    let mut from = 0;
    while let Some(off) = line[from..].find(prefix) {
        let i = from + off;
        from = i + prefix.len();
        let starts_path =
            i == 0 || !(bytes[i - 1].is_ascii_alphanumeric() || bytes[i - 1] == b'_' || bytes[i - 1] == b':');
        let name: String = line[from..].chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
        let followed_by_path = line[from + name.len()..].starts_with("::");
        if starts_path && !name.is_empty() && name != "super" && (followed_by_path || prefix == "crate::") {
            out.push(name);
        }
    }
    out
}

struct File {
    /// Top-level module (`fit` for `src/fit/search.rs` and for
    /// `src/fit/split/check.rs`, `io` for `src/io.rs`).
    top: String,
    /// The folder below `src/` as a module path (`fit`, `fit::split`), or
    /// the top-level name.
    folder: String,
    /// File stem inside its folder (`check`), or the top-level name.
    stem: String,
    lines: Vec<String>,
}

fn files() -> Vec<(PathBuf, File)> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut paths = vec![];
    rust_files(&src, &mut paths);
    paths.sort();
    paths
        .into_iter()
        .filter_map(|p| {
            let rel = p.strip_prefix(&src).unwrap().to_path_buf();
            let parts: Vec<String> = rel.iter().map(|s| s.to_string_lossy().into_owned()).collect();
            let stem = |s: &str| s.trim_end_matches(".rs").to_string();
            let (top, folder, file_stem) = match parts.as_slice() {
                [f] => (stem(f), stem(f), stem(f)),
                [d, f] => (d.clone(), d.clone(), stem(f)),
                // A file's own folder inside a layer (`fit/split/`).
                [d, sub, f] => (d.clone(), format!("{d}::{sub}"), stem(f)),
                _ => panic!("{}: the layout has at most two folder levels under src/", rel.display()),
            };
            if top == "lib" || top == "main" {
                return None;
            }
            let text = std::fs::read_to_string(&p).unwrap();
            Some((rel, File { top, folder, stem: file_stem, lines: code_lines(&text) }))
        })
        .collect()
}

#[test]
fn every_file_imports_only_its_folder_or_lower_layers() {
    let mut bad = vec![];
    for (rel, f) in files() {
        let own = rank(&f.top).unwrap_or_else(|| panic!("{}: module '{}' has no layer", rel.display(), f.top));
        for line in &f.lines {
            for m in after(line, "crate::") {
                if m == f.top || (f.top == "cli" && m == "cli") {
                    continue;
                }
                match rank(&m) {
                    Some(r) if r < own => {}
                    _ => bad.push(format!("{}: `{line}` reaches up or sideways to `{m}`", rel.display())),
                }
            }
        }
    }
    assert!(bad.is_empty(), "imports against the layering:\n{}", bad.join("\n"));
}

#[test]
fn files_of_a_folder_import_each_other_without_cycles() {
    // Graph per folder: file stem -> sibling stems it names through `super::`
    // or `crate::<folder>::`. `mod.rs` only declares and re-exports. A
    // folder inside a layer (`fit/split/`) is one node of its layer's graph
    // (`split`), with the layer's files its files name as `crate::fit::x`.
    let mut graphs: BTreeMap<String, BTreeMap<String, BTreeSet<String>>> = BTreeMap::new();
    for (_, f) in files() {
        if f.stem == f.top || f.stem == "mod" {
            continue;
        }
        let mut deps = BTreeSet::new();
        for line in &f.lines {
            deps.extend(after(line, "super::"));
            deps.extend(after(line, &format!("crate::{}::", f.folder)));
        }
        deps.remove(&f.stem);
        graphs.entry(f.folder.clone()).or_default().entry(f.stem.clone()).or_default().extend(deps);
        if let Some(sub) = f.folder.strip_prefix(&format!("{}::", f.top)) {
            let mut up = BTreeSet::new();
            for line in &f.lines {
                up.extend(after(line, &format!("crate::{}::", f.top)));
            }
            up.remove(sub);
            graphs.entry(f.top.clone()).or_default().entry(sub.to_string()).or_default().extend(up);
        }
    }
    assert!(graphs.len() >= 5, "folders found: {:?}", graphs.keys().collect::<Vec<_>>());
    for (folder, g) in &graphs {
        // Depth-first search for a back edge.
        fn visit(
            n: &str,
            g: &BTreeMap<String, BTreeSet<String>>,
            state: &mut BTreeMap<String, u8>,
            path: &mut Vec<String>,
        ) -> Option<Vec<String>> {
            match state.get(n) {
                Some(1) => {
                    let mut cycle = path.clone();
                    cycle.push(n.to_string());
                    return Some(cycle);
                }
                Some(2) => return None,
                _ => {}
            }
            state.insert(n.to_string(), 1);
            path.push(n.to_string());
            for d in g.get(n).into_iter().flatten() {
                if g.contains_key(d) {
                    if let Some(c) = visit(d, g, state, path) {
                        return Some(c);
                    }
                }
            }
            path.pop();
            state.insert(n.to_string(), 2);
            None
        }
        let mut state = BTreeMap::new();
        for n in g.keys() {
            if let Some(c) = visit(n, g, &mut state, &mut vec![]) {
                panic!("src/{}: import cycle {}", folder.replace("::", "/"), c.join(" -> "));
            }
        }
    }
}

#[test]
fn the_checker_sees_a_violation() {
    // The checks above must be able to fail: an upward import and a cycle.
    let up = code_lines("use crate::report::run;\n// use crate::cli::x;\n#[cfg(test)]\nuse crate::cli::y;");
    assert_eq!(up.iter().flat_map(|l| after(l, "crate::")).collect::<Vec<_>>(), vec!["report"]);
    assert!(rank("report").unwrap() > rank("data").unwrap());
    assert_eq!(after("use super::super::csv::x; use super::split::y;", "super::"), vec!["split"]);
}
