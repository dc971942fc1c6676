//! The paper's experiment (Section VI) written out: the four runs' CSVs, Fig. 5 and Fig. 6
//! (PNG and SVG), an HTML animation of the NDOB run with the push, and `summary.json` — what
//! `hzd-ndob reproduce` and `hzd_ndob.reproduce` write.

use super::animation::{frames, write_html};
use super::plots::{write_figure, Panel, Series};
use super::{write_impacts, write_json, write_timeseries, OutputDir, OutputError};
use crate::analysis::paper::{
    compare_jump_maps, run_paper, ExperimentError, Identities, JumpMapStats, PaperSettings,
};
use crate::gait::GaitError;
use crate::model::{AnyModel, ModelError};
use crate::sim::{RunStats, Sample};
use plotters::style::RGBColor;
use std::path::Path;
use thiserror::Error;

/// Why the experiment could not be reproduced.
#[derive(Debug, Error)]
pub enum ReproduceError {
    /// A setting out of its range ([`crate::limits`]).
    #[error("{setting}: {message}")]
    Setting {
        /// The setting (as `PaperSettings` spells it).
        setting: &'static str,
        /// What is wrong, in words.
        message: String,
    },
    /// The gait file could not be read.
    #[error(transparent)]
    Gait(#[from] GaitError),
    /// The gait's model could not be loaded.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The gait is not for a five-link robot.
    #[error(
        "reproduce runs the paper's five-link RABBIT experiment; gait {path} is for '{model}'"
    )]
    NotFiveLink {
        /// The gait file.
        path: String,
        /// The model it records.
        model: String,
    },
    /// A run could not be set up.
    #[error(transparent)]
    Experiment(#[from] ExperimentError),
    /// An output could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// What [`reproduce`] computed (and wrote into `summary.json`).
#[derive(Debug, Clone)]
pub struct Reproduction {
    /// The settings, with the model the gait file records.
    pub settings: PaperSettings,
    /// The gait file, as reported.
    pub gait_path: String,
    /// The model's name.
    pub model: String,
    /// The observer's ν2.
    pub nu2: f64,
    /// Statistics of the four runs (nominal/NDOB × no push/push), over the push window 2–7 s.
    pub runs: Vec<RunStats>,
    /// The paper's identities on the NDOB runs.
    pub identities: Identities,
    /// The NDOB run with the push under each jump map.
    pub jump_maps: Vec<JumpMapStats>,
    /// Wall-clock time of the simulations, s.
    pub compute_seconds: f64,
}

/// The files of the four runs, in the order of [`crate::analysis::paper::paper_scenarios`].
pub const RUN_FILES: [&str; 4] = [
    "nominal_no_push",
    "nominal_push",
    "ndob_push",
    "ndob_no_push",
];

const GREEN: RGBColor = RGBColor(0, 150, 60);
const BLACK: RGBColor = RGBColor(0, 0, 0);
const BLUE: RGBColor = RGBColor(30, 80, 200);

/// Run the paper's experiment with `settings` (the model is the one the gait file records)
/// and write everything into `out` (created if missing).
pub fn reproduce(out: &Path, settings: &PaperSettings) -> Result<Reproduction, ReproduceError> {
    settings
        .check()
        .map_err(|(setting, message)| ReproduceError::Setting { setting, message })?;
    let (file, path) = crate::gait::builtin::load(&settings.gait, &settings.gait)?;
    let model_source = file.model_source(&path);
    let AnyModel::N5(model) = AnyModel::load(&model_source)? else {
        return Err(ReproduceError::NotFiveLink {
            path,
            model: file.gait.model,
        });
    };
    let settings = PaperSettings {
        model: model_source,
        ..settings.clone()
    };
    // The folder is checked before the runs; the files appear in it together at the end.
    let mut dir = OutputDir::create(out)?;
    let t0 = std::time::Instant::now();
    let (runs, identities, ndob) = run_paper::<5>(&settings)?;
    let jump_maps = compare_jump_maps::<5>(&settings)?;
    let compute_seconds = t0.elapsed().as_secs_f64();
    let located = |p: &Path, e: std::io::Error| dir.located(OutputError::file(p, e));
    for (run, f) in runs.iter().zip(RUN_FILES) {
        let p = dir.file(&format!("{f}.csv"));
        write_timeseries(&p, &model.joint_names, &run.result).map_err(|e| located(&p, e))?;
        let p = dir.file(&format!("{f}_impacts.csv"));
        write_impacts(&p, &model.joint_names, &run.result).map_err(|e| located(&p, e))?;
    }
    // The NDOB run with the push, animated (the arrows default to the hip, where it acts).
    let anim = frames(
        &model,
        &runs[2].result,
        None,
        true,
        30.0,
        "Section VI: RABBIT, NDOB (ε = 0.1), the paper's push at the hip",
    );
    let p = dir.file("animation.html");
    write_html(&p, &anim).map_err(|e| located(&p, e))?;
    let rep = Reproduction {
        settings,
        gait_path: path,
        model: model.name.clone(),
        nu2: ndob.nu2,
        runs: runs.iter().map(|r| r.stats.clone()).collect(),
        identities,
        jump_maps,
        compute_seconds,
    };
    let summary = serde_json::json!({
        "model": rep.model,
        "gait": rep.gait_path,
        "settings": rep.settings,
        "nu2": rep.nu2,
        "runs": rep.runs,
        "identities": rep.identities,
        "jump_maps": rep.jump_maps,
        "compute_seconds": rep.compute_seconds,
    });
    let p = dir.file("summary.json");
    write_json(&p, &summary).map_err(|e| located(&p, e))?;
    let results: Vec<_> = runs.iter().map(|r| &r.result).collect();
    write_figure(&dir.file("fig5"), &fig5(results[2]), (3, 1), (900, 1000))
        .map_err(|e| dir.located(e))?;
    write_figure(&dir.file("fig6"), &fig6(&results), (1, 2), (1400, 600))
        .map_err(|e| dir.located(e))?;
    dir.commit()?;
    Ok(rep)
}

/// Fig. 5: ‖u‖, ‖y‖ and ‖e_d‖ of the NDOB run with the push.
fn fig5(r: &crate::sim::SimResult<5>) -> [Panel; 3] {
    let series = |f: &dyn Fn(&Sample<5>) -> f64| Series {
        label: "NDOB, push".to_string(),
        color: BLACK,
        points: r.samples.iter().map(|s| (s.t, f(s))).collect(),
    };
    let panel = |title: &str, y: &str, s: Series| Panel {
        title: title.into(),
        x_label: "t (s)".into(),
        y_label: y.into(),
        series: vec![s],
        shade: Some((2.0, 7.0)),
        marks: Vec::new(),
        log: (false, false),
    };
    [
        panel("(a) motor torques", "‖u‖ (N·m)", series(&|s| s.u.norm())),
        panel(
            "(b) output tracking error",
            "‖y‖ (rad)",
            series(&|s| s.y.norm()),
        ),
        panel(
            "(c) disturbance tracking error",
            "‖e_d‖ (N·m)",
            series(&|s| (s.dhat - s.d).norm()),
        ),
    ]
}

/// Fig. 6: projected phase portraits θ vs θ̇ (curves break at impacts: the jump is not a
/// trajectory), with the point where a run stops walking marked.
fn fig6(runs: &[&crate::sim::SimResult<5>]) -> [Panel; 2] {
    let phase = |i: usize, label: &str, color| {
        let mut points = Vec::new();
        let mut step = 0;
        for s in &runs[i].samples {
            if s.step != step {
                points.push((f64::NAN, f64::NAN));
                step = s.step;
            }
            points.push((s.theta, s.theta_dot));
        }
        Series {
            label: label.to_string(),
            color,
            points,
        }
    };
    let fall_mark = |i: usize| -> Vec<(f64, f64, String)> {
        let r = runs[i];
        match (r.fall_time, r.samples.last()) {
            (Some(t), Some(s)) => vec![(
                s.theta,
                s.theta_dot,
                format!("   stops walking at {t:.2} s"),
            )],
            _ => Vec::new(),
        }
    };
    let panel = |title: &str, series, marks| Panel {
        title: title.into(),
        x_label: "θ (rad)".into(),
        y_label: "θ̇ (rad/s)".into(),
        series,
        shade: None,
        marks,
        log: (false, false),
    };
    [
        panel(
            "(a) nominal, no push vs NDOB, push",
            vec![
                phase(2, "NDOB, push", BLACK),
                phase(0, "nominal, no push", GREEN),
            ],
            fall_mark(2),
        ),
        panel(
            "(b) nominal, no push vs nominal, push",
            vec![
                phase(1, "nominal, push", BLUE),
                phase(0, "nominal, no push", GREEN),
            ],
            fall_mark(1),
        ),
    ]
}
