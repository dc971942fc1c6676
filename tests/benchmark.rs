//! Issue 30, item 2: `hzd-ndob benchmark` — every observer against the same cases — writes its
//! tables, JSON and figure, and its rows say what the observers are known to do: on the paper's
//! push the nominal controller stops and every observer walks; the ESO has no `‖e_d‖` (its `d̂`
//! is not an estimate of `d`), the ideal compensation no compensation error; torque noise only
//! under sensor noise, where every observer adds to it; each best ε on the grid, at least as
//! tolerant as the others.

mod common;
use common::run;
use serde_json::Value;

#[test]
fn the_benchmark_writes_its_tables_and_figure_and_its_rows_hold_what_is_known() {
    let dir = std::env::temp_dir().join(format!("hzd-ndob-bench-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.join("b");
    let args = |grid: &str, ground: &str| {
        run(&[
            "benchmark",
            "--eps-grid",
            grid,
            "--ground",
            ground,
            "--random-runs",
            "2",
            "--tol",
            "1",
            "--calls",
            "500",
            "--out",
            out.to_str().unwrap(),
        ])
    };
    let o = args("0.05,0.2", "none");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "benchmark.csv",
        "benchmark-tuning.csv",
        "benchmark.json",
        "benchmark.png",
        "benchmark.svg",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    let v: Value =
        serde_json::from_slice(&std::fs::read(out.join("benchmark.json")).unwrap()).unwrap();
    let rows = v["rows"].as_array().unwrap();
    // Seven cases (no ground), seven controllers, five of them twice (common and best).
    assert_eq!(rows.len(), 7 * 12);
    let csv = std::fs::read_to_string(out.join("benchmark.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + rows.len());
    let row = |case: &str, kind: &str, tuning: &str| {
        rows.iter()
            .find(|r| r["case"] == case && r["controller"] == kind && r["tuning"] == tuning)
            .unwrap_or_else(|| panic!("{case} {kind} {tuning}"))
    };
    assert_eq!(row("paper push", "none", "common")["survival"], 0.0);
    for kind in ["hybrid", "momentum", "eso", "kalman", "ekf", "ideal"] {
        assert_eq!(row("paper push", kind, "common")["survival"], 1.0, "{kind}");
    }
    for r in rows {
        let kind = r["controller"].as_str().unwrap();
        assert_eq!(
            r["rms_ed"].is_null(),
            ["eso", "ideal"].contains(&kind),
            "{r}"
        );
        assert_eq!(
            r["rms_compensation_error"].is_null(),
            kind == "ideal",
            "{r}"
        );
        assert_eq!(
            r["torque_noise"].is_null(),
            r["case"] != "sensor noise",
            "{r}"
        );
        assert_eq!(
            r["runs"],
            if r["case"] == "random pushes 10 N" {
                2
            } else {
                1
            }
        );
    }
    // Each observer's estimate carries the measured velocity's noise into the torques (the
    // NDOB's X⁻¹n, the momentum residual's M n/ε, the ESO's B Π_d M n/ε): more torque noise
    // than the nominal controller's, which the ideal compensation adds nothing to. The EKF,
    // which weighs the noise it is told of against its model, adds less than any of them.
    let noise = |kind: &str| {
        row("sensor noise", kind, "common")["torque_noise"]
            .as_f64()
            .unwrap()
    };
    for kind in ["hybrid", "momentum", "eso"] {
        assert!(
            noise(kind) > 1.2 * noise("none"),
            "{kind}: {} against {}",
            noise(kind),
            noise("none")
        );
    }
    assert!((noise("ideal") - noise("none")).abs() < 0.05 * noise("none"));
    for kind in ["hybrid", "momentum", "eso", "kalman"] {
        assert!(
            noise("ekf") < noise(kind),
            "ekf {} against {kind} {}",
            noise("ekf"),
            noise(kind)
        );
    }
    // The ideal compensation cancels the push on the outputs (the flow, no mismatch).
    let ideal = row("paper push", "ideal", "common")["rms_output"]
        .as_f64()
        .unwrap();
    assert!(ideal < 1e-6, "{ideal}");
    let tuning = v["tuning"].as_array().unwrap();
    // Nominal, ideal, and each observer at 0.05, 0.1 (the common ε) and 0.2.
    assert_eq!(tuning.len(), 2 + 5 * 3);
    for (o, best) in v["best_eps"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (p[0].as_str().unwrap(), p[1].as_f64().unwrap()))
    {
        assert!([0.05, 0.2].contains(&best), "{o}: {best}");
        let at = |e: f64| {
            tuning
                .iter()
                .find(|p| p["controller"] == o && p["eps"] == e)
                .map(|p| p["backward"].as_f64().unwrap())
                .unwrap()
        };
        assert!(at(best) >= at(0.05).max(at(0.2)), "{o}");
    }
    assert_eq!(v["cost"].as_array().unwrap().len(), 6);
    let _ = std::fs::remove_dir_all(&dir);
    for (grid, ground, says) in [
        ("0.05,x", "none", "--eps-grid: 'x' is not a number"),
        ("0.05", "mujuco", "mujuco"),
        ("0", "none", "eps"),
    ] {
        let o = args(grid, ground);
        assert_eq!(o.status.code(), Some(2), "{grid} {ground}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(says) && err.lines().count() == 1, "{err}");
        assert!(!out.exists(), "an error wrote {}", out.display());
    }
}
