//! The layers as `src/lib.rs` and `docs/architecture.md` state them, checked on the source: no
//! import circle between sibling modules anywhere in the daemon's or the SITL's library (a
//! file's `crate::…` and `super::…` paths, test modules left out: they are leaves), and the
//! daemon's top-level modules importing only the layers below them.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

type Module = Vec<String>;

/// Every `.rs` file under `dir`.
fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            sources(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// `src/daemon/core/mod.rs` → `daemon::core`; `lib.rs` and `main.rs` are the root.
fn module_of(root: &Path, file: &Path) -> Module {
    let rel = file.strip_prefix(root).unwrap().with_extension("");
    let mut m: Module = rel
        .iter()
        .map(|s| s.to_string_lossy().into_owned())
        .collect();
    if matches!(m.last().map(String::as_str), Some("mod" | "lib" | "main")) {
        m.pop();
    }
    m
}

/// The code a module runs: comments and its inline `#[cfg(test)] mod tests { … }` (at the end
/// by convention) cut; an out-of-line `mod tests;` is a file of its own, skipped by its path.
fn code(text: &str) -> String {
    let inline_tests = text
        .match_indices("#[cfg(test)]\nmod ")
        .map(|(i, _)| i)
        .find(|&i| {
            let rest = &text[i..];
            rest.find('{').unwrap_or(usize::MAX) < rest.find(';').unwrap_or(usize::MAX)
        });
    let text = inline_tests.map_or(text, |i| &text[..i]);
    text.lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n")
}

fn is_ident(s: &str) -> bool {
    !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
}

/// The module paths a file names: `crate::a::b…`, `super::a…`, and the first segment of each
/// item of `use crate::{a, b::c}` / `use super::{…}`.
fn paths_named(module: &Module, code: &str) -> Vec<Module> {
    let mut out = Vec::new();
    let bytes = code.as_bytes();
    for start in ["crate::", "super::"] {
        let mut from = 0;
        while let Some(i) = code[from..].find(start) {
            let at = from + i;
            from = at + start.len();
            if at > 0 && (bytes[at - 1].is_ascii_alphanumeric() || bytes[at - 1] == b'_') {
                continue;
            }
            let mut base: Module = if start == "crate::" {
                Vec::new()
            } else {
                module.clone()
            };
            let mut rest = &code[at..];
            if start == "super::" {
                while let Some(r) = rest.strip_prefix("super::") {
                    base.pop();
                    rest = r;
                }
            } else {
                rest = &rest["crate::".len()..];
            }
            if let Some(group) = rest.strip_prefix('{') {
                let group = group.split('}').next().unwrap_or("");
                for item in group.split(',') {
                    let first = item.trim().split("::").next().unwrap_or("").trim();
                    if is_ident(first) && first != "self" {
                        let mut m = base.clone();
                        m.push(first.to_string());
                        out.push(m);
                    }
                }
                continue;
            }
            let mut m = base;
            for seg in rest.split("::").take(3) {
                let seg: String = seg
                    .chars()
                    .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                    .collect();
                if !is_ident(&seg) {
                    break;
                }
                m.push(seg);
            }
            out.push(m);
        }
    }
    out
}

/// Edges between siblings: a file of `a::b::x` naming `a::c::y` is an edge `a::b → a::c`.
fn sibling_edges(root: &Path) -> BTreeMap<Module, BTreeSet<Module>> {
    let mut files = Vec::new();
    sources(root, &mut files);
    let modules: BTreeSet<Module> = files.iter().map(|f| module_of(root, f)).collect();
    let mut edges: BTreeMap<Module, BTreeSet<Module>> = BTreeMap::new();
    for file in &files {
        let m = module_of(root, file);
        if m.iter().any(|s| s == "tests") {
            continue;
        }
        let text = std::fs::read_to_string(file).unwrap();
        for mut target in paths_named(&m, &code(&text)) {
            while !target.is_empty() && !modules.contains(&target) {
                target.pop();
            }
            let common = m.iter().zip(&target).take_while(|(a, b)| a == b).count();
            if common < m.len() && common < target.len() {
                edges
                    .entry(m[..=common].to_vec())
                    .or_default()
                    .insert(target[..=common].to_vec());
            }
        }
    }
    edges
}

/// A circle in `edges`, if there is one (depth-first search).
fn circle(edges: &BTreeMap<Module, BTreeSet<Module>>) -> Option<Vec<Module>> {
    fn visit(
        v: &Module,
        edges: &BTreeMap<Module, BTreeSet<Module>>,
        done: &mut BTreeSet<Module>,
        path: &mut Vec<Module>,
    ) -> Option<Vec<Module>> {
        if let Some(i) = path.iter().position(|p| p == v) {
            return Some(path[i..].to_vec());
        }
        if !done.insert(v.clone()) {
            return None;
        }
        path.push(v.clone());
        for w in edges.get(v).into_iter().flatten() {
            if let Some(c) = visit(w, edges, done, path) {
                return Some(c);
            }
        }
        path.pop();
        None
    }
    let mut done = BTreeSet::new();
    for v in edges.keys() {
        if let Some(c) = visit(v, edges, &mut done, &mut Vec::new()) {
            return Some(c);
        }
    }
    None
}

fn show(c: &[Module]) -> String {
    c.iter()
        .map(|m| m.join("::"))
        .collect::<Vec<_>>()
        .join(" → ")
}

#[test]
fn no_import_circle_in_either_library() {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    for root in [
        repo.join("src"),
        repo.join("sitl/vehicle/src"),
        repo.join("sitl/src"),
    ] {
        let edges = sibling_edges(&root);
        assert!(
            edges.len() > 10,
            "{}: the scan found the modules",
            root.display()
        );
        if let Some(c) = circle(&edges) {
            panic!("{}: import circle {} → …", root.display(), show(&c));
        }
    }
}

/// `src/lib.rs`'s rule: `daemon → control, estimate, params, link`; `estimate → control,
/// params`; `ident` reads the daemon's tick CSV; `control` and `link` import nothing of ours but
/// `params`.
#[test]
fn the_daemons_layers_point_one_way() {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    let edges = sibling_edges(&repo.join("src"));
    let allowed: &[(&str, &[&str])] = &[
        ("params", &[]),
        ("control", &["params"]),
        ("ident", &["daemon", "params"]),
        ("link", &["params"]),
        ("estimate", &["control", "params"]),
        ("daemon", &["control", "estimate", "link", "params"]),
    ];
    for (from, to) in allowed {
        let named: BTreeSet<String> = edges
            .get(&vec![from.to_string()])
            .into_iter()
            .flatten()
            .map(|m| m[0].clone())
            .collect();
        let extra: Vec<&String> = named.iter().filter(|n| !to.contains(&n.as_str())).collect();
        assert!(extra.is_empty(), "{from} imports {extra:?}, beyond {to:?}");
    }
    // The checker sees the layers it checks (a scan that found nothing would pass).
    assert!(edges[&vec!["daemon".to_string()]].contains(&vec!["control".to_string()]));
}

/// The checker itself: a circle written in two files is found.
#[test]
fn a_circle_is_found() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("lib.rs"), "mod a;\nmod b;\n").unwrap();
    std::fs::write(dir.path().join("a.rs"), "use crate::b::X;\n").unwrap();
    std::fs::write(
        dir.path().join("b.rs"),
        "use super::{a::Y, c};\n#[cfg(test)]\nmod tests { use crate::zz; }\n",
    )
    .unwrap();
    let edges = sibling_edges(dir.path());
    let c = circle(&edges).expect("a ↔ b");
    assert_eq!(show(&c).len(), "a → b".len(), "{}", show(&c));
}

/// The daemon and the simulated vehicle link no plotting, batch or progress crate: only the
/// lab (`depthhold-sitl`) does. Read from the manifests' `[dependencies]`.
#[test]
fn only_the_lab_links_plotters_rayon_and_indicatif() {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    let deps = |manifest: &str| -> BTreeSet<String> {
        let text = std::fs::read_to_string(repo.join(manifest)).unwrap();
        let section = text
            .split("\n[dependencies]\n")
            .nth(1)
            .expect("a [dependencies] section");
        let section = section.split("\n[").next().unwrap_or("");
        section
            .lines()
            .filter_map(|l| l.split(['.', ' ', '=']).next())
            .filter(|n| !n.is_empty() && !n.starts_with('#'))
            .map(str::to_string)
            .collect()
    };
    let heavy = ["plotters", "rayon", "indicatif"];
    for manifest in ["Cargo.toml", "sitl/vehicle/Cargo.toml"] {
        let d = deps(manifest);
        assert!(
            d.contains("mavlink"),
            "{manifest}: the scan read its dependencies: {d:?}"
        );
        for h in heavy {
            assert!(!d.contains(h), "{manifest} depends on {h}");
        }
    }
    let lab = deps("sitl/Cargo.toml");
    assert!(
        heavy.iter().all(|h| lab.contains(*h)),
        "the lab has them: {lab:?}"
    );
}

/// The testkit is for tests: no product crate depends on it, and it links the daemon's
/// library alone (the daemon's tests use it, so what it links shows in `cargo tree -p
/// depthhold`: neither the vehicle nor the lab with their plotting and batch crates).
#[test]
fn the_testkit_is_a_dev_dependency_of_the_daemon_alone() {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    let section = |manifest: &str, name: &str| -> String {
        let text = std::fs::read_to_string(repo.join(manifest)).unwrap();
        text.split(&format!("\n[{name}]\n"))
            .nth(1)
            .unwrap_or("")
            .split("\n[")
            .next()
            .unwrap_or("")
            .to_string()
    };
    for manifest in ["Cargo.toml", "sitl/Cargo.toml", "sitl/vehicle/Cargo.toml"] {
        let deps = section(manifest, "dependencies");
        assert!(
            deps.contains("mavlink") || deps.contains("depthhold"),
            "{manifest}: read"
        );
        assert!(
            !deps.contains("depthhold-testkit"),
            "{manifest} depends on the testkit outside [dev-dependencies]"
        );
    }
    assert!(section("Cargo.toml", "dev-dependencies").contains("depthhold-testkit"));
    let kit = section("testkit/Cargo.toml", "dependencies");
    assert!(
        kit.contains("depthhold.workspace"),
        "the testkit's dependencies: {kit}"
    );
    for other in [
        "depthhold-vehicle",
        "depthhold-sitl",
        "plotters",
        "rayon",
        "indicatif",
    ] {
        assert!(!kit.contains(other), "the testkit links {other}");
    }
}

/// With `autotests = false`, a test file not declared in its `integration.rs` would never be
/// compiled: every one is.
#[test]
fn every_test_file_is_a_module_of_its_integration_binary() {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    for dir in ["tests", "sitl/tests"] {
        let root = std::fs::read_to_string(repo.join(dir).join("integration.rs")).unwrap();
        let mut seen = 0;
        for entry in std::fs::read_dir(repo.join(dir)).unwrap() {
            let path = entry.unwrap().path();
            let name = path.file_stem().unwrap().to_string_lossy().into_owned();
            let module =
                path.extension().is_some_and(|e| e == "rs") || path.join("mod.rs").is_file();
            if module && name != "integration" {
                seen += 1;
                assert!(
                    root.contains(&format!("mod {name};")),
                    "{dir}/{name} is not declared in {dir}/integration.rs"
                );
            }
        }
        assert!(seen > 5, "{dir}: the scan found the test files");
    }
}
