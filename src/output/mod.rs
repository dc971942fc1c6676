//! Writing results: CSV time series and impact logs, JSON summaries.

pub mod animation;
mod commit;
mod dir;
mod error;
mod exchange;
mod faults;
mod floating;
mod fresh;
mod lock;
mod manifest;
pub mod paper;
pub mod plots;
pub mod report;

pub use crate::sim::RunSummary;
use crate::sim::SimResult;
pub(crate) use dir::TempFile;
pub use dir::{check_writable, create_new, fresh_name, write_atomic, OutputDir, STAGING_PREFIX};
pub use error::OutputError;
pub use floating::{
    floating_impacts_csv, floating_timeseries_columns, floating_timeseries_csv,
    write_floating_figures, write_floating_impacts, write_floating_timeseries,
    FLOATING_IMPACT_COLUMNS,
};
pub use lock::LOCK;
pub use manifest::MANIFEST;
use serde::Serialize;
use std::io::Write;
use std::path::Path;

/// A key or name as a column name MATLAB and pandas take: every run of characters other than
/// letters, digits and `_` becomes one `_`, none at the ends, and a leading digit gets an `x`
/// (`observer.kind` → `observer_kind`, `disturbance[0].profile.magnitude` →
/// `disturbance_0_profile_magnitude`).
pub fn column_name(key: &str) -> String {
    let mut out = String::new();
    for c in key.chars() {
        if c.is_ascii_alphanumeric() || c == '_' {
            out.push(c);
        } else if !out.ends_with('_') {
            out.push('_');
        }
    }
    let out = out.trim_matches('_').to_string();
    match out.chars().next() {
        None => "x".into(),
        Some(c) if !c.is_ascii_alphabetic() => format!("x{out}"),
        _ => out,
    }
}

/// The columns of `timeseries.csv` for a model with these joints (joint names as
/// [`column_name`]s, so every column is one MATLAB and pandas take).
pub fn timeseries_columns(joints: &[String]) -> Vec<String> {
    let joints: Vec<String> = joints.iter().map(|j| column_name(j)).collect();
    let joints = joints.as_slice();
    let n = joints.len();
    let mut head = vec![
        "t".to_string(),
        "step".into(),
        "theta".into(),
        "theta_dot".into(),
    ];
    head.extend(joints.iter().map(|j| format!("q_{j}")));
    head.extend(joints.iter().map(|j| format!("qd_{j}")));
    head.extend(joints[1..].iter().map(|j| format!("u_{j}")));
    head.extend((1..n).map(|i| format!("y_{i}")));
    head.extend((1..n).map(|i| format!("yd_{i}")));
    head.extend(["grf_t", "grf_n", "hip_x", "hip_z"].map(String::from));
    head.extend(joints.iter().map(|j| format!("d_{j}")));
    head.extend(joints.iter().map(|j| format!("dhat_{j}")));
    head.extend(joints.iter().map(|j| format!("ed_{j}")));
    head.extend(["force_x", "force_z"].map(String::from));
    head
}

/// The columns of `impacts.csv` for a model with these joints (as [`timeseries_columns`]).
pub fn impacts_columns(joints: &[String]) -> Vec<String> {
    let joints: Vec<String> = joints.iter().map(|j| column_name(j)).collect();
    let mut head: Vec<String> = [
        "step",
        "t",
        "step_time",
        "step_length",
        "theta_dot_minus",
        "impulse_t",
        "impulse_n",
    ]
    .map(String::from)
    .to_vec();
    head.extend(joints.iter().map(|j| format!("q_minus_{j}")));
    head.extend(joints.iter().map(|j| format!("qd_minus_{j}")));
    head
}

/// The unit of a column of `timeseries.csv` or `impacts.csv` ("" for counts): by name, else by
/// prefix (`q_*` rad, `qd_*` rad/s, `u_*`, `d_*`, `dhat_*`, `ed_*` N·m, …).
pub fn column_unit(column: &str) -> &'static str {
    let exact = [
        ("t", "s"),
        ("step", ""),
        ("stance", ""),
        ("base_x", "m"),
        ("base_z", "m"),
        ("theta", "rad"),
        ("theta_dot", "rad/s"),
        ("grf_t", "N"),
        ("grf_n", "N"),
        ("hip_x", "m"),
        ("hip_z", "m"),
        ("force_x", "N"),
        ("force_z", "N"),
        ("step_time", "s"),
        ("step_length", "m"),
        ("theta_dot_minus", "rad/s"),
        ("impulse_t", "N·s"),
        ("impulse_n", "N·s"),
    ];
    if let Some((_, u)) = exact.iter().find(|(c, _)| *c == column) {
        return u;
    }
    let prefixes = [
        ("qd_minus_", "rad/s"),
        ("q_minus_", "rad"),
        ("qd_", "rad/s"),
        ("q_", "rad"),
        ("u_", "N·m"),
        ("yd_", "rad/s"),
        ("y_", "rad"),
        ("dhat_", "N·m"),
        ("ed_", "N·m"),
        ("d_", "N·m"),
        ("grf_", "N"),
    ];
    prefixes
        .iter()
        .find(|(p, _)| column.starts_with(p))
        .map_or("", |(_, u)| u)
}

/// Write the units sidecar of a CSV file (`x.csv` → `x.units.json`: `{column: unit}`, in the
/// columns' order).
fn write_units(csv: &Path, columns: &[String]) -> std::io::Result<()> {
    let map: serde_json::Map<String, serde_json::Value> = columns
        .iter()
        .map(|c| (c.clone(), serde_json::Value::String(column_unit(c).into())))
        .collect();
    write_json(&csv.with_extension("units.json"), &map)
}

/// The time series at the fixed output rate: `t, step, theta, theta_dot, q_*, qd_*, u_*, y_*,
/// yd_*, grf_t, grf_n, hip_x, hip_z, d_*, dhat_*, ed_*, force_x, force_z` (joint names in the
/// headers; `ed = d̂ − d`, the observer's error, 0 without an observer), with its units beside
/// it in `<name>.units.json`.
pub fn write_timeseries<const N: usize>(
    path: &Path,
    joints: &[String],
    r: &SimResult<N>,
) -> std::io::Result<()> {
    write_atomic(path, |w| timeseries_csv(w, joints, r))?;
    write_units(path, &timeseries_columns(joints))
}

/// [`write_timeseries`] to any writer.
pub fn timeseries_csv<const N: usize>(
    mut f: impl Write,
    joints: &[String],
    r: &SimResult<N>,
) -> std::io::Result<()> {
    let head = timeseries_columns(joints);
    debug_assert_eq!(head.len(), 4 + 5 * N + 2 * (N - 1) + 6);
    writeln!(f, "{}", head.join(","))?;
    // Written field by field into the buffered file, each number in its shortest form that
    // reads back to the same f64 (ryu): lossless, and 5× faster than fixed precision.
    let mut fb = ryu::Buffer::new();
    for s in &r.samples {
        let ed = s.dhat - s.d;
        f.write_all(fb.format(s.t).as_bytes())?;
        write!(f, ",{}", s.step)?;
        let values = [s.theta, s.theta_dot]
            .into_iter()
            .chain(s.q.iter().copied())
            .chain(s.qd.iter().copied())
            .chain(s.u.iter().take(N - 1).copied())
            .chain(s.y.iter().take(N - 1).copied())
            .chain(s.y_dot.iter().take(N - 1).copied())
            .chain([s.grf[0], s.grf[1], s.hip[0], s.hip[1]])
            .chain(s.d.iter().copied())
            .chain(s.dhat.iter().copied())
            .chain(ed.iter().copied())
            .chain(s.force.iter().copied());
        write_numbers(&mut f, &mut fb, values)?;
    }
    f.flush()
}

/// The rest of a CSV row: each value after a comma in its shortest form that reads back to the
/// same f64 (ryu), then the line's end.
pub(crate) fn write_numbers(
    f: &mut impl Write,
    fb: &mut ryu::Buffer,
    values: impl IntoIterator<Item = f64>,
) -> std::io::Result<()> {
    for v in values {
        f.write_all(b",")?;
        f.write_all(fb.format(v).as_bytes())?;
    }
    writeln!(f)
}

/// One row per impact: `step, t, step_time, step_length, theta_dot_minus, impulse_t, impulse_n,
/// q_minus_*, qd_minus_*`, with its units beside it in `<name>.units.json`.
pub fn write_impacts<const N: usize>(
    path: &Path,
    joints: &[String],
    r: &SimResult<N>,
) -> std::io::Result<()> {
    write_atomic(path, |w| impacts_csv(w, joints, r))?;
    write_units(path, &impacts_columns(joints))
}

/// [`write_impacts`] to any writer.
pub fn impacts_csv<const N: usize>(
    mut f: impl Write,
    joints: &[String],
    r: &SimResult<N>,
) -> std::io::Result<()> {
    let head = impacts_columns(joints);
    writeln!(f, "{}", head.join(","))?;
    // Lossless, as the time series (shortest form that reads back to the same f64).
    let mut fb = ryu::Buffer::new();
    let mut num = |v: &f64| fb.format(*v).to_string();
    for i in &r.impacts {
        let mut row = vec![(i.step + 1).to_string()];
        row.extend(
            [
                i.t,
                i.step_time,
                i.step_length,
                i.theta_dot_minus,
                i.impulse[0],
                i.impulse[1],
            ]
            .iter()
            .map(&mut num),
        );
        row.extend(i.q_minus.iter().chain(i.qd_minus.iter()).map(&mut num));
        writeln!(f, "{}", row.join(","))?;
    }
    f.flush()
}

/// Write a value as pretty JSON (atomically: [`write_atomic`]).
pub fn write_json<T: Serialize>(path: &Path, v: &T) -> std::io::Result<()> {
    write_atomic(path, |f| {
        serde_json::to_writer_pretty(&mut *f, v).map_err(std::io::Error::other)?;
        writeln!(f)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every CSV column is a name MATLAB and pandas take, whatever the URDF calls its joints.
    #[test]
    fn csv_columns_are_identifiers() {
        let joints = ["stance-pivot", "knee.l", "2hip"].map(String::from);
        let mut cols = timeseries_columns(&joints);
        cols.extend(impacts_columns(&joints));
        for c in &cols {
            assert!(
                c.starts_with(|ch: char| ch.is_ascii_alphabetic())
                    && c.chars().all(|ch| ch.is_ascii_alphanumeric() || ch == '_'),
                "{c}"
            );
        }
        assert!(cols.contains(&"q_stance_pivot".to_string()));
        assert!(cols.contains(&"qd_minus_knee_l".to_string()));
        assert!(cols.contains(&"u_x2hip".to_string()));
        assert_eq!(column_unit("q_stance_pivot"), "rad");
    }
}
