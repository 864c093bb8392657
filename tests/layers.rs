//! The crate's layers (issue #29, ARCHITECTURE.md "Layers"): every `crate::x` path in
//! a top-level module of `src/` names a module of a strictly lower layer. Read from
//! the text as `../shared/tools/module_cycles.py` reads it (a path in a comment or a
//! doc link counts too; `super::` paths stay inside their module), so this test and
//! the tool's "0 cycles" agree, and it needs no Python.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Each top-level module of `src/` and its layer, lowest first: numbers and limits
/// (0–1), the model (2), what reads a model (3), the laws and their certificates (4),
/// problems and outcomes (5), the contract and the text report (6), the commands (7),
/// `execute` (8), the batch and the exports (9), the form (10), the service (11).
const LAYERS: &[(&str, u8)] = &[
    ("bounds", 0),
    ("error", 0),
    ("format", 0),
    ("gains", 0),
    ("nearest", 0),
    ("optim", 0),
    ("work", 0),
    ("validate", 1),
    ("model", 2),
    ("http", 3),
    ("robot", 3),
    ("sim", 3),
    ("laws", 4),
    ("outcome", 5),
    ("problem", 5),
    ("contract", 6),
    ("text", 6),
    ("commands", 7),
    ("execute", 8),
    ("batch", 9),
    ("export", 9),
    ("ui", 10),
    ("service", 11),
];

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .expect("read src")
        .map(|e| e.expect("dir entry").path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The top-level module a file of `src/` belongs to (`None`: lib.rs or main.rs).
fn module_of(path: &Path) -> Option<String> {
    let rel = path.strip_prefix(src()).expect("under src");
    let first = rel.components().next()?.as_os_str().to_str()?.to_string();
    let name = first.strip_suffix(".rs").unwrap_or(&first).to_string();
    (name != "lib" && name != "main").then_some(name)
}

fn is_ident(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// The first lowercase segment of every `crate::` path in `text`, and of each
/// lowercase name in a `use crate::{…};` group.
fn named_modules(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let mut rest = text;
    while let Some(i) = rest.find("crate::") {
        let before_ok = rest[..i].chars().next_back().is_none_or(|c| !is_ident(c));
        let after = &rest[i + "crate::".len()..];
        if before_ok {
            if let Some(group) = after.strip_prefix('{') {
                let end = group.find("};").unwrap_or(group.len());
                for name in group[..end].split(|c: char| !is_ident(c) && c != ':') {
                    let first = name.split("::").next().unwrap_or("");
                    if first.starts_with(|c: char| c.is_ascii_lowercase()) {
                        out.insert(first.to_string());
                    }
                }
            } else {
                let seg: String = after.chars().take_while(|c| is_ident(*c)).collect();
                if seg.starts_with(|c: char| c.is_ascii_lowercase()) {
                    out.insert(seg);
                }
            }
        }
        rest = after;
    }
    out
}

#[test]
fn every_module_names_only_modules_of_lower_layers() {
    let layer: BTreeMap<&str, u8> = LAYERS.iter().copied().collect();
    let mut files = Vec::new();
    rust_files(&src(), &mut files);
    let mut wrong = Vec::new();
    let mut unplaced = BTreeSet::new();
    for f in &files {
        let Some(me) = module_of(f) else { continue };
        let Some(&mine) = layer.get(me.as_str()) else {
            unplaced.insert(me);
            continue;
        };
        let text = std::fs::read_to_string(f).expect("read source");
        for target in named_modules(&text) {
            if target == me {
                continue;
            }
            match layer.get(target.as_str()) {
                Some(&theirs) if theirs < mine => {}
                Some(&theirs) => wrong.push(format!(
                    "{} (layer {mine}) names crate::{target} (layer {theirs})",
                    f.strip_prefix(src()).expect("under src").display()
                )),
                // A path that is not a module of src (a macro, `crate::Error`'s
                // lowercase cousin) is not an edge.
                None => {}
            }
        }
    }
    assert!(
        unplaced.is_empty(),
        "modules without a layer in LAYERS (place them, and in ARCHITECTURE.md): {unplaced:?}"
    );
    assert!(
        wrong.is_empty(),
        "imports against the layers:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn every_layered_module_exists() {
    for (name, _) in LAYERS {
        let file = src().join(format!("{name}.rs"));
        let dir = src().join(name).join("mod.rs");
        assert!(
            file.exists() || dir.exists(),
            "LAYERS names {name}, which src has not"
        );
    }
}

/// The reader finds what the layer test relies on: plain paths, groups, and no
/// match inside a longer name.
#[test]
fn the_path_reader_sees_paths_groups_and_not_lookalikes() {
    let found = named_modules(
        "use crate::laws::kasac;\nuse crate::{sim::Plant, work::WorkLimit};\n/// [`x`](crate::model::Model)\nmy_crate::service::x",
    );
    let want: BTreeSet<String> = ["laws", "sim", "work", "model"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    assert_eq!(found, want);
}
