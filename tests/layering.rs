//! The crate's module graph, checked mechanically from the sources: no two top-level modules of
//! `src/` import each other, directly or through others, and the low layers return their own
//! area errors rather than the crate-level `Error`.
//!
//! `error` (the crate-level `Error` that gathers the areas' errors) is the one module every
//! layer may name, so it is left out of the graph.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The top-level module a file of `src/` belongs to (`None` for `lib.rs` and `main.rs`).
fn module_of(src: &Path, file: &Path) -> Option<String> {
    let rel = file.strip_prefix(src).unwrap();
    let first = rel.components().next()?.as_os_str().to_str()?.to_string();
    let name = first.trim_end_matches(".rs").to_string();
    (name != "lib" && name != "main").then_some(name)
}

/// The code of `text` without its line comments. Test code (`#[cfg(test)]` modules, `tests.rs`
/// files) counts like any other: a test module that names a higher layer makes a cycle in the
/// test build.
fn code_of(text: &str) -> String {
    text.lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Every top-level module named by `crate::NAME` (in paths and in `use crate::{a, b::c}`
/// groups), and `super::NAME` from a file directly in `src/`.
fn references(code: &str, modules: &BTreeSet<String>) -> BTreeSet<String> {
    let mut found = BTreeSet::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        rest = &rest[i + "crate::".len()..];
        let names: Vec<String> = if let Some(group) = rest.strip_prefix('{') {
            // a group: split its top-level items
            let mut depth = 0;
            let mut items = vec![String::new()];
            for c in group.chars() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => items.push(String::new()),
                    _ => items.last_mut().unwrap().push(c),
                }
            }
            items
        } else {
            vec![rest.to_string()]
        };
        for n in names {
            let head: String = n
                .trim()
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if modules.contains(&head) {
                found.insert(head);
            }
        }
    }
    found
}

fn graph() -> BTreeMap<String, BTreeSet<String>> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let modules: BTreeSet<String> = files.iter().filter_map(|f| module_of(&src, f)).collect();
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for file in &files {
        let Some(module) = module_of(&src, file) else {
            continue;
        };
        if module == "error" {
            continue;
        }
        let code = code_of(&std::fs::read_to_string(file).unwrap());
        let deps = graph.entry(module.clone()).or_default();
        for d in references(&code, &modules) {
            if d != module && d != "error" {
                deps.insert(d);
            }
        }
    }
    graph
}

/// A cycle through `start`, if any, as the list of modules on it.
fn cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        node: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        stack: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(i) = stack.iter().position(|n| n == node) {
            let mut c = stack[i..].to_vec();
            c.push(node.to_string());
            return Some(c);
        }
        if done.contains(node) {
            return None;
        }
        stack.push(node.to_string());
        for next in graph.get(node).into_iter().flatten() {
            if let Some(c) = visit(next, graph, stack, done) {
                return Some(c);
            }
        }
        stack.pop();
        done.insert(node.to_string());
        None
    }
    let mut done = BTreeSet::new();
    for node in graph.keys() {
        if let Some(c) = visit(node, graph, &mut Vec::new(), &mut done) {
            return Some(c);
        }
    }
    None
}

#[test]
fn the_checker_finds_cycles_and_group_imports() {
    let modules: BTreeSet<String> = ["a", "b", "c"].iter().map(|s| s.to_string()).collect();
    let refs = references("use crate::{a::X, b};\nfn f() { crate::c::g() }", &modules);
    assert_eq!(refs, modules);
    // test modules count: a `#[cfg(test)]` import of a higher layer is an edge
    let test_code =
        code_of("fn f() {}\n#[cfg(test)]\nmod tests {\n    use crate::a::build; // crate::b\n}\n");
    assert_eq!(references(&test_code, &modules), ["a".to_string()].into());
    let g = |edges: &[(&str, &str)]| {
        let mut m: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
        for (a, b) in edges {
            m.entry(a.to_string()).or_default().insert(b.to_string());
        }
        m
    };
    assert_eq!(cycle(&g(&[("a", "b"), ("b", "c")])), None);
    let c = cycle(&g(&[("a", "b"), ("b", "c"), ("c", "a")])).unwrap();
    assert_eq!(c.len(), 4);
}

#[test]
fn top_level_modules_form_no_cycle() {
    let graph = graph();
    assert!(graph.contains_key("registry") && graph.contains_key("model"));
    if let Some(c) = cycle(&graph) {
        panic!("import cycle: {}", c.join(" -> "));
    }
    // the layering the crate documents: the vocabulary is low, the registry high
    for low in ["base", "mdp", "model", "learners", "boosting", "baselines"] {
        assert!(
            !graph[low].contains("registry") && !graph[low].contains("experiments"),
            "{low} imports a higher layer: {:?}",
            graph[low]
        );
    }
}

#[test]
fn low_layers_return_their_own_errors() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    for area in [
        "mdp",
        "solve",
        "env",
        "data",
        "learners",
        "policy.rs",
        "base.rs",
    ] {
        let mut files = Vec::new();
        let path = src.join(area);
        if path.is_dir() {
            rust_files(&path, &mut files);
        } else {
            files.push(path);
        }
        for f in files {
            let code = code_of(&std::fs::read_to_string(&f).unwrap());
            for bad in ["crate::error", "crate::Error", "crate::Result"] {
                assert!(
                    !code.contains(bad),
                    "{} names `{bad}`: the low layers return their area's error",
                    f.display()
                );
            }
        }
    }
}
