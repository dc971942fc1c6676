//! `hzd-ndob simulate`: an undisturbed walk from the gait's periodic orbit: the paper's
//! scenario without push or observer, on the given model and gait.

use anyhow::{bail, Context, Result};
use clap::Args;
use hzd_ndob::analysis::paper::PaperSettings;
use hzd_ndob::limits;
use hzd_ndob::model::Model;
use hzd_ndob::output::{write_impacts, write_json, write_timeseries, OutputDir, RunSummary};
use hzd_ndob::scenario::{InitialKind, ModelCache, Scenario};
use hzd_ndob::with_model;
use serde_json::json;
use std::path::PathBuf;

#[derive(Args)]
#[command(allow_negative_numbers = true)]
pub struct SimArgs {
    /// Model (default: the one the gait file records).
    #[arg(long)]
    model: Option<String>,
    /// Gait: built-in name (rabbit, rabbit-efficient, rabbit-mujoco, rabbit-mujoco-strict, rabbit-mujoco-stiff, three-link) or a gait file.
    #[arg(long, default_value = "rabbit")]
    gait: String,
    /// Simulated time, s.
    #[arg(long, default_value_t = 10.0, value_parser = |s: &str| limits::DURATION.parse(s))]
    duration: f64,
    /// Controller time constant ε_c (Kp = 1/ε_c², Kd = 2/ε_c), s.
    #[arg(long, default_value_t = 0.1, value_parser = |s: &str| limits::EPS_C.parse(s))]
    eps_c: f64,
    /// Clamp torques to the model's limits.
    #[arg(long)]
    saturate: bool,
    /// Relative tolerance of the integrator.
    #[arg(long, default_value_t = 1e-8, value_parser = |s: &str| limits::RTOL.parse(s))]
    rtol: f64,
    /// Output rate of the time series, Hz.
    #[arg(long, default_value_t = 200.0, value_parser = |s: &str| limits::OUTPUT_RATE.parse(s))]
    rate: f64,
    /// Scale the initial phase rate θ̇⁺ of the orbit by this factor (1 = on the orbit).
    #[arg(long, default_value_t = 1.0, value_parser = |s: &str| limits::SPEED_FACTOR.parse(s))]
    speed_factor: f64,
    /// Directory for timeseries.csv, impacts.csv and summary.json.
    #[arg(long)]
    out: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

pub fn run(a: SimArgs) -> Result<i32> {
    // Each flag's range is checked as it is parsed (hzd_ndob::limits).
    if a.rate * a.duration > hzd_ndob::sim::MAX_SAMPLES {
        bail!(
            "--rate {} for --duration {} is {:.3e} samples, more than the {:.0e} a run may record: lower the rate or the duration",
            a.rate,
            a.duration,
            a.rate * a.duration,
            hzd_ndob::sim::MAX_SAMPLES
        );
    }
    let (file, path) = super::load_gait_file(&a.gait)?;
    let models = ModelCache::default();
    let model = a.model.clone().unwrap_or_else(|| file.model_source(&path));
    // The paper's scenario without push or observer, on this model and gait.
    let paper = PaperSettings {
        model,
        gait: a.gait.clone(),
        duration: a.duration,
        eps_c: a.eps_c,
        output_rate: a.rate,
        ..PaperSettings::default()
    }
    .scenario(&models)?;
    let sc = paper.derive(
        |f| {
            f.name = Some("simulate".into());
            f.observer = f.observer.with_kind("none");
            f.disturbances.clear();
            f.controller.saturate = a.saturate;
            f.integrator.rtol = a.rtol;
            f.integrator.atol = a.rtol * 1e-2;
            if a.speed_factor != 1.0 {
                f.initial.kind = InitialKind::Perturbed;
                f.initial.speed_factor = Some(a.speed_factor);
            }
        },
        &models,
    )?;
    with_model!(sc.model(), m => sim::<_>(m, &sc, &a))
}

fn sim<const N: usize>(m: &Model<N>, sc: &Scenario, a: &SimArgs) -> Result<i32> {
    // The folder is checked before the simulation; the files appear in it together at the end.
    let dir = a.out.as_deref().map(OutputDir::create).transpose()?;
    let t0 = std::time::Instant::now();
    let run = sc.run(m)?;
    let wall = t0.elapsed().as_secs_f64();
    let (r, path) = (&run.result, &run.built.gait_path);
    let speed = run.built.predicted_speed.unwrap_or(f64::NAN);
    let summary = RunSummary::of(r);
    if let Some(mut dir) = dir {
        let writing = |f: &str| format!("writing {}", dir.dir().join(f).display());
        write_timeseries(&dir.file("timeseries.csv"), &m.joint_names, r)
            .with_context(|| writing("timeseries.csv"))?;
        write_impacts(&dir.file("impacts.csv"), &m.joint_names, r)
            .with_context(|| writing("impacts.csv"))?;
        write_json(
            &dir.file("summary.json"),
            &json!({"model": m.name, "gait": path, "eps_c": a.eps_c, "predicted_speed": speed, "predicted_step_time": run.built.step_time, "run": summary}),
        )
        .with_context(|| writing("summary.json"))?;
        dir.commit()?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!(
            "{} on {path}: {} steps, {:.3} m in {:.3} s ({:.4} m/s; zero dynamics predict {:.4} m/s), {}",
            m.name,
            r.steps,
            r.distance,
            r.t_end,
            r.average_speed,
            speed,
            match (&r.fall_reason, r.fall_time) {
                (Some(why), Some(t)) => format!("FELL at {t:.3} s: {why}"),
                _ => "no fall".to_string(),
            }
        );
        println!(
            "  {} right-hand-side evaluations, {:.1} ms wall",
            r.rhs_evaluations,
            wall * 1e3
        );
        if let Some(dir) = &a.out {
            println!(
                "  wrote {}/timeseries.csv, impacts.csv, summary.json",
                dir.display()
            );
        }
    }
    Ok(0)
}
