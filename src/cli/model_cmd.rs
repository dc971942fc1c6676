//! `hzd-ndob model info|dynamics|impact`.

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use hzd_ndob::model::*;
use hzd_ndob::output::report::{dynamics_report, impact_report, mat, vecv};
use hzd_ndob::with_model;
use serde_json::{json, Value};
use std::io::{BufRead, Write};

#[derive(Subcommand)]
pub enum ModelCommand {
    /// Describe the model: joints, bodies, frames, limits, relabelling.
    Info(InfoArgs),
    /// M, h, G, B, frame positions, swing-foot Jacobian, energies and CoM at a state.
    Dynamics(StateArgs),
    /// The rigid impact map and leg swap at a pre-impact state.
    Impact(StateArgs),
}

#[derive(Args)]
pub struct InfoArgs {
    /// Built-in model name (rabbit, three-link) or a .urdf / .toml file.
    #[arg(long, default_value = "rabbit")]
    model: String,
    /// Machine-readable JSON output.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct StateArgs {
    /// Built-in model name (rabbit, three-link) or a .urdf / .toml file.
    #[arg(long, default_value = "rabbit")]
    model: String,
    /// Joint angles, comma separated, in the model's joint order (rad).
    #[arg(long, allow_hyphen_values = true, required_unless_present = "batch")]
    q: Option<String>,
    /// Joint velocities, comma separated (rad/s); zero if omitted.
    #[arg(long, allow_hyphen_values = true)]
    qd: Option<String>,
    /// Machine-readable JSON output.
    #[arg(long)]
    json: bool,
    /// Read one JSON object {"q":[..],"qd":[..]} per line on stdin; write one JSON result per line.
    #[arg(long, conflicts_with_all = ["q", "qd"])]
    batch: bool,
}

pub fn run(cmd: ModelCommand) -> Result<i32> {
    match cmd {
        ModelCommand::Info(a) => {
            let model = AnyModel::load(&a.model)?;
            with_model!(&model, m => info(m, a.json));
            Ok(0)
        }
        ModelCommand::Dynamics(a) => {
            let model = AnyModel::load(&a.model)?;
            with_model!(&model, m => state_command(m, &a, Kind::Dynamics))
        }
        ModelCommand::Impact(a) => {
            let model = AnyModel::load(&a.model)?;
            with_model!(&model, m => state_command(m, &a, Kind::Impact))
        }
    }
}

#[derive(Clone, Copy)]
enum Kind {
    Dynamics,
    Impact,
}

fn parse_list(flag: &str, text: &str, n: usize, joints: &[String]) -> Result<Vec<f64>> {
    let mut out = Vec::new();
    for (i, part) in text.split(',').enumerate() {
        let t = part.trim();
        let v: f64 = t
            .parse()
            .map_err(|_| anyhow::anyhow!("{flag}: value {} '{t}' is not a number", i + 1))?;
        if !v.is_finite() {
            bail!(
                "{flag}: value {} is {t}; every value must be a finite number",
                i + 1
            );
        }
        out.push(v);
    }
    check_len(flag, &out, n, joints)?;
    Ok(out)
}

fn check_len(flag: &str, v: &[f64], n: usize, joints: &[String]) -> Result<()> {
    if v.len() != n {
        bail!(
            "{flag} has {} values; the model has {n} joints ({})",
            v.len(),
            joints.join(", ")
        );
    }
    Ok(())
}

fn json_list(flag: &str, v: Option<&Value>, n: usize, joints: &[String]) -> Result<Vec<f64>> {
    let Some(v) = v else {
        if flag == "qd" {
            return Ok(vec![0.0; n]);
        }
        bail!("missing key \"{flag}\"");
    };
    let arr = v
        .as_array()
        .with_context(|| format!("\"{flag}\" must be an array of numbers"))?;
    let mut out = Vec::new();
    for (i, x) in arr.iter().enumerate() {
        let f = x
            .as_f64()
            .with_context(|| format!("\"{flag}\"[{i}] = {x} is not a number"))?;
        out.push(f);
    }
    check_len(&format!("\"{flag}\""), &out, n, joints)?;
    Ok(out)
}

fn state_command<const N: usize>(m: &Model<N>, a: &StateArgs, kind: Kind) -> Result<i32> {
    let mut data = Data::new(m);
    if a.batch {
        let stdin = std::io::stdin();
        let stdout = std::io::stdout();
        let mut out = std::io::BufWriter::new(stdout.lock());
        let mut failed = 0usize;
        for (ln, line) in stdin.lock().lines().enumerate() {
            let line = line.context("reading stdin")?;
            if line.trim().is_empty() {
                continue;
            }
            let res = (|| -> Result<Value> {
                let v: Value = serde_json::from_str(&line).context("not a JSON object")?;
                let keys_ok = v
                    .as_object()
                    .map(|o| o.keys().all(|k| k == "q" || k == "qd"));
                match keys_ok {
                    None => bail!("not a JSON object"),
                    Some(false) => bail!("unknown key; expected only \"q\" and \"qd\""),
                    Some(true) => {}
                }
                let q = json_list("q", v.get("q"), N, &m.joint_names)?;
                let qd = json_list("qd", v.get("qd"), N, &m.joint_names)?;
                evaluate(m, &mut data, &q, &qd, kind)
            })();
            let v = match res {
                Ok(v) => v,
                Err(e) => {
                    failed += 1;
                    let msg = format!("line {}: {e:#}", ln + 1);
                    eprintln!("error: {msg}");
                    json!({ "line": ln + 1, "error": msg })
                }
            };
            writeln!(out, "{v}")?;
        }
        out.flush()?;
        return Ok(if failed > 0 { 2 } else { 0 });
    }
    let q = parse_list("--q", a.q.as_deref().unwrap_or(""), N, &m.joint_names)?;
    let qd = match &a.qd {
        Some(t) => parse_list("--qd", t, N, &m.joint_names)?,
        None => vec![0.0; N],
    };
    let v = evaluate(m, &mut data, &q, &qd, kind)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print!("{}", readable(m, &v, kind));
    }
    Ok(0)
}

fn evaluate<const N: usize>(
    m: &Model<N>,
    data: &mut Data<N>,
    q: &[f64],
    qd: &[f64],
    kind: Kind,
) -> Result<Value> {
    let q = VecN::<N>::from_column_slice(q);
    let qd = VecN::<N>::from_column_slice(qd);
    let v = match kind {
        Kind::Dynamics => dynamics_report(m, data, &q, &qd),
        Kind::Impact => impact_report(m, data, &q, &qd)?,
    };
    hzd_ndob::output::report::finite_report(v).map_err(anyhow::Error::msg)
}

fn fmt_row(v: &Value) -> String {
    v.as_array()
        .map(|a| {
            a.iter()
                .map(|x| format!("{:>12.6}", x.as_f64().unwrap_or(f64::NAN)))
                .collect::<String>()
        })
        .unwrap_or_default()
}

fn readable<const N: usize>(m: &Model<N>, v: &Value, kind: Kind) -> String {
    let mut s = String::new();
    let w = m.joint_names.iter().map(|n| n.len()).max().unwrap_or(0);
    let row = |s: &mut String, name: &str, val: &Value| {
        s.push_str(&format!("  {name:<w$} {}\n", fmt_row(val)))
    };
    match kind {
        Kind::Dynamics => {
            s.push_str(&format!("model {} at q = {}\n", m.name, fmt_row(&v["q"])));
            s.push_str(&format!(
                "{:>w$}   qd = {}\n\nM(q):\n",
                "",
                fmt_row(&v["qd"])
            ));
            for (i, n) in m.joint_names.iter().enumerate() {
                row(&mut s, n, &v["M"][i]);
            }
            s.push_str(&format!(
                "\n  {:<w$} {:>12} {:>12}\n",
                "", "h = Cq̇ + G", "G"
            ));
            for (i, n) in m.joint_names.iter().enumerate() {
                s.push_str(&format!(
                    "  {n:<w$} {:>12.6} {:>12.6}\n",
                    v["h"][i].as_f64().unwrap_or(f64::NAN),
                    v["G"][i].as_f64().unwrap_or(f64::NAN)
                ));
            }
            s.push_str("\nframes (x, z) relative to the stance foot, m:\n");
            if let Some(f) = v["frames"].as_object() {
                let fw = f.keys().map(|k| k.len()).max().unwrap_or(0);
                for (k, p) in f {
                    s.push_str(&format!("  {k:<fw$} {}\n", fmt_row(p)));
                }
            }
            s.push_str(&format!(
                "\nswing foot (horizontal, height) {}\ncentre of mass                {}\nkinetic energy   {:.6} J\npotential energy {:.6} J\n",
                fmt_row(&v["swing_foot"]["p"]),
                fmt_row(&v["com"]),
                v["kinetic_energy"].as_f64().unwrap_or(f64::NAN),
                v["potential_energy"].as_f64().unwrap_or(f64::NAN)
            ));
        }
        Kind::Impact => {
            s.push_str(&format!(
                "model {} impact at q⁻ = {}\n",
                m.name,
                fmt_row(&v["q"])
            ));
            s.push_str(&format!(
                "{:>w$}          q̇⁻ = {}\n\n",
                "",
                fmt_row(&v["qd"])
            ));
            s.push_str(&format!(
                "  {:<w$} {:>12} {:>12} {:>12}\n",
                "joint", "q̇ post", "q⁺", "q̇⁺"
            ));
            for (i, n) in m.joint_names.iter().enumerate() {
                let g = |k: &str| v[k][i].as_f64().unwrap_or(f64::NAN);
                s.push_str(&format!(
                    "  {n:<w$} {:>12.6} {:>12.6} {:>12.6}\n",
                    g("qd_post"),
                    g("q_plus"),
                    g("qd_plus")
                ));
            }
            s.push_str(&format!(
                "\nimpulse (tangential, normal) {} N·s, |F_t|/F_n = {:.4} (μ = {})\nold stance foot velocity     {} m/s\n",
                fmt_row(&v["impulse"]),
                v["friction_ratio"].as_f64().unwrap_or(f64::NAN),
                m.mu,
                fmt_row(&v["old_stance_foot_velocity"])
            ));
            match v["problems"].as_array() {
                Some(p) if !p.is_empty() => {
                    s.push_str("\nnot a valid walking impact:\n");
                    for x in p {
                        s.push_str(&format!("  - {}\n", x.as_str().unwrap_or("")));
                    }
                }
                _ => s.push_str("valid walking impact: positive normal impulse, inside the friction cone, the new swing foot lifts off\n"),
            }
        }
    }
    s
}

fn info<const N: usize>(m: &Model<N>, as_json: bool) {
    let mut data = Data::new(m);
    let q0 = VecN::<N>::zeros();
    forward_kinematics(m, &mut data, &q0);
    let hip0 = frame_position(m, &data, m.hip);
    let bodies: Vec<Value> = (0..N)
        .map(|i| {
            json!({
                "link": m.link_names[i],
                "joint": m.joint_names[i],
                "actuated": i > 0,
                "parent": if m.parent[i] == ROOT { Value::Null } else { json!(m.link_names[m.parent[i]]) },
                "mass": m.mass[i],
                "com": [m.com[i][0], m.com[i][1]],
                "inertia": m.inertia[i],
                "mirror": m.link_names[m.mirror[i]],
            })
        })
        .collect();
    let v = json!({
        "model": m.name,
        "joints": m.joint_names,
        "bodies": bodies,
        "frames": m.frames.iter().map(|f| json!({"name": f.name, "body": m.link_names[f.body], "offset": [f.offset[0], f.offset[1]]})).collect::<Vec<_>>(),
        "total_mass": m.total_mass,
        "gravity": m.gravity,
        "mu": m.mu,
        "torque_limit": m.torque_limit.iter().map(|x| if x.is_finite() { json!(x) } else { Value::Null }).collect::<Vec<_>>(),
        "rotor_inertia": &m.rotor_inertia[1..],
        "rotor_inertia_source": m.rotor_inertia_source,
        "coordinates": m.coordinates,
        "swing_foot": m.frames[m.swing_foot].name,
        "hip": m.frames[m.hip].name,
        "torso": m.torso.map(|t| m.frames[t].name.clone()),
        "hip_at_zero": [hip0[0], hip0[1]],
        "relabel_matrix": mat(&m.relabel_matrix),
        "relabel_offset": vecv(&m.relabel_offset),
        "touchdown": m.touchdown,
        "ignored": m.ignored,
    });
    if as_json {
        println!("{}", serde_json::to_string_pretty(&v).expect("JSON"));
        return;
    }
    println!(
        "model {} — {} joints ({} actuated), total mass {} kg, g = {} m/s², μ = {}",
        m.name,
        N,
        N - 1,
        m.total_mass,
        m.gravity,
        m.mu
    );
    println!(
        "swing foot '{}', hip '{}' (at q = 0: x = {:.4} m, z = {:.4} m)",
        m.frames[m.swing_foot].name, m.frames[m.hip].name, hip0[0], hip0[1]
    );
    for note in &m.ignored {
        println!("left out of the URDF: {note}");
    }
    println!();
    println!(
        "  {:<2} {:<14} {:<14} {:<9} {:>8} {:>17} {:>10} {:>9}  mirror",
        "#", "joint", "link", "actuated", "mass kg", "CoM (x, z) m", "I kg·m²", "limit N·m"
    );
    for i in 0..N {
        let lim = if i == 0 {
            "-".to_string()
        } else if m.torque_limit[i - 1].is_finite() {
            format!("{}", m.torque_limit[i - 1])
        } else {
            "none".into()
        };
        println!(
            "  {:<2} {:<14} {:<14} {:<9} {:>8.3} {:>8.3},{:>8.3} {:>10.4} {:>9}  {}",
            i + 1,
            m.joint_names[i],
            m.link_names[i],
            if i == 0 { "no" } else { "yes" },
            m.mass[i],
            m.com[i][0],
            m.com[i][1],
            m.inertia[i],
            lim,
            m.link_names[m.mirror[i]]
        );
    }
    println!(
        "\nrotor inertia per actuated joint: {:?} kg·m² ({})",
        &m.rotor_inertia[1..],
        match m.rotor_inertia_source {
            RotorInertiaSource::None => "none given",
            RotorInertiaSource::Description => "the description's rotor_inertia",
            RotorInertiaSource::Transmission =>
                "the URDF's <transmission>s: motorInertia × mechanicalReduction²",
        }
    );
    println!("coordinates:");
    for (i, c) in m.coordinates.iter().enumerate() {
        println!("  q{} = {c}", i + 1);
    }
    println!("frames: {}", m.frame_list());
    println!(
        "a step ends {}",
        match m.touchdown {
            Touchdown::Foot => "when the swing foot reaches the ground (touchdown = \"foot\")",
            Touchdown::Phase =>
                "when the phase reaches θ⁻, the swing leg passing through the ground (touchdown = \"phase\")",
        }
    );
    println!("\nleg swap at impact: q⁺ = R q⁻ + c");
    for i in 0..N {
        let r: String = (0..N)
            .map(|j| format!("{:>4}", m.relabel_matrix[(i, j)]))
            .collect();
        println!("  [{r} ]   c = {:>9.6}", m.relabel_offset[i]);
    }
}
