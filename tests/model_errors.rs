//! Every rejection of a bad model has a test that checks the message names the problem.

use hzd_ndob::model::builtin::{RABBIT_TOML, RABBIT_URDF};
use hzd_ndob::model::spec::{build_spec, Description};
use hzd_ndob::model::{AnyModel, ModelError};

fn load(urdf: &str, toml: &str) -> Result<AnyModel, ModelError> {
    let d = Description::from_toml(toml, "test.toml")?;
    AnyModel::from_spec(&build_spec(urdf, "test.urdf", &d)?)
}

fn err(urdf: &str, toml: &str) -> String {
    match load(urdf, toml) {
        Ok(_) => panic!("model was accepted"),
        Err(e) => e.to_string(),
    }
}

/// Replace exactly one occurrence (the test is wrong if the text is not there once).
fn edit(src: &str, from: &str, to: &str) -> String {
    assert_eq!(
        src.matches(from).count(),
        1,
        "pattern {from:?} must occur once"
    );
    src.replacen(from, to, 1)
}

fn joint_block(name: &str) -> String {
    let start = RABBIT_URDF
        .find(&format!("<joint name=\"{name}\""))
        .unwrap();
    let end = start + RABBIT_URDF[start..].find("</joint>").unwrap() + "</joint>".len();
    RABBIT_URDF[start..end].to_string()
}

#[test]
fn the_shipped_model_loads() {
    assert!(load(RABBIT_URDF, RABBIT_TOML).is_ok());
}

#[test]
fn non_parallel_axes_are_named() {
    let b = joint_block("swing_knee");
    let urdf = edit(
        RABBIT_URDF,
        &b,
        &b.replace("<axis xyz=\"0 1 0\"/>", "<axis xyz=\"1 0 0\"/>"),
    );
    let e = err(&urdf, RABBIT_TOML);
    assert!(
        e.contains("'swing_knee'") && e.contains("'stance_pivot'") && e.contains("not parallel"),
        "{e}"
    );
}

#[test]
fn unsupported_joint_types_are_named() {
    let b = joint_block("stance_knee");
    let urdf = edit(
        RABBIT_URDF,
        &b,
        &b.replace("type=\"revolute\"", "type=\"prismatic\""),
    );
    let e = err(&urdf, RABBIT_TOML);
    assert!(
        e.contains("'stance_knee'") && e.contains("prismatic"),
        "{e}"
    );
}

#[test]
fn a_forest_is_rejected() {
    let urdf = edit(
        RABBIT_URDF,
        "</robot>",
        "  <link name=\"loose_part\"/>\n</robot>",
    );
    let e = err(&urdf, RABBIT_TOML);
    assert!(
        e.contains("single stance-foot pivot") && e.contains("loose_part") && e.contains("world"),
        "{e}"
    );
}

#[test]
fn a_root_with_two_joints_is_rejected() {
    let extra = "  <link name=\"pole\"><inertial><mass value=\"1\"/><inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1\"/></inertial></link>\n  <joint name=\"pole_joint\" type=\"revolute\"><parent link=\"world\"/><child link=\"pole\"/><axis xyz=\"0 1 0\"/><limit effort=\"1\" velocity=\"1\" lower=\"-1\" upper=\"1\"/></joint>\n</robot>";
    let urdf = edit(RABBIT_URDF, "</robot>", extra);
    let e = err(&urdf, RABBIT_TOML);
    assert!(
        e.contains("exactly one revolute joint") && e.contains("pole_joint"),
        "{e}"
    );
}

#[test]
fn a_massive_root_is_rejected() {
    let urdf = edit(
        RABBIT_URDF,
        "<link name=\"world\"/>",
        "<link name=\"world\"><inertial><mass value=\"3\"/><inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1\"/></inertial></link>",
    );
    let e = err(&urdf, RABBIT_TOML);
    assert!(e.contains("'world'") && e.contains("massless"), "{e}");
}

#[test]
fn zero_total_mass_is_rejected() {
    let mut urdf = RABBIT_URDF.to_string();
    for m in ["3.2", "6.8", "12.0"] {
        urdf = urdf.replace(&format!("<mass value=\"{m}\"/>"), "<mass value=\"0\"/>");
    }
    let e = err(&urdf, RABBIT_TOML);
    assert!(
        e.contains("total mass") && e.contains("must be positive"),
        "{e}"
    );
}

#[test]
fn negative_mass_and_inertia_are_named() {
    let urdf = edit(
        RABBIT_URDF,
        "<mass value=\"12.0\"/>",
        "<mass value=\"-12.0\"/>",
    );
    let e = err(&urdf, RABBIT_TOML);
    assert!(e.contains("'torso'") && e.contains("negative mass"), "{e}");
    let urdf = edit(
        RABBIT_URDF,
        "ixx=\"1.33\" ixy=\"0\" ixz=\"0\" iyy=\"1.33\"",
        "ixx=\"1.33\" ixy=\"0\" ixz=\"0\" iyy=\"-1.33\"",
    );
    let e = err(&urdf, RABBIT_TOML);
    assert!(e.contains("'torso'") && e.contains("inertia iyy"), "{e}");
}

#[test]
fn unknown_frames_are_named_with_the_alternatives() {
    let toml = edit(
        RABBIT_TOML,
        "swing_foot = \"swing_foot\"",
        "swing_foot = \"toe\"",
    );
    let e = err(RABBIT_URDF, &toml);
    assert!(
        e.contains("'toe'") && e.contains("swing_foot") && e.contains("stance_tibia"),
        "{e}"
    );
    let toml = edit(RABBIT_TOML, "hip = \"hip\"", "hip = \"pelvis\"");
    let e = err(RABBIT_URDF, &toml);
    assert!(e.contains("'pelvis'") && e.contains("for hip"), "{e}");
}

#[test]
fn mirror_pairs_must_exist_and_match() {
    let toml = edit(
        RABBIT_TOML,
        "[\"stance_femur\", \"swing_femur\"]",
        "[\"stance_femur\", \"left_femur\"]",
    );
    let e = err(RABBIT_URDF, &toml);
    assert!(e.contains("no link 'left_femur'"), "{e}");
    // The stance tibia must be mirrored by the link that carries the swing foot.
    let toml = edit(RABBIT_TOML, "[\"stance_tibia\", \"swing_tibia\"], ", "");
    let e = err(RABBIT_URDF, &toml);
    assert!(
        e.contains("stance-foot link 'stance_tibia'") && e.contains("swing_tibia"),
        "{e}"
    );
    // A longer swing femur is not the mirror image of the stance femur.
    let b = joint_block("swing_knee");
    let urdf = edit(
        RABBIT_URDF,
        &b,
        &b.replace("xyz=\"0 0 -0.4\"", "xyz=\"0 0 -0.45\""),
    );
    let e = err(&urdf, RABBIT_TOML);
    assert!(e.contains("not mirror images"), "{e}");
}

#[test]
fn singular_mass_matrix_names_the_joint() {
    let extra = "  <link name=\"flag\"/>\n  <joint name=\"flag_joint\" type=\"revolute\"><parent link=\"torso_top\"/><child link=\"flag\"/><axis xyz=\"0 1 0\"/><limit effort=\"1\" velocity=\"1\" lower=\"-1\" upper=\"1\"/></joint>\n</robot>";
    let urdf = edit(RABBIT_URDF, "</robot>", extra);
    let e = err(&urdf, RABBIT_TOML);
    assert!(
        e.contains("singular") && e.contains("'flag_joint' moves no mass"),
        "{e}"
    );
}

#[test]
fn non_planar_origins_are_rejected() {
    let b = joint_block("stance_hip");
    let urdf = edit(
        RABBIT_URDF,
        &b,
        &b.replace("rpy=\"0 0 0\"", "rpy=\"0.3 0 0\""),
    );
    let e = err(&urdf, RABBIT_TOML);
    assert!(
        e.contains("'stance_hip'") && e.contains("not a rotation about y"),
        "{e}"
    );
}

#[test]
fn broken_files_say_where() {
    let e = err("<robot name=\"x\"><link name=", RABBIT_TOML);
    assert!(
        e.contains("test.urdf") && e.contains("not a valid URDF"),
        "{e}"
    );
    let e = err(RABBIT_URDF, &format!("{RABBIT_TOML}\nfriction = 0.5\n"));
    assert!(e.contains("test.toml") && e.contains("friction"), "{e}");
    let e = err(RABBIT_URDF, &edit(RABBIT_TOML, "mu = 0.7", "mu = -1.0"));
    assert!(e.contains("mu: -1 is not allowed"), "{e}");
    let e = err(
        RABBIT_URDF,
        &format!("{RABBIT_TOML}\ntouchdown = \"heel\"\n"),
    );
    assert!(
        e.contains("test.toml") && e.contains("heel") && e.contains("foot") && e.contains("phase"),
        "{e}"
    );
    let e = AnyModel::load("robbit").unwrap_err();
    assert!(
        matches!(&e, ModelError::UnknownModel(n) if n == "robbit"),
        "{e:?}"
    );
    let e = e.to_string();
    assert!(
        e.contains("unknown model 'robbit'") && e.contains("rabbit"),
        "{e}"
    );
    let e = AnyModel::load("no/such/file.urdf").unwrap_err();
    assert!(
        matches!(&e, ModelError::Io { path, .. } if path == "no/such/file.urdf"),
        "{e:?}"
    );
    let e = e.to_string();
    assert!(
        e.contains("no/such/file.urdf") && e.contains("no such file"),
        "{e}"
    );
}

/// Joint names are the coordinates' names (CSV columns, scenario keys): a name used twice is
/// refused, naming it.
#[test]
fn a_joint_name_used_twice_is_refused() {
    let names: Vec<&str> = RABBIT_URDF
        .match_indices("<joint name=\"")
        .map(|(i, m)| {
            let rest = &RABBIT_URDF[i + m.len()..];
            &rest[..rest.find('"').unwrap()]
        })
        .collect();
    assert!(names.len() >= 2);
    let urdf = edit(
        RABBIT_URDF,
        &format!("<joint name=\"{}\"", names[1]),
        &format!("<joint name=\"{}\"", names[0]),
    );
    let e = load(&urdf, RABBIT_TOML).unwrap_err();
    assert!(matches!(e, ModelError::Urdf { .. }), "{e:?}");
    let e = e.to_string();
    assert!(
        e.contains("test.urdf") && e.contains(&format!("joint '{}' is defined twice", names[0])),
        "{e}"
    );
}

/// A URDF of very many elements is refused by count before the parser builds its tree (a
/// 32 MiB file of empty elements held ~4.8 GB there; issue 32), and one just within the bound
/// is read.
#[test]
fn a_urdf_of_too_many_elements_is_refused_before_parsing() {
    use hzd_ndob::model::urdf_scan::MAX_ELEMENTS;
    let close = RABBIT_URDF.rfind("</robot>").expect("the URDF ends");
    let padded = |n: usize| {
        format!(
            "{}{}{}",
            &RABBIT_URDF[..close],
            "<material name=\"m\"/>".repeat(n),
            &RABBIT_URDF[close..]
        )
    };
    let e = err(&padded(MAX_ELEMENTS), RABBIT_TOML);
    assert!(
        e.contains("test.urdf") && e.contains(&format!("more than {MAX_ELEMENTS} elements")),
        "{e}"
    );
    let used = RABBIT_URDF.matches('<').count();
    let within = padded(MAX_ELEMENTS / 2 - used);
    match load(&within, RABBIT_TOML) {
        Ok(_) => {}
        Err(e) => assert!(!e.to_string().contains("elements"), "{e}"),
    }
}
