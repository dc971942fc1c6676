//! Scenario files on the floating plant (`[plant] kind = "floating"`, issue 29): checked with
//! the key named before anything runs, the same run as the plant's own API, the files `run`
//! writes, and sweeps over the ground.

mod common;
use common::*;
use hzd_ndob::scenario::Scenario;

const BASE: &str = include_str!("../examples/scenarios/floating-mujoco-push.toml");

fn err(text: &str) -> String {
    match Scenario::parse(text, "s.toml") {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn a_floating_scenario_is_checked_with_the_key_named() {
    assert!(Scenario::parse(BASE, "s.toml").is_ok());
    let e = err(&BASE.replace("solref = [0.002, 1.0]", "solref = [0.0002, 1.0]"));
    assert!(
        e.contains("plant.contact")
            && e.contains("solref[0]")
            && e.contains("twice the integration step"),
        "{e}"
    );
    let e = err(&BASE.replace("foot_radius = 0.005", "foot_radus = 0.005"));
    assert!(e.contains("foot_radus"), "{e}");
    let e = err(&BASE.replace("law = \"mujoco\"", "law = \"rubber\""));
    assert!(e.contains("rubber"), "{e}");
    let e = err(&BASE.replace("dt = 0.0005", "dt = 0.05"));
    assert!(e.contains("plant.dt") && e.contains("(0, 0.01]"), "{e}");
    let e = err(&BASE.replace("kind = \"floating\"", "kind = \"pinned\""));
    assert!(
        e.contains("plant.") && e.contains("setting of the floating plant"),
        "{e}"
    );
    let e = err(&format!("{BASE}\n[noise]\nq_std = 0.001\nseed = 1\n"));
    assert!(
        e.contains("noise") && e.contains("not supported on the floating plant"),
        "{e}"
    );
    let e = err(&format!("{BASE}\n[integrator]\nrtol = 1e-6\n"));
    assert!(e.contains("integrator") && e.contains("plant.dt"), "{e}");
    let generalised = BASE.replace(
        "kind = \"force\"\nframe = \"hip\"\ndirection = [1.0, 0.0]",
        "kind = \"generalised\"\nvector = [1.0, 0.0, 0.0, 0.0, 0.0]",
    );
    let e = err(&generalised);
    assert!(
        e.contains("disturbance[0]") && e.contains("generalised"),
        "{e}"
    );
    let e = err(&BASE.replace("kind = \"hybrid\"", "kind = \"hybrid\"\nepss = 0.1"));
    assert!(e.contains("epss"), "{e}");
    let e = err(&BASE.replace(
        "profile = {",
        "onset = { step = 2, phase = 0.5 }\nprofile = {",
    ));
    assert!(e.contains("disturbance[0]") && e.contains("onset"), "{e}");
}

/// The scenario runs what the plant's API runs with the same ground, controller and push: the
/// same steps and distance to the bit; its statistics are the run's.
#[test]
fn a_floating_scenario_runs_the_plant_the_api_runs() {
    use hzd_ndob::plant::{walk, Experiment, Ground, GroundContact, Method, SoftContact};
    use hzd_ndob::runtime::ControllerOptions;
    let m = rabbit();
    let text = BASE.replace("duration = 15.0", "duration = 8.0");
    let sc = Scenario::parse(&text, "s.toml").unwrap();
    assert!(sc.is_floating());
    let r = sc.run_floating(&m).unwrap();
    let g = shipped_gait(&m);
    let zd = hzd_ndob::gait::analyze(&m, &g, 0.0).unwrap();
    let (q0, qd0) = zd.orbit_start();
    let opts = ControllerOptions::parse(
        "eps_c = 0.1\nsaturate = true\nobserver = \"hybrid\"\neps = 0.1\nimpact = \"hold\"",
    )
    .unwrap();
    let mut c = opts.build(&m, &g).unwrap();
    let mut soft = SoftContact::mujoco_default(m.mu);
    soft.timeconst = 0.002;
    let ground = Ground {
        contact: GroundContact::Soft(soft),
        dt: 5e-4,
        control_period: 5e-4,
        method: Method::SemiImplicitEuler,
    };
    let push = [paper_push(&m, -10.0)];
    let e = Experiment {
        step_time: zd.step_time,
        duration: 8.0,
        disturbances: &push,
        output_rate: 0.0,
    };
    let direct = walk(&m, &mut c, &q0, &qd0, &ground, &e).unwrap();
    assert_eq!(r.ground, ground);
    assert_eq!(
        (r.run.steps, r.run.distance, r.run.fell),
        (direct.steps, direct.distance, direct.fell)
    );
    assert!(!r.run.fell && r.run.steps > 10, "{:?}", r.stats);
    assert_eq!(r.stats.run.steps, r.run.steps);
    assert_eq!(r.stats.rms_ed_during_push, r.run.rms_ed_during_push);
    assert_eq!(r.run.samples.len(), 1600);
    // The nominal controller on the same ground stops walking under the push.
    let nominal = text.replace("kind = \"hybrid\"\neps = 0.1", "kind = \"none\"");
    let n = Scenario::parse(&nominal, "s.toml")
        .unwrap()
        .run_stats(&m)
        .unwrap();
    assert!(n.run.fell && n.run.fall_time.unwrap() > 3.0, "{n:?}");
}

#[test]
fn run_writes_a_floating_runs_files_and_a_sweep_varies_the_ground() {
    let root = std::env::temp_dir().join(format!("hzd-ndob-floating-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(&root).unwrap();
    let dir = &root;
    let sc = dir.join("f.toml");
    std::fs::write(&sc, BASE.replace("duration = 15.0", "duration = 3.0")).unwrap();
    let out = dir.join("out");
    let o = run(&["run", sc.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let ts = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let head = ts.lines().next().unwrap();
    assert!(head.starts_with("t,step,stance,base_x,base_z,q_"), "{head}");
    assert_eq!(ts.lines().count(), 1 + 600);
    let units: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("timeseries.units.json")).unwrap())
            .unwrap();
    assert_eq!(units["base_z"], "m");
    assert_eq!(units["grf_second_n"], "N");
    let im = std::fs::read_to_string(out.join("impacts.csv")).unwrap();
    assert!(
        im.starts_with("step,t,step_time,step_length,stance\n1,"),
        "{im}"
    );
    for fig in [
        "joint_angles",
        "torques",
        "outputs",
        "disturbance",
        "ground_reaction",
        "hip",
    ] {
        let png = std::fs::read(out.join(format!("{fig}.png"))).unwrap();
        assert!(png.starts_with(b"\x89PNG") && png.len() > 5000, "{fig}.png");
        let svg = std::fs::read_to_string(out.join(format!("{fig}.svg"))).unwrap();
        assert!(svg.contains("<svg") && svg.contains("t (s)"), "{fig}.svg");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["plant"], "floating");
    assert_eq!(summary["run"]["fell"], false);
    assert_eq!(summary["settings"]["plant"]["contact"]["solref"][0], 0.002);
    // A sweep over the contact's time constant and the observer.
    let sweep = dir.join("s.toml");
    std::fs::write(
        &sweep,
        "name = \"g\"\nscenario = \"f.toml\"\n[[axis]]\nkey = \"plant.contact.solref[0]\"\nvalues = [0.002, 0.02]\n[[axis]]\nkey = \"observer.kind\"\nvalues = [\"none\", \"hybrid\"]\n",
    )
    .unwrap();
    let sout = dir.join("sweep");
    let o = run(&[
        "sweep",
        sweep.to_str().unwrap(),
        "--out",
        sout.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = std::fs::read_to_string(sout.join("runs.csv")).unwrap();
    assert_eq!(rows.lines().count(), 5, "{rows}");
    for line in rows.lines().skip(1) {
        assert!(line.ends_with(','), "a run failed: {line}");
    }
    std::fs::remove_dir_all(&root).unwrap();
}

/// `push-tolerance --scenario` bisects the first disturbance of any scenario, the floating
/// plant's too: on stiff soft contact the NDOB survives a stronger backward push than the
/// nominal controller; a scenario without a disturbance is refused in words.
#[test]
fn push_tolerance_runs_on_the_floating_plant() {
    let o = run(&[
        "push-tolerance",
        "--scenario",
        "examples/scenarios/floating-mujoco-push.toml",
        "--eps-c",
        "0.1",
        "--tol",
        "0.5",
        "--max",
        "20",
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let backward = |label: &str| -> f64 {
        let line = text
            .lines()
            .find(|l| l.contains(&format!(" {label} ")))
            .unwrap();
        let cols: Vec<&str> = line.split_whitespace().collect();
        cols[4].parse().unwrap()
    };
    let (nominal, ndob) = (backward("nominal"), backward("NDOB"));
    assert!(nominal > 3.0 && ndob > nominal + 1.5, "{text}");
    let root = std::env::temp_dir().join(format!("hzd-ndob-floating-tol-{}", std::process::id()));
    std::fs::create_dir_all(&root).unwrap();
    let quiet = root.join("quiet.toml");
    let text = std::fs::read_to_string("examples/scenarios/floating-mujoco-push.toml").unwrap();
    let cut = text.find("[[disturbance]]").unwrap();
    std::fs::write(&quiet, &text[..cut]).unwrap();
    let o = run(&["push-tolerance", "--scenario", quiet.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("no [[disturbance]]"), "{e}");
    std::fs::remove_dir_all(&root).unwrap();
}

/// Issue 33, item 1: `push-tolerance --ground` predicts each controller's margin on MuJoCo's
/// soft contact beside the rigid model's, with the gait's unpushed walk there (slower, longer
/// steps: the compliant impact loses energy); a ground that is not one is said in words
/// naming it, before any table.
#[test]
fn push_tolerance_predicts_the_margins_on_a_ground_beside_the_rigid_models() {
    let root = std::env::temp_dir().join(format!("hzd-ndob-ground-tol-{}", std::process::id()));
    std::fs::create_dir_all(&root).unwrap();
    let out = root.join("tol.json");
    let o = run(&[
        "push-tolerance",
        "--gaits",
        "rabbit",
        "--eps-c",
        "0.1",
        "--tol",
        "0.5",
        "--max",
        "20",
        "--ground",
        "mujoco-0.002",
        "--out",
        out.to_str().unwrap(),
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let grounds = v["tables"][0]["grounds"].as_array().unwrap();
    assert_eq!(grounds.len(), 2);
    assert_eq!(grounds[0]["ground"], "rigid");
    assert_eq!(grounds[1]["ground"], "mujoco-0.002");
    let back = |g: usize, obs: &str| {
        let rows = grounds[g]["rows"].as_array().unwrap();
        let r = rows.iter().find(|r| r["observer"] == obs).unwrap();
        r["backward"].as_f64().unwrap()
    };
    for g in 0..2 {
        // The paper's contrast: the NDOB's margin above 10 N, the nominal controller's below.
        assert!(back(g, "hybrid") > 10.0 && back(g, "none") < 10.0, "{text}");
    }
    // The rigid model's walk is the orbit's; on contact the steps are longer and slower.
    let walk = |g: usize, k: &str| grounds[g]["unpushed"][k].as_f64().unwrap();
    assert!((walk(0, "speed") - 0.7485).abs() < 1e-3, "{text}");
    assert!(walk(1, "speed") < walk(0, "speed") && walk(1, "step_time") > walk(0, "step_time"));
    assert!(
        text.contains(
            "rabbit on mujoco-0.002 (floating plant on MuJoCo's soft contact, solref [0.002, 1]"
        ),
        "{text}"
    );
    assert_eq!(v["tables"][0]["rows"], grounds[0]["rows"]);

    let bad = root.join("ground.toml");
    std::fs::write(&bad, "[plant]\nkind = \"floating\"\ndt = 0.5\n").unwrap();
    for (ground, says) in [
        (
            "mujuco",
            "ground 'mujuco': not a built-in ground".to_string(),
        ),
        (
            "mujoco-0.0001",
            "must be a number of seconds in [0.001, 1]".to_string(),
        ),
        (
            bad.to_str().unwrap(),
            format!("ground file {}: plant.dt", bad.display()),
        ),
    ] {
        let o = run(&[
            "push-tolerance",
            "--gaits",
            "rabbit",
            "--eps-c",
            "0.1",
            "--ground",
            ground,
        ]);
        assert_eq!(o.status.code(), Some(2), "{ground}");
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains(&says) && o.stdout.is_empty(), "{ground}: {e}");
    }
    std::fs::remove_dir_all(&root).unwrap();
}

/// `push-tolerance --grid`: every push of a grid run, each way. Where survival is monotone in
/// the push (the default gait on the rigid model) the grid's first fall is one step above its
/// last walk and the bisection's edge lies between; on MuJoCo's default contact the nominal
/// controller of `rabbit-mujoco` walks pushes above its first fall (8.2–8.4 N), which the
/// bisection's one edge cannot show. Bad spacings are refused naming the flag.
#[test]
fn a_grid_check_shows_the_windows_a_bisection_cannot_see() {
    use hzd_ndob::analysis::ground::GroundChoice;
    use hzd_ndob::analysis::tolerance::{grid_check, push_limit, survives, tolerance_scenario};
    let models = hzd_ndob::scenario::ModelCache::default();
    let base = tolerance_scenario("rabbit", "rabbit-mujoco", &models).unwrap();
    let ground = &GroundChoice::parse_list("mujoco").unwrap()[0];
    let soft = ground.apply(&base, &models).unwrap();
    let g = grid_check(&soft, &models, 0.1, "none", -1.0, 0.1, 10.0).unwrap();
    let (first, last) = (g.first_fall.unwrap(), g.last_walk.unwrap());
    assert!(g.walks_above_first_fall >= 1 && last > first, "{g:?}");
    assert!(first <= 8.0 + 1e-9 && last >= 8.3 - 1e-9, "{g:?}");
    assert_eq!(g.runs, 100);
    // The verdicts are the runs' own (deterministic): the last walk walks, the first fall falls.
    assert!(survives(&soft, &models, 0.1, "none", -last).unwrap());
    assert!(!survives(&soft, &models, 0.1, "none", -first).unwrap());
    let edge = push_limit(&soft, &models, 0.1, "none", -1.0, 0.1, 10.0)
        .unwrap()
        .limit;
    assert!(
        edge >= first - 0.1 - 1e-9 && edge <= last + 0.1,
        "{edge} vs {g:?}"
    );

    let rigid = tolerance_scenario("rabbit", "rabbit", &models).unwrap();
    let g = grid_check(&rigid, &models, 0.1, "none", -1.0, 0.5, 12.0).unwrap();
    let (first, last) = (g.first_fall.unwrap(), g.last_walk.unwrap());
    assert_eq!((g.walks_above_first_fall, first - last), (0, 0.5), "{g:?}");
    let edge = push_limit(&rigid, &models, 0.1, "none", -1.0, 0.1, 12.0)
        .unwrap()
        .limit;
    assert!(edge >= last && edge < first, "{edge} vs {g:?}");

    let root = std::env::temp_dir().join(format!("hzd-ndob-grid-tol-{}", std::process::id()));
    std::fs::create_dir_all(&root).unwrap();
    let out = root.join("tol.json");
    let args = [
        "push-tolerance",
        "--gaits",
        "rabbit",
        "--eps-c",
        "0.1",
        "--max",
        "12",
    ];
    let o = run(&[
        &args[..],
        &["--grid", "0.5", "--out", out.to_str().unwrap()],
    ]
    .concat());
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{text}");
    assert!(
        text.contains(&format!(
            "backward, every 0.5 N: first fall {first} N, last walk {last} N (every push of the grid above it falls)"
        )),
        "{text}"
    );
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let row = &v["tables"][0]["rows"][0];
    assert_eq!(row["observer"], "none");
    assert_eq!(row["backward_grid"]["first_fall"].as_f64(), Some(first));
    assert_eq!(row["backward_grid"]["runs"], 24);
    for (grid, says) in [
        (
            "0",
            "--grid must be positive and at most --max (12 N): it is 0",
        ),
        (
            "0.001",
            "--grid 0.001 N up to --max 12 N is 12000 pushes a direction",
        ),
    ] {
        let o = run(&[&args[..], &["--grid", grid]].concat());
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(
            o.status.code() == Some(2) && e.contains(says),
            "{grid}: {e}"
        );
    }
    std::fs::remove_dir_all(&root).unwrap();
}

/// Issue 33, items 3 and 5, strictly: `rabbit-mujoco-strict` (designed at ε_c = 0.12 with its
/// contrast checked every 0.05 N) on MuJoCo's default contact, and `rabbit-mujoco-stiff` (ε_c
/// = 0.16) on stiff contact (solref 0.005 s), keep the contrast on every push of a 0.1 N grid
/// with 1 N to spare: the nominal controller walks unpushed and falls under every push from
/// 7 N up (the 2 N margin asks from 8 N), the NDOB walks every push to 13 N (it asks to 12 N).
#[test]
fn the_strict_gaits_keep_their_contrast_on_every_push_of_a_grid() {
    use hzd_ndob::analysis::ground::GroundChoice;
    use hzd_ndob::analysis::tolerance::{grid_check, survives, tolerance_scenario};
    let models = hzd_ndob::scenario::ModelCache::default();
    for (gait, ground, eps_c) in [
        ("rabbit-mujoco-strict", "mujoco", 0.12),
        ("rabbit-mujoco-stiff", "mujoco-0.005", 0.16),
    ] {
        let base = tolerance_scenario("rabbit", gait, &models).unwrap();
        let soft = GroundChoice::parse_list(ground).unwrap()[0]
            .apply(&base, &models)
            .unwrap();
        assert!(
            survives(&soft, &models, eps_c, "none", 0.0).unwrap(),
            "{gait}"
        );
        let nominal = grid_check(&soft, &models, eps_c, "none", -1.0, 0.1, 10.0).unwrap();
        assert!(
            nominal.last_walk.is_some_and(|w| w < 7.0),
            "{gait}: {nominal:?}"
        );
        let ndob = grid_check(&soft, &models, eps_c, "hybrid", -1.0, 0.1, 13.0).unwrap();
        assert_eq!(ndob.first_fall, None, "{gait}: {ndob:?}");
    }
}

/// `law = "rigid"` in a scenario runs the rigid plant the API runs (1 ms step, the 1 kHz
/// clock); RK4 is its only method, and its μ is checked with the key named.
#[test]
fn a_rigid_ground_scenario_runs_the_plant_the_api_runs() {
    use hzd_ndob::plant::{walk, Experiment, Ground, GroundContact, Method, RigidContact};
    use hzd_ndob::runtime::ControllerOptions;
    let m = rabbit();
    let base = include_str!("../examples/scenarios/floating-rigid-slippery.toml");
    let text = base.replace("duration = 15.0", "duration = 6.0");
    let sc = Scenario::parse(&text, "s.toml").unwrap();
    let r = sc.run_floating(&m).unwrap();
    let ground = Ground {
        contact: GroundContact::Rigid(RigidContact { mu: 0.3 }),
        dt: 1e-3,
        control_period: 1e-3,
        method: Method::Rk4,
    };
    assert_eq!(r.ground, ground);
    let g = shipped_gait(&m);
    let zd = hzd_ndob::gait::analyze(&m, &g, 0.0).unwrap();
    let (q0, qd0) = zd.orbit_start();
    let opts = ControllerOptions::parse(
        "eps_c = 0.1\nobserver = \"hybrid\"\neps = 0.1\nimpact = \"jump\"",
    )
    .unwrap();
    let mut c = opts.build(&m, &g).unwrap();
    let push = [paper_push(&m, -10.0)];
    let e = Experiment {
        step_time: zd.step_time,
        duration: 6.0,
        disturbances: &push,
        output_rate: 0.0,
    };
    let direct = walk(&m, &mut c, &q0, &qd0, &ground, &e).unwrap();
    assert_eq!(
        (r.run.steps, r.run.distance, r.run.slip_time),
        (direct.steps, direct.distance, direct.slip_time)
    );
    assert!(!r.run.fell && r.run.slip_time > 0.1, "{:?}", r.run.why);
    let e = err(&text.replace(
        "impact = \"jump\"",
        "impact = \"jump\"\nmethod = \"semi_implicit_euler\"",
    ));
    assert!(e.contains("plant.method") && e.contains("RK4"), "{e}");
    let e = err(&text.replace("mu = 0.3", "mu = -0.3"));
    assert!(e.contains("plant.contact") && e.contains("mu"), "{e}");
    let e = err(&text.replace("mu = 0.3", "mu = 0.3\nsolref = [0.02, 1.0]"));
    assert!(e.contains("solref"), "{e}");
}

/// The rigid-ground study of docs/runtime.md (`examples/sweeps/rigid-friction.toml`, all 84
/// runs): under the paper's −10 N the nominal controller falls at every μ and the NDOB and the
/// ideal compensation walk from μ = 0.3 up (their feet slipping at 0.3 and 0.35); for every
/// controller and push, more friction never turns a walk into a fall.
#[test]
fn the_rigid_friction_study_keeps_the_contrast_down_to_mu_0_3() {
    let root = std::env::temp_dir().join(format!("hzd-ndob-rigid-sweep-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let o = run(&[
        "sweep",
        "examples/sweeps/rigid-friction.toml",
        "--out",
        root.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = std::fs::read_to_string(root.join("runs.csv")).unwrap();
    let mut runs = Vec::new();
    for line in rows.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let (observer, mu, push) = (
            f[1],
            f[2].parse::<f64>().unwrap(),
            f[3].parse::<f64>().unwrap(),
        );
        let walks = f[4] == "false";
        if push == -10.0 {
            assert_eq!(walks, observer != "none" && mu >= 0.3, "{line}");
        }
        runs.push((observer.to_string(), push, mu, walks));
    }
    assert_eq!(runs.len(), 84);
    for a in &runs {
        for b in &runs {
            if a.0 == b.0 && a.1 == b.1 && b.2 > a.2 && a.3 {
                assert!(b.3, "walks at μ {} but not at {}: {a:?}", a.2, b.2);
            }
        }
    }
    std::fs::remove_dir_all(&root).unwrap();
}
