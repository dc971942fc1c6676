//! Scenario files: validation messages (file, line, key, what is allowed), nothing written for
//! an invalid scenario, every example runs, and the paper's experiment as a scenario gives the
//! same summary as `hzd-ndob reproduce`.

mod common;
use common::run;
use hzd_ndob::scenario::{Scenario, ScenarioError};
use serde_json::Value;

fn example(name: &str) -> String {
    std::fs::read_to_string(format!(
        "{}/examples/scenarios/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap()
}

/// Parse `text` (the paper's NDOB scenario with one edit) and return the error's parts.
fn error_of(text: &str) -> (usize, String, String) {
    match Scenario::parse(text, "s.toml") {
        Err(ScenarioError::At {
            path,
            line,
            key,
            message,
            ..
        }) => {
            assert_eq!(path, "s.toml");
            (line, key, message)
        }
        other => panic!("expected a located error, got {other:?}"),
    }
}

fn line_of(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.contains(needle)).unwrap() + 1
}

#[test]
fn validation_names_the_line_the_key_and_what_is_allowed() {
    let base = example("paper-ndob-push");
    let edit = |from: &str, to: &str| {
        assert!(base.contains(from), "{from}");
        base.replacen(from, to, 1)
    };
    // A typo in a key.
    let t = edit("eps_c = 0.1", "eps_cc = 0.1");
    let (line, key, msg) = error_of(&t);
    assert_eq!(line, line_of(&t, "eps_cc"));
    assert!(key.contains("eps_cc"), "{key}");
    assert!(
        msg.contains("unknown field") && msg.contains("eps_c"),
        "{msg}"
    );
    // A typo in a profile key (inside an inline table).
    let t = edit("hold_end = 6.0", "hold_ned = 6.0");
    let (line, _, msg) = error_of(&t);
    assert_eq!(line, line_of(&t, "hold_ned"));
    assert!(
        msg.contains("hold_ned") && msg.contains("hold_end"),
        "{msg}"
    );
    // A wrong type.
    let t = edit("duration = 15.0", "duration = \"long\"");
    let (line, _, msg) = error_of(&t);
    assert_eq!(line, line_of(&t, "duration"));
    assert!(msg.contains("invalid type"), "{msg}");
    // An unknown choice lists the allowed ones.
    let t = edit("kind = \"hybrid\"", "kind = \"hybird\"");
    let (line, _, msg) = error_of(&t);
    assert_eq!(line, line_of(&t, "hybird"));
    assert!(msg.contains("standard") && msg.contains("ideal"), "{msg}");
    // Out-of-range values, located at their key.
    for (from, to, needle, key, says) in [
        (
            "eps = 0.1 ",
            "eps = -0.1 ",
            "eps = -0.1",
            "observer.eps",
            "must be in [1e-6, 1e6]",
        ),
        (
            "duration = 15.0",
            "duration = 0.0",
            "duration = 0.0",
            "duration",
            "must be in [1e-6, 1e9]",
        ),
        (
            "rtol = 1e-8",
            "rtol = 2.0",
            "rtol = 2.0",
            "integrator.rtol",
            "[1e-13, 0.01)",
        ),
        (
            "observer_error_weight = 0.1",
            "observer_error_weight = 0.0",
            "observer_error_weight = 0.0",
            "integrator.observer_error_weight",
            "[1e-6, 1e6]",
        ),
        (
            "rate = 200.0",
            "rate = -5.0",
            "rate = -5.0",
            "output.rate",
            "[0, 1e6]",
        ),
        (
            "frame = \"hip\"",
            "frame = \"hips\"",
            "frame = \"hips\"",
            "disturbance[0].frame",
            "frames are",
        ),
        (
            "start = 2.0, full = 3.0",
            "start = 4.0, full = 3.0",
            "start = 4.0",
            "disturbance[0].profile",
            "start < full",
        ),
        (
            "[model]\nname = \"rabbit\"",
            "[model]\nname = \"robbit\"",
            "robbit",
            "model.name",
            "robbit",
        ),
        (
            "file = \"rabbit\"",
            "file = \"no-such-gait.toml\"",
            "no-such-gait",
            "gait.file",
            "no-such-gait",
        ),
    ] {
        let t = edit(from, to);
        let (line, k, msg) = error_of(&t);
        assert_eq!(k, key, "{to}: {msg}");
        assert_eq!(line, line_of(&t, needle), "{to}: {k}: {msg}");
        assert!(msg.contains(says), "{to}: {msg}");
    }
    // Model mismatch and sensor noise.
    let mm = |entry: &str| edit("[initial]", &format!("[[mismatch]]\n{entry}\n\n[initial]"));
    for (text, needle, key, says) in [
        (
            mm("link = \"head\"\nmass = 1.2"),
            "link = \"head\"",
            "mismatch[0].link",
            "links are: stance_tibia",
        ),
        (
            mm("link = \"stance_femur\"\nmass = 1.2"),
            "link = \"stance_femur\"",
            "mismatch[0].link",
            "scale them alike",
        ),
        (
            mm("link = \"torso\"\nmass = -1.0"),
            "mass = -1.0",
            "mismatch[0].mass",
            "≥ 0",
        ),
        (
            mm("link = \"torso\"\nlenght = 1.1"),
            "lenght",
            "mismatch[0].lenght",
            "length",
        ),
        (
            edit(
                "[initial]",
                "[noise]\nqd_std = [0.01, 0.01]\nseed = 1\n\n[initial]",
            ),
            "qd_std = [",
            "noise.qd_std",
            "5 of them",
        ),
        (
            edit(
                "[initial]",
                "[noise]\nq_std = 0.001\nrate = 0.0\nseed = 1\n\n[initial]",
            ),
            "rate = 0.0",
            "noise.rate",
            "must be in (0, 1e5]",
        ),
    ] {
        let (line, k, msg) = error_of(&text);
        assert_eq!(k, key, "{msg}");
        assert_eq!(line, line_of(&text, needle), "{k}: {msg}");
        assert!(msg.contains(says), "{k}: {msg}");
    }
    // A jump mid-step with the observer (DH1), and a jump map for the standard NDOB.
    let t = edit(
        "profile = { kind = \"trapezoid\"",
        "profile = { kind = \"step\", time = 2.5, magnitude = -3.0 }\n# was: { kind = \"trapezoid\"",
    );
    let (_, key, msg) = error_of(&t);
    assert_eq!(key, "disturbance");
    assert!(msg.contains("DH1"), "{msg}");
    let t = edit("kind = \"hybrid\"", "kind = \"standard\"");
    let (line, key, msg) = error_of(&t);
    assert_eq!(
        (key.as_str(), line),
        ("observer.jump", line_of(&t, "jump = "))
    );
    assert!(msg.contains("hybrid"), "{msg}");
    // The error as the user sees it: one line, file:line:column: key: message.
    let e = Scenario::parse(&edit("eps_c = 0.1", "eps_c = -1.0"), "dir/x.toml")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("dir/x.toml:"), "{e}");
    assert!(e.contains(": controller.eps_c: -1 is not allowed"), "{e}");
}

#[test]
fn an_invalid_scenario_writes_nothing() {
    let dir = std::env::temp_dir().join(format!("hzd-ndob-bad-{}", std::process::id()));
    let file = std::env::temp_dir().join(format!("hzd-ndob-bad-{}.toml", std::process::id()));
    std::fs::write(
        &file,
        example("paper-ndob-push").replace("frame = \"hip\"", "frame = \"elbow\""),
    )
    .unwrap();
    let o = run(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("disturbance[0].frame") && err.contains("'elbow'"),
        "{err}"
    );
    assert!(!err.contains("panicked"));
    assert!(
        !dir.exists(),
        "nothing may be written for an invalid scenario"
    );
    let _ = std::fs::remove_file(file);
}

#[test]
fn every_example_scenario_runs_and_writes_its_outputs() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/scenarios");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        n += 1;
        let out = std::env::temp_dir().join(format!(
            "hzd-ndob-ex-{}-{}",
            p.file_stem().unwrap().to_string_lossy(),
            std::process::id()
        ));
        let o = run(&["run", p.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert!(
            o.status.success(),
            "{}: {}",
            p.display(),
            String::from_utf8_lossy(&o.stderr)
        );
        for f in ["timeseries.csv", "impacts.csv", "summary.json"] {
            assert!(out.join(f).exists(), "{}: {f}", p.display());
        }
        let s: Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert!(s["run"]["steps"].as_u64().is_some());
        let _ = std::fs::remove_dir_all(out);
    }
    assert!(n >= 5, "{n} example scenarios");
}

#[test]
fn the_paper_scenarios_give_reproduce_s_summary() {
    let out = std::env::temp_dir().join(format!("hzd-ndob-rep-{}", std::process::id()));
    let o = run(&["reproduce", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rep: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let runs = rep["runs"].as_array().unwrap();
    for (file, row) in [
        ("paper-ndob-push", "NDOB, push"),
        ("paper-nominal-push", "nominal, push"),
    ] {
        let want = runs.iter().find(|r| r["name"] == row).unwrap();
        let sc_out = out.join(file);
        let o = run(&[
            "run",
            &format!("examples/scenarios/{file}.toml"),
            "--out",
            sc_out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let got: Value =
            serde_json::from_str(&std::fs::read_to_string(sc_out.join("summary.json")).unwrap())
                .unwrap();
        let got = &got["run"];
        for k in ["fell", "steps", "fall_reason", "rhs_evaluations"] {
            assert_eq!(got[k], want[k], "{file}: {k}");
        }
        for k in [
            "distance",
            "average_speed",
            "peak_torque_norm",
            "rms_output_norm",
            "rms_ed_during_push",
            "simulated_time",
        ] {
            let (a, b) = (got[k].as_f64().unwrap(), want[k].as_f64().unwrap());
            assert!(
                (a - b).abs() <= 1e-12 * (1.0 + b.abs()),
                "{file}: {k} {a} vs {b}"
            );
        }
    }
    let _ = std::fs::remove_dir_all(out);
}

/// The fields the sweeps treat as whole numbers really are: a fraction there is refused.
#[test]
fn the_integer_fields_take_whole_numbers_only() {
    use hzd_ndob::scenario::INTEGER_FIELDS;
    assert_eq!(
        INTEGER_FIELDS,
        &[
            &["disturbance", "onset", "step"][..],
            &["noise", "seed"][..],
            &["controller", "delay"][..]
        ]
    );
    for (name, from, to) in [
        ("mid-stance-kicks", "step = 4", "step = 4.5"),
        ("sensor-noise", "seed = 7", "seed = 7.5"),
        ("sampled-1khz", "delay = 1 ", "delay = 1.5 "),
    ] {
        let base = example(name);
        assert!(Scenario::parse(&base, "s.toml").is_ok(), "{name}");
        assert!(base.contains(from), "{name}: {from}");
        let (_, _, msg) = error_of(&base.replacen(from, to, 1));
        assert!(msg.contains("invalid type"), "{name}: {msg}");
    }
}

/// The paper's contrast on the three-link walker: under a −6 N hip push the NDOB walks on and
/// the nominal controller stops walking.
#[test]
fn the_three_link_push_example_shows_the_papers_contrast() {
    let text = example("three-link-push");
    let path = format!(
        "{}/examples/scenarios/three-link-push.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let summary = |text: &str| {
        let sc = Scenario::parse(text, &path).unwrap();
        hzd_ndob::with_model!(sc.model(), m => sc.run(m).map(|r| r.stats.run)).unwrap()
    };
    let ndob = summary(&text);
    assert!(!ndob.fell, "{:?}", ndob.fall_reason);
    let nominal = summary(&text.replacen("kind = \"hybrid\"", "kind = \"none\"", 1));
    assert!(nominal.fell);
    let why = nominal.fall_reason.unwrap();
    assert!(why.contains("stopped walking"), "{why}");
    let t = nominal.fall_time.unwrap();
    assert!(t > 3.0 && t < 8.0, "stopped at {t} s");
}

/// A time series too large to hold is refused before the run, naming the field (issue 17:
/// `rate = 1e12` tried a 12 GB allocation and aborted).
#[test]
fn an_output_rate_beyond_memory_is_refused() {
    let t = example("paper-ndob-push").replace("rate = 200.0 ", "rate = 1e12 ");
    let (line, key, msg) = error_of(&t);
    assert_eq!(
        (key.as_str(), line),
        ("output.rate", line_of(&t, "rate = 1e12"))
    );
    assert!(msg.contains("must be in [0, 1e6]"), "{msg}");
    // Within the rate's range, but too many samples for the duration.
    let t = example("paper-ndob-push").replace("rate = 200.0 ", "rate = 1e6 ");
    let (line, key, msg) = error_of(&t);
    assert_eq!(
        (key.as_str(), line),
        ("output.rate", line_of(&t, "rate = 1e6"))
    );
    assert!(
        msg.contains("samples") && msg.contains("lower the rate"),
        "{msg}"
    );
    // A high rate that fits (1.5e6 samples) still parses.
    let ok = example("paper-ndob-push").replace("rate = 200.0 ", "rate = 1e5 ");
    assert!(Scenario::parse(&ok, "s.toml").is_ok());
}

/// A perturbed start that puts the swing foot under the ground is refused, naming the offsets
/// (issue 17: one 9 mm under the ground was accepted and "walked").
#[test]
fn a_start_under_the_ground_is_refused() {
    let t = example("perturbed-start").replace(
        "dq = [0.0, 0.0, 0.0, 0.0, 0.02]",
        "dq = [0.0, 0.0, 0.0, 0.0, -0.05]",
    );
    let (line, key, msg) = error_of(&t);
    assert_eq!((key.as_str(), line), ("initial.dq", line_of(&t, "dq = [")));
    assert!(
        msg.contains("swing_foot") && msg.contains("below the ground"),
        "{msg}"
    );
}

/// A start whose dynamics overflow (q̇ = 1e200) is refused at its key: before, q̇ = 1e308 was
/// accepted and the run wrote `"distance": null` (issue 32).
#[test]
fn a_start_whose_dynamics_overflow_is_refused() {
    let t = example("perturbed-start").replacen(
        "dq = [0.0, 0.0, 0.0, 0.0, 0.02]",
        "dq = [0.0, 0.0, 0.0, 0.0, 0.02]\ndqd = [1e200, 0.0, 0.0, 0.0, 0.0]",
        1,
    );
    let (at, key, msg) = error_of(&t);
    assert_eq!((key.as_str(), at), ("initial.dqd", line_of(&t, "dqd = [")));
    assert!(msg.contains("the dynamics overflow"), "{msg}");
}

/// `impacts.csv` is lossless: every number reads back to the same double the run holds (it was
/// written with 9 fixed decimals; issue 17, item 13).
#[test]
fn the_impacts_file_reads_back_exactly() {
    let sc = Scenario::parse(
        &example("paper-ndob-push"),
        &format!(
            "{}/examples/scenarios/paper-ndob-push.toml",
            env!("CARGO_MANIFEST_DIR")
        ),
    )
    .unwrap();
    let hzd_ndob::model::AnyModel::N5(m) = sc.model() else {
        panic!("RABBIT has five joints")
    };
    let r = sc.run(m).unwrap().result;
    let path = std::env::temp_dir().join(format!("hzd-ndob-impacts-{}.csv", std::process::id()));
    hzd_ndob::output::write_impacts(&path, &m.joint_names, &r).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let _ = std::fs::remove_file(&path);
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), r.impacts.len());
    for (row, i) in rows.iter().zip(&r.impacts) {
        let expect: Vec<f64> = [
            (i.step + 1) as f64,
            i.t,
            i.step_time,
            i.step_length,
            i.theta_dot_minus,
            i.impulse[0],
            i.impulse[1],
        ]
        .into_iter()
        .chain(i.q_minus.iter().copied())
        .chain(i.qd_minus.iter().copied())
        .collect();
        assert_eq!(row, &expect);
    }
}

/// A scenario derived by key paths (as `reproduce`, `push-tolerance`, `simulate` and sweeps
/// derive theirs) is the one the edited file gives; every example survives the trip through
/// its TOML tree; a bad derived value is refused naming the key, with no line of a file that
/// does not exist.
#[test]
fn derived_scenarios_equal_edited_files_and_name_the_key() {
    use hzd_ndob::scenario::ModelCache;
    let models = ModelCache::default();
    let text = example("paper-ndob-push");
    let base = Scenario::parse(&text, "examples/scenarios/paper-ndob-push.toml").unwrap();
    let derived = base
        .with_changes(
            &[
                ("observer.eps", toml::Value::Float(0.2)),
                ("disturbance[0].profile.magnitude", toml::Value::Float(-7.5)),
            ],
            &models,
        )
        .unwrap();
    let edited = Scenario::parse(
        &text
            .replace("eps = 0.1 ", "eps = 0.2 ")
            .replace("magnitude = -10.0", "magnitude = -7.5"),
        "s.toml",
    )
    .unwrap();
    assert_eq!(derived.file, edited.file);
    assert_ne!(derived.file, base.file);
    for name in [
        "ideal-compensation",
        "mid-stance-kicks",
        "paper-ndob-push",
        "paper-nominal-push",
        "perturbed-start",
        "sensor-noise",
        "three-link-push",
        "torso-mismatch",
    ] {
        let path = format!(
            "{}/examples/scenarios/{name}.toml",
            env!("CARGO_MANIFEST_DIR")
        );
        let sc = Scenario::read(&path).unwrap();
        let again = Scenario::from_table(sc.table(), &path, &models).unwrap();
        assert_eq!(again.file, sc.file, "{name}");
    }
    let removed = base
        .with_changes(&[("disturbance", toml::Value::Array(vec![]))], &models)
        .unwrap();
    assert!(removed.file.disturbances.is_empty());
    let e = base
        .with_changes(&[("observer.eps", toml::Value::Float(-1.0))], &models)
        .unwrap_err();
    match &e {
        ScenarioError::At {
            line: 0, key, path, ..
        } => {
            assert_eq!(key, "observer.eps");
            assert_eq!(path, "examples/scenarios/paper-ndob-push.toml");
        }
        other => panic!("{other:?}"),
    }
    assert!(
        e.to_string()
            .starts_with("examples/scenarios/paper-ndob-push.toml: observer.eps: "),
        "{e}"
    );
    let e = base
        .with_changes(&[("mismatch[0].mass", toml::Value::Float(1.2))], &models)
        .unwrap_err();
    assert!(
        matches!(&e, ScenarioError::At { key, line: 0, .. } if key == "mismatch[0].mass"),
        "{e:?}"
    );
    let e = base
        .with_changes(&[("observer.epsilon", toml::Value::Float(0.1))], &models)
        .unwrap_err();
    assert!(
        matches!(&e, ScenarioError::At { line: 0, message, .. } if message.contains("epsilon")),
        "{e:?}"
    );
}

/// Write `text` as `dir/s.toml` and `hzd-ndob run` it into `dir/out` (which it returns); the
/// run must succeed.
fn run_in(dir: &std::path::Path, text: &str) -> std::path::PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join("s.toml");
    std::fs::write(&path, text).unwrap();
    let out = dir.join("out");
    let o = run(&[
        "run",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

/// Rerunning into the same directory with the figures and the animation off leaves none of the
/// previous run's figures or animation beside the new CSVs (issue 17, item 4).
#[test]
fn a_rerun_leaves_no_stale_figures() {
    let dir = std::env::temp_dir().join(format!("hzd-ndob-rerun-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let base = example("three-link-push");
    let out = run_in(&dir, &base);
    let had = |ext: &str| {
        std::fs::read_dir(&out)
            .unwrap()
            .filter(|e| {
                e.as_ref()
                    .unwrap()
                    .path()
                    .extension()
                    .is_some_and(|x| x == ext)
            })
            .count()
    };
    assert!(
        had("png") > 0 || had("html") > 0,
        "the first run wrote figures or an animation"
    );
    let mut t: toml::Table = base.parse().unwrap();
    let o_section = t
        .entry("output")
        .or_insert_with(|| toml::Value::Table(toml::Table::new()))
        .as_table_mut()
        .unwrap();
    o_section.insert("plots".into(), toml::Value::Boolean(false));
    o_section.insert("animation".into(), toml::Value::String("none".into()));
    assert_eq!(run_in(&dir, &toml::to_string(&t).unwrap()), out);
    assert_eq!(
        (had("png"), had("svg"), had("html"), had("gif")),
        (0, 0, 0, 0)
    );
    assert!(out.join("timeseries.csv").exists() && out.join("summary.json").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Finite but overflowing numbers (issue 17, item 9) are refused with their key, in words that
/// echo them as `1e308` (not their 309 digits); nothing is run.
#[test]
fn overflowing_disturbance_numbers_are_refused_in_scientific_notation() {
    let base = example("paper-ndob-push");
    let push = "profile = { kind = \"trapezoid\", start = 2.0, full = 3.0, hold_end = 6.0, end = 7.0, magnitude = -10.0 }";
    assert!(base.contains(push));
    let cases = [
        (push.replace("magnitude = -10.0", "magnitude = 1e308"), "magnitude = 1e308"),
        (push.replace("start = 2.0", "start = -1e308"), "start = -1e308"),
        (
            "profile = { kind = \"sinusoid\", amplitude = 1.0, frequency = 1e308, phase = 0.0, start = 2.0 }".to_string(),
            "frequency = 1e308",
        ),
        (
            "profile = { kind = \"sinusoid\", amplitude = 1e300, frequency = 1.0, phase = 0.0, start = 2.0 }".to_string(),
            "amplitude = 1e300",
        ),
    ];
    for (profile, want) in cases {
        let text = base.replacen(push, &profile, 1);
        let (_, key, msg) = error_of(&text);
        assert!(key.starts_with("disturbance"), "{key}: {msg}");
        assert!(msg.contains(want) && msg.contains("out of range"), "{msg}");
        assert!(!msg.contains("00000000000"), "{msg}");
    }
    let text = base.replacen("direction = [1.0, 0.0]", "direction = [1e308, 0.0]", 1);
    let (_, key, msg) = error_of(&text);
    assert_eq!(key, "disturbance[0].direction", "{msg}");
    assert!(msg.contains("at most 1e9"), "{msg}");
    let (_, key, msg) = error_of(&base.replacen("rtol = 1e-8", "rtol = 1e300", 1));
    assert_eq!(key, "integrator.rtol");
    assert!(msg.starts_with("1e300 is not allowed"), "{msg}");
}

/// The statistics do not depend on the output rate (issue 17, item 2: with `rate = 0` they were
/// 0, at 0.1 Hz wrong): the same to the bit with no time series, 0.1 Hz and 200 Hz, and equal to
/// what a dense 20 kHz record of the same run gives (RMS by the rectangle rule, the peak over the
/// samples and the instants just after the impacts).
#[test]
fn statistics_do_not_depend_on_the_output_rate() {
    statistics_without_the_record("paper-ndob-push", "rate = 200.0", 1e-4);
}

/// The same on a 1 kHz controller clock, whose statistics' points need no dynamics. (d̂ jumps
/// at every sample, which the 20 kHz record's rectangle rule meets 20 samples a period: it
/// agrees to 1e-3.)
#[test]
fn sampled_statistics_do_not_depend_on_the_output_rate() {
    statistics_without_the_record("sampled-1khz", "rate = 1000.0\n", 1e-3);
}

fn statistics_without_the_record(name: &str, output_rate: &str, tol: f64) {
    let base = example(name).replacen("duration = 15.0", "duration = 8.0", 1);
    // (The output rate is the last `rate = …` line: [output] comes last.)
    let at = base.rfind(output_rate).unwrap();
    let run = |rate: &str| {
        let mut text = base.clone();
        let nl = if output_rate.ends_with('\n') {
            "\n"
        } else {
            ""
        };
        text.replace_range(at..at + output_rate.len(), &format!("rate = {rate}{nl}"));
        let sc = Scenario::parse(&text, "s.toml").unwrap();
        hzd_ndob::with_model!(sc.model(), m => sc.run(m).map(|r| {
            let samples: Vec<(f64, f64, f64, f64)> = r.result.samples.iter()
                .map(|s| (s.t, s.u.norm(), s.y.norm_squared(), (s.dhat - s.d).norm_squared()))
                .collect();
            (r.stats, samples)
        }))
        .unwrap()
    };
    let (none, no_samples) = run("0.0");
    assert!(no_samples.is_empty());
    assert!(none.peak_torque_norm > 20.0 && none.rms_output_norm > 1e-4);
    assert!(none.rms_ed_during_push > 0.1);
    for rate in ["0.1", "200.0"] {
        let (s, _) = run(rate);
        let bits = |s: &hzd_ndob::sim::RunStats| {
            [s.peak_torque_norm, s.rms_output_norm, s.rms_ed_during_push].map(f64::to_bits)
        };
        assert_eq!(bits(&s), bits(&none), "rate {rate}");
    }
    let (_, dense) = run("20000.0");
    let n = dense.len() as f64;
    let rms_y = (dense.iter().map(|s| s.2).sum::<f64>() / n).sqrt();
    let push: Vec<f64> = dense
        .iter()
        .filter(|s| s.0 >= 2.0 && s.0 < 7.0)
        .map(|s| s.3)
        .collect();
    let rms_e = (push.iter().sum::<f64>() / push.len() as f64).sqrt();
    let peak = dense.iter().map(|s| s.1).fold(0.0, f64::max);
    let rel = |a: f64, b: f64| (a - b).abs() / b;
    assert!(
        rel(rms_y, none.rms_output_norm) < tol,
        "{rms_y} vs {}",
        none.rms_output_norm
    );
    assert!(
        rel(rms_e, none.rms_ed_during_push) < tol,
        "{rms_e} vs {}",
        none.rms_ed_during_push
    );
    // The peak is a torque jump at an impact: 50 µs of samples miss at most its first instant.
    assert!(
        peak <= none.peak_torque_norm + 1e-9,
        "{peak} vs {}",
        none.peak_torque_norm
    );
    assert!(
        rel(peak, none.peak_torque_norm) < 5e-4,
        "{peak} vs {}",
        none.peak_torque_norm
    );
}

/// Every CSV a run writes has its units beside it (`x.units.json`), column for column.
#[test]
fn the_csv_files_have_units_sidecars() {
    let dir = std::env::temp_dir().join(format!("hzd-ndob-units-{}", std::process::id()));
    let text = example("paper-ndob-push")
        .replacen("duration = 15.0", "duration = 2.0", 1)
        .replacen("plots = true", "plots = false", 1);
    let out = run_in(&dir, &text);
    for name in ["timeseries", "impacts"] {
        let csv = std::fs::read_to_string(out.join(format!("{name}.csv"))).unwrap();
        let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
        let units: serde_json::Map<String, Value> = serde_json::from_str(
            &std::fs::read_to_string(out.join(format!("{name}.units.json"))).unwrap(),
        )
        .unwrap();
        let keys: Vec<&str> = units.keys().map(|k| k.as_str()).collect();
        assert_eq!(keys, header, "{name}");
        for (c, u) in &units {
            let u = u.as_str().unwrap();
            assert_eq!(u.is_empty(), c == "step", "{name}: {c} has unit '{u}'");
        }
        assert_eq!(units["t"], "s");
    }
    let ts: serde_json::Map<String, Value> =
        serde_json::from_str(&std::fs::read_to_string(out.join("timeseries.units.json")).unwrap())
            .unwrap();
    assert_eq!(ts["q_stance_knee"], "rad");
    assert_eq!(ts["dhat_swing_hip"], "N·m");
    assert_eq!(ts["hip_x"], "m");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A scenario derived by typed edits (`Scenario::derive`, as `reproduce`, `push-tolerance`,
/// `rate-study` and `simulate` derive theirs) is the file it came from when nothing is edited,
/// for every example, and an edit is checked as a file is: an ε out of range is refused at its
/// key by the observer's own check.
#[test]
fn typed_derivations_round_trip_and_are_checked() {
    let models = hzd_ndob::scenario::ModelCache::default();
    let dir = format!("{}/examples/scenarios", env!("CARGO_MANIFEST_DIR"));
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let path = path.to_str().unwrap();
        let sc = Scenario::read(path).unwrap();
        let same = sc.derive(|_| (), &models).unwrap();
        assert_eq!(same.file, sc.file, "{path}");
        assert_eq!(same.observer(), sc.observer(), "{path}");
        n += 1;
    }
    assert!(n >= 9, "{n} examples");
    let base = Scenario::read(&format!("{dir}/paper-ndob-push.toml")).unwrap();
    let e = base
        .derive(
            |f| {
                f.observer
                    .settings
                    .insert("eps".into(), toml::Value::Float(1e-9));
            },
            &models,
        )
        .unwrap_err();
    assert!(
        matches!(&e, ScenarioError::At { key, line: 0, message, .. }
            if key == "observer.eps" && message.contains("must be in [1e-6, 1e6]")),
        "{e:?}"
    );
}

/// An input that is not of its kind is named with the place of the error, never quoted: a
/// "gait" or "model description" file holding a secret does not echo it, a pipe is refused
/// without being opened (it would block), a device without being read.
#[test]
fn inputs_are_regular_files_and_never_quoted() {
    let dir = std::env::temp_dir().join(format!("hzd-ndob-inputs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let secret = dir.join("secret.toml");
    std::fs::write(&secret, "API_TOKEN=abc123secret\nmore = \"abc123secret\"\n").unwrap();
    let fifo = dir.join("fifo.toml");
    let have_fifo = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success());
    let mut cases = vec![
        format!("[gait]\nfile = {:?}\n", secret.to_str().unwrap()),
        format!(
            "[model]\nname = {:?}\n[gait]\nfile = \"rabbit\"\n",
            secret.to_str().unwrap()
        ),
        "[gait]\nfile = \"/dev/zero\"\n".to_string(),
    ];
    if have_fifo {
        cases.push(format!("[gait]\nfile = {:?}\n", fifo.to_str().unwrap()));
    }
    for text in cases {
        let e = Scenario::parse(&text, "s.toml").unwrap_err().to_string();
        assert!(!e.contains("abc123"), "{e}");
        assert!(
            e.contains("line 1, column") || e.contains("not a regular file"),
            "{text}: {e}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
