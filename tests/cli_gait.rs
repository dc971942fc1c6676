//! `hzd-ndob gait design|analyze` and `hzd-ndob simulate`, and the shipped gaits.

mod common;
use common::run;
use serde_json::Value;

fn ok_json(args: &[&str]) -> Value {
    let o = run(args);
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

fn read_gait(name: &str) -> toml::Table {
    let text = std::fs::read_to_string(format!(
        "{}/models/gaits/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    text.parse().unwrap()
}

/// Each shipped gait is reproduced by the command recorded in its `[design]` table (to 1e-4
/// rad: the optimiser may stop at a slightly different iterate of the same optimum).
#[test]
fn shipped_gaits_are_reproducible_by_their_commands() {
    for name in [
        "rabbit",
        "rabbit-efficient",
        "rabbit-mujoco",
        "rabbit-mujoco-strict",
        "rabbit-mujoco-stiff",
        "three-link",
    ] {
        let shipped = read_gait(name);
        let cmd = shipped["design"]["command"].as_str().unwrap().to_string();
        let args: Vec<&str> = cmd.split_whitespace().skip(1).collect();
        let out =
            std::env::temp_dir().join(format!("hzd-ndob-test-{name}-{}.toml", std::process::id()));
        let mut full = args.clone();
        full.extend(["--out", out.to_str().unwrap()]);
        let o = run(&full);
        assert!(
            o.status.success(),
            "{cmd}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let again: toml::Table = std::fs::read_to_string(&out).unwrap().parse().unwrap();
        let a = shipped["gait"]["alpha"].as_array().unwrap();
        let b = again["gait"]["alpha"].as_array().unwrap();
        let mut worst: f64 = 0.0;
        for (ra, rb) in a.iter().zip(b) {
            for (x, y) in ra.as_array().unwrap().iter().zip(rb.as_array().unwrap()) {
                worst = worst.max((x.as_float().unwrap() - y.as_float().unwrap()).abs());
            }
        }
        eprintln!("{name}: largest coefficient difference {worst:.2e} rad");
        assert!(
            worst < 1e-4,
            "{name}: a coefficient differs by {worst:.2e} rad"
        );
        let _ = std::fs::remove_file(out);
    }
}

#[test]
fn shipped_rabbit_gaits_meet_the_issue_requirements() {
    // The default gait carries sustained pushes of 10 N both ways (issue 15), the energy-optimal
    // one need not.
    for (name, min_push) in [("rabbit", 10.0), ("rabbit-efficient", 0.0)] {
        let v = ok_json(&["gait", "analyze", name, "--json"]);
        assert!(v["invariance_defect"].as_f64().unwrap() <= 1e-9);
        assert!(
            v["violations"].as_array().unwrap().is_empty(),
            "{name}: {}",
            v["violations"]
        );
        let m = &v["metrics"];
        for p in m["peak_torque"].as_array().unwrap() {
            assert!(p.as_f64().unwrap() <= 150.0);
        }
        assert!(m["min_normal_force"].as_f64().unwrap() > 0.0);
        assert!(m["max_friction_ratio"].as_f64().unwrap() <= 0.7);
        let d2 = v["delta2_zero"].as_f64().unwrap();
        assert!(d2 > 0.0 && d2 < 1.0);
        for e in v["full_order_poincare_eigenvalues"].as_array().unwrap() {
            let (re, im) = (e[0].as_f64().unwrap(), e[1].as_f64().unwrap());
            assert!(re.hypot(im) < 1.0, "{name}: eigenvalue {re}+{im}i");
        }
        let speed = v["speed"].as_f64().unwrap();
        assert!((speed / 0.75 - 1.0).abs() < 0.05, "{name}: {speed}");
        assert!(v["sustained_push_backward_N"].as_f64().unwrap() >= min_push);
        for side in ["ground_limit_backward", "ground_limit_forward"] {
            let f = v[side]["force"].as_f64().unwrap();
            assert!(f >= min_push, "{name}: {side} {f} N");
        }
    }
}

#[test]
fn simulate_writes_its_outputs_and_matches_the_prediction() {
    let dir = std::env::temp_dir().join(format!("hzd-ndob-sim-{}", std::process::id()));
    let o = run(&[
        "simulate",
        "--gait",
        "rabbit",
        "--duration",
        "5",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["run"]["fell"], false);
    let predicted = summary["predicted_speed"].as_f64().unwrap();
    let speed = summary["run"]["average_speed"].as_f64().unwrap();
    assert!(
        (speed / predicted - 1.0).abs() < 5e-3,
        "{speed} vs {predicted}"
    );
    let ts = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    assert_eq!(ts.lines().count(), 1 + 1001, "200 Hz for 5 s, both ends");
    let head = ts.lines().next().unwrap();
    assert!(head.starts_with("t,step,theta,theta_dot,q_stance_pivot"));
    assert!(head.ends_with("ed_swing_knee,force_x,force_z"), "{head}");
    let columns = head.split(',').count();
    for (i, line) in ts.lines().enumerate().skip(1) {
        assert_eq!(line.split(',').count(), columns, "row {i}: {line}");
        assert!(line.split(',').all(|v| !v.is_empty() && !v.contains("NaN")));
    }
    let imp = std::fs::read_to_string(dir.join("impacts.csv")).unwrap();
    assert_eq!(
        imp.lines().count() - 1,
        summary["run"]["steps"].as_u64().unwrap() as usize
    );
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn gait_and_simulation_errors_are_explained() {
    let e = |args: &[&str], needle: &str| {
        let o = run(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"));
    };
    e(
        &["simulate", "--model", "three-link", "--gait", "rabbit"],
        "model 'rabbit', not 'three-link'",
    );
    e(
        &["simulate", "--gait", "no-such-gait.toml"],
        "no-such-gait.toml",
    );
    e(
        &["simulate", "--duration", "-1"],
        "'--duration <DURATION>': -1 is not allowed: the simulated time (s) must be in [1e-6, 1e9]",
    );
    e(
        &["gait", "design", "--speed", "0"],
        "'--speed <SPEED>': 0 is not allowed: the walking speed (m/s) must be in (0, 10]",
    );
    // A hand-edited gait that is not invariant.
    let text = std::fs::read_to_string(format!(
        "{}/models/gaits/rabbit.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let mut t: toml::Table = text.parse().unwrap();
    let a = t["gait"]["alpha"][1][1].as_float().unwrap();
    t["gait"].as_table_mut().unwrap()["alpha"]
        .as_array_mut()
        .unwrap()[1]
        .as_array_mut()
        .unwrap()[1] = (a + 0.05).into();
    let p = std::env::temp_dir().join(format!("hzd-ndob-bad-{}.toml", std::process::id()));
    std::fs::write(&p, toml::to_string(&t).unwrap()).unwrap();
    e(
        &["gait", "analyze", p.to_str().unwrap()],
        "not hybrid invariant",
    );
    let _ = std::fs::remove_file(p);
}

#[test]
fn reproduce_writes_the_figures_csvs_and_summary() {
    let dir = std::env::temp_dir().join(format!("hzd-ndob-repro-{}", std::process::id()));
    let o = run(&["reproduce", "--out", dir.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("nominal, push") && text.contains("identities"),
        "{text}"
    );
    for f in [
        "fig5.png",
        "fig5.svg",
        "fig6.png",
        "fig6.svg",
        "nominal_no_push.csv",
        "nominal_push.csv",
        "ndob_push.csv",
        "ndob_no_push.csv",
        "summary.json",
    ] {
        let meta = std::fs::metadata(dir.join(f)).unwrap_or_else(|_| panic!("{f} missing"));
        assert!(meta.len() > 1000, "{f} is too small");
    }
    let png = std::fs::read(dir.join("fig5.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let svg = std::fs::read_to_string(dir.join("fig6.svg")).unwrap();
    assert!(
        svg.contains("<svg") && svg.contains("stops walking"),
        "the fall is marked"
    );
    let s: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let runs = s["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 4);
    assert_eq!(runs[1]["fell"], true);
    assert_eq!(runs[2]["fell"], false);
    for k in [
        "fell",
        "fall_time",
        "fall_reason",
        "steps",
        "distance",
        "average_speed",
        "peak_torque_norm",
        "rms_output_norm",
        "rms_ed_during_push",
    ] {
        assert!(runs[0].get(k).is_some(), "{k}");
    }
    assert!(s["identities"]["dhat_jump"].as_f64().unwrap() < 1e-9);
    assert_eq!(s["settings"]["integrator"], "auto");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn reproduce_with_dopri5_gives_the_same_result() {
    let dir = std::env::temp_dir().join(format!("hzd-ndob-repro-dp-{}", std::process::id()));
    let o = run(&[
        "reproduce",
        "--integrator",
        "dopri5",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["settings"]["integrator"], "dopri5");
    let runs = s["runs"].as_array().unwrap();
    assert_eq!(runs[1]["fell"], true);
    assert_eq!(runs[2]["fell"], false);
    // The same steps and fall time as the default run (ARK for the NDOB runs).
    let _ = std::fs::remove_dir_all(&dir);
    let o = run(&["reproduce", "--out", dir.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let d: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let ark = d["runs"].as_array().unwrap();
    assert_eq!(d["settings"]["integrator"], "auto");
    assert_eq!(runs[2]["steps"], ark[2]["steps"]);
    let fall = runs[1]["fall_time"].as_f64().unwrap();
    let fall_ark = ark[1]["fall_time"].as_f64().unwrap();
    assert!((fall - fall_ark).abs() < 1e-3, "{fall} vs {fall_ark}");
    let _ = std::fs::remove_dir_all(&dir);
    let o = run(&[
        "reproduce",
        "--integrator",
        "rk4",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("rk4") && err.contains("dopri5"), "{err}");
    assert!(!dir.exists(), "nothing written for an invalid setting");
}

#[test]
fn design_refuses_an_unsupported_degree() {
    for degree in ["2", "16"] {
        let o = run(&["gait", "design", "--model", "rabbit", "--degree", degree]);
        assert_eq!(o.status.code(), Some(2), "--degree {degree}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains(&format!("--degree {degree}")) && err.contains("from 3 to 15"),
            "{err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
}

/// `--sustained-push BACK,FWD` and `--friction-fraction`: a range that does not straddle zero,
/// one number, or a fraction above 1 is one line naming the flag, exit code 2.
#[test]
fn bad_sustained_push_ranges_are_named() {
    for (args, says) in [
        (vec!["--sustained-push", "5,10"], "backward push (≤ 0)"),
        (vec!["--sustained-push", "-10"], "give two forces"),
        (vec!["--sustained-push", "-10,x"], "not a number"),
        (vec!["--friction-fraction", "1.5"], "friction_fraction"),
    ] {
        let mut full = vec!["gait", "design"];
        full.extend(&args);
        let o = run(&full);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
}

/// `--min-sustained-push F` is `--sustained-push -F,0` (the same gait, the same recorded range),
/// and giving both is refused.
#[test]
fn min_sustained_push_is_the_backward_side_of_the_range() {
    let dir = std::env::temp_dir().join(format!("hzd-ndob-synonym-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut gaits = Vec::new();
    for (k, flags) in [
        ["--min-sustained-push", "10"],
        ["--sustained-push", "-10,0"],
    ]
    .iter()
    .enumerate()
    {
        let out = dir.join(format!("{k}.toml"));
        let mut args = vec!["gait", "design", "--model", "rabbit"];
        args.extend(flags);
        args.extend(["--out", out.to_str().unwrap()]);
        let o = run(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let t: toml::Table = std::fs::read_to_string(&out).unwrap().parse().unwrap();
        gaits.push(t);
    }
    assert_eq!(gaits[0]["gait"], gaits[1]["gait"]);
    for g in &gaits {
        assert_eq!(
            g["design"]["sustained_push"],
            toml::Value::Array(vec![(-10.0).into(), 0.0.into()])
        );
    }
    let o = run(&[
        "gait",
        "design",
        "--min-sustained-push",
        "10",
        "--sustained-push",
        "-1,1",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("cannot be used with"), "{err}");
    let _ = std::fs::remove_dir_all(dir);
}

/// `gait analyze` judges the closed loop at the ε_c in use: RABBIT's shipped gait at
/// ε_c = 0.3 s has a full-order spectral radius above 1, is reported unstable (not "all
/// constraints hold") with the largest stable ε_c below; the map is stable there and unstable
/// just above it, and the simulated robot agrees — from a perturbed start it walks 10 s at 90 %
/// of that ε_c and falls at 0.3 s.
#[test]
fn analyze_reports_an_unstable_closed_loop_with_its_stable_range() {
    let v = ok_json(&["gait", "analyze", "rabbit", "--eps-c", "0.3", "--json"]);
    assert_eq!(v["closed_loop_stable"], false, "{v}");
    let e = v["stable_eps_c_below"].as_f64().unwrap();
    assert!(e > 0.15 && e < 0.3, "{e}");
    let o = run(&["gait", "analyze", "rabbit", "--eps-c", "0.3"]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("UNSTABLE at ε_c = 0.3"), "{text}");
    assert!(!text.contains("all constraints hold"), "{text}");
    // The extended map (robot and NDOB) is unstable there too, and no ε mends it: its own
    // bisection of ε_c finds the robot's edge.
    let o = &v["observer_stability"];
    assert_eq!(o["stable"], false, "{o}");
    assert!(o["eps_range"].is_null(), "{o}");
    let ext = o["stable_eps_c_below"].as_f64().unwrap();
    assert!(
        (ext / e - 1.0).abs() < 0.03,
        "extended {ext} against the robot's {e}"
    );
    assert!(text.contains("the extended orbit is UNSTABLE"), "{text}");
    let at = |eps: f64| {
        ok_json(&[
            "gait",
            "analyze",
            "rabbit",
            "--eps-c",
            &eps.to_string(),
            "--json",
        ])
    };
    assert_eq!(at(e)["closed_loop_stable"], true);
    assert_eq!(at(1.03 * e)["closed_loop_stable"], false);
    let walk = |eps: f64| {
        let text = format!(
            "name = \"s\"\nduration = 10.0\n[model]\nname = \"rabbit\"\n[gait]\nfile = \"rabbit\"\n\
             [initial]\nkind = \"perturbed\"\nspeed_factor = 1.02\ndq = [0.0, 0.0, 0.0, 0.0, 0.01]\n\
             [controller]\neps_c = {eps}\n[observer]\nkind = \"none\"\n[output]\nrate = 0.0\nplots = false\nanimation = \"none\"\n"
        );
        let sc = hzd_ndob::scenario::Scenario::parse(&text, "s.toml").unwrap();
        let m: &hzd_ndob::model::Model<5> = sc.model().get().unwrap();
        sc.run(m).unwrap().result
    };
    let stable = walk(0.9 * e);
    assert!(!stable.fell, "{:?}", stable.fall_reason);
    let unstable = walk(0.3);
    assert!(unstable.fell, "walked 10 s at an unstable ε_c");
    // push-tolerance's zero there says why, and its table carries the verdict per ε_c.
    let out = std::env::temp_dir().join(format!("hzd-ndob-tol-{}.json", std::process::id()));
    let _ = std::fs::remove_file(&out);
    let o = run(&[
        "push-tolerance",
        "--gaits",
        "rabbit",
        "--eps-c",
        "0.1,0.3",
        "--tol",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("0.0 N")
            && text.contains("the closed loop is UNSTABLE at ε_c = 0.3 s")
            && text.contains("stable at ε_c = 0.1 s"),
        "{text}"
    );
    let table: Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    std::fs::remove_file(&out).unwrap();
    let cl = &table["tables"][0]["closed_loop"];
    assert_eq!(cl[0]["stable"], true, "{cl}");
    assert_eq!(cl[1]["stable"], false, "{cl}");
    assert_eq!(cl[1]["stable_eps_c_below"].as_f64(), Some(e), "{cl}");
    // gait design checks the gait it writes at the ε_c given (default 0.1).
    let design = |eps: &str| {
        ok_json(&[
            "gait", "design", "--speed", "0.75", "--eps-c", eps, "--json",
        ])["closed_loop"]
            .clone()
    };
    let d = design("0.3");
    assert_eq!(d["stable"], false, "{d}");
    assert!(d["spectral_radius"].as_f64().unwrap() >= 1.0, "{d}");
    let below = d["stable_eps_c_below"].as_f64().unwrap();
    assert!(below > 0.15 && below < 0.3, "{d}");
    let d = design("0.1");
    assert_eq!(d["stable"], true, "{d}");
    assert!(d["spectral_radius"].as_f64().unwrap() < 1.0, "{d}");
    let o = run(&["gait", "design", "--speed", "0.75", "--eps-c", "0.3"]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("closed loop: UNSTABLE at ε_c = 0.3 s"),
        "{text}"
    );
}

/// Issue 30, item 3: `gait analyze` reports Proposition 6 numerically — the extended map of
/// the robot and the hybrid NDOB at --eps with --jump, and the range of ε where it is stable —
/// in its text and JSON, and warns when the chosen ε is outside it.
#[test]
fn analyze_reports_the_extended_orbit_of_proposition_6_and_its_range_of_eps() {
    let v = ok_json(&["gait", "analyze", "rabbit", "--json"]);
    let o = &v["observer_stability"];
    assert_eq!(o["stable"], true, "{o}");
    assert_eq!(o["jump"], "paper", "{o}");
    let robot = (v["full_order_poincare_eigenvalues"][0]
        .as_array()
        .unwrap()
        .iter())
    .map(|x| x.as_f64().unwrap().powi(2))
    .sum::<f64>()
    .sqrt();
    let radius = o["spectral_radius"].as_f64().unwrap();
    assert!((radius - robot).abs() < 1e-6, "{radius} against {robot}");
    assert_eq!(o["eps_range"]["high"]["kind"], "beyond", "{o}");
    assert_eq!(o["eps_range"]["high"]["eps"], 100.0, "{o}");
    assert!(o["fixed_estimate"].as_f64().unwrap() < 1e-9, "{o}");
    let r = o["observer_radius"].as_f64().unwrap();
    assert!(r > 0.0 && r < 0.05, "{o}");
    let o = run(&["gait", "analyze", "rabbit", "--jump", "continuous"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("jump map continuous) the extended orbit is UNSTABLE")
            && text.contains("stable for ε from")
            && text.contains("the closed loop with the NDOB is unstable at ε = 0.1")
            && !text.contains("all constraints hold"),
        "{text}"
    );
    let o = run(&["gait", "analyze", "rabbit", "--eps", "0"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("ε"), "{err}");
}

/// Issue 33, item 1: `gait analyze --ground` predicts the push margins at its ε_c on the
/// rigid model and on each ground, in its text and its JSON (the same numbers as
/// `push-tolerance --ground`); a bad ground is one line, exit 2.
#[test]
fn gait_analyze_predicts_the_push_margins_on_a_ground() {
    let v = ok_json(&[
        "gait",
        "analyze",
        "rabbit",
        "--no-poincare",
        "--ground",
        "mujoco",
        "--json",
    ]);
    let g = v["ground_margins"].as_array().unwrap();
    assert_eq!(g.len(), 2);
    assert_eq!(
        (g[0]["ground"].as_str(), g[1]["ground"].as_str()),
        (Some("rigid"), Some("mujoco"))
    );
    let back = |i: usize, obs: &str| {
        let rows = g[i]["rows"].as_array().unwrap();
        rows.iter().find(|r| r["observer"] == obs).unwrap()["backward"]
            .as_f64()
            .unwrap()
    };
    // On MuJoCo's default contact the paper's −10 N is beyond both controllers (the issue's
    // measurement in MuJoCo); on the rigid model it is within the NDOB's margin alone.
    assert!(
        back(1, "hybrid") < 10.0 && back(1, "none") < back(1, "hybrid"),
        "{v}"
    );
    assert!(back(0, "hybrid") > 10.0 && back(0, "none") < 10.0, "{v}");
    let o = run(&[
        "gait",
        "analyze",
        "rabbit",
        "--no-poincare",
        "--ground",
        "mujoco",
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("    mujoco         walks 0.5") && text.contains("NDOB 6."),
        "{text}"
    );
    let o = run(&["gait", "analyze", "rabbit", "--ground", "soft"]);
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("--ground: ground 'soft'") && e.lines().count() == 1,
        "{e}"
    );
}

/// Issue 33, item 3: `gait design --ground G --contrast F` scans designs by their push
/// margins on G and keeps the most robust contrast; here, on MuJoCo's default contact, a gait
/// on which the NDOB survives the paper's −10 N with 2 N to spare and the nominal controller
/// falls 2 N short — margins `push-tolerance` finds again on the gait written.
#[test]
fn a_gait_designed_for_a_contrast_on_a_ground_has_it() {
    let dir = std::env::temp_dir().join(format!("hzd-ndob-contrast-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let gait = dir.join("gait.toml");
    let v = ok_json(&[
        "gait",
        "design",
        "--ground",
        "mujoco",
        "--contrast",
        "-10",
        "--speeds",
        "1.08",
        "--contrast-reach",
        "4",
        "--json",
        "--out",
        gait.to_str().unwrap(),
    ]);
    assert_eq!(v["met"], true, "{v}");
    let scan = v["candidates"].as_array().unwrap();
    assert_eq!(scan.len(), 5, "{v}");
    // Near its margin the nominal walk is not monotone in the push: at sustained −10 N the
    // bisection's margins meet the contrast, but the nominal controller walks 8.25 N. The
    // grid sees it, and such a gait is not kept.
    assert!(scan[0]["exceptions"][0] == "nominal walks 8.25 N", "{v}");
    let kept = &scan[v["chosen"].as_u64().unwrap() as usize];
    assert!(kept["exceptions"].as_array().unwrap().is_empty(), "{kept}");
    let (ndob, nominal) = (
        kept["ndob_margin"].as_f64().unwrap(),
        kept["nominal_margin"].as_f64().unwrap(),
    );
    assert!(ndob >= 12.0 && nominal <= 8.0, "{kept}");
    let text = std::fs::read_to_string(&gait).unwrap();
    assert!(
        text.contains("contrast_ground = \"mujoco\"")
            && text.contains("contrast_grid = 0.25")
            && text.contains("--contrast -10"),
        "{text}"
    );
    let out = dir.join("tol.json");
    let o = run(&[
        "push-tolerance",
        "--gaits",
        gait.to_str().unwrap(),
        "--eps-c",
        "0.1",
        "--ground",
        "mujoco",
        // The scan's bisection bound (4 × 10 N): the same bisection, the same margins. (From
        // 60 N the nominal one ends at 8.4 N, in a window where the nominal controller walks
        // again above a push it does not survive: the margin is one edge, docs/theory.md.)
        "--max",
        "40",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let t: Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let rows = t["tables"][0]["grounds"][1]["rows"].as_array().unwrap();
    let back = |obs: &str| {
        rows.iter().find(|r| r["observer"] == obs).unwrap()["backward"]
            .as_f64()
            .unwrap()
    };
    assert!(back("hybrid") == ndob && back("none") == nominal, "{t}");
    // A scan that cannot reach the contrast says so and keeps the closest.
    let o = run(&[
        "gait",
        "design",
        "--ground",
        "mujoco",
        "--contrast",
        "-10",
        "--contrast-reach",
        "0",
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && text.contains("no gait of the scan meets both margins"),
        "{text}"
    );
    for (args, says) in [
        (&["--contrast", "-10"][..], "--ground"),
        (
            &[
                "--ground",
                "mujoco",
                "--contrast",
                "-10",
                "--contrast-margin",
                "20",
            ][..],
            "--contrast-margin 20: it must be positive",
        ),
        (
            &[
                "--ground",
                "mujoco",
                "--contrast",
                "-10",
                "--contrast-grid",
                "0",
            ][..],
            "--contrast-grid 0: it must be in [0.01, 2] N (at most the margin)",
        ),
    ] {
        let o = run(&[&["gait", "design"][..], args].concat());
        assert_eq!(o.status.code(), Some(2));
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains(says), "{e}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Issue 30, item 4: `iss-study` writes its table, JSON and figure; its JSON's rows are its
/// CSV's; a bad family or amplitude list is one line, exit 2, with nothing written.
#[test]
fn iss_study_writes_its_table_json_and_figure_and_refuses_bad_families() {
    let dir = std::env::temp_dir().join(format!("hzd-ndob-iss-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.join("study");
    let args = |families: &str, amplitudes: &str| {
        run(&[
            "iss-study",
            "--families",
            families,
            "--amplitudes",
            amplitudes,
            "--duration",
            "8",
            "--out",
            out.to_str().unwrap(),
        ])
    };
    let o = args("sinusoid-2,random-3", "0.5,1");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("sinusoid 2 Hz") && stdout.contains("random pulses (seed 3)"),
        "{stdout}"
    );
    for f in [
        "iss-study.csv",
        "iss-study.json",
        "iss-study.png",
        "iss-study.svg",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    let csv = std::fs::read_to_string(out.join("iss-study.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2 * 2 * 7, "{csv}");
    let v: Value =
        serde_json::from_slice(&std::fs::read(out.join("iss-study.json")).unwrap()).unwrap();
    assert_eq!(v["gains"].as_array().unwrap().len(), 2 * 7);
    for (line, row) in csv.lines().skip(1).zip(v["rows"].as_array().unwrap()) {
        let cells: Vec<&str> = line.split(',').collect();
        assert_eq!(cells[0], row["family"].as_str().unwrap());
        // (serde_json's parser may be one ulp off the shortest decimal)
        let (c, j) = (
            cells[5].parse::<f64>().unwrap(),
            row["bound_state"].as_f64().unwrap(),
        );
        assert!((c - j).abs() <= 1e-15 * c.abs(), "{line}");
    }
    let _ = std::fs::remove_dir_all(&dir);
    for (families, amplitudes, says) in [
        ("sinusoid-2,wobble", "1", "'wobble' is not a family"),
        ("sinusoid-x", "1", "'x' is not a number"),
        ("constant-forward", "2,1", "ascend"),
        ("constant-forward", "1,abc", "--amplitudes"),
    ] {
        let o = args(families, amplitudes);
        assert_eq!(o.status.code(), Some(2), "{families} {amplitudes}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(says) && err.lines().count() == 1, "{err}");
        assert!(!out.exists(), "an error wrote {}", out.display());
    }
}
