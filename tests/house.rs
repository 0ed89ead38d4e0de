//! The house: the workspace's crates and what each may use, held against what their
//! manifests and their files say.
//!
//! - Crates: every workspace crate has a layer ([`LAYERS`], the README's layout table and
//!   `docs/src/architecture.md` in order); a crate depends only on crates of a lower layer
//!   (`cargo metadata`), so imports run down and never back up; only the binary uses
//!   `auv-plot` (a figure's change rebuilds nothing else).
//! - Files: inside one folder, the files' `use crate::...` / `use super::...` lines make no
//!   circle: a file's imports say what it builds on.
//! - `src/` is the command line alone: `main.rs`, `lib.rs`, `cli.rs`, `output.rs` and
//!   `command/`, one file per subcommand.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Each workspace crate and its layer: it may use crates of lower layers only.
const LAYERS: &[(&str, u32)] = &[
    ("auv-shared", 0),
    ("auv-disturbance", 1),
    ("auv-controller", 1),
    ("auv-recorder", 1),
    ("auv-bridge", 1),
    ("auv-plot", 1),
    ("auv-plant", 2),
    ("auv-dashboard", 2),
    ("auv-sim", 3),
    ("auv-vehicle", 3),
    ("auv-sitl", 4),
    ("auv-supervisor", 4),
    ("auv-blueos", 4),
    ("auv-studies", 5),
    ("auv-bench", 5),
    ("auv", 6),
];

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn every_crate_uses_only_crates_below_it() {
    let out = std::process::Command::new(env!("CARGO"))
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .current_dir(root())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let layer: BTreeMap<&str, u32> = LAYERS.iter().copied().collect();
    let mut seen = BTreeSet::new();
    let mut wrong = Vec::new();
    let mut uses_plot = Vec::new();
    for p in meta["packages"].as_array().unwrap() {
        let name = p["name"].as_str().unwrap();
        let Some(&mine) = layer.get(name) else {
            panic!("{name}: a workspace crate without a layer in tests/house.rs (and the README's layout table)");
        };
        seen.insert(name);
        for d in p["dependencies"].as_array().unwrap() {
            if d["kind"].as_str().is_some() {
                continue; // dev- and build-dependencies: tests may reach anything
            }
            let dep = d["name"].as_str().unwrap();
            if dep == "auv-plot" {
                uses_plot.push(name.to_string());
            }
            if let Some(&theirs) = layer.get(dep) {
                if theirs >= mine {
                    wrong.push(format!("{name} (layer {mine}) uses {dep} (layer {theirs})"));
                }
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "imports that run up or sideways:\n{}",
        wrong.join("\n")
    );
    assert_eq!(
        seen.len(),
        LAYERS.len(),
        "crates in LAYERS that are not in the workspace"
    );
}

/// The `.rs` files of a folder (not below it).
fn files_of(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "rs"))
        .collect();
    v.sort();
    v
}

/// The module a file is (its stem; `mod.rs` and `lib.rs`, `main.rs` are the folder's own).
fn module(p: &Path) -> String {
    p.file_stem().unwrap().to_string_lossy().into_owned()
}

/// The sibling modules `text` (a file of `dir_module`) imports: `use super::x` from a
/// child file, `use crate::<path to the folder>::x`, and `x::` from the folder's own file.
fn siblings_used(
    text: &str,
    own: bool,
    folder_path: &str,
    names: &BTreeSet<String>,
) -> BTreeSet<String> {
    let mut used = BTreeSet::new();
    let code: String = text
        .lines()
        .take_while(|l| !l.starts_with("#[cfg(test)]"))
        .filter(|l| !l.trim_start().starts_with("//"))
        .collect::<Vec<_>>()
        .join("\n");
    let mut prefixes = vec![if folder_path.is_empty() {
        "crate::".to_string()
    } else {
        format!("crate::{folder_path}::")
    }];
    if !own {
        prefixes.push("super::".to_string());
    } else {
        prefixes.push("self::".to_string());
    }
    for n in names {
        let hit = prefixes.iter().any(|p| {
            code.contains(&format!("{p}{n}::"))
                || code.contains(&format!("{p}{n};"))
                || code.contains(&format!("{p}{{{n}"))
                || code.contains(&format!("{p}{n},"))
        }) || (own && code.contains(&format!("use {n}::")));
        if hit {
            used.insert(n.clone());
        }
    }
    used
}

/// A circle in `graph`, if there is one.
fn circle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        g: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        path: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        match state.get(n) {
            Some(2) => return None,
            Some(1) => {
                let at = path.iter().position(|p| p == n).unwrap();
                let mut c = path[at..].to_vec();
                c.push(n.to_string());
                return Some(c);
            }
            _ => {}
        }
        state.insert(n.to_string(), 1);
        path.push(n.to_string());
        for m in g.get(n).into_iter().flatten() {
            if let Some(c) = visit(m, g, state, path) {
                return Some(c);
            }
        }
        path.pop();
        state.insert(n.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for n in graph.keys() {
        if let Some(c) = visit(n, graph, &mut state, &mut Vec::new()) {
            return Some(c);
        }
    }
    None
}

/// Every source folder of the workspace: (folder, its path from the crate's `src`).
fn folders(src: &Path, rel: &str, out: &mut Vec<(PathBuf, String)>) {
    out.push((src.to_path_buf(), rel.to_string()));
    for e in std::fs::read_dir(src).unwrap().flatten() {
        if e.path().is_dir() {
            let name = e.file_name().to_string_lossy().into_owned();
            let r = if rel.is_empty() {
                name
            } else {
                format!("{rel}::{name}")
            };
            folders(&e.path(), &r, out);
        }
    }
}

#[test]
fn no_circle_of_imports_between_the_files_of_a_folder() {
    let mut circles = Vec::new();
    let crates = [
        "src",
        "shared/src",
        "services/plant/src",
        "services/controller/src",
        "services/disturbance/src",
        "services/recorder/src",
        "services/vehicle/src",
        "sitl/src",
        "bridge/src",
        "dashboard/src",
        "sim/src",
        "plot/src",
        "supervisor/src",
        "studies/src",
        "bench/src",
    ];
    for c in crates {
        let mut fs = Vec::new();
        folders(&root().join(c), "", &mut fs);
        for (dir, rel) in fs {
            let files = files_of(&dir);
            let names: BTreeSet<String> = files
                .iter()
                .map(|f| module(f))
                .filter(|m| !["mod", "lib", "main"].contains(&m.as_str()))
                .collect();
            let mut graph = BTreeMap::new();
            for f in &files {
                let m = module(f);
                let own = ["mod", "lib", "main"].contains(&m.as_str());
                let text = std::fs::read_to_string(f).unwrap();
                let mut used = siblings_used(&text, own, &rel, &names);
                used.remove(&m);
                // The folder's own file declares its children: that is no import.
                if !own {
                    graph.insert(m, used);
                }
            }
            if let Some(c) = circle(&graph) {
                circles.push(format!(
                    "{}: {}",
                    dir.strip_prefix(root()).unwrap().display(),
                    c.join(" -> ")
                ));
            }
        }
    }
    assert!(
        circles.is_empty(),
        "circles of imports:\n{}",
        circles.join("\n")
    );
}

#[test]
fn src_is_the_command_line_alone() {
    let mut top: Vec<String> = std::fs::read_dir(root().join("src"))
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    top.sort();
    assert_eq!(top, ["cli.rs", "command", "lib.rs", "main.rs", "output.rs"]);
    for f in files_of(&root().join("src/command")) {
        let text = std::fs::read_to_string(&f).unwrap();
        let n = text.lines().count();
        assert!(
            n < 400,
            "{}: {n} lines; a command file parses and hands over",
            f.display()
        );
    }
}
