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
    let mut examples: Vec<PathBuf> = std::fs::read_dir(root().join("examples"))
        .expect("examples/")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    examples.sort();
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
