//! `gaintune batch` (issue #13): every file a job through the one dispatcher, isolated
//! and in a deterministic order whatever `--jobs`; the JSON and JUnit reports; shards;
//! the comparison with an earlier report; exit statuses.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn gaintune(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_gaintune"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("binary runs")
}

/// A fresh folder under the target directory, holding the fleet's quick jobs (the
/// paper's cases, the Pelican with and without payload) and `extra` files.
fn fleet(name: &str, extra: &[(&str, &str)]) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/ci/fleet");
    for sub in ["paper", "pelican"] {
        std::fs::create_dir_all(dir.join("fleet").join(sub)).expect("mkdir");
        for entry in std::fs::read_dir(src.join(sub)).expect("fleet") {
            let path = entry.expect("entry").path();
            let to = dir
                .join("fleet")
                .join(sub)
                .join(path.file_name().expect("name"));
            std::fs::copy(&path, to).expect("copy");
        }
    }
    for (file, text) in extra {
        let path = dir.join("fleet").join(file);
        std::fs::create_dir_all(path.parent().expect("parent")).expect("mkdir");
        std::fs::write(path, text).expect("write");
    }
    dir
}

fn report(dir: &Path, name: &str) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join(name)).expect("report written");
    serde_json::from_str(&text).expect("report JSON")
}

/// The report without its wall times (which differ run to run).
fn without_times(mut v: serde_json::Value) -> serde_json::Value {
    if let Some(jobs) = v["jobs"].as_array_mut() {
        for j in jobs {
            j["elapsed_s"] = serde_json::Value::Null;
        }
    }
    v
}

#[test]
fn a_batch_isolates_bad_files_and_reports_in_the_same_order_at_any_parallelism() {
    let dir = fleet(
        "batch_isolation",
        &[
            ("broken/not_json.json", "{\"kind\": \"tune\", "),
            ("broken/no_kind.json", r#"{"robot": {"preset": "pelican"}}"#),
            (
                "broken/bad_field.json",
                r#"{"kind": "check", "robot": {"bounds": {"dof": 2, "lambda_max": -1, "k_c": 0.7, "k_g": 75.46}}, "controller": {"kp": 500, "kd": 37.4, "ki": 921.4}}"#,
            ),
            ("broken/not_a_kind.json", r#"{"kind": "optimise"}"#),
            ("notes.txt", "not a request: not a .json file, not a job"),
        ],
    );
    let one = gaintune(
        &["batch", "fleet", "--jobs", "1", "--out", "one.json"],
        &dir,
    );
    assert_eq!(
        one.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&one.stderr)
    );
    let two = gaintune(
        &["batch", "fleet", "--jobs", "2", "--out", "two.json"],
        &dir,
    );
    assert_eq!(two.status.code(), Some(1));
    let (r1, r2) = (report(&dir, "one.json"), report(&dir, "two.json"));
    assert_eq!(without_times(r1.clone()), without_times(r2));
    let jobs = r1["jobs"].as_array().expect("jobs");
    let files: Vec<&str> = jobs.iter().filter_map(|j| j["file"].as_str()).collect();
    let mut sorted = files.clone();
    sorted.sort_unstable();
    assert_eq!(files, sorted, "sorted by path");
    assert_eq!(
        jobs.len(),
        9,
        "5 fleet jobs and 4 broken ones; notes.txt is no job"
    );
    let job = |name: &str| {
        jobs.iter()
            .find(|j| j["file"].as_str().is_some_and(|f| f.ends_with(name)))
            .unwrap_or_else(|| panic!("{name} in the report"))
    };
    let pointer = |name: &str| {
        job(name)["errors"][0]["pointer"]
            .as_str()
            .map(str::to_string)
    };
    assert_eq!(job("not_json.json")["status"], "invalid");
    assert_eq!(pointer("no_kind.json").as_deref(), Some("/kind"));
    assert_eq!(pointer("not_a_kind.json").as_deref(), Some("/kind"));
    assert_eq!(
        pointer("bad_field.json").as_deref(),
        Some("/robot/bounds/lambda_max")
    );
    // The good jobs ran despite the bad ones, with their verdicts and margins.
    let case1 = job("kasac_case1.json");
    assert_eq!(case1["status"], "certified");
    assert!(
        case1["margins"]["kasac.eq34"]
            .as_f64()
            .is_some_and(|m| m > 0.0)
    );
    assert!(case1["gains"]["kd"].is_array());
    assert_eq!(job("check_failing.json")["reasons"][0], "kasac.eq34");
    // The batch's hash is the single request's (kind included in both).
    let value: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("fleet/paper/kasac_case1.json")).expect("file"),
    )
    .expect("JSON");
    let mut request = value.clone();
    request.as_object_mut().expect("object").remove("kind");
    assert_eq!(
        case1["input_sha256"],
        gaintune::execute::input_sha256(gaintune::execute::Kind::Tune, &request)
    );
    assert_eq!(r1["totals"]["jobs"], 9);
    // The fleet's two failures are expected (their files' "expect").
    assert_eq!(r1["totals"]["passed"], 5);
    // --fail-on never reports without failing the build.
    let never = gaintune(&["batch", "fleet", "--fail-on", "never"], &dir);
    assert_eq!(never.status.code(), Some(0));
}

#[test]
fn junit_has_a_suite_per_folder_and_a_failure_per_failing_file() {
    // The fleet's failing check with no `expect`: a failure (the fleet's own copy
    // expects it to fail, so it passes).
    let unexpected = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/ci/fleet/paper/check_failing.json"),
    )
    .expect("fleet file")
    .replace(
        r#""expect": {"status": "not_certified", "reasons": ["kasac.eq34"]},"#,
        "",
    );
    assert!(!unexpected.contains("expect"), "{unexpected}");
    let dir = fleet("batch_junit", &[("unexpected/check.json", &unexpected)]);
    let o = gaintune(
        &["batch", "fleet", "--junit", "report.xml", "--out", "-"],
        &dir,
    );
    assert_eq!(o.status.code(), Some(1));
    // With --out -, stdout is the report and nothing else.
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("only JSON on stdout");
    assert_eq!(v["totals"]["jobs"], 6);
    let xml = std::fs::read_to_string(dir.join("report.xml")).expect("junit");
    let junit = quick_junit::Report::deserialize_from_str(&xml).expect("JUnit XML parses");
    assert_eq!(junit.tests, 6);
    assert_eq!(junit.failures, 1);
    let names: Vec<String> = junit
        .test_suites
        .iter()
        .map(|s| s.name.to_string())
        .collect();
    assert_eq!(names, ["fleet/paper", "fleet/pelican", "fleet/unexpected"]);
    assert!(xml.contains("not_certified: kasac.eq34"), "{xml}");
}

#[test]
fn shards_split_the_fleet_stably_and_completely() {
    let dir = fleet("batch_shards", &[]);
    let mut seen: Vec<String> = Vec::new();
    for i in 1..=3 {
        let shard = format!("{i}/3");
        let out = format!("shard{i}.json");
        let o = gaintune(
            &[
                "batch",
                "fleet",
                "--shard",
                &shard,
                "--out",
                &out,
                "--fail-on",
                "never",
            ],
            &dir,
        );
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        for j in report(&dir, &out)["jobs"].as_array().expect("jobs") {
            seen.push(j["file"].as_str().expect("file").to_string());
        }
    }
    seen.sort();
    let before = seen.len();
    seen.dedup();
    assert_eq!(before, seen.len(), "no file in two shards");
    assert_eq!(seen.len(), 5, "every file in one shard");
    // Stable: a shard of a file does not depend on the other files.
    assert!((1..=3).any(|i| gaintune::batch::in_shard("fleet/paper/kasac_case1.json", i, 3)));
    for bad in ["0/3", "4/3", "1/0", "x"] {
        let o = gaintune(&["batch", "fleet", "--shard", bad], &dir);
        assert_eq!(o.status.code(), Some(2), "{bad}");
    }
}

#[test]
fn compare_names_status_changes_shrunk_margins_and_changed_gains() {
    let dir = fleet("batch_compare", &[]);
    let first = gaintune(&["batch", "fleet", "--out", "before.json"], &dir);
    assert_eq!(
        first.status.code(),
        Some(0),
        "the fleet's failures are expected"
    );
    // Nothing changed: the comparison says so.
    let same = gaintune(
        &[
            "batch",
            "fleet",
            "--compare",
            "before.json",
            "--markdown",
            "same.md",
        ],
        &dir,
    );
    assert!(String::from_utf8_lossy(&same.stdout).contains("no job changed"));
    // Edit the fleet: case 2 loses margin (a smaller K_P), the failing check passes.
    let case2 = dir.join("fleet/paper/kasac_case2.json");
    let text = std::fs::read_to_string(&case2).expect("case 2");
    std::fs::write(&case2, text.replace("\"kp\": 150", "\"kp\": 140")).expect("write");
    let check = dir.join("fleet/paper/check_failing.json");
    std::fs::remove_file(check).expect("remove");
    let o = gaintune(
        &[
            "batch",
            "fleet",
            "--compare",
            "before.json",
            "--markdown",
            "changes.md",
        ],
        &dir,
    );
    let table = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(table.contains("kasac_case2.json"), "{table}");
    assert!(table.contains("gains changed"), "{table}");
    // k₁ = λ_m{K_P} − √2·75.46 falls from 43.3 to 33.3: more than the 10 % threshold.
    assert!(table.contains("kasac.k1_positive margin"), "{table}");
    assert!(table.contains("check_failing.json"), "{table}");
    let md = std::fs::read_to_string(dir.join("changes.md")).expect("markdown");
    assert!(
        md.contains("| file | before | after | what changed |"),
        "{md}"
    );
    assert!(
        md.contains("| `fleet/paper/check_failing.json` | not_certified | — |"),
        "{md}"
    );
    // A file that is not a report is refused as a bad argument.
    let o = gaintune(
        &[
            "batch",
            "fleet",
            "--compare",
            "fleet/paper/kasac_case1.json",
        ],
        &dir,
    );
    assert_eq!(o.status.code(), Some(2));
}

/// The committed fleet, as the README's batch section and
/// `examples/ci/github-workflow.yml` run it: the UR5 is certified, and the
/// payload-mismatched saturated PID and the failing check fail as their files say they
/// should (`"expect"`), so the batch exits 0 as copied (issue #27: it exited 1) and
/// prints exactly what the README shows.
#[test]
fn the_example_fleet_passes_as_copied_and_prints_what_the_readme_shows() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("README.md")).expect("README");
    let command = "$ gaintune batch examples/ci/fleet --out report.json --junit report.xml";
    let shown: Vec<&str> = readme[readme.find(command).expect("the README's batch command")..]
        .lines()
        .skip(1)
        .take_while(|l| !l.starts_with("```"))
        .collect();
    // The command as written, in a folder of its own (it writes report.json and
    // report.xml where it runs).
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("fleet_as_copied");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("mkdir");
    #[cfg(unix)]
    std::os::unix::fs::symlink(root.join("examples"), dir.join("examples")).expect("link");
    #[cfg(not(unix))]
    return;
    let args: Vec<&str> = command.split_whitespace().skip(2).collect();
    let o = gaintune(&args, &dir);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    let printed = String::from_utf8_lossy(&o.stdout).to_string();
    assert_eq!(
        printed.lines().collect::<Vec<_>>(),
        shown,
        "README: {shown:#?}"
    );
    let v = report(&dir, "report.json");
    let status: Vec<(String, String, bool)> = v["jobs"]
        .as_array()
        .expect("jobs")
        .iter()
        .map(|j| {
            (
                j["file"].as_str().unwrap_or_default().to_string(),
                j["status"].as_str().unwrap_or_default().to_string(),
                j["passed"].as_bool().unwrap_or(false),
            )
        })
        .collect();
    let want = [
        (
            "examples/ci/fleet/paper/check_failing.json",
            "not_certified",
        ),
        ("examples/ci/fleet/paper/kasac_case1.json", "certified"),
        ("examples/ci/fleet/paper/kasac_case2.json", "certified"),
        ("examples/ci/fleet/pelican/gravity_pid.json", "certified"),
        (
            "examples/ci/fleet/pelican/saturated_pid_payload.json",
            "not_certified",
        ),
        ("examples/ci/fleet/ur5/pid_0.4rad.json", "certified"),
    ];
    let want: Vec<(String, String, bool)> = want
        .iter()
        .map(|(f, s)| (f.to_string(), s.to_string(), true))
        .collect();
    assert_eq!(status, want);
    assert_eq!(v["totals"]["expected_failures"], 2);
    let xml = std::fs::read_to_string(dir.join("report.xml")).expect("junit");
    let junit = quick_junit::Report::deserialize_from_str(&xml).expect("JUnit XML parses");
    assert_eq!((junit.tests, junit.failures), (6, 0), "{xml}");
    // The README's comparison, against that report, prints where and what it shows.
    let command = "$ gaintune batch examples/ci/fleet/paper --compare report.json";
    let shown: Vec<&str> = readme[readme.find(command).expect("the README's compare command")..]
        .lines()
        .skip(1)
        .take_while(|l| !l.starts_with("```"))
        .collect();
    let args: Vec<&str> = command.split_whitespace().skip(2).collect();
    let o = gaintune(&args, &dir);
    assert_eq!(o.status.code(), Some(0));
    let printed = String::from_utf8_lossy(&o.stdout).to_string();
    assert_eq!(
        printed.lines().collect::<Vec<_>>(),
        shown,
        "README: {shown:#?}"
    );
}

/// Review of issue #13: standard output carries one document; an empty folder is a
/// bad argument (a mistyped CI path must not pass); a symbolic link to a request
/// file is a job, one to a folder is not followed (no loops).
#[test]
fn stdout_holds_one_document_and_empty_or_linked_folders_are_handled() {
    let dir = fleet("batch_edges", &[]);
    let o = gaintune(&["batch", "fleet", "--out", "-", "--junit", "-"], &dir);
    assert_eq!(o.status.code(), Some(2));
    std::fs::create_dir_all(dir.join("empty")).expect("mkdir");
    let o = gaintune(&["batch", "empty"], &dir);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no request files"));
    #[cfg(unix)]
    {
        let linked = dir.join("linked");
        std::fs::create_dir_all(&linked).expect("mkdir");
        std::os::unix::fs::symlink(
            dir.join("fleet/paper/kasac_case1.json"),
            linked.join("case1.json"),
        )
        .expect("link");
        std::os::unix::fs::symlink(&linked, linked.join("loop")).expect("loop");
        let o = gaintune(&["batch", "linked", "--out", "-"], &dir);
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
        assert_eq!(v["totals"]["jobs"], 1);
    }
}

/// The task-space PID runs as batch jobs through the same dispatcher: a simulate that
/// settles passes, a check is never certified with the law's reason.
#[test]
fn task_space_jobs_run_in_a_batch() {
    let simulate = r#"{"kind": "simulate", "robot": {"preset": "pelican"}, "controller": {"law": "task_space_pid", "task_axes": ["x", "y"], "kd": [2, 1], "kp": 300, "ki": 0}, "q0": [0.3, 0.5], "y_d": [0.3, 0.2]}"#;
    let check = r#"{"kind": "check", "robot": {"preset": "pelican"}, "controller": {"law": "task_space_pid", "task_axes": ["x", "y"], "kd": [2, 1], "kp": 300, "ki": 60}, "q0": [0.3, 0.5], "y_d": [0.3, 0.2]}"#;
    let dir = fleet(
        "batch_task_space",
        &[("task/simulate.json", simulate), ("task/check.json", check)],
    );
    let out = gaintune(&["batch", "fleet/task", "--out", "report.json"], &dir);
    assert_eq!(out.status.code(), Some(1), "a check is never certified");
    let r = report(&dir, "report.json");
    let jobs = r["jobs"].as_array().expect("jobs");
    assert_eq!(jobs.len(), 2);
    let by = |file: &str| {
        jobs.iter()
            .find(|j| j["file"].as_str().is_some_and(|f| f.ends_with(file)))
            .expect("job")
    };
    assert_eq!(by("simulate.json")["status"], "settled");
    assert_eq!(by("check.json")["status"], "not_certified");
    assert_eq!(by("check.json")["reasons"][0], "task_space.no_certificate");
    // Its conditions' margins are reported, so --compare sees them shrink.
    assert!(
        by("check.json")["margins"]["task_space.alpha_interval"]
            .as_f64()
            .is_some(),
        "{}",
        by("check.json")["margins"]
    );
}

// ------------------------------------------------------------------ issue #27

/// Issue #27: `--compare` printed its table on stderr, among the progress lines,
/// while the jobs' table went to stdout; the README says both are the run's text
/// report on standard output (the comparison after the jobs), and on stderr only
/// when stdout carries a document (`--out -`).
#[test]
fn compare_prints_its_table_on_stdout_after_the_jobs() {
    let dir = fleet("batch_compare_stdout", &[]);
    let first = gaintune(
        &[
            "batch",
            "fleet",
            "--out",
            "before.json",
            "--fail-on",
            "never",
        ],
        &dir,
    );
    assert_eq!(first.status.code(), Some(0));
    let case2 = dir.join("fleet/paper/kasac_case2.json");
    let text = std::fs::read_to_string(&case2).expect("case 2");
    std::fs::write(&case2, text.replace("\"kp\": 150", "\"kp\": 140")).expect("write");
    let o = gaintune(
        &[
            "batch",
            "fleet",
            "--compare",
            "before.json",
            "--fail-on",
            "never",
        ],
        &dir,
    );
    let stdout = String::from_utf8_lossy(&o.stdout).to_string();
    let stderr = String::from_utf8_lossy(&o.stderr).to_string();
    let totals = stdout.find(" jobs: ").expect("the jobs' table on stdout");
    let table = stdout
        .find("what changed")
        .unwrap_or_else(|| panic!("the comparison on stdout: {stdout}\nstderr: {stderr}"));
    assert!(totals < table, "the comparison follows the jobs: {stdout}");
    assert!(
        stdout[table..].contains("fleet/paper/kasac_case2.json"),
        "{stdout}"
    );
    assert!(!stderr.contains("what changed"), "not on stderr: {stderr}");
    // With the report on stdout, stdout is that document only and the text goes to
    // stderr.
    let o = gaintune(
        &[
            "batch",
            "fleet",
            "--compare",
            "before.json",
            "--out",
            "-",
            "--fail-on",
            "never",
        ],
        &dir,
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("only JSON on stdout");
    assert_eq!(v["totals"]["jobs"], 5);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("what changed"), "{stderr}");
}

/// Issue #27: a fleet could not say that a job is meant to fail (a check kept to
/// show a refusal), so the example fleet exited 1 as copied. A job file's top-level
/// `"expect"` states the status (and optionally the reasons) it should have: the job
/// passes when it has them, and fails when it has not, even by being certified.
#[test]
fn a_job_expected_to_fail_passes_and_one_that_stops_failing_does_not() {
    let check = r#"{"kind": "check", "expect": {"status": "not_certified", "reasons": ["kasac.eq34"]}, "robot": {"bounds": {"dof": 2, "lambda_max": 1.33, "k_c": 0.7, "k_g": 75.46}}, "controller": {"law": "saturated_pid", "kp": 500, "kd": [5, 8], "ki": [2000, 1500]}, "q_d": [0.7853981633974483, 1.0471975511965976]}"#;
    // The same check with gains that certify: no longer the expected failure.
    let fixed = check
        .replace("\"kd\": [5, 8]", "\"kd\": [37.8, 37.8]")
        .replace("\"ki\": [2000, 1500]", "\"ki\": [916, 916]");
    // The short form, and a wrong reason.
    let short = check.replace(
        r#"{"status": "not_certified", "reasons": ["kasac.eq34"]}"#,
        r#""not_certified""#,
    );
    let other_reason = check.replace("kasac.eq34", "kasac.k1_positive");
    let dir = fleet(
        "batch_expect",
        &[
            ("expect/fails.json", check),
            ("expect/fixed.json", &fixed),
            ("expect/short.json", &short),
            ("expect/other_reason.json", &other_reason),
        ],
    );
    let o = gaintune(
        &[
            "batch",
            "fleet/expect",
            "--out",
            "report.json",
            "--junit",
            "report.xml",
        ],
        &dir,
    );
    assert_eq!(o.status.code(), Some(1), "two jobs miss their expectation");
    let r = report(&dir, "report.json");
    let jobs = r["jobs"].as_array().expect("jobs");
    let by = |file: &str| {
        jobs.iter()
            .find(|j| j["file"].as_str().is_some_and(|f| f.ends_with(file)))
            .expect("job")
    };
    for (file, status, passed) in [
        ("fails.json", "not_certified", true),
        ("short.json", "not_certified", true),
        ("fixed.json", "certified", false),
        ("other_reason.json", "not_certified", false),
    ] {
        let j = by(file);
        assert_eq!(j["status"], status, "{file}: {j}");
        assert_eq!(j["passed"], passed, "{file}: {j}");
        assert_eq!(j["expect"]["status"], "not_certified", "{file}: {j}");
    }
    assert_eq!(r["totals"]["passed"], 2);
    assert_eq!(r["totals"]["failed"], 2);
    assert_eq!(r["totals"]["expected_failures"], 2);
    // `expect` is no part of the request: the hash is the request's.
    assert_eq!(
        by("fails.json")["input_sha256"],
        by("short.json")["input_sha256"]
    );
    let text = String::from_utf8_lossy(&o.stdout);
    let line = |file: &str| {
        text.lines()
            .find(|l| l.contains(file))
            .unwrap_or_else(|| panic!("{file} in {text}"))
            .to_string()
    };
    assert!(line("fails.json").starts_with('✓'), "{text}");
    assert!(line("fails.json").contains("(expected)"), "{text}");
    assert!(line("fixed.json").starts_with('✗'), "{text}");
    assert!(
        line("fixed.json").contains("expected not_certified"),
        "{text}"
    );
    assert!(
        line("other_reason.json").contains("expected not_certified (kasac.k1_positive)"),
        "{text}"
    );
    let xml = std::fs::read_to_string(dir.join("report.xml")).expect("junit");
    let junit = quick_junit::Report::deserialize_from_str(&xml).expect("JUnit XML parses");
    assert_eq!((junit.tests, junit.failures), (4, 2), "{xml}");
    assert!(xml.contains("certified, expected not_certified"), "{xml}");
}

/// Issue #27: what `expect` may say is checked like any field, by its pointer.
#[test]
fn an_invalid_expect_is_an_invalid_job_naming_it() {
    let base = r#"{"kind": "tune", "expect": EXPECT, "robot": {"bounds": {"dof": 2, "lambda_max": 1.33, "k_c": 0.7, "k_g": 75.46}}, "controller": {"kp": 500}, "q_d": [0.7, 1.0]}"#;
    let cases = [
        ("typo.json", r#""certifed""#, "/expect"),
        ("kind.json", r#""settled""#, "/expect"),
        ("number.json", "3", "/expect"),
        (
            "reasons.json",
            r#"{"status": "not_certified", "reasons": "kasac.eq34"}"#,
            "/expect/reasons",
        ),
        (
            "certified_reasons.json",
            r#"{"status": "certified", "reasons": ["kasac.eq34"]}"#,
            "/expect/reasons",
        ),
        (
            "unknown.json",
            r#"{"status": "not_certified", "why": "x"}"#,
            "/expect/why",
        ),
        ("no_status.json", r#"{"reasons": []}"#, "/expect/status"),
    ];
    let files: Vec<(String, String)> = cases
        .iter()
        .map(|(f, e, _)| (format!("bad/{f}"), base.replace("EXPECT", e)))
        .collect();
    let refs: Vec<(&str, &str)> = files
        .iter()
        .map(|(f, t)| (f.as_str(), t.as_str()))
        .collect();
    let dir = fleet("batch_expect_invalid", &refs);
    let o = gaintune(&["batch", "fleet/bad", "--out", "report.json"], &dir);
    assert_eq!(o.status.code(), Some(1));
    let r = report(&dir, "report.json");
    for (file, _, pointer) in cases {
        let j = r["jobs"]
            .as_array()
            .expect("jobs")
            .iter()
            .find(|j| j["file"].as_str().is_some_and(|f| f.ends_with(file)))
            .expect("job");
        assert_eq!(j["status"], "invalid", "{file}: {j}");
        assert_eq!(j["errors"][0]["pointer"], pointer, "{file}: {j}");
    }
}

/// Review of issue #28: a job whose bounds search a time limit ended showed no sign
/// of it (`cut: false`, nothing on its line), so a `--compare` change could be the
/// clock's without a word. Its entry carries the answer's `clock_cut`, and its text
/// line says it is not reproducible.
#[test]
fn a_job_a_clock_shaped_says_so_in_the_report_and_on_its_line() {
    let urdf = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/arm6.urdf"),
    )
    .expect("fixture");
    let job = serde_json::json!({"kind": "bounds",
        "robot": {"urdf": urdf, "bounds_options": {"time_limit": 0.001}}});
    let dir = fleet("clock_cut", &[("clocked/bounds.json", &job.to_string())]);
    let out = gaintune(&["batch", "fleet/clocked", "--out", "report.json"], &dir);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("not reproducible"), "{text}");
    let r = report(&dir, "report.json");
    let clock = r["jobs"][0]["clock_cut"].as_str().expect("clock_cut");
    assert!(clock.starts_with("not reproducible"), "{clock}");
}
