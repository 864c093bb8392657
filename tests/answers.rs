//! The answer to every example request, timing fields aside, as committed in
//! `tests/fixtures/answers/` (issue #29: nothing changes for users through a
//! refactor, and the same request gives the same answer on every run). A change that
//! means to change an answer regenerates them, and the diff goes in with it:
//! `GAINTUNE_WRITE_ANSWERS=1 cargo test --test answers`.
//! (`benches/answer_corpus.sh` adds the slow requests: the Panda's and the Z1's
//! full-turn bounds and the README's UR5 tune on its motion's box.)

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

/// Fields that depend on the clock or the process, not on the request.
const TIMING_FIELDS: [&str; 3] = ["elapsed_s", "wall_time_s", "from_cache"];

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The command an example is for, from its name (as `benches/answer_corpus.sh`).
fn command_of(name: &str) -> Option<&'static str> {
    [
        ("tune_", "tune"),
        ("kasac_", "tune"),
        ("check_", "check"),
        ("simulate_", "simulate"),
        ("bounds_", "bounds"),
    ]
    .iter()
    .find(|(prefix, _)| name.starts_with(prefix))
    .map(|(_, c)| *c)
}

/// Every `examples/*.json`, sorted.
fn examples() -> Vec<PathBuf> {
    let mut examples: Vec<PathBuf> = std::fs::read_dir(root().join("examples"))
        .expect("examples/")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    examples.sort();
    examples
}

fn strip(v: &mut Value) {
    match v {
        Value::Object(map) => {
            for f in TIMING_FIELDS {
                map.remove(f);
            }
            map.values_mut().for_each(strip);
        }
        Value::Array(items) => items.iter_mut().for_each(strip),
        _ => {}
    }
}

/// The CLI's answer to `file` (stdout; its error text when stdout is empty),
/// timing fields removed, as pretty JSON (or the text as it is).
fn answer(command: &str, file: &Path) -> String {
    let name = file.file_stem().and_then(|s| s.to_str()).unwrap_or("");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_gaintune"));
    cmd.current_dir(root()).arg(command);
    if name.contains("ur5") {
        cmd.args(["--urdf", "tests/fixtures/ur5.urdf", "--tip", "tool0"]);
    }
    let out = cmd.arg(file).output().expect("the binary runs");
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr: String = String::from_utf8_lossy(&out.stderr)
        .lines()
        .filter(|l| !l.starts_with("gaintune: working"))
        .map(|l| format!("{l}\n"))
        .collect();
    let text = if stdout.trim().is_empty() {
        stderr
    } else {
        stdout
    };
    match serde_json::from_str::<Value>(&text) {
        Ok(mut v) => {
            strip(&mut v);
            let mut s = serde_json::to_string_pretty(&v).expect("serialise");
            s.push('\n');
            s
        }
        Err(_) => text,
    }
}

#[test]
fn every_example_gets_the_committed_answer() {
    let dir = root().join("tests/fixtures/answers");
    let write = std::env::var_os("GAINTUNE_WRITE_ANSWERS").is_some();
    let examples = examples();
    let mut differ = Vec::new();
    let mut checked = 0;
    for file in &examples {
        let name = file.file_stem().and_then(|s| s.to_str()).expect("name");
        let Some(command) = command_of(name) else {
            continue;
        };
        let got = answer(command, file);
        let fixture = dir.join(format!("{name}.json"));
        if write {
            std::fs::create_dir_all(&dir).expect("answers dir");
            std::fs::write(&fixture, &got).expect("write answer");
            continue;
        }
        let want = std::fs::read_to_string(&fixture).unwrap_or_else(|_| {
            panic!(
                "no committed answer for examples/{name}.json: GAINTUNE_WRITE_ANSWERS=1 cargo test --test answers"
            )
        });
        checked += 1;
        if got != want {
            let line = got
                .lines()
                .zip(want.lines())
                .position(|(a, b)| a != b)
                .map_or_else(|| "its length".to_string(), |i| format!("line {}", i + 1));
            differ.push(format!("{name} (first difference at {line})"));
        }
    }
    assert!(
        write || checked >= 15,
        "only {checked} examples were checked"
    );
    assert!(
        differ.is_empty(),
        "answers differ from tests/fixtures/answers/ (if the change is meant, regenerate with GAINTUNE_WRITE_ANSWERS=1 cargo test --test answers and commit the diff): {}",
        differ.join(", ")
    );
}

/// What an edge reads of an answer through `laws::answer::Answer` (batch's verdict,
/// reasons, gains and margins; the top-level `clock_cut`) says what the answer's
/// document says, for every example of every law and kind (issue #29: the answers
/// went behind one trait; a law whose `Answer` forgot its conditions or read the
/// wrong gains would pass the document's comparison above and fail here).
#[test]
fn what_an_edge_reads_of_an_answer_agrees_with_its_document() {
    use gaintune::execute::{self, Kind, Verdict};
    let examples = examples();
    let mut laws = std::collections::BTreeSet::new();
    let mut checked = 0;
    for file in &examples {
        let name = file.file_stem().and_then(|s| s.to_str()).expect("name");
        // The UR5's examples name their URDF on the command line (`--urdf`).
        let Some(kind) = command_of(name).and_then(Kind::from_name) else {
            continue;
        };
        if name.contains("ur5") {
            continue;
        }
        let text = std::fs::read_to_string(file).expect("example");
        let (outcome, provenance) =
            execute::execute(kind, &text, &gaintune::work::WorkLimit::none())
                .unwrap_or_else(|e| panic!("{name}: {e}"));
        let doc = outcome.to_json(&provenance);
        assert_eq!(outcome.kind(), kind, "{name}");
        let law = doc["law"].as_str().unwrap_or("(none)").to_string();
        laws.insert(law.clone());
        // The verdict.
        let settled = doc["status"] == "settled" || doc["verification"]["passed"] == true;
        let want = match (kind, doc["mode"].as_str()) {
            (Kind::Bounds, _) => Verdict::Computed,
            (Kind::Simulate, _) | (_, Some("simulate")) => {
                if settled {
                    Verdict::Settled
                } else {
                    Verdict::NotSettled
                }
            }
            _ if doc["certified"] == true => Verdict::Certified,
            _ => Verdict::NotCertified,
        };
        assert_eq!(outcome.verdict(), want, "{name} ({law})");
        // The reasons, as the document lists them (a simulation report: its status).
        let reasons: Vec<String> = match doc.get("reasons") {
            Some(r) => serde_json::from_value(r.clone()).expect("reasons are strings"),
            None if kind == Kind::Simulate && !settled => {
                vec![format!(
                    "simulation.{}",
                    doc["status"].as_str().expect("status")
                )]
            }
            None => Vec::new(),
        };
        assert_eq!(outcome.reasons(), reasons, "{name} ({law})");
        // The gains.
        let gains = doc.get("gains").filter(|g| !g.is_null()).cloned();
        // A simulation report of a certified law lists no gains of its own.
        let report = kind == Kind::Simulate && doc.get("mode").is_none();
        let gains = if report { None } else { gains };
        assert_eq!(outcome.gains_json(), gains, "{name} ({law})");
        // The certificate's conditions, where the document has them.
        let listed = [&doc["conditions"], &doc["stability"]["conditions"]]
            .into_iter()
            .find_map(|c| c.as_array().cloned())
            .unwrap_or_default();
        let ids: Vec<&str> = listed.iter().filter_map(|c| c["id"].as_str()).collect();
        let read: Vec<&str> = outcome.conditions().iter().map(|c| c.id).collect();
        if report {
            // A simulation report carries its gains' certificate for the run's
            // Lyapunov check, but it is no answer with a certificate.
            assert!(read.is_empty(), "{name}");
        } else {
            assert_eq!(read, ids, "{name} ({law})");
        }
        assert_eq!(
            outcome
                .clock_cut()
                .map(Value::String)
                .unwrap_or(Value::Null),
            doc["clock_cut"],
            "{name}"
        );
        // The text rendering is there for every answer.
        assert!(!outcome.text().trim().is_empty(), "{name}");
        checked += 1;
    }
    assert!(checked >= 12, "only {checked} examples");
    // Every law with an example (and the bounds report, which has no law).
    for law in [
        "saturated_pid",
        "pid_gravity_compensation",
        "decentralised_pid",
        "task_space_pid",
        "(none)",
    ] {
        assert!(laws.contains(law), "no example of {law}: {laws:?}");
    }
}
