//! The crate's module import graph has no cycle (the layering in the crate docs): read every
//! source file, collect the `crate::`, `super::` and `self::` paths of its non-test code, resolve
//! each to the deepest module it names, and look for a cycle.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Edges between modules that other work owns and that this test does not judge yet.
/// `exact` <-> `obstacle`: the exact phase places obstacle boxes and obstacles call the exact phase.
const KNOWN_ELSEWHERE: [(&str, &str); 1] = [("exact", "obstacle")];

/// Module path of a source file relative to `src/` (`lib.rs` is the root, `crate`).
fn module_of(rel: &Path) -> String {
    let mut parts: Vec<String> = rel.iter().map(|p| p.to_string_lossy().into_owned()).collect();
    let last = parts.pop().expect("file name");
    let stem = last.trim_end_matches(".rs").to_string();
    if stem != "mod" && !(parts.is_empty() && stem == "lib") {
        parts.push(stem);
    }
    if parts.is_empty() {
        "crate".into()
    } else {
        parts.join("::")
    }
}

/// Source text without comments, string literals and the `#[cfg(test)]` part (tests sit at the end).
fn code_of(text: &str) -> String {
    let text = text.split("#[cfg(test)]").next().unwrap_or("");
    let chars: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        let next = chars.get(i + 1).copied();
        if c == '/' && next == Some('/') {
            while i < chars.len() && chars[i] != '\n' {
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            while i + 1 < chars.len() && !(chars[i] == '*' && chars[i + 1] == '/') {
                i += 1;
            }
            i += 2;
        } else if c == '"' {
            i += 1;
            while i < chars.len() && chars[i] != '"' {
                i += if chars[i] == '\\' { 2 } else { 1 };
            }
            i += 1;
            out.push_str("\"\"");
        } else if c == '\'' && chars.get(i + 2) == Some(&'\'') {
            // A char literal such as '"' or '{'.
            i += 3;
        } else if c == '\'' && next == Some('\\') {
            // An escaped char literal such as '\'' or '\n': skip to its closing quote.
            i += 3;
            while i < chars.len() && chars[i] != '\'' {
                i += 1;
            }
            i += 1;
        } else {
            out.push(c);
            i += 1;
        }
    }
    out
}

fn is_ident(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// Every path starting at `crate`, `super` or `self`, brace groups expanded, as segment lists.
fn paths_in(code: &str) -> Vec<Vec<String>> {
    let chars: Vec<char> = code.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let starts_word = i == 0 || !is_ident(chars[i - 1]) && chars[i - 1] != ':';
        let rest: String = chars[i..chars.len().min(i + 8)].iter().collect();
        let head = ["crate::", "super::", "self::"]
            .into_iter()
            .find(|h| rest.starts_with(h));
        match head {
            Some(h) if starts_word => {
                let (paths, end) = parse_path(&chars, i, Vec::new());
                out.extend(paths);
                i = end.max(i + h.len());
            }
            _ => i += 1,
        }
    }
    out
}

/// Parses `a::b::{c, d::e}` from `i`; returns the expanded paths and the index after the path.
fn parse_path(chars: &[char], mut i: usize, prefix: Vec<String>) -> (Vec<Vec<String>>, usize) {
    let mut segs = prefix;
    loop {
        while i < chars.len() && chars[i].is_whitespace() {
            i += 1;
        }
        if i < chars.len() && chars[i] == '{' {
            let mut out = Vec::new();
            i += 1;
            loop {
                while i < chars.len() && (chars[i].is_whitespace() || chars[i] == ',') {
                    i += 1;
                }
                if i >= chars.len() || chars[i] == '}' {
                    return (out, i + 1);
                }
                let (paths, end) = parse_path(chars, i, segs.clone());
                out.extend(paths);
                // Skip `as name` and anything else up to the next item.
                i = end;
                while i < chars.len() && chars[i] != ',' && chars[i] != '}' {
                    i += 1;
                }
            }
        }
        let start = i;
        while i < chars.len() && is_ident(chars[i]) {
            i += 1;
        }
        if i == start {
            return (vec![segs], i);
        }
        segs.push(chars[start..i].iter().collect());
        if chars.get(i) == Some(&':') && chars.get(i + 1) == Some(&':') {
            i += 2;
        } else {
            return (vec![segs], i);
        }
    }
}

/// The deepest module a path names, from module `from`.
fn resolve(from: &str, path: &[String], modules: &BTreeSet<String>) -> Option<String> {
    let mut base: Vec<String> = if from == "crate" {
        Vec::new()
    } else {
        from.split("::").map(String::from).collect()
    };
    let mut rest = path;
    match path.first().map(String::as_str) {
        Some("crate") => {
            base.clear();
            rest = &path[1..];
        }
        Some("super") | Some("self") => {
            while let Some(s) = rest.first() {
                match s.as_str() {
                    "super" => {
                        base.pop();
                    }
                    "self" => {}
                    _ => break,
                }
                rest = &rest[1..];
            }
        }
        _ => return None,
    }
    let mut best = if base.is_empty() {
        "crate".to_string()
    } else {
        base.join("::")
    };
    let mut cur = base;
    for s in rest {
        cur.push(s.clone());
        let name = cur.join("::");
        if modules.contains(&name) {
            best = name;
        } else {
            break;
        }
    }
    Some(best)
}

fn graph() -> BTreeMap<String, BTreeSet<String>> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    let mut stack = vec![src.clone()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).expect("read src") {
            let p = entry.expect("entry").path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|e| e == "rs") {
                files.push(p);
            }
        }
    }
    let modules: BTreeSet<String> = files.iter().map(|p| module_of(p.strip_prefix(&src).unwrap())).collect();
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for p in &files {
        let from = module_of(p.strip_prefix(&src).unwrap());
        let code = code_of(&std::fs::read_to_string(p).expect("read file"));
        let targets = edges.entry(from.clone()).or_default();
        for path in paths_in(&code) {
            if let Some(to) = resolve(&from, &path, &modules) {
                let known = KNOWN_ELSEWHERE
                    .iter()
                    .any(|&(a, b)| (a == from && b == to) || (b == from && a == to));
                if to != from && !known {
                    targets.insert(to);
                }
            }
        }
    }
    edges
}

/// A cycle through the graph, if any (depth-first search with colours).
fn find_cycle(edges: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        edges: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(n.to_string(), 1);
        stack.push(n.to_string());
        for m in edges.get(n).into_iter().flatten() {
            match state.get(m.as_str()).copied().unwrap_or(0) {
                1 => {
                    let at = stack.iter().position(|s| s == m).unwrap();
                    let mut cycle = stack[at..].to_vec();
                    cycle.push(m.clone());
                    return Some(cycle);
                }
                0 => {
                    if let Some(c) = visit(m, edges, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(n.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for n in edges.keys() {
        if state.get(n.as_str()).copied().unwrap_or(0) == 0 {
            let mut stack = Vec::new();
            if let Some(c) = visit(n, edges, &mut state, &mut stack) {
                return Some(c);
            }
        }
    }
    None
}

#[test]
fn the_module_import_graph_has_no_cycle() {
    let edges = graph();
    assert!(edges.len() > 20, "read the crate's modules: {:?}", edges.keys());
    if let Some(cycle) = find_cycle(&edges) {
        panic!("module import cycle: {}", cycle.join(" -> "));
    }
}

#[test]
fn the_plain_model_sits_below_kinematics_and_collision() {
    let edges = graph();
    // Everything the plain model and the model file reach, transitively.
    for root in ["plain", "model_file", "tool_file"] {
        let mut seen = BTreeSet::new();
        let mut todo = vec![root.to_string()];
        while let Some(n) = todo.pop() {
            for m in edges.get(&n).into_iter().flatten() {
                if seen.insert(m.clone()) {
                    todo.push(m.clone());
                }
            }
        }
        for above in ["model", "fk", "collision", "motion_bound", "self_pairs", "batch"] {
            assert!(!seen.contains(above), "{root} reaches {above}: {seen:?}");
        }
        assert!(
            !seen.iter().any(|m| m == "ik" || m.starts_with("ik::")),
            "{root} reaches ik: {seen:?}"
        );
    }
    // The derived caches come from modules that see only the plain model.
    for cache in ["ik::select", "motion_bound", "self_pairs"] {
        assert!(edges[cache].contains("plain"), "{cache} builds on the plain model");
        assert!(!edges[cache].contains("model"), "{cache} imports the robot model");
    }
    assert!(edges["model"].contains("ik::select") && edges["model"].contains("self_pairs"));
}

#[test]
fn the_parser_finds_the_paths_of_a_use_group() {
    let code = code_of(
        "use crate::a::{b::C, d};\n// use crate::zz;\nlet s = \"crate::yy\";\nsuper::super::e::f(); x::crate_like::g",
    );
    let found = paths_in(&code);
    let want: Vec<Vec<String>> = [
        vec!["crate", "a", "b", "C"],
        vec!["crate", "a", "d"],
        vec!["super", "super", "e", "f"],
    ]
    .iter()
    .map(|v| v.iter().map(|s| s.to_string()).collect())
    .collect();
    assert_eq!(found, want);
    let modules: BTreeSet<String> = ["a", "a::b", "e"].iter().map(|s| s.to_string()).collect();
    assert_eq!(resolve("crate", &found[0], &modules).as_deref(), Some("a::b"));
    assert_eq!(resolve("x::y", &found[2], &modules).as_deref(), Some("e"));
}
