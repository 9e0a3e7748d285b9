//! Every document the repository cites is in it: a path `docs/….md` (with its `§N` section, if
//! one is given) in any source, model, scenario, parameter or script file, and every relative
//! link of the README and of `docs/`. Documents outside the repository are cited as public
//! sources (a paper by title and section, ArduPilot's files by path), never by a local path.

use std::path::{Path, PathBuf};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");
/// Text files that may cite, by extension; `fuzz/corpus` and `fuzz/regressions` are data.
const KINDS: [&str; 9] = [
    "rs", "toml", "parm", "py", "sh", "lua", "md", "service", "txt",
];
const SKIP: [&str; 5] = ["target", ".git", "corpus", "regressions", "venv"];

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if path.is_dir() {
            if !SKIP.contains(&name.as_str()) && !name.starts_with('.') {
                files(&path, out);
            }
        } else if path
            .extension()
            .is_some_and(|e| KINDS.contains(&e.to_string_lossy().as_ref()))
        {
            out.push(path);
        }
    }
}

/// Whether `doc` has a heading numbered `section` (`## 4.` / `### 2.3 …`).
fn has_section(doc: &str, section: &str) -> bool {
    doc.lines().filter(|l| l.starts_with('#')).any(|l| {
        l.trim_start_matches('#')
            .trim_start()
            .strip_prefix(section)
            .is_some_and(|rest| rest.is_empty() || rest.starts_with([' ', '.']))
    })
}

/// `docs/x.md §2.3` citations in `text`: (path, section).
fn cited(text: &str) -> Vec<(String, Option<String>)> {
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(i) = text[from..].find("docs/") {
        let at = from + i;
        from = at + 5;
        let before = text[..at].chars().next_back();
        if before.is_some_and(|c| c.is_alphanumeric() || c == '/' || c == '_' || c == '-') {
            continue;
        }
        let path: String = text[at..]
            .chars()
            .take_while(|c| c.is_alphanumeric() || "/._-".contains(*c))
            .collect();
        let Some(path) = path.strip_suffix('.').map_or(Some(path.as_str()), Some) else {
            continue;
        };
        if !path.ends_with(".md") {
            continue;
        }
        let rest = &text[at + path.len()..];
        let section = rest
            .strip_prefix(" §")
            .or_else(|| rest.strip_prefix(", §"))
            .map(|r| {
                r.chars()
                    .take_while(|c| c.is_ascii_digit() || *c == '.')
                    .collect::<String>()
                    .trim_end_matches('.')
                    .to_string()
            })
            .filter(|s| !s.is_empty());
        out.push((path.to_string(), section));
    }
    out
}

/// Relative Markdown links `](target)` of a document (not URLs, not anchors alone).
fn links(text: &str) -> Vec<String> {
    text.split("](")
        .skip(1)
        .filter_map(|r| r.split(')').next())
        .map(|t| t.split('#').next().unwrap_or("").to_string())
        .filter(|t| !t.is_empty() && !t.contains("://") && !t.starts_with("mailto:"))
        .collect()
}

#[test]
fn every_cited_document_is_in_the_repository() {
    let root = Path::new(ROOT);
    let mut all = Vec::new();
    files(root, &mut all);
    assert!(all.len() > 100, "the scan found the repository's files");
    let mut missing = Vec::new();
    let mut checked = 0;
    for file in &all {
        let Ok(text) = std::fs::read_to_string(file) else {
            continue;
        };
        let rel = file.strip_prefix(root).unwrap().display().to_string();
        if rel == "tests/citations.rs" {
            continue; // its own examples
        }
        for note in ["DESIGN.md", "../shared/reference", "rust-mavlink.md"] {
            if text.contains(note) {
                missing.push(format!(
                    "{rel}: cites {note}, which is not in the repository"
                ));
            }
        }
        for (path, section) in cited(&text) {
            checked += 1;
            match std::fs::read_to_string(root.join(&path)) {
                Err(_) => missing.push(format!("{rel}: {path} does not exist")),
                Ok(doc) => {
                    if let Some(s) = section
                        && !has_section(&doc, &s)
                    {
                        missing.push(format!("{rel}: {path} has no section {s}"));
                    }
                }
            }
        }
        if rel.ends_with(".md") {
            for link in links(&text) {
                checked += 1;
                if !file.parent().unwrap().join(&link).exists() {
                    missing.push(format!("{rel}: link {link} does not resolve"));
                }
            }
        }
    }
    assert!(checked > 100, "citations found: {checked}");
    assert!(missing.is_empty(), "{}", missing.join("\n"));
}

#[test]
fn the_scanner_finds_sections_and_links() {
    assert_eq!(
        cited("see docs/reference/auv-model.md §2.3, and (docs/tuning.md)."),
        vec![
            (
                "docs/reference/auv-model.md".to_string(),
                Some("2.3".to_string())
            ),
            ("docs/tuning.md".to_string(), None)
        ]
    );
    assert!(has_section("# T\n\n### 2.3 Equations\n", "2.3"));
    assert!(has_section("# T\n\n## 4. NPS AUV II\n", "4"));
    assert!(!has_section("# T\n\n### 2.31 Other\n", "2.3"));
    assert_eq!(
        links("[a](b.md#x) [u](https://x) [c](../d.png)"),
        ["b.md", "../d.png"]
    );
}
