//! Writing results: CSV time series and impact logs, JSON summaries.

pub mod animation;
pub mod paper;
pub mod plots;
pub mod report;

pub use crate::sim::RunSummary;
use crate::sim::SimResult;
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Why an output file could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// The file could not be created, written or read.
    #[error("{}: {reason}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What went wrong, in words.
        reason: String,
    },
    /// Drawing a figure or an animation frame failed.
    #[error("{}: drawing failed: {reason}", path.display())]
    Draw {
        /// The file being drawn.
        path: PathBuf,
        /// What went wrong, in words.
        reason: String,
    },
}

impl OutputError {
    /// A file error on `path`.
    pub fn file(path: &Path, e: impl std::fmt::Display) -> Self {
        OutputError::File {
            path: path.to_path_buf(),
            reason: e.to_string(),
        }
    }

    /// A drawing error on `path`.
    pub fn draw(path: &Path, e: impl std::fmt::Display) -> Self {
        OutputError::Draw {
            path: path.to_path_buf(),
            reason: e.to_string(),
        }
    }
}

fn create(path: &Path) -> std::io::Result<std::io::BufWriter<std::fs::File>> {
    Ok(std::io::BufWriter::new(std::fs::File::create(path)?))
}

/// The time series at the fixed output rate: `t, step, theta, theta_dot, q_*, qd_*, u_*, y_*,
/// yd_*, grf_t, grf_n, hip_x, hip_z, d_*, dhat_*, ed_*, force_x, force_z` (joint names in the
/// headers; `ed = d̂ − d`, the observer's error, 0 without an observer).
pub fn write_timeseries<const N: usize>(
    path: &Path,
    joints: &[String],
    r: &SimResult<N>,
) -> std::io::Result<()> {
    timeseries_csv(create(path)?, joints, r)
}

/// [`write_timeseries`] to any writer.
pub fn timeseries_csv<const N: usize>(
    mut f: impl Write,
    joints: &[String],
    r: &SimResult<N>,
) -> std::io::Result<()> {
    let mut head = vec![
        "t".to_string(),
        "step".into(),
        "theta".into(),
        "theta_dot".into(),
    ];
    head.extend(joints.iter().map(|j| format!("q_{j}")));
    head.extend(joints.iter().map(|j| format!("qd_{j}")));
    head.extend(joints[1..].iter().map(|j| format!("u_{j}")));
    head.extend((1..N).map(|i| format!("y_{i}")));
    head.extend((1..N).map(|i| format!("yd_{i}")));
    head.extend(["grf_t", "grf_n", "hip_x", "hip_z"].map(String::from));
    head.extend(joints.iter().map(|j| format!("d_{j}")));
    head.extend(joints.iter().map(|j| format!("dhat_{j}")));
    head.extend(joints.iter().map(|j| format!("ed_{j}")));
    head.extend(["force_x", "force_z"].map(String::from));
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
        for v in values {
            f.write_all(b",")?;
            f.write_all(fb.format(v).as_bytes())?;
        }
        writeln!(f)?;
    }
    f.flush()
}

/// One row per impact: `step, t, step_time, step_length, theta_dot_minus, impulse_t, impulse_n,
/// q_minus_*, qd_minus_*`.
pub fn write_impacts<const N: usize>(
    path: &Path,
    joints: &[String],
    r: &SimResult<N>,
) -> std::io::Result<()> {
    impacts_csv(create(path)?, joints, r)
}

/// [`write_impacts`] to any writer.
pub fn impacts_csv<const N: usize>(
    mut f: impl Write,
    joints: &[String],
    r: &SimResult<N>,
) -> std::io::Result<()> {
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

/// Write a value as pretty JSON.
pub fn write_json<T: Serialize>(path: &Path, v: &T) -> std::io::Result<()> {
    let mut f = create(path)?;
    serde_json::to_writer_pretty(&mut f, v).map_err(std::io::Error::other)?;
    writeln!(f)?;
    f.flush()
}
