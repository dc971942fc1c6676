//! A floating run's files (issue 29): `timeseries.csv` with the floating plant's columns and
//! `impacts.csv` with its touch-downs, each with its units beside it.

use super::{column_name, write_atomic, write_numbers, write_units};
use crate::plant::FloatingRun;
use crate::runtime::Leg;
use std::io::Write;
use std::path::Path;

/// The columns of a floating run's `timeseries.csv`: `t, step, stance` (1 or 2: the leg the
/// controller has in stance), `base_x, base_z` (the first leg's foot point), `q_*, qd_*` (the
/// fixed labelling), `u_*`, `y_*`, `grf_first_t, grf_first_n, grf_second_t, grf_second_n` (each
/// foot's contact force), `hip_x, hip_z`, `d_*, dhat_*, ed_*` (the stance leg's coordinates),
/// `force_x, force_z`.
pub fn floating_timeseries_columns(joints: &[String]) -> Vec<String> {
    let joints: Vec<String> = joints.iter().map(|j| column_name(j)).collect();
    let n = joints.len();
    let mut head: Vec<String> = ["t", "step", "stance", "base_x", "base_z"]
        .map(String::from)
        .to_vec();
    head.extend(joints.iter().map(|j| format!("q_{j}")));
    head.extend(joints.iter().map(|j| format!("qd_{j}")));
    head.extend(joints[1..].iter().map(|j| format!("u_{j}")));
    head.extend((1..n).map(|i| format!("y_{i}")));
    head.extend(
        [
            "grf_first_t",
            "grf_first_n",
            "grf_second_t",
            "grf_second_n",
            "hip_x",
            "hip_z",
        ]
        .map(String::from),
    );
    head.extend(joints.iter().map(|j| format!("d_{j}")));
    head.extend(joints.iter().map(|j| format!("dhat_{j}")));
    head.extend(joints.iter().map(|j| format!("ed_{j}")));
    head.extend(["force_x", "force_z"].map(String::from));
    head
}

fn leg_number(l: Leg) -> u8 {
    match l {
        Leg::First => 1,
        Leg::Second => 2,
    }
}

/// A floating run's time series (see [`floating_timeseries_columns`]) to any writer, each
/// number in its shortest form that reads back to the same f64.
pub fn floating_timeseries_csv<const N: usize>(
    mut f: impl Write,
    joints: &[String],
    r: &FloatingRun<N>,
) -> std::io::Result<()> {
    writeln!(f, "{}", floating_timeseries_columns(joints).join(","))?;
    let mut fb = ryu::Buffer::new();
    for s in &r.samples {
        let ed = s.dhat - s.d;
        f.write_all(fb.format(s.t).as_bytes())?;
        write!(f, ",{},{}", s.step, leg_number(s.stance))?;
        let values = [s.base[0], s.base[1]]
            .into_iter()
            .chain(s.q.iter().copied())
            .chain(s.qd.iter().copied())
            .chain(s.u.iter().take(N - 1).copied())
            .chain(s.y.iter().take(N - 1).copied())
            .chain([
                s.feet[0][0],
                s.feet[0][1],
                s.feet[1][0],
                s.feet[1][1],
                s.hip[0],
                s.hip[1],
            ])
            .chain(s.d.iter().copied())
            .chain(s.dhat.iter().copied())
            .chain(ed.iter().copied())
            .chain(s.force.iter().copied());
        write_numbers(&mut f, &mut fb, values)?;
    }
    f.flush()
}

/// [`floating_timeseries_csv`] to `path` (atomically), with `<name>.units.json` beside it.
pub fn write_floating_timeseries<const N: usize>(
    path: &Path,
    joints: &[String],
    r: &FloatingRun<N>,
) -> std::io::Result<()> {
    write_atomic(path, |w| floating_timeseries_csv(w, joints, r))?;
    write_units(path, &floating_timeseries_columns(joints))
}

/// The columns of a floating run's `impacts.csv`: one row per touch-down the controller
/// switched on.
pub const FLOATING_IMPACT_COLUMNS: [&str; 5] = ["step", "t", "step_time", "step_length", "stance"];

/// A floating run's touch-downs to any writer.
pub fn floating_impacts_csv<const N: usize>(
    mut f: impl Write,
    r: &FloatingRun<N>,
) -> std::io::Result<()> {
    writeln!(f, "{}", FLOATING_IMPACT_COLUMNS.join(","))?;
    let mut fb = ryu::Buffer::new();
    for td in &r.touchdowns {
        write!(f, "{}", td.step)?;
        for v in [td.t, td.step_time, td.step_length] {
            f.write_all(b",")?;
            f.write_all(fb.format(v).as_bytes())?;
        }
        writeln!(f, ",{}", leg_number(td.stance))?;
    }
    f.flush()
}

/// [`floating_impacts_csv`] to `path` (atomically), with its units beside it.
pub fn write_floating_impacts<const N: usize>(
    path: &Path,
    r: &FloatingRun<N>,
) -> std::io::Result<()> {
    write_atomic(path, |w| floating_impacts_csv(w, r))?;
    write_units(path, &FLOATING_IMPACT_COLUMNS.map(String::from))
}

/// The figures of a floating run, each as `<name>.png` + `<name>.svg` in `dir`:
/// `joint_angles` (the fixed labelling), `torques`, `outputs`, `disturbance` (d against d̂ per
/// joint, the stance leg's coordinates), `ground_reaction` (each foot's tangential and normal
/// force) and `hip` (its height, and the push). `shade`: the interval the disturbances act in;
/// a fall is marked on the hip's height. `joints` names the fixed labelling's coordinates (the
/// URDF's joints), `roles` the stance leg's ([`Model::role_names`](crate::model::Model::role_names)).
/// Returns the names written.
pub fn write_floating_figures<const N: usize>(
    dir: &Path,
    joints: &[String],
    roles: &[String],
    r: &FloatingRun<N>,
    shade: Option<(f64, f64)>,
) -> Result<Vec<String>, super::OutputError> {
    use super::plots::{write_figures, Figure, Panel, Series, PALETTE};
    use crate::plant::FloatingSample;
    use plotters::style::colors::BLACK;
    let series = |label: String, i: usize, f: &dyn Fn(&FloatingSample<N>) -> f64| Series {
        label,
        color: PALETTE[i % PALETTE.len()],
        points: r.samples.iter().map(|s| (s.t, f(s))).collect(),
    };
    let panel = |title: &str, y: &str, series: Vec<Series>| Panel {
        title: title.into(),
        x_label: "t (s)".into(),
        y_label: y.into(),
        series,
        shade,
        marks: Vec::new(),
        log: (false, false),
    };
    let per_joint =
        |title: &str, y: &str, from: usize, f: &dyn Fn(&FloatingSample<N>, usize) -> f64| {
            panel(
                title,
                y,
                (from..N)
                    .map(|i| series(joints[i].clone(), i, &|s| f(s, i)))
                    .collect(),
            )
        };
    let dist: Vec<Panel> = (0..N)
        .map(|i| Panel {
            series: vec![
                Series {
                    color: BLACK,
                    ..series("d".into(), 0, &|s| s.d[i])
                },
                series("d̂".into(), 3, &|s| s.dhat[i]),
            ],
            ..panel(&roles[i], "d, d̂ (N·m)", Vec::new())
        })
        .collect();
    let feet = |k: usize, name: &str| {
        panel(
            &format!("{name} leg's foot: contact force"),
            "force (N)",
            vec![
                series("tangential".into(), 0, &|s| s.feet[k][0]),
                series("normal".into(), 1, &|s| s.feet[k][1]),
            ],
        )
    };
    let mut hip = panel(
        "hip height and the disturbances' force",
        "m, N",
        vec![
            series("hip height (m)".into(), 0, &|s| s.hip[1]),
            series("force x (N) / 100".into(), 3, &|s| s.force[0] / 100.0),
        ],
    );
    if let (true, Some(s)) = (r.fell, r.samples.last()) {
        hip.marks = vec![(s.t, s.hip[1], format!("   fell at {:.2} s", r.time))];
    }
    let figures: Vec<Figure> = vec![
        (
            "joint_angles",
            vec![per_joint(
                "joint angles (fixed labelling)",
                "q (rad)",
                0,
                &|s, i| s.q[i],
            )],
            (1, 1),
            (1000, 500),
        ),
        (
            "torques",
            vec![per_joint("motor torques", "u (N·m)", 1, &|s, i| {
                s.u[i - 1]
            })],
            (1, 1),
            (1000, 500),
        ),
        (
            "outputs",
            vec![panel(
                "virtual-constraint outputs",
                "y (rad)",
                (0..N - 1)
                    .map(|i| series(format!("y{}", i + 1), i, &|s| s.y[i]))
                    .collect(),
            )],
            (1, 1),
            (1000, 500),
        ),
        ("disturbance", dist, (N, 1), (1000, 220 * N as u32)),
        (
            "ground_reaction",
            vec![feet(0, "first"), feet(1, "second")],
            (2, 1),
            (1000, 600),
        ),
        ("hip", vec![hip], (1, 1), (1000, 500)),
    ];
    write_figures(dir, &figures)
}
