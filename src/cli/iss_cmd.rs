//! `hzd-ndob iss-study`: Theorem 1 numerically — the ultimate bound of the distance to the
//! orbit against the size of hip pushes of several shapes, for the nominal controller, every
//! observer and the ideal compensation; the gains and where the linear region ends
//! (docs/theory.md, "Theorem 1 numerically").

use anyhow::{anyhow, Context, Result};
use clap::Args;
use hzd_ndob::analysis::iss::{iss_study, Family, IssRow, IssSettings, IssStudy, CONTROLLERS};
use hzd_ndob::limits;
use hzd_ndob::model::Model;
use hzd_ndob::output::plots::{write_figure, Panel, Series};
use hzd_ndob::output::write_json;
use hzd_ndob::with_model;
use plotters::style::RGBColor;
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct IssArgs {
    /// Output directory: iss-study.csv, iss-study.json, iss-study.{png,svg}.
    #[arg(long, default_value = "out/iss-study")]
    out: PathBuf,
    /// Gait (built-in name or file).
    #[arg(long, default_value = "rabbit")]
    gait: String,
    /// Model (default: the one the gait file records).
    #[arg(long)]
    model: Option<String>,
    /// Push families, comma separated: constant-backward, constant-forward, sinusoid-<f Hz>,
    /// random-<seed> [default: constant-backward,constant-forward,sinusoid-0.5,sinusoid-1,
    /// sinusoid-2,sinusoid-4,random-1].
    #[arg(long)]
    families: Option<String>,
    /// Push amplitudes, N, comma separated, ascending [default: 0.25 to 64 by factors of 2].
    #[arg(long)]
    amplitudes: Option<String>,
    /// Length of each run, s (the bound is taken over its second half).
    #[arg(long, default_value_t = 20.0, value_parser = |s: &str| limits::DURATION.parse(s))]
    duration: f64,
    /// Observer ε, s.
    #[arg(long, default_value_t = 0.1, value_parser = |s: &str| limits::OBSERVER_EPS.parse(s))]
    eps: f64,
    /// Controller time constant ε_c, s.
    #[arg(long, default_value_t = 0.1, value_parser = |s: &str| limits::EPS_C.parse(s))]
    eps_c: f64,
}

fn settings(a: &IssArgs) -> Result<IssSettings> {
    let mut s = IssSettings {
        duration: a.duration,
        eps: a.eps,
        eps_c: a.eps_c,
        ..IssSettings::default()
    };
    if let Some(f) = &a.families {
        s.families = (f.split(','))
            .map(|w| Family::parse(w).map_err(|e| anyhow!("--families: {e}")))
            .collect::<Result<_>>()?;
    }
    if let Some(list) = &a.amplitudes {
        s.amplitudes = (list.split(','))
            .map(|x| {
                (x.trim().parse::<f64>())
                    .map_err(|_| anyhow!("--amplitudes: '{}' is not a number", x.trim()))
            })
            .collect::<Result<_>>()?;
    }
    Ok(s)
}

pub fn run(a: IssArgs) -> Result<i32> {
    let settings = settings(&a)?;
    let (file, path) = super::load_gait_file(&a.gait)?;
    let model = hzd_ndob::model::AnyModel::load(
        &a.model.clone().unwrap_or_else(|| file.model_source(&path)),
    )?;
    // The folder is checked before the runs; the files appear in it together at the end.
    let mut dir = hzd_ndob::output::OutputDir::create(&a.out)?;
    let t0 = std::time::Instant::now();
    let study = with_model!(&model, m => study_of(m, &file, &path, &settings))?;
    let compute = t0.elapsed().as_secs_f64();
    print_study(&study, &a.gait);
    write_csv(&dir.file("iss-study.csv"), &study.rows)
        .with_context(|| format!("writing {}", a.out.join("iss-study.csv").display()))?;
    write_json(&dir.file("iss-study.json"), &study)
        .with_context(|| format!("writing {}", a.out.join("iss-study.json").display()))?;
    let panels = panels(&study);
    let cols = panels.len().min(4);
    let rows = panels.len().div_ceil(cols);
    write_figure(
        &dir.file("iss-study"),
        &panels,
        (rows, cols),
        (450 * cols as u32, 400 * rows as u32),
    )
    .map_err(|e| anyhow!(dir.located(e)))?;
    dir.commit()?;
    println!(
        "computed in {compute:.1} s ({} runs); wrote {}/iss-study.{{csv,json,png,svg}}",
        study.rows.len(),
        a.out.display()
    );
    Ok(0)
}

fn study_of<const N: usize>(
    m: &Model<N>,
    file: &hzd_ndob::gait::GaitFile,
    path: &str,
    settings: &IssSettings,
) -> Result<IssStudy> {
    let gait = file.to_gait(m, path)?;
    Ok(iss_study(m, &gait, settings)?)
}

fn print_study(study: &IssStudy, gait: &str) {
    let s = &study.settings;
    println!(
        "ultimate bound of ‖[q⁺; q̇⁺] − x*‖₂ over the second half of {} s runs from the orbit of gait {gait} (ε = {} s, ε_c = {} s), against the hip push's amplitude:",
        s.duration, s.eps, s.eps_c
    );
    println!(
        "{:<24} {:<8} {:>12} {:>14} {:>14} {:>14}",
        "family", "control", "gain per N", "per rad/s² d∥", "linear to N", "walks to N"
    );
    let n = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x}"));
    let e = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.4e}"));
    for g in &study.gains {
        println!(
            "{:<24} {:<8} {:>12} {:>14} {:>14} {:>14}",
            g.family,
            g.controller,
            e(g.slope),
            e(g.slope_tangential),
            n(g.linear_up_to),
            n(g.survives_up_to)
        );
    }
}

fn write_csv(path: &Path, rows: &[IssRow]) -> Result<()> {
    let mut out = String::from(
        "family,amplitude_n,controller,fell,fall_time_s,bound_state,bound_estimate_nm,d_tangential,d_rate_nm_per_s,d_jump_nm\n",
    );
    let n = |v: Option<f64>| v.map(|x| x.to_string()).unwrap_or_default();
    for r in rows {
        out.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{}\n",
            r.family,
            r.amplitude,
            r.controller,
            r.fell,
            n(r.fall_time),
            n(r.bound_state),
            n(r.bound_estimate),
            r.d_tangential,
            n(r.d_rate),
            r.d_jump
        ));
    }
    Ok(hzd_ndob::output::write_atomic(path, |w| {
        w.write_all(out.as_bytes())
    })?)
}

/// A panel per family: the state's ultimate bound against the amplitude (log axes), a curve per
/// controller; a run that fell ends its curve.
fn panels(study: &IssStudy) -> Vec<Panel> {
    let colors = [
        RGBColor(0, 0, 0),
        RGBColor(30, 80, 200),
        RGBColor(0, 150, 60),
        RGBColor(200, 120, 0),
        RGBColor(140, 60, 170),
        RGBColor(0, 160, 170),
        RGBColor(200, 60, 30),
    ];
    let families: Vec<String> = (study.settings.families.iter()).map(|f| f.name()).collect();
    families
        .iter()
        .map(|family| {
            let series = (CONTROLLERS.iter().zip(colors))
                .map(|(c, color)| Series {
                    label: (*c).to_string(),
                    color,
                    points: (study.rows.iter())
                        .filter(|r| &r.family == family && r.controller == *c)
                        .map(|r| (r.amplitude, r.bound_state.unwrap_or(f64::NAN)))
                        .collect(),
                })
                .collect();
            Panel {
                title: family.clone(),
                x_label: "push amplitude (N)".into(),
                y_label: "ultimate ‖x⁺ − x*‖₂".into(),
                series,
                shade: None,
                marks: Vec::new(),
                log: (true, true),
            }
        })
        .collect()
}
