//! `hzd-ndob run <scenario.toml>`: one scenario, checked completely before anything is written.

use anyhow::{Context, Result};
use clap::Args;
use hzd_ndob::model::Model;
use hzd_ndob::output::animation::{frames, push_point, write_gif, write_html};
use hzd_ndob::output::plots::write_run_figures;
use hzd_ndob::output::{
    write_floating_figures, write_floating_impacts, write_floating_timeseries, write_impacts,
    write_json, write_timeseries, OutputDir,
};
use hzd_ndob::scenario::{AnimationKind, Scenario};
use hzd_ndob::sim::Compensation;
use hzd_ndob::with_model;
use std::path::PathBuf;

#[derive(Args)]
pub struct RunArgs {
    /// The scenario file (see examples/scenarios/).
    scenario: String,
    /// Output directory (default: out/<scenario name>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

pub fn run(a: RunArgs) -> Result<i32> {
    // Every check happens here, before the output directory is touched.
    let sc = Scenario::read(&a.scenario)?;
    let model = sc.model();
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(sc.name()));
    with_model!(model, m => go(m, &sc, &out, &a))
}

fn go<const N: usize>(
    m: &Model<N>,
    sc: &Scenario,
    out: &std::path::Path,
    a: &RunArgs,
) -> Result<i32> {
    if sc.is_floating() {
        return go_floating(m, sc, out, a);
    }
    // The folder is checked before the simulation; the files appear in it together at the end.
    let mut dir = OutputDir::create(out)?;
    let t0 = std::time::Instant::now();
    let run = sc.run(m)?;
    let compute = t0.elapsed().as_secs_f64();
    let r = &run.result;
    let writing = |f: &str| format!("writing {}", out.join(f).display());
    write_timeseries(&dir.file("timeseries.csv"), &m.joint_names, r)
        .with_context(|| writing("timeseries.csv"))?;
    write_impacts(&dir.file("impacts.csv"), &m.joint_names, r)
        .with_context(|| writing("impacts.csv"))?;
    let figures = if sc.file.output.plots {
        write_run_figures(dir.staging(), &m.role_names(), r, run.push_window)
            .map_err(|e| anyhow::anyhow!("writing the figures: {}", dir.located(e)))?
    } else {
        Vec::new()
    };
    let mut written = vec!["{timeseries,impacts}.{csv,units.json}", "summary.json"];
    let anim = sc.file.output.animation;
    if anim != AnimationKind::None {
        let plant = run.built.cfg.plant_or(m);
        let observer = !matches!(run.built.cfg.compensation, Compensation::None);
        // 20 frames per second: GIF delays are whole centiseconds.
        let f = frames(
            plant,
            r,
            push_point(&run.built.cfg, plant),
            observer,
            20.0,
            &format!("{} — {} on {}", sc.name(), m.name, run.built.gait_path),
        );
        if matches!(anim, AnimationKind::Html | AnimationKind::Both) {
            write_html(&dir.file("animation.html"), &f)
                .with_context(|| writing("animation.html"))?;
            written.push("animation.html");
        }
        if matches!(anim, AnimationKind::Gif | AnimationKind::Both) {
            write_gif(&dir.file("animation.gif"), &f, (720, 360))
                .map_err(|e| anyhow::anyhow!("writing animation.gif: {}", dir.located(e)))?;
            written.push("animation.gif");
        }
    }
    let summary = run.summary(sc, m, compute);
    write_json(&dir.file("summary.json"), &summary).with_context(|| writing("summary.json"))?;
    // The previous run's figures or animation that this run does not write would sit beside
    // its outputs, showing another run: the commit removes them.
    dir.commit()?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
        return Ok(0);
    }
    let s = &run.stats;
    println!(
        "{}: {} on {}: {} steps, {:.3} m in {:.3} s ({:.4} m/s), peak ‖u‖ {:.2} N·m, RMS ‖y‖ {:.2e}, RMS ‖e_d‖ during the disturbance {:.3}",
        sc.name(),
        m.name,
        run.built.gait_path,
        r.steps,
        r.distance,
        r.t_end,
        r.average_speed,
        s.peak_torque_norm,
        s.rms_output_norm,
        s.rms_ed_during_push
    );
    match (&r.fall_reason, r.fall_time) {
        (Some(why), Some(t)) => println!("  FELL at {t:.3} s: {why}"),
        _ => println!("  walked to the end"),
    }
    println!(
        "  {} right-hand-side evaluations, computed in {:.1} ms; wrote {}/{}{}",
        r.rhs_evaluations,
        compute * 1e3,
        out.display(),
        written.join(", "),
        if figures.is_empty() {
            String::new()
        } else {
            format!(", {{{}}}.{{png,svg}}", figures.join(","))
        }
    );
    Ok(0)
}

/// A scenario on the floating plant: its time series, touch-downs, summary and figures (no
/// animation yet).
fn go_floating<const N: usize>(
    m: &Model<N>,
    sc: &Scenario,
    out: &std::path::Path,
    a: &RunArgs,
) -> Result<i32> {
    let mut dir = OutputDir::create(out)?;
    let t0 = std::time::Instant::now();
    let run = sc.run_floating(m)?;
    let compute = t0.elapsed().as_secs_f64();
    let writing = |f: &str| format!("writing {}", out.join(f).display());
    write_floating_timeseries(&dir.file("timeseries.csv"), &m.joint_names, &run.run)
        .with_context(|| writing("timeseries.csv"))?;
    write_floating_impacts(&dir.file("impacts.csv"), &run.run)
        .with_context(|| writing("impacts.csv"))?;
    let figures = if sc.file.output.plots {
        write_floating_figures(
            dir.staging(),
            &m.joint_names,
            &m.role_names(),
            &run.run,
            run.run.push_window,
        )
        .map_err(|e| anyhow::anyhow!("writing the figures: {}", dir.located(e)))?
    } else {
        Vec::new()
    };
    let summary = run.summary(sc, m, compute);
    write_json(&dir.file("summary.json"), &summary).with_context(|| writing("summary.json"))?;
    dir.commit()?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
        return Ok(0);
    }
    let r = &run.stats.run;
    println!(
        "{}: {} on {} on the floating plant: {} steps, {:.3} m in {:.3} s ({:.4} m/s), peak ‖u‖ {:.2} N·m, RMS ‖y‖ {:.2e}, RMS ‖e_d‖ during the disturbance {:.3}, feet at most {:.2} mm deep, a foot slid {:.3} s",
        sc.name(),
        m.name,
        run.gait_path,
        r.steps,
        r.distance,
        r.simulated_time,
        r.average_speed,
        run.stats.peak_torque_norm,
        run.stats.rms_output_norm,
        run.stats.rms_ed_during_push,
        run.run.max_depth * 1e3,
        run.run.slip_time
    );
    match (&r.fall_reason, r.fall_time) {
        (Some(why), Some(t)) => println!("  FELL at {t:.3} s: {why}"),
        _ => println!("  walked to the end"),
    }
    println!(
        "  {} plant evaluations, computed in {:.1} ms; wrote {}/{{timeseries,impacts}}.{{csv,units.json}}, summary.json{} (no animation for the floating plant yet)",
        r.rhs_evaluations,
        compute * 1e3,
        out.display(),
        if figures.is_empty() {
            String::new()
        } else {
            format!(", {{{}}}.{{png,svg}}", figures.join(","))
        }
    );
    Ok(0)
}
