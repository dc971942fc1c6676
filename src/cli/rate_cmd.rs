//! `hzd-ndob rate-study`: the paper's push with the controller and the NDOB on a clock, over
//! controller rates and observer discretisations (docs/sampled.md).

use anyhow::{bail, Context, Result};
use clap::Args;
use hzd_ndob::analysis::paper::PaperSettings;
use hzd_ndob::analysis::rate_study::{rate_study, RateRow, RateStudy, DEFAULT_RATES};
use hzd_ndob::limits;
use hzd_ndob::observer::Discretization;
use hzd_ndob::output::plots::{write_figure, Panel, Series};
use hzd_ndob::output::write_json;
use plotters::style::RGBColor;
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(Args)]
#[command(allow_negative_numbers = true)]
pub struct RateArgs {
    /// Output directory: rate-study.csv, rate-study.json, rate-study.{png,svg}.
    #[arg(long, default_value = "out/rate-study")]
    out: PathBuf,
    /// Gait (built-in name or file).
    #[arg(long, default_value = "rabbit")]
    gait: String,
    /// Controller rates, Hz, comma separated (default: 100 Hz to 10 kHz, 13 log-spaced).
    #[arg(long)]
    rates: Option<String>,
    /// Push magnitude, N (negative pushes backward).
    #[arg(long, default_value_t = -10.0, value_parser = |s: &str| limits::FORCE.parse(s))]
    push: f64,
    /// Observer ε.
    #[arg(long, default_value_t = 0.1, value_parser = |s: &str| limits::OBSERVER_EPS.parse(s))]
    eps: f64,
}

/// The table's name for a row's controller.
fn label(d: Option<Discretization>) -> &'static str {
    match d {
        None => "nominal",
        Some(d) => d.name(),
    }
}

pub fn run(a: RateArgs) -> Result<i32> {
    let rates: Vec<f64> = match &a.rates {
        None => DEFAULT_RATES.to_vec(),
        Some(s) => s
            .split(',')
            .map(|x| {
                x.trim()
                    .parse::<f64>()
                    .map_err(|_| anyhow::anyhow!("--rates: '{}' is not a number", x.trim()))
            })
            .collect::<Result<_>>()?,
    };
    if rates.is_empty() {
        bail!("--rates: give at least one rate (Hz)");
    }
    for &r in &rates {
        limits::CONTROLLER_RATE
            .check(r)
            .map_err(|m| anyhow::anyhow!("--rates: {m}"))?;
    }
    let (file, path) = super::load_gait_file(&a.gait)?;
    let settings = PaperSettings {
        model: file.model_source(&path),
        gait: a.gait.clone(),
        push: a.push,
        observer: hzd_ndob::observer::NdobSettings {
            eps: a.eps,
            ..Default::default()
        },
        ..PaperSettings::default()
    };
    // The folder is checked before the runs; the files appear in it together at the end.
    let mut dir = hzd_ndob::output::OutputDir::create(&a.out)?;
    let t0 = std::time::Instant::now();
    let study = rate_study(&settings, &rates)?;
    let compute = t0.elapsed().as_secs_f64();
    println!(
        "the paper's push ({} N at the hip, 2→3 s, held to 6 s, 0 at 7 s) on gait {}, 15 s runs; controller and observer (ε = {}) on a clock, torque held between samples:",
        a.push, study.gait, a.eps
    );
    println!(
        "{:>8} {:<15} {:>6} {:>9} {:>10} {:>10} {:>12}",
        "rate Hz", "controller", "fell", "fall t s", "peak‖u‖", "RMS‖y‖", "RMS‖e_d‖ push"
    );
    for r in &study.rows {
        let s = &r.stats;
        println!(
            "{:>8} {:<15} {:>6} {:>9} {:>10.2} {:>10.2e} {:>12.3}",
            r.rate,
            label(r.discretization),
            if s.run.fell { "yes" } else { "no" },
            s.run
                .fall_time
                .map(|t| format!("{t:.3}"))
                .unwrap_or_else(|| "-".into()),
            s.peak_torque_norm,
            s.rms_output_norm,
            s.rms_ed_during_push
        );
    }
    println!("lowest rate from which on the NDOB walks the push and the nominal controller stops:");
    for l in &study.lowest {
        match l.rate {
            Some(r) => println!("  {:<15} {r} Hz", l.discretization.name()),
            None => println!("  {:<15} none of the rates", l.discretization.name()),
        }
    }
    write_csv(&dir.file("rate-study.csv"), &study.rows)
        .with_context(|| format!("writing {}", a.out.join("rate-study.csv").display()))?;
    write_json(&dir.file("rate-study.json"), &study)
        .with_context(|| format!("writing {}", a.out.join("rate-study.json").display()))?;
    write_figure(
        &dir.file("rate-study"),
        &panels(&study),
        (1, 3),
        (1500, 500),
    )
    .map_err(|e| anyhow::anyhow!(dir.located(e)))?;
    dir.commit()?;
    println!(
        "computed in {compute:.1} s; wrote {}/rate-study.{{csv,json,png,svg}}",
        a.out.display()
    );
    Ok(0)
}

fn write_csv(path: &Path, rows: &[RateRow]) -> Result<()> {
    let mut out = String::from(
        "rate_hz,controller,fell,fall_time_s,fall_kind,steps,average_speed_m_s,peak_torque_norm_nm,rms_output_norm_rad,rms_ed_during_push_nm\n",
    );
    for r in rows {
        let s = &r.stats;
        out.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{}\n",
            r.rate,
            label(r.discretization),
            s.run.fell,
            s.run.fall_time.map(|t| t.to_string()).unwrap_or_default(),
            s.run.fall_kind.unwrap_or(""),
            s.run.steps,
            s.run.average_speed,
            s.peak_torque_norm,
            s.rms_output_norm,
            s.rms_ed_during_push
        ));
    }
    Ok(hzd_ndob::output::write_atomic(path, |w| {
        w.write_all(out.as_bytes())
    })?)
}

/// RMS ‖y‖, RMS ‖e_d‖ and peak ‖u‖ against the rate (log axes), a curve per controller; the
/// runs that fell are left out of the curves and marked.
fn panels(study: &RateStudy) -> Vec<Panel> {
    let colors = [
        (None, RGBColor(30, 80, 200)),
        (Some(Discretization::Exact), RGBColor(0, 0, 0)),
        (Some(Discretization::BackwardEuler), RGBColor(0, 150, 60)),
        (Some(Discretization::Euler), RGBColor(200, 60, 30)),
    ];
    let metric = |title: &str, y: &str, f: &dyn Fn(&RateRow) -> f64| {
        let mut marks = Vec::new();
        let series = colors
            .iter()
            .map(|&(d, color)| {
                // The fastest run of this controller that fell is labelled with its name.
                let fastest_fell = study
                    .rows
                    .iter()
                    .filter(|r| r.discretization == d && r.stats.run.fell)
                    .map(|r| r.rate)
                    .fold(f64::NAN, f64::max);
                let points = study
                    .rows
                    .iter()
                    .filter(|r| r.discretization == d)
                    .map(|r| {
                        // A run that fell is a cross (its statistics cover the run until the
                        // fall), not a point of the curve.
                        if r.stats.run.fell {
                            if f(r) > 0.0 {
                                let name = if r.rate == fastest_fell {
                                    format!("  {}", label(d))
                                } else {
                                    String::new()
                                };
                                marks.push((r.rate, f(r), name));
                            }
                            (f64::NAN, f64::NAN)
                        } else {
                            (r.rate, f(r))
                        }
                    })
                    .collect();
                Series {
                    label: label(d).to_string(),
                    color,
                    points,
                }
            })
            .collect();
        Panel {
            title: title.into(),
            x_label: "controller rate (Hz)".into(),
            y_label: y.into(),
            series,
            shade: None,
            marks,
            log: (true, true),
        }
    };
    vec![
        metric(
            "RMS output error (×: the run fell)",
            "RMS ‖y‖ (rad)",
            &|r| r.stats.rms_output_norm,
        ),
        metric(
            "RMS disturbance-estimate error, 2–7 s (×: fell)",
            "RMS ‖e_d‖ (N·m)",
            &|r| r.stats.rms_ed_during_push,
        ),
        metric(
            "peak torque (×: the run fell)",
            "peak ‖u‖ (N·m)",
            &|r| r.stats.peak_torque_norm,
        ),
    ]
}
