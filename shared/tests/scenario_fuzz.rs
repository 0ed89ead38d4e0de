//! Fuzzing of the scenario loader: whatever the text, `parse` returns, never panics; an
//! error is one line that starts with the file name; a scenario that loads builds a model
//! and an initial state the dynamics accept.
//!
//! Inputs: the seed corpus `tests/corpus/scenario/*.toml` (the built-in scenarios and
//! tricky files) mutated by byte edits, line deletions and duplications, value swaps,
//! tricky value tokens and truncation; random strings; and random TOML-like lines from
//! the scenario's own keys. Some thousands of cases in all, well under a second in release, so it runs in CI.

use std::sync::OnceLock;

use auv_shared::model::{jacobian, Model};
use auv_shared::scenario;
use auv_shared::{Vector6, DT};
use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::FileFailurePersistence;

const FILE: &str = "fuzz.toml";

/// The seed corpus, sorted by file name.
fn corpus() -> &'static [(String, String)] {
    static CORPUS: OnceLock<Vec<(String, String)>> = OnceLock::new();
    CORPUS.get_or_init(|| {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/corpus/scenario");
        let mut files: Vec<(String, String)> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .map(|p| {
                let text = std::fs::read_to_string(&p).unwrap();
                (p.file_name().unwrap().to_string_lossy().into_owned(), text)
            })
            .collect();
        files.sort();
        assert!(files.len() >= 10, "the corpus is missing: {dir}");
        files
    })
}

/// What the loader must do with any text.
fn check(src: &str) {
    match scenario::parse(src, FILE, "fuzz") {
        Ok(s) => {
            let model = Model::new(s.vehicle.clone());
            assert!(
                model.is_ok(),
                "loaded, but the model cannot be built: {src}"
            );
            assert!(
                jacobian(&Vector6::from(s.initial.eta)).is_ok(),
                "loaded at the singularity: {src}"
            );
            assert!(s.duration_s >= DT && s.duration_s.is_finite());
        }
        Err(e) => {
            let text = e.to_string();
            assert!(
                text.starts_with(&format!("scenario {FILE}:")),
                "does not start with the file: {text:?}"
            );
            assert!(
                !text.chars().any(char::is_control),
                "not one line: {text:?}"
            );
        }
    }
}

/// Values that have broken loaders: the ends of f64 and i64, NaN, signed zero, the
/// singular pitch, wrong types, strings with control characters.
const TOKENS: &[&str] = &[
    "nan",
    "-nan",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e-320",
    "-0.0",
    "0",
    "-1",
    "1024",
    "4294967296",
    "9223372036854775807",
    "-9223372036854775808",
    "1.5707963267948966",
    "[nan, inf, -inf, 0.0, -0.0, 1e308]",
    "[0.0, 0.0, 0.0, 0.0, 1.5707963267948966, 0.0]",
    "[-5.5, -12.7, 20.0, -0.12, -0.12, -0.12]",
    "[]",
    "[1.0]",
    "[[1.0]]",
    "{}",
    "{ a = 1 }",
    "true",
    "\"\"",
    "\"x\\ny\\u001b[2J\"",
    "'..'",
    "\"../../x\"",
    "1979-05-27T07:32:00Z",
    "\"pid-ftsmc\"",
    "\"ctc\"",
    "\"smc\"",
    "\"hold\"",
    "\"constant\"",
    "\"stage\"",
];

/// Keys of the scenario, for the TOML-like generator.
const KEYS: &[&str] = &[
    "name",
    "duration_s",
    "evaluation",
    "kind",
    "m",
    "W",
    "B",
    "inertia",
    "z_g",
    "added_mass",
    "linear_damping",
    "quadratic_damping",
    "limit",
    "tau_max",
    "kp",
    "ki",
    "k1",
    "k2",
    "k3",
    "a",
    "alpha",
    "gamma",
    "eps",
    "kd",
    "lambda",
    "K",
    "wrench",
    "eta",
    "nu",
    "window_s",
    "settle_band",
    "vehicle_id",
    "cpu",
    "fifo_priority",
    "phase_us",
    "start_timeout_s",
    "command_timeout_ms",
    "recorder",
    "enabled",
];

const SECTIONS: &[&str] = &[
    "[vehicle]",
    "[actuator]",
    "[controller]",
    "[controller.pid_ftsmc]",
    "[controller.ctc]",
    "[controller.smc]",
    "[disturbance]",
    "[reference]",
    "[initial]",
    "[metrics]",
    "[runtime]",
    "[runtime.phase_us]",
    "[bridge]",
    "[bridge.rates]",
];

#[derive(Clone, Debug)]
enum Edit {
    /// Overwrite one byte.
    Byte(Index, u8),
    /// Remove one byte.
    DeleteByte(Index),
    DeleteLine(Index),
    DuplicateLine(Index),
    /// Swap the values of two `key = value` lines.
    SwapValues(Index, Index),
    /// Replace the value of a `key = value` line by a token.
    Token(Index, &'static str),
    /// Cut the file at a byte.
    Truncate(Index),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<Index>(), any::<u8>()).prop_map(|(i, b)| Edit::Byte(i, b)),
        any::<Index>().prop_map(Edit::DeleteByte),
        any::<Index>().prop_map(Edit::DeleteLine),
        any::<Index>().prop_map(Edit::DuplicateLine),
        (any::<Index>(), any::<Index>()).prop_map(|(a, b)| Edit::SwapValues(a, b)),
        (any::<Index>(), proptest::sample::select(TOKENS)).prop_map(|(i, t)| Edit::Token(i, t)),
        any::<Index>().prop_map(Edit::Truncate),
    ]
}

/// The lines of `text` that assign a value, as (line number, byte offset of the value).
fn assignments(lines: &[String]) -> Vec<(usize, usize)> {
    lines
        .iter()
        .enumerate()
        .filter_map(|(n, l)| l.find(" = ").map(|at| (n, at + 3)))
        .collect()
}

fn apply(text: &str, edits: &[Edit]) -> String {
    let mut bytes = text.as_bytes().to_vec();
    for e in edits {
        match e {
            Edit::Byte(i, b) if !bytes.is_empty() => {
                let at = i.index(bytes.len());
                bytes[at] = *b;
            }
            Edit::DeleteByte(i) if !bytes.is_empty() => {
                bytes.remove(i.index(bytes.len()));
            }
            Edit::Truncate(i) if !bytes.is_empty() => bytes.truncate(i.index(bytes.len())),
            Edit::DeleteLine(_)
            | Edit::DuplicateLine(_)
            | Edit::SwapValues(..)
            | Edit::Token(..) => {
                let text = String::from_utf8_lossy(&bytes).into_owned();
                let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
                line_edit(&mut lines, e);
                bytes = lines.join("\n").into_bytes();
            }
            _ => {}
        }
    }
    String::from_utf8_lossy(&bytes).into_owned()
}

fn line_edit(lines: &mut Vec<String>, e: &Edit) {
    if lines.is_empty() {
        return;
    }
    let values = assignments(lines);
    match e {
        Edit::DeleteLine(i) => {
            lines.remove(i.index(lines.len()));
        }
        Edit::DuplicateLine(i) => {
            let at = i.index(lines.len());
            lines.insert(at, lines[at].clone());
        }
        Edit::SwapValues(a, b) if !values.is_empty() => {
            let (la, va) = values[a.index(values.len())];
            let (lb, vb) = values[b.index(values.len())];
            let (x, y) = (lines[la][va..].to_string(), lines[lb][vb..].to_string());
            lines[la].replace_range(va.., &y);
            lines[lb].replace_range(vb.., &x);
        }
        Edit::Token(i, t) if !values.is_empty() => {
            let (l, v) = values[i.index(values.len())];
            lines[l].replace_range(v.., t);
        }
        _ => {}
    }
}

/// TOML-like text: section headers and `key = token` lines from the scenario's own words.
fn toml_like() -> impl Strategy<Value = String> {
    let line = prop_oneof![
        proptest::sample::select(SECTIONS).prop_map(str::to_string),
        (
            proptest::sample::select(KEYS),
            proptest::sample::select(TOKENS)
        )
            .prop_map(|(k, v)| format!("{k} = {v}")),
        Just("duration_s = 1.0".to_string()),
        Just("[controller]\nkind = \"ctc\"\n[controller.ctc]\nkp = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]\nkd = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]".to_string()),
    ];
    proptest::collection::vec(line, 0..30).prop_map(|l| l.join("\n"))
}

fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource(
            "proptest-regressions",
        ))),
        ..ProptestConfig::default()
    }
}

#[test]
fn every_corpus_file_loads_or_fails_on_one_line() {
    // The built-in scenarios and the file with every key are valid; the tricky files not.
    let builtins: Vec<String> = scenario::builtin_names()
        .iter()
        .map(|n| format!("{n}.toml"))
        .collect();
    for (name, text) in corpus() {
        check(text);
        let loads = scenario::parse(text, name, "x");
        if builtins.contains(name) || name == "all-sections.toml" {
            loads.unwrap_or_else(|e| panic!("{e}"));
        } else {
            assert!(loads.is_err(), "{name} loads");
        }
    }
}

/// Every value of the file that sets every key, replaced by every token in turn: each
/// key meets NaN, infinities, the ends of f64 and i64 and the wrong types at least once.
#[test]
fn every_key_meets_every_tricky_token() {
    let (_, text) = corpus()
        .iter()
        .find(|(n, _)| n == "all-sections.toml")
        .unwrap();
    let lines: Vec<String> = text.lines().map(str::to_string).collect();
    let (mut loaded, mut refused_by_a_range_check) = (0, 0);
    for (line, at) in assignments(&lines) {
        for token in TOKENS {
            let mut edited = lines.clone();
            edited[line].replace_range(at.., token);
            let src = edited.join("\n");
            check(&src);
            match scenario::parse(&src, FILE, "fuzz") {
                Ok(_) => loaded += 1,
                Err(scenario::ScenarioError::Invalid { line: l, key, .. })
                    if l == line + 1 && key != "(top level)" =>
                {
                    refused_by_a_range_check += 1
                }
                Err(_) => {}
            }
        }
    }
    // The sweep reaches both sides of the checks, and errors name the edited line.
    assert!(loaded > 50, "{loaded}");
    assert!(
        refused_by_a_range_check > 1000,
        "{refused_by_a_range_check}"
    );
}

#[test]
fn deep_nesting_and_a_large_file_are_errors_not_crashes() {
    let depth = 10_000;
    check(&format!("{} = 1", vec!["a"; depth].join(".")));
    check(&format!("x = {}{}", "[".repeat(depth), "]".repeat(depth)));
    check(&format!(
        "x = {}1{}",
        "{a = ".repeat(depth),
        "}".repeat(depth)
    ));
    check(&format!("[{}]", vec!["vehicle"; depth].join(".")));
    check(&"duration_s = 1.0\n".repeat(100_000));
}

proptest! {
    #![proptest_config(config(2000))]

    #[test]
    fn mutated_corpus_files_never_panic(
        file in any::<Index>(),
        edits in proptest::collection::vec(edit(), 1..8),
    ) {
        let corpus = corpus();
        let (_, text) = &corpus[file.index(corpus.len())];
        check(&apply(text, &edits));
    }
}

proptest! {
    #![proptest_config(config(500))]

    #[test]
    fn random_strings_never_panic(src in any::<String>()) {
        check(&src);
    }

    #[test]
    fn random_toml_like_text_never_panics(src in toml_like()) {
        check(&src);
    }
}
