//! Bringing your own robot: a published-style URDF (rooted at the torso, two leg chains, no foot
//! links, rotor inertia in `<transmission>` tags) is the same robot as the built-in one it
//! describes, and a robot that is not RABBIT goes from its URDF to a push-tolerance table with
//! commands only.

mod common;
use common::run;
use hzd_ndob::gait::design::{design, DesignSettings};
use hzd_ndob::gait::start::first_gait;
use hzd_ndob::model::*;
use nalgebra::{SMatrix, SVector};
use std::path::{Path, PathBuf};

/// A planar five-link walker as such URDFs are published: a floating base above the torso, the
/// hips `lateral` m to either side, thigh and shin frames at their upper joints.
struct Walker {
    torso: (f64, f64, f64, f64), // mass, length, CoM above the hip, inertia about the CoM
    femur: (f64, f64, f64, f64), // mass, length, CoM below the hip, inertia
    tibia: (f64, f64, f64, f64), // mass, length, CoM below the knee, inertia
    lateral: f64,
    /// `(motorInertia, mechanicalReduction)` for every actuated joint, if any.
    transmission: Option<(f64, f64)>,
}

const RABBIT: Walker = Walker {
    torso: (12.0, 0.625, 0.24, 1.33),
    femur: (6.8, 0.4, 0.11, 0.47),
    tibia: (3.2, 0.4, 0.24, 0.2),
    lateral: 0.1,
    transmission: None,
};

impl Walker {
    fn urdf(&self) -> String {
        let inertial = |m: f64, z: f64, i: f64, pitch: f64| {
            format!(
                "<inertial><origin xyz=\"0 0 {z}\" rpy=\"0 {pitch} 0\"/><mass value=\"{m}\"/><inertia ixx=\"{i}\" ixy=\"0\" ixz=\"0\" iyy=\"{i}\" iyz=\"0\" izz=\"0.01\"/></inertial>"
            )
        };
        let (tm, _, tc, ti) = self.torso;
        let (fm, fl, fc, fi) = self.femur;
        let (sm, _, sc, si) = self.tibia;
        let mut s = format!(
            "<?xml version=\"1.0\"?>\n<robot name=\"walker\">\n  <link name=\"base\"/>\n  <joint name=\"floating_base\" type=\"floating\"><parent link=\"base\"/><child link=\"torso\"/></joint>\n  <link name=\"torso\">{}</link>\n",
            inertial(tm, tc, ti, 0.0)
        );
        for (side, y) in [("l", self.lateral), ("r", -self.lateral)] {
            s += &format!(
                "  <joint name=\"{side}_hip\" type=\"revolute\"><parent link=\"torso\"/><child link=\"{side}_thigh\"/><origin xyz=\"0 {y} 0\" rpy=\"0 0 0\"/><axis xyz=\"0 1 0\"/><limit lower=\"-3\" upper=\"3\" effort=\"150\" velocity=\"20\"/></joint>\n  <link name=\"{side}_thigh\">{}</link>\n  <joint name=\"{side}_knee\" type=\"revolute\"><parent link=\"{side}_thigh\"/><child link=\"{side}_shin\"/><origin xyz=\"0 0 {}\" rpy=\"0 0 0\"/><axis xyz=\"0 1 0\"/><limit lower=\"-3\" upper=\"3\" effort=\"150\" velocity=\"20\"/></joint>\n  <link name=\"{side}_shin\">{}</link>\n",
                // The thigh's inertial is given rotated about y: the same body.
                inertial(fm, -fc, fi, 0.3),
                -fl,
                inertial(sm, -sc, si, 0.0),
            );
            if let Some((mi, red)) = self.transmission {
                for j in ["hip", "knee"] {
                    s += &format!(
                        "  <transmission name=\"{side}_{j}_tr\"><type>transmission_interface/SimpleTransmission</type><joint name=\"{side}_{j}\"><hardwareInterface>EffortJointInterface</hardwareInterface></joint><actuator name=\"{side}_{j}_motor\"><mechanicalReduction>{red}</mechanicalReduction><motorInertia>{mi}</motorInertia></actuator></transmission>\n"
                    );
                }
            }
        }
        s + "</robot>\n"
    }

    fn description(&self, name: &str) -> String {
        let foot = -self.tibia.1;
        format!(
            "name = \"{name}\"\nurdf = \"{name}.urdf\"\nstance_foot = {{ link = \"l_shin\", point = [0.0, 0.0, {foot}] }}\nswing_foot = {{ link = \"r_shin\", point = [0.0, 0.0, {foot}] }}\nhip = {{ link = \"torso\", point = [0.0, 0.0, 0.0] }}\ntorso = \"torso\"\npoints = {{ torso_top = {{ link = \"torso\", point = [0.0, 0.0, {}] }} }}\n",
            self.torso.1
        )
    }

    /// Write `dir/name.urdf` and `dir/name.toml`; the description's path.
    fn write(&self, dir: &Path, name: &str) -> PathBuf {
        std::fs::create_dir_all(dir).unwrap();
        std::fs::write(dir.join(format!("{name}.urdf")), self.urdf()).unwrap();
        let p = dir.join(format!("{name}.toml"));
        std::fs::write(&p, self.description(name)).unwrap();
        p
    }
}

fn tmp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hzd-ndob-own-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn five(path: &Path) -> Model<5> {
    match AnyModel::load(path.to_str().unwrap()).unwrap() {
        AnyModel::N5(m) => m,
        _ => panic!("not five joints"),
    }
}

/// The physical points both descriptions name: stance foot, stance knee, hip, swing knee, swing
/// foot, torso top.
fn points<const N: usize>(
    m: &Model<N>,
    names: [&str; 6],
    q: &VecN<N>,
) -> (SVector<f64, 12>, SMatrix<f64, 12, N>) {
    let mut d = Data::new(m);
    forward_kinematics(m, &mut d, q);
    let mut p = SVector::<f64, 12>::zeros();
    let mut j = SMatrix::<f64, 12, N>::zeros();
    for (k, n) in names.iter().enumerate() {
        let f = m
            .frame_id(n)
            .unwrap_or_else(|| panic!("no frame {n}: {}", m.frame_list()));
        let x = frame_position(m, &d, f);
        let jf = frame_jacobian(m, &d, f);
        p[2 * k] = x[0];
        p[2 * k + 1] = x[1];
        for c in 0..N {
            j[(2 * k, c)] = jf[(0, c)];
            j[(2 * k + 1, c)] = jf[(1, c)];
        }
    }
    (p, j)
}

const BUILT_IN: [&str; 6] = [
    "stance_tibia",
    "stance_femur",
    "hip",
    "swing_tibia",
    "swing_foot",
    "torso_top",
];
const WALKER: [&str; 6] = [
    "stance_foot",
    "l_shin",
    "hip",
    "r_shin",
    "swing_foot",
    "torso_top",
];

/// The walker's coordinates and velocities for the built-in model's physical state: matched by
/// the positions and velocities of the six points (Gauss–Newton, then least squares).
fn same_state(b: &Model<5>, w: &Model<5>, qb: &VecN<5>, qdb: &VecN<5>) -> (VecN<5>, VecN<5>) {
    let (target, jb) = points(b, BUILT_IN, qb);
    let mut q = VecN::<5>::zeros();
    for _ in 0..100 {
        let (p, j) = points(w, WALKER, &q);
        let r = p - target;
        if r.norm() < 1e-14 {
            break;
        }
        let step = (j.transpose() * j).try_inverse().unwrap() * j.transpose() * r;
        q -= step;
    }
    let (p, jw) = points(w, WALKER, &q);
    assert!(
        (p - target).norm() < 1e-12,
        "posture not matched: {:e}",
        (p - target).norm()
    );
    let v = jb * qdb;
    let qd = (jw.transpose() * jw).try_inverse().unwrap() * jw.transpose() * v;
    assert!((jw * qd - v).norm() < 1e-12);
    (q, qd)
}

#[test]
fn a_torso_rooted_urdf_of_rabbit_is_the_built_in_rabbit() {
    let dir = tmp("rabbit");
    let w = five(&RABBIT.write(&dir, "walker"));
    let b = common::rabbit();
    assert_eq!(
        w.joint_names,
        ["stance_pivot", "l_knee", "l_hip", "r_hip", "r_knee"]
    );
    assert!((w.total_mass - b.total_mass).abs() < 1e-12);
    // Every URDF link's origin is a frame: the shin's at the knee, 0.4 m above the foot.
    let mut d = Data::new(&w);
    forward_kinematics(&w, &mut d, &VecN::<5>::zeros());
    let knee = frame_position(&w, &d, w.frame_id("l_shin").unwrap());
    assert!(
        (knee - nalgebra::Vector2::new(0.0, 0.4)).norm() < 1e-15,
        "{knee}"
    );
    let mut rng = common::rng(7);
    let base = VecN::<5>::from_column_slice(&[0.25, -0.15, 0.0, -0.3, 0.15]);
    let (mut db, mut dw) = (Data::new(&b), Data::new(&w));
    for _ in 0..20 {
        let qb = base + common::random_vec::<5>(&mut rng, 0.2);
        let qdb = common::random_vec::<5>(&mut rng, 1.5);
        let (qw, qdw) = same_state(&b, &w, &qb, &qdb);
        let pe = (
            potential_energy(&b, &mut db, &qb),
            potential_energy(&w, &mut dw, &qw),
        );
        assert!((pe.0 - pe.1).abs() < 1e-10 * pe.0.abs().max(1.0), "{pe:?}");
        forward_kinematics(&b, &mut db, &qb);
        forward_kinematics(&w, &mut dw, &qw);
        let com = (center_of_mass(&b, &db), center_of_mass(&w, &dw));
        assert!((com.0 - com.1).norm() < 1e-12, "{com:?}");
        let ke = (
            kinetic_energy(&b, &mut db, &qb, &qdb),
            kinetic_energy(&w, &mut dw, &qw, &qdw),
        );
        assert!((ke.0 - ke.1).abs() < 1e-10 * ke.0.max(1.0), "{ke:?}");
        // The impact map: the same impulse and the same velocities of the points after it.
        let ib = impact_map(&b, &mut db, &qb, &qdb).unwrap();
        let iw = impact_map(&w, &mut dw, &qw, &qdw).unwrap();
        assert!((ib.impulse - iw.impulse).norm() < 1e-9 * (1.0 + ib.impulse.norm()));
        let vb = points(&b, BUILT_IN, &qb).1 * ib.qd_post;
        let vw = points(&w, WALKER, &qw).1 * iw.qd_post;
        assert!((vb - vw).norm() < 1e-10 * (1.0 + vb.norm()), "{vb} vs {vw}");
        // After the leg swap both stand on the other foot in the same posture.
        let (pb, _) = points(&b, BUILT_IN, &ib.q_plus);
        let (pw, _) = points(&w, WALKER, &iw.q_plus);
        assert!((pb - pw).norm() < 1e-12);
    }
    // The energy-optimal design from the first gait reaches the same optimum.
    let s = DesignSettings::default();
    let rb = design(&b, &first_gait(&b, 5).unwrap(), &s).unwrap();
    let rw = design(&w, &first_gait(&w, 5).unwrap(), &s).unwrap();
    assert!(rb.violations.is_empty() && rw.violations.is_empty());
    let rel = (rb.metrics.cost - rw.metrics.cost).abs() / rb.metrics.cost;
    eprintln!(
        "design cost: built-in {}, torso-rooted {}",
        rb.metrics.cost, rw.metrics.cost
    );
    assert!(
        rel < 1e-3,
        "cost {} vs {}",
        rb.metrics.cost,
        rw.metrics.cost
    );
    let _ = std::fs::remove_dir_all(dir);
}

/// `<transmission>`s give the reflected inertia `motorInertia × reduction²`, as the
/// description's `rotor_inertia` does; the description's value wins when both are given.
#[test]
fn transmissions_give_the_reflected_rotor_inertia() {
    let dir = tmp("tr");
    let geared = Walker {
        transmission: Some((0.83 / 2500.0, 50.0)),
        ..RABBIT
    };
    let w = five(&geared.write(&dir, "walker"));
    assert_eq!(w.rotor_inertia_source, RotorInertiaSource::Transmission);
    for r in &w.rotor_inertia[1..] {
        assert!((r - 0.83).abs() < 1e-12, "{:?}", w.rotor_inertia);
    }
    let o = run(&[
        "model",
        "info",
        "--model",
        dir.join("walker.toml").to_str().unwrap(),
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("<transmission>"), "{text}");
    assert!(text.contains("q1 = pitch of link 'l_shin'"), "{text}");
    let p = dir.join("walker.toml");
    let desc = std::fs::read_to_string(&p).unwrap() + "rotor_inertia = 0.5\n";
    std::fs::write(&p, desc).unwrap();
    let w = five(&p);
    assert_eq!(w.rotor_inertia_source, RotorInertiaSource::Description);
    assert_eq!(w.rotor_inertia[1..], [0.5; 4]);
    let _ = std::fs::remove_dir_all(dir);
}

/// Bad published URDFs: one line naming the link, joint or key, exit code 2, nothing written.
#[test]
fn bad_torso_rooted_descriptions_are_named() {
    let dir = tmp("bad");
    let p = RABBIT.write(&dir, "walker");
    let desc = std::fs::read_to_string(&p).unwrap();
    let urdf = std::fs::read_to_string(dir.join("walker.urdf")).unwrap();
    let cases: Vec<(String, String, &str)> = vec![
        (desc.replace("link = \"l_shin\"", "link = \"l_foot\""), urdf.clone(), "stance_foot.link: 'l_foot' is not a link"),
        (desc.replace("{ link = \"r_shin\"", "{ link = \"r_ankle\""), urdf.clone(), "swing_foot.link: 'r_ankle' is not a link"),
        (desc.clone(), urdf.replace("<mass value=\"3.2\"/>", "<mass value=\"3.3\"/>").replacen("<mass value=\"3.3\"/>", "<mass value=\"3.2\"/>", 1), "not mirror images"),
        (desc.clone(), urdf.replace("</robot>", "<transmission name=\"t\"><joint name=\"l_ankle\"/><actuator name=\"m\"><mechanicalReduction>10</mechanicalReduction></actuator></transmission></robot>"), "transmission 't' names joint 'l_ankle'"),
        (desc.clone(), urdf.replacen("effort=\"150\"", "effort=\"nan\"", 1), "<limit effort"),
        (desc.clone(), urdf.replacen("effort=\"150\"", "effort=\"-5\"", 1), "joint 'l_hip'"),
        // No stance_foot for a torso-rooted URDF: say to add one, and where the legs end.
        (desc.lines().filter(|l| !l.starts_with("stance_foot")).collect::<Vec<_>>().join("\n"), urdf.clone(), "no stance_foot: add `stance_foot = { link = \"…\", point = [x, y, z] }` to the description, the standing leg's contact point in that link's frame (the legs end at: l_shin, r_shin)"),
        (desc.lines().filter(|l| !l.starts_with("stance_foot")).collect::<Vec<_>>().join("\n"), urdf.replace("<link name=\"base\"/>\n", "").replace("<joint name=\"floating_base\" type=\"floating\"><parent link=\"base\"/><child link=\"torso\"/></joint>\n", ""), "its root link 'torso' has mass 12 kg) and the description has no stance_foot"),
        // The swing foot on the stance leg is refused at load, naming the leg.
        (desc.replace("swing_foot = { link = \"r_shin\"", "swing_foot = { link = \"l_shin\""), urdf.clone(), "swing_foot is on link 'l_shin', which is on the stance leg (the links from the stance contact to the hip frame: l_shin → l_thigh)"),
        // A contact point with the wrong sign: the legs are not mirror images through their feet.
        (desc.replace("swing_foot = { link = \"r_shin\", point = [0.0, 0.0, -0.4]", "swing_foot = { link = \"r_shin\", point = [0.0, 0.0, 0.4]"), urdf.clone(), "check that swing_foot's point is the mirror of the stance contact"),
        // Description values of the wrong type are named in TOML's words, not Rust's.
        (desc.replace("hip = { link = \"torso\", point = [0.0, 0.0, 0.0] }", "hip = 5"), urdf.clone(), "expected a frame's name (\"torso\") or a point on a link"),
        (desc.replace("stance_foot = { link = \"l_shin\", point = [0.0, 0.0, -0.4] }", "stance_foot = 5"), urdf.clone(), "expected a point on a link: { link = \"…\", point = [x, y, z] }"),
        (format!("{desc}mu = \"high\"\n"), urdf.clone(), "expected a number"),
    ];
    for (d, u, want) in cases {
        std::fs::write(&p, &d).unwrap();
        std::fs::write(dir.join("walker.urdf"), &u).unwrap();
        let out = dir.join("out");
        let o = run(&[
            "gait",
            "design",
            "--model",
            p.to_str().unwrap(),
            "--out",
            out.join("g.toml").to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{want}: {err}");
        assert!(err.contains(want), "want '{want}' in: {err}");
        assert!(!err.contains("struct") && !err.contains("enum"), "{err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(!out.exists(), "{want}: something was written");
    }
    // A URDF alone: the hint lists what its description needs, stance_foot included.
    std::fs::write(dir.join("lone.urdf"), &urdf).unwrap();
    let o = run(&[
        "model",
        "info",
        "--model",
        dir.join("lone.urdf").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("with swing_foot and hip, and stance_foot for a URDF rooted at the torso"),
        "{err}"
    );
    // Nesting deep enough to exhaust a recursive parser is refused by depth.
    let deep = format!("{}{}", "<a>".repeat(30_000), "</a>".repeat(30_000));
    std::fs::write(dir.join("walker.urdf"), deep).unwrap();
    std::fs::write(&p, &desc).unwrap();
    let o = run(&["model", "info", "--model", p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("nested"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let _ = std::fs::remove_dir_all(dir);
}

/// The README's "Bringing your own robot" commands, run as written (in a scratch directory) on
/// a robot generated here — the issue's "tallbot": torso 8 kg / 0.5 m, femur 4 kg / 0.45 m,
/// tibia 2 kg / 0.45 m, rooted at the torso — with the shipped push scenario.
#[test]
fn the_readme_walks_a_new_robot_from_urdf_to_push_tolerance() {
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    let start = readme
        .find("<!-- own-robot")
        .expect("the README's own-robot block");
    let end = readme.find("<!-- /own-robot -->").unwrap();
    let commands: Vec<Vec<String>> = readme[start..end]
        .lines()
        .filter(|l| l.starts_with("hzd-ndob "))
        .map(|l| {
            let l = l.split(" #").next().unwrap();
            l.split_whitespace().skip(1).map(String::from).collect()
        })
        .collect();
    assert_eq!(commands.len(), 6, "{commands:?}");
    let dir = tmp("readme");
    let tallbot = Walker {
        torso: (8.0, 0.5, 0.18, 0.5),
        femur: (4.0, 0.45, 0.16, 0.08),
        tibia: (2.0, 0.45, 0.18, 0.04),
        lateral: 0.12,
        transmission: Some((5e-5, 40.0)),
    };
    tallbot.write(&dir.join("examples/own-robot"), "walker");
    std::fs::copy(
        concat!(env!("CARGO_MANIFEST_DIR"), "/examples/own-robot/push.toml"),
        dir.join("examples/own-robot/push.toml"),
    )
    .unwrap();
    let mut outputs = Vec::new();
    for args in &commands {
        let o = common::bin().args(args).current_dir(&dir).output().unwrap();
        assert!(
            o.status.success(),
            "hzd-ndob {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&o.stderr)
        );
        outputs.push(String::from_utf8_lossy(&o.stdout).into_owned());
    }
    assert!(outputs[0].contains("total mass 20 kg"), "{}", outputs[0]);
    assert!(
        outputs[2].contains("for model walker") && outputs[2].contains("all constraints hold"),
        "{}",
        outputs[2]
    );
    assert!(outputs[3].contains("no fall"), "{}", outputs[3]);
    assert!(outputs[4].contains("walked to the end"), "{}", outputs[4]);
    let rows: Vec<&str> = outputs[5]
        .lines()
        .filter(|l| l.starts_with("out/walker/gait.toml"))
        .collect();
    assert_eq!(rows.len(), 3, "{}", outputs[5]);
    let gait = std::fs::read_to_string(dir.join("out/walker/gait.toml")).unwrap();
    assert!(
        gait.contains("model_file = \"../../examples/own-robot/walker.toml\""),
        "{gait}"
    );
    assert!(dir.join("out/walker/push/summary.json").exists());
    // Its legends name the relabelled coordinates by role, not by the URDF joint they start as.
    let torques = std::fs::read_to_string(dir.join("out/walker/push/torques.svg")).unwrap();
    for role in ["stance knee", "stance hip", "swing hip", "swing knee"] {
        assert!(torques.contains(role), "{role} not in the torques' legend");
    }
    assert!(
        !torques.contains("l_knee"),
        "a URDF joint name in the legend"
    );
    // The paper's experiment on this five-link robot names it, not RABBIT (issue 31).
    let o = common::bin()
        .args([
            "reproduce",
            "--gait",
            "out/walker/gait.toml",
            "--out",
            "out/rep",
        ])
        .current_dir(&dir)
        .output()
        .unwrap();
    let head = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        head.starts_with("walker, gait out/walker/gait.toml"),
        "{head}"
    );
    let _ = std::fs::remove_dir_all(dir);
}

/// The shipped example robot loads, as the README says.
#[test]
fn the_shipped_example_robot_loads() {
    let m = five(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/own-robot/walker.toml"
    )));
    assert!((m.total_mass - 20.0).abs() < 1e-12);
    assert_eq!(m.rotor_inertia_source, RotorInertiaSource::Transmission);
    assert!((m.rotor_inertia[1] - 0.1).abs() < 1e-12);
}

/// A compass biped (two joints: the stance pivot and a hip motor), as a stance-rooted URDF: two
/// legs of 10 kg and `length` m, each with its centre of mass 0.75 `length` from its foot (the
/// hip's mass split between them) and `inertia` kg·m² about it, 100 N·m at the hip.
fn compass(dir: &Path, inertia: f64, length: f64) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let leg = |z: f64| {
        format!("<inertial><origin xyz=\"0 0 {z}\" rpy=\"0 0 0\"/><mass value=\"10\"/><inertia ixx=\"0\" ixy=\"0\" ixz=\"0\" iyy=\"{inertia}\" iyz=\"0\" izz=\"0\"/></inertial>")
    };
    let urdf = format!(
        "<?xml version=\"1.0\"?>\n<robot name=\"compass\">\n<link name=\"world\"/>\n<joint name=\"stance_pivot\" type=\"revolute\"><parent link=\"world\"/><child link=\"stance_leg\"/><origin xyz=\"0 0 0\" rpy=\"0 0 0\"/><axis xyz=\"0 1 0\"/><limit lower=\"-3.14\" upper=\"3.14\" effort=\"0\" velocity=\"20\"/></joint>\n<link name=\"stance_leg\">{}</link>\n<joint name=\"hip\" type=\"revolute\"><parent link=\"stance_leg\"/><child link=\"swing_leg\"/><origin xyz=\"0 0 {length}\" rpy=\"0 0 0\"/><axis xyz=\"0 1 0\"/><limit lower=\"-3.14\" upper=\"3.14\" effort=\"100\" velocity=\"20\"/></joint>\n<link name=\"swing_leg\">{}</link>\n<joint name=\"foot\" type=\"fixed\"><parent link=\"swing_leg\"/><child link=\"swing_foot\"/><origin xyz=\"0 0 {}\" rpy=\"0 0 0\"/></joint>\n<link name=\"swing_foot\"/>\n</robot>\n",
        leg(0.75 * length),
        leg(-0.25 * length),
        -length
    );
    std::fs::write(dir.join("compass.urdf"), urdf).unwrap();
    let p = dir.join("compass.toml");
    std::fs::write(
        &p,
        "name = \"compass\"\nurdf = \"compass.urdf\"\nswing_foot = \"swing_foot\"\nhip = { link = \"swing_leg\", point = [0.0, 0.0, 0.0] }\nmirror = [[\"stance_leg\", \"swing_leg\"]]\ntouchdown = \"phase\"\n",
    )
    .unwrap();
    p
}

/// A seven-link walker as published URDFs give one: rooted at the torso (12 kg), three
/// segments a leg (thigh 6 kg / 0.4 m, shank 3 kg / (0.4 − l/2) m, a 1 kg lowest segment of
/// length `l`), the contact at the end of the lowest segment.
fn seven(dir: &Path, l: f64) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let inertial = |m: f64, z: f64, i: f64| {
        format!("<inertial><origin xyz=\"0 0 {z}\" rpy=\"0 0 0\"/><mass value=\"{m}\"/><inertia ixx=\"{i}\" ixy=\"0\" ixz=\"0\" iyy=\"{i}\" iyz=\"0\" izz=\"0.01\"/></inertial>")
    };
    let segments = [
        ("hip", "thigh", 6.0, 0.4, 0.15, 0.1),
        ("knee", "shank", 3.0, 0.4 - l / 2.0, 0.15, 0.05),
        ("ankle", "foot", 1.0, l, l / 2.0, 0.01),
    ];
    let mut s = format!(
        "<?xml version=\"1.0\"?>\n<robot name=\"seven\">\n<link name=\"base\"/>\n<joint name=\"floating_base\" type=\"floating\"><parent link=\"base\"/><child link=\"torso\"/></joint>\n<link name=\"torso\">{}</link>\n",
        inertial(12.0, 0.25, 1.0)
    );
    for (side, y) in [("l", 0.1), ("r", -0.1)] {
        let (mut parent, mut z, mut lateral) = ("torso".to_string(), 0.0, y);
        for (joint, link, m, length, com, i) in segments {
            s += &format!(
                "<joint name=\"{side}_{joint}\" type=\"revolute\"><parent link=\"{parent}\"/><child link=\"{side}_{link}\"/><origin xyz=\"0 {lateral} {z}\" rpy=\"0 0 0\"/><axis xyz=\"0 1 0\"/><limit lower=\"-3\" upper=\"3\" effort=\"150\" velocity=\"20\"/></joint>\n<link name=\"{side}_{link}\">{}</link>\n",
                inertial(m, -com, i)
            );
            parent = format!("{side}_{link}");
            z = -length;
            lateral = 0.0;
        }
    }
    s += "</robot>\n";
    std::fs::write(dir.join("seven.urdf"), s).unwrap();
    let p = dir.join("seven.toml");
    std::fs::write(
        &p,
        format!("name = \"seven\"\nurdf = \"seven.urdf\"\nstance_foot = {{ link = \"l_foot\", point = [0.0, 0.0, {}] }}\nswing_foot = {{ link = \"r_foot\", point = [0.0, 0.0, {}] }}\nhip = {{ link = \"torso\", point = [0.0, 0.0, 0.0] }}\ntorso = \"torso\"\n", -l, -l),
    )
    .unwrap();
    p
}

/// `gait design` then `simulate`, as a user runs them: the design meets every constraint and
/// the gait walks 10 s without a fall at the designed speed.
fn design_and_walk(dir: &Path, model: &Path, speed: &str, extra: &[&str]) {
    let gait = dir.join("gait.toml");
    let mut args = vec![
        "gait",
        "design",
        "--model",
        model.to_str().unwrap(),
        "--speed",
        speed,
        "--out",
        gait.to_str().unwrap(),
    ];
    args.extend(extra);
    let o = run(&args);
    let said =
        String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{}: {said}", model.display());
    let out = dir.join("walk");
    let o = run(&[
        "simulate",
        "--gait",
        gait.to_str().unwrap(),
        "--duration",
        "10",
        "--out",
        out.to_str().unwrap(),
    ]);
    let walked = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success() && walked.contains("no fall"),
        "{}: {walked} {}",
        model.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let v = summary["run"]["average_speed"].as_f64().unwrap();
    let target: f64 = speed.parse().unwrap();
    assert!(
        (v / target - 1.0).abs() < 0.01,
        "{}: {v} m/s",
        model.display()
    );
}

/// A first gait for any biped (issue 14): a compass biped, whose first gait (a posture) has no
/// orbit at all — it lacks 70 J at the potential barrier — designs through the feasibility
/// phase; seven-link walkers with lowest segments of 0.1, 0.2 and 0.3 m design and walk.
#[test]
fn a_compass_biped_and_seven_link_walkers_design_a_first_gait_and_walk() {
    let dir = tmp("first-gaits");
    let c = compass(&dir.join("compass"), 0.725, 1.0);
    let AnyModel::N2(m) = AnyModel::load(c.to_str().unwrap()).unwrap() else {
        panic!("two joints")
    };
    let start = first_gait(&m, 5).unwrap();
    let zd = hzd_ndob::gait::analyze(&m, &start, 0.0).unwrap();
    assert!(
        !zd.exists,
        "the compass's first gait has an orbit: the test would not test"
    );
    for speed in ["0.3", "0.5"] {
        design_and_walk(&dir.join("compass"), &c, speed, &["--no-clearance"]);
    }
    for (k, l) in [0.1, 0.2, 0.3].into_iter().enumerate() {
        let d = dir.join(format!("seven{k}"));
        let p = seven(&d, l);
        design_and_walk(&d, &p, "0.6", &[]);
    }
    let _ = std::fs::remove_dir_all(dir);
}

/// The compass biped with 0.675 kg·m² legs (issue 31), whose first design passed λ(θ) — the
/// stance-foot angular momentum per θ̇ — through zero and reported 1.6e10 N·m: it designs and
/// walks at 0.3 and 0.5 m/s. Around it (inertias 0.5–0.9 kg·m², legs 0.8–1.2 m, 0.3–0.6 m/s)
/// every design is feasible or fails with its motors at their limit, never with unbounded
/// torques, and its log ends with the verdict and the cost the check reports.
#[test]
fn compass_bipeds_around_the_first_design_design_or_say_why() {
    let dir = tmp("compass-sweep");
    let c = compass(&dir.join("c675"), 0.675, 1.0);
    for speed in ["0.3", "0.5"] {
        design_and_walk(&dir.join("c675"), &c, speed, &["--no-clearance"]);
    }
    let (mut feasible, mut bound) = (0, 0);
    for (k, length) in [0.8, 1.0, 1.2].into_iter().enumerate() {
        for (i, inertia) in [0.5, 0.65, 0.675, 0.7, 0.9].into_iter().enumerate() {
            let p = compass(&dir.join(format!("c{k}{i}")), inertia, length);
            let AnyModel::N2(m) = AnyModel::load(p.to_str().unwrap()).unwrap() else {
                panic!("two joints")
            };
            let start = first_gait(&m, 5).unwrap();
            for speed in [0.3, 0.45, 0.6] {
                let settings = DesignSettings {
                    speed,
                    require_clearance: false,
                    ..DesignSettings::default()
                };
                let r = design(&m, &start, &settings).unwrap();
                let at = format!("I = {inertia}, L = {length}, {speed} m/s");
                let peak = r.metrics.peak_torque[0];
                assert!(
                    peak.is_finite() && peak <= 1.05 * m.torque_limit[0],
                    "{at}: {peak} N·m, {:?}",
                    r.violations
                );
                if r.violations.is_empty() {
                    feasible += 1;
                    let said = format!(
                        "result: feasible, cost {:.2} on the 401-point check grid",
                        r.metrics.cost
                    );
                    assert!(r.status.ends_with(&said), "{at}: {}", r.status);
                } else {
                    assert!(
                        r.status.contains("result: infeasible"),
                        "{at}: {}",
                        r.status
                    );
                    assert!(
                        r.violations.iter().any(|v| v
                            .contains("the robot cannot reach the speed within them")
                            || v.starts_with("peak torque")
                            || v.contains("the zero dynamics are singular")),
                        "{at}: not a reason about the robot: {:?}",
                        r.violations
                    );
                    bound += 1;
                }
            }
        }
    }
    assert!(
        feasible >= 35,
        "{feasible} of 45 feasible ({bound} torque-bound)"
    );
    let _ = std::fs::remove_dir_all(dir);
}

/// URDFs as Drake writes planar models (issue 31): the floating base as joints — massless
/// links on prismatic x and z joints, then a `continuous` pitch joint — `<limit>`s without the
/// `velocity` the model never uses, and joint `<dynamics>`: the same robot as the floating-joint
/// URDF (its mass matrix at random states to 1e-12), with the missing velocities and the
/// unmodelled damping reported by joint and line in `model info`.
#[test]
fn a_drake_style_planar_urdf_loads_and_reports_what_it_leaves_out() {
    let dir = tmp("drake");
    let reference = five(&RABBIT.write(&dir.join("ref"), "walker"));
    let p = RABBIT.write(&dir, "walker");
    let urdf = dir.join("walker.urdf");
    let text = std::fs::read_to_string(&urdf).unwrap();
    let planar_base = "<link name=\"base\"/>\n  <joint name=\"planar_x\" type=\"prismatic\"><parent link=\"base\"/><child link=\"base_x\"/><axis xyz=\"1 0 0\"/><limit effort=\"0\"/></joint>\n  <link name=\"base_x\"/>\n  <joint name=\"planar_z\" type=\"prismatic\"><parent link=\"base_x\"/><child link=\"base_z\"/><axis xyz=\"0 0 1\"/><limit effort=\"0\"/></joint>\n  <link name=\"base_z\"/>\n  <joint name=\"planar_roty\" type=\"continuous\"><parent link=\"base_z\"/><child link=\"torso\"/><axis xyz=\"0 1 0\"/></joint>";
    let text = text
        .replace(
            "<link name=\"base\"/>\n  <joint name=\"floating_base\" type=\"floating\"><parent link=\"base\"/><child link=\"torso\"/></joint>",
            planar_base,
        )
        .replace(" velocity=\"20\"", "")
        .replace(
            "<child link=\"l_shin\"/>",
            "<child link=\"l_shin\"/><dynamics damping=\"0.1\" friction=\"0\"/>",
        );
    assert!(text.contains("planar_roty") && !text.contains("velocity"));
    std::fs::write(&urdf, &text).unwrap();
    let m = five(&p);
    assert_eq!(m.joint_names, reference.joint_names);
    let mut rng = common::rng(31);
    let (mut a, mut b) = (Data::new(&m), Data::new(&reference));
    for _ in 0..10 {
        let q = common::random_vec::<5>(&mut rng, 0.5);
        crba(&m, &mut a, &q);
        crba(&reference, &mut b, &q);
        assert!((a.m - b.m).amax() < 1e-12);
    }
    assert_eq!(m.torque_limit, reference.torque_limit);
    let limits: Vec<&String> = m
        .ignored
        .iter()
        .filter(|s| s.contains("<limit> has no velocity"))
        .collect();
    assert_eq!(limits.len(), 6, "{:?}", m.ignored);
    assert!(m
        .ignored
        .iter()
        .any(|s| s.starts_with("joint 'l_hip': <limit> has no velocity (line ")));
    let damping: Vec<&String> = m
        .ignored
        .iter()
        .filter(|s| s.contains("<dynamics"))
        .collect();
    assert_eq!(damping.len(), 1, "{:?}", m.ignored);
    assert!(
        damping[0].starts_with("joint 'l_knee': <dynamics damping=\"0.1\" friction=\"0\"> (line "),
        "{}",
        damping[0]
    );
    let o = run(&["model", "info", "--model", p.to_str().unwrap()]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && out.contains("left out of the URDF: joint 'l_knee': <dynamics"),
        "{out}"
    );
    let _ = std::fs::remove_dir_all(dir);
}

/// `hip = "torso"` (a frame's name) gives a frame called `hip` too, at the torso's origin, as
/// `hip = { link, point }` does (issue 31: only the point form made one, so `frame = "hip"` in
/// a scenario was refused).
#[test]
fn the_hip_given_by_a_frames_name_is_a_frame_called_hip() {
    let dir = tmp("hip-alias");
    let p = RABBIT.write(&dir, "walker");
    let desc = std::fs::read_to_string(&p).unwrap();
    let by_point = five(&p);
    std::fs::write(
        &p,
        desc.replace(
            "hip = { link = \"torso\", point = [0.0, 0.0, 0.0] }",
            "hip = \"torso\"",
        ),
    )
    .unwrap();
    let by_name = five(&p);
    let hip = by_name.frame_id("hip").expect("a frame called hip");
    let mut d = Data::new(&by_name);
    let mut e = Data::new(&by_point);
    let q = VecN::<5>::from_column_slice(&[0.2, -0.3, 0.4, -0.1, 0.3]);
    forward_kinematics(&by_name, &mut d, &q);
    forward_kinematics(&by_point, &mut e, &q);
    let (a, b) = (
        frame_position(&by_name, &d, hip),
        frame_position(&by_point, &e, by_point.frame_id("hip").unwrap()),
    );
    assert!((a - b).norm() < 1e-12, "{a} vs {b}");
    assert!((frame_position(&by_name, &d, by_name.hip) - a).norm() < 1e-12);
    let _ = std::fs::remove_dir_all(dir);
}
