//! The `hzd-ndob model` command line: JSON contents, batch mode, error handling.

mod common;
use common::{bin, run};
use serde_json::Value;
use std::io::Write;
use std::process::{Output, Stdio};

fn run_stdin(args: &[&str], input: &str) -> Output {
    let mut child = bin()
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    child.wait_with_output().unwrap()
}

fn json(o: &Output) -> Value {
    assert!(
        o.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

const Q: &str = "0.2,0.3,-0.4,-0.3,0.4";
const QD: &str = "-0.8,0.5,0.4,1,-1.5";

#[test]
fn dynamics_json_has_every_field_in_joint_order() {
    let v = json(&run(&[
        "model", "dynamics", "--model", "rabbit", "--q", Q, "--qd", QD, "--json",
    ]));
    let joints: Vec<&str> = v["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap())
        .collect();
    assert_eq!(
        joints,
        [
            "stance_pivot",
            "stance_knee",
            "stance_hip",
            "swing_hip",
            "swing_knee"
        ]
    );
    assert_eq!(v["M"].as_array().unwrap().len(), 5);
    assert_eq!(v["M"][0].as_array().unwrap().len(), 5);
    assert_eq!(v["h"].as_array().unwrap().len(), 5);
    assert_eq!(v["G"].as_array().unwrap().len(), 5);
    assert_eq!(v["B"].as_array().unwrap().len(), 5);
    assert_eq!(v["B"][0].as_array().unwrap().len(), 4);
    assert_eq!(v["B"][1][0].as_f64(), Some(1.0));
    assert_eq!(v["swing_foot"]["J"].as_array().unwrap().len(), 2);
    assert!(v["frames"]["hip"].as_array().unwrap().len() == 2);
    assert!(v["kinetic_energy"].as_f64().unwrap() > 0.0);
    assert!(v["potential_energy"].as_f64().unwrap() > 0.0);
    // Symmetric M in the output; swing-foot position equals its frame.
    for i in 0..5 {
        for j in 0..5 {
            assert_eq!(v["M"][i][j], v["M"][j][i]);
        }
    }
    assert_eq!(v["swing_foot"]["p"], v["frames"]["swing_foot"]);
}

#[test]
fn builtin_and_file_give_identical_output() {
    let a = run(&[
        "model", "dynamics", "--model", "rabbit", "--q", Q, "--qd", QD, "--json",
    ]);
    let b = run(&[
        "model",
        "dynamics",
        "--model",
        "models/rabbit.urdf",
        "--q",
        Q,
        "--qd",
        QD,
        "--json",
    ]);
    assert!(a.status.success() && b.status.success());
    assert_eq!(a.stdout, b.stdout);
    let a = run(&[
        "model",
        "impact",
        "--model",
        "rabbit",
        "--q",
        "0.25,0,-0.25,-0.25,0",
        "--qd",
        QD,
        "--json",
    ]);
    let b = run(&[
        "model",
        "impact",
        "--model",
        "models/rabbit.toml",
        "--q",
        "0.25,0,-0.25,-0.25,0",
        "--qd",
        QD,
        "--json",
    ]);
    assert!(a.status.success());
    assert_eq!(a.stdout, b.stdout);
}

#[test]
fn impact_json_and_its_checks() {
    let v = json(&run(&[
        "model",
        "impact",
        "--q",
        "0.25,0,-0.25,-0.25,0",
        "--qd",
        "1.2,0,-1.2,-0.5,0.8",
        "--json",
    ]));
    for k in ["qd_post", "q_plus", "qd_plus"] {
        assert_eq!(v[k].as_array().unwrap().len(), 5, "{k}");
    }
    assert_eq!(v["impulse"].as_array().unwrap().len(), 2);
    assert!(v["problems"].is_array());
    // A state off the switching surface is said to be so.
    let v = json(&run(&[
        "model",
        "impact",
        "--q",
        "0.1,0,-0.1,-0.3,0",
        "--qd",
        "1,0,-1,0,0",
        "--json",
    ]));
    let p = v["problems"].to_string();
    assert!(p.contains("not on the switching surface"), "{p}");
}

#[test]
fn three_link_walker_works() {
    let v = json(&run(&[
        "model",
        "dynamics",
        "--model",
        "three-link",
        "--q",
        "0.2,-0.1,-0.3",
        "--json",
    ]));
    assert_eq!(v["M"].as_array().unwrap().len(), 3);
    let o = run(&["model", "info", "--model", "three-link"]);
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).contains("total mass 35 kg"));
}

#[test]
fn batch_mode_answers_line_by_line() {
    let input = format!(
        "{{\"q\":[{Q}],\"qd\":[{QD}]}}\n{{\"q\":[0,0,0,0,0]}}\n{{\"q\":[1,2]}}\nnot json\n{{\"q\":[0,0,0,0,0],\"qdd\":[1]}}\n"
    );
    let o = run_stdin(&["model", "dynamics", "--batch"], &input);
    assert_eq!(o.status.code(), Some(2), "bad lines make the exit code 2");
    let lines: Vec<Value> = String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 5, "one result per input line");
    let single = json(&run(&["model", "dynamics", "--q", Q, "--qd", QD, "--json"]));
    assert_eq!(lines[0]["M"], single["M"]);
    assert_eq!(lines[0]["h"], single["h"]);
    assert!(lines[1]["M"].is_array());
    assert!(lines[2]["error"]
        .as_str()
        .unwrap()
        .contains("line 3: \"q\" has 2 values"));
    assert!(lines[3]["error"].as_str().unwrap().contains("line 4"));
    assert!(lines[4]["error"].as_str().unwrap().contains("unknown key"));
    // All good lines: exit 0.
    let o = run_stdin(
        &["model", "impact", "--batch"],
        "{\"q\":[0.25,0,-0.25,-0.25,0],\"qd\":[1,0,-1,0,0]}\n",
    );
    assert!(o.status.success());
}

fn expect_error(args: &[&str], needle: &str) {
    let o = run(args);
    assert_eq!(o.status.code(), Some(2), "{args:?}");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains(needle), "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
}

#[test]
fn bad_input_is_a_one_line_error_with_exit_code_2() {
    expect_error(
        &["model", "dynamics", "--q", "1,2,3"],
        "--q has 3 values; the model has 5 joints",
    );
    expect_error(
        &["model", "dynamics", "--q", "1,2,NaN,4,5"],
        "value 3 is NaN",
    );
    expect_error(
        &["model", "dynamics", "--q", "1,2,x,4,5"],
        "value 3 'x' is not a number",
    );
    expect_error(
        &["model", "dynamics", "--q", Q, "--qd", "1,inf,0,0,0"],
        "--qd: value 2 is inf",
    );
    expect_error(
        &["model", "dynamics", "--model", "robbit", "--q", Q],
        "unknown model 'robbit'",
    );
    expect_error(
        &["model", "info", "--model", "missing.urdf"],
        "missing.urdf",
    );
    expect_error(
        &["model", "impact", "--q", Q, "--qd", "1,2"],
        "--qd has 2 values",
    );
}

#[test]
fn simulate_refuses_a_time_series_beyond_memory() {
    let o = run(&["simulate", "--gait", "rabbit", "--rate", "1e12"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--rate") && err.contains("must be in [0, 1e6]"),
        "{err}"
    );
    let o = run(&[
        "simulate",
        "--gait",
        "rabbit",
        "--rate",
        "1e5",
        "--duration",
        "100",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--rate") && err.contains("samples"), "{err}");
    assert!(
        !err.contains("panicked") && !err.contains("memory allocation"),
        "{err}"
    );
}

/// Issue 17, item 12: the edge cases that gave NaN, a hang or a silent "no limit" are refused
/// with the range every entry point shares (`hzd_ndob::limits`); a scenario refuses the same
/// value as the flag, with the same words.
#[test]
fn flags_and_scenario_keys_share_their_ranges() {
    let cases: [(&[&str], &str); 6] = [
        (
            &["simulate", "--rtol", "1e-300"],
            "the relative tolerance must be in [1e-13, 0.01)",
        ),
        (
            &["simulate", "--rtol", "1"],
            "the relative tolerance must be in [1e-13, 0.01)",
        ),
        (
            &["simulate", "--duration", "5e-324"],
            "the simulated time (s) must be in [1e-6, 1e9]",
        ),
        (
            &["gait", "design", "--mid-clearance", "nan"],
            "NaN is not allowed: the swing-foot clearance (m) must be in [0, 1]",
        ),
        (
            &["reproduce", "--eps", "1e15"],
            "the observer's ε (s) must be in [1e-6, 1e6]",
        ),
        (
            &[
                "sweep",
                "examples/sweeps/random-pushes.toml",
                "--threads",
                "100000",
            ],
            "100000 threads is not allowed",
        ),
    ];
    for (args, needle) in cases {
        let o = run(args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    // The scenario key says the same as the flag.
    let dir = std::env::temp_dir().join(format!("hzd-ndob-limits-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("examples/scenarios/paper-ndob-push.toml"),
    )
    .unwrap();
    for (from, to, needle) in [
        (
            "rtol = 1e-8",
            "rtol = 1e-300",
            "the relative tolerance must be in [1e-13, 0.01)",
        ),
        (
            "duration = 15.0",
            "duration = 5e-324",
            "the simulated time (s) must be in [1e-6, 1e9]",
        ),
        (
            "eps = 0.1 ",
            "eps = 1e15 ",
            "the observer's ε (s) must be in [1e-6, 1e6]",
        ),
        // The lower bounds where the cost stays bounded (docs/validation.md).
        (
            "eps_c = 0.1 ",
            "eps_c = 1e-300 ",
            "controller.eps_c: 1e-300 is not allowed: the controller time constant ε_c (s) must be in [0.001, 100]",
        ),
        (
            "observer_error_weight = 0.1 ",
            "observer_error_weight = 1e-12 ",
            "integrator.observer_error_weight: 1e-12 is not allowed: the observer's error weight must be in [1e-6, 1e6]",
        ),
    ] {
        let p = dir.join("s.toml");
        std::fs::write(&p, text.replacen(from, to, 1)).unwrap();
        let o = run(&[
            "run",
            p.to_str().unwrap(),
            "--out",
            dir.join("out").to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{to}: {err}");
        assert!(err.contains(needle), "{to}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
    assert!(
        !dir.join("out").exists(),
        "nothing written for a refused scenario"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A state whose dynamics overflow (q̇ = 1e308) is an error naming the first number that is not
/// finite, in the batch mode too — never a `null` in the JSON (issue 17).
#[test]
fn dynamics_that_overflow_are_an_error_not_null() {
    let o = run_stdin(
        &["model", "dynamics", "--batch"],
        "{\"q\":[0,0,0,0,0],\"qd\":[1e308,1e308,0,0,0]}\n{\"q\":[0.1,0,0,0,0],\"qd\":[1,0,0,0,0]}\n",
    );
    assert_eq!(o.status.code(), Some(2));
    let out = String::from_utf8_lossy(&o.stdout);
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 2, "{out}");
    assert!(
        lines[0].contains("\"error\"") && lines[0].contains("h[0] is not a finite number"),
        "{}",
        lines[0]
    );
    assert!(
        !lines[1].contains("null") && lines[1].contains("\"M\""),
        "{}",
        lines[1]
    );
    let o = run(&[
        "model",
        "dynamics",
        "--q",
        "0,0,0,0,0",
        "--qd",
        "1e308,0,0,0,0",
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("is not a finite number"));
}

/// One name for each choice: the command line offers the names scenario files and Python use
/// (`force_reestimate`, `paper_predicted`, `ark548`), and still takes the former spellings
/// (`force`, `paper-predicted`, `ark`) as aliases.
#[test]
fn the_command_line_names_choices_as_the_files_do() {
    let o = run(&["reproduce", "--help"]);
    assert!(o.status.success());
    let help = String::from_utf8_lossy(&o.stdout);
    for name in ["force_reestimate:", "paper_predicted:", "ark548:"] {
        assert!(help.contains(name), "{name} not in the help:\n{help}");
    }
    for old in ["- force:", "- paper-predicted:", "- ark:"] {
        assert!(!help.contains(old), "{old} still offered:\n{help}");
    }
    let dir = std::env::temp_dir().join(format!("hzd-ndob-names-{}", std::process::id()));
    let out = dir.to_str().unwrap();
    for args in [
        ["--jump", "paper_predicted", "--integrator", "ark548"],
        ["--jump", "paper-predicted", "--integrator", "ark"],
    ] {
        let o = run(&[&["reproduce", "--out", out][..], &args[..]].concat());
        assert!(
            o.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}
