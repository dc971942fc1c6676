//! `hzd-ndob benchmark`: every observer (the hybrid NDOB, the generalized-momentum observer,
//! the extended-state observer, the Kalman filter) beside the nominal controller and the ideal compensation on the
//! same cases — the paper's push, model mismatch, sensor noise, quantisation, a clock with
//! delay, random pushes, a compliant ground — at a common ε and at each one's best, with push
//! tolerance and the cost per call (docs/theory.md, "The observers' benchmark").

use anyhow::{anyhow, Context, Result};
use clap::Args;
use hzd_ndob::analysis::benchmark::{
    benchmark, label, Benchmark, BenchmarkSettings, Tuning, CONTROLLERS, OBSERVERS,
};
use hzd_ndob::limits;
use hzd_ndob::output::plots::{write_figure, Panel, Series};
use hzd_ndob::output::write_json;
use plotters::style::RGBColor;
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct BenchmarkArgs {
    /// Output directory: benchmark.csv, benchmark-tuning.csv, benchmark.json,
    /// benchmark.{png,svg}.
    #[arg(long, default_value = "out/benchmark")]
    out: PathBuf,
    /// Gait (built-in name or file).
    #[arg(long, default_value = "rabbit")]
    gait: String,
    /// Model (built-in name or file).
    #[arg(long, default_value = "rabbit")]
    model: String,
    /// The common ε of every observer, s.
    #[arg(long, default_value_t = 0.1, value_parser = |s: &str| limits::OBSERVER_EPS.parse(s))]
    eps: f64,
    /// The grid of ε each observer's best is chosen from, s, comma separated.
    #[arg(long, default_value = "0.02,0.05,0.1,0.2,0.5")]
    eps_grid: String,
    /// The compliant ground of the floating-plant case (rigid, mujoco, mujoco-<τ>, a file), or
    /// `none` for no such case.
    #[arg(long, default_value = "mujoco-0.005")]
    ground: String,
    /// How many random push trains (seeds 1, 2, …).
    #[arg(long, default_value_t = 8)]
    random_runs: u64,
    /// The random pushes' amplitude, N.
    #[arg(long, default_value_t = 10.0, value_parser = |s: &str| limits::FORCE.parse(s))]
    random_amplitude: f64,
    /// Push tolerance's resolution, N.
    #[arg(long, default_value_t = 0.25)]
    tol: f64,
    /// Push tolerance's search bound, N.
    #[arg(long, default_value_t = 40.0)]
    max: f64,
    /// Controller calls timed per controller.
    #[arg(long, default_value_t = 20_000)]
    calls: usize,
}

fn settings(a: &BenchmarkArgs) -> Result<BenchmarkSettings> {
    let eps_grid = (a.eps_grid.split(','))
        .map(|x| {
            (x.trim().parse::<f64>())
                .map_err(|_| anyhow!("--eps-grid: '{}' is not a number", x.trim()))
        })
        .collect::<Result<_>>()?;
    if !(1..=1000).contains(&a.random_runs) {
        return Err(anyhow!(
            "--random-runs: {} is not in 1..=1000",
            a.random_runs
        ));
    }
    Ok(BenchmarkSettings {
        model: a.model.clone(),
        gait: a.gait.clone(),
        eps: a.eps,
        eps_grid,
        ground: (a.ground != "none").then(|| a.ground.clone()),
        random_seeds: (1..=a.random_runs).collect(),
        random_amplitude: a.random_amplitude,
        tol: a.tol,
        max: a.max,
        calls: a.calls,
    })
}

pub fn run(a: BenchmarkArgs) -> Result<i32> {
    let settings = settings(&a)?;
    settings.check()?;
    // The folder is checked before the runs; the files appear in it together at the end.
    let mut dir = hzd_ndob::output::OutputDir::create(&a.out)?;
    let t0 = std::time::Instant::now();
    let b = benchmark(&settings)?;
    let compute = t0.elapsed().as_secs_f64();
    print_benchmark(&b);
    for (name, text) in [
        ("benchmark.csv", rows_csv(&b)),
        ("benchmark-tuning.csv", tuning_csv(&b)),
    ] {
        write_text(&dir.file(name), &text)
            .with_context(|| format!("writing {}", a.out.join(name).display()))?;
    }
    write_json(&dir.file("benchmark.json"), &b)
        .with_context(|| format!("writing {}", a.out.join("benchmark.json").display()))?;
    write_figure(&dir.file("benchmark"), &panels(&b), (2, 2), (1300, 900))
        .map_err(|e| anyhow!(dir.located(e)))?;
    dir.commit()?;
    println!(
        "computed in {compute:.1} s; wrote {}/benchmark{{.csv,-tuning.csv,.json,.png,.svg}}",
        a.out.display()
    );
    Ok(0)
}

fn write_text(path: &Path, text: &str) -> Result<()> {
    Ok(hzd_ndob::output::write_atomic(path, |w| {
        w.write_all(text.as_bytes())
    })?)
}

fn opt(v: Option<f64>) -> String {
    v.map(|x| format!("{x}")).unwrap_or_default()
}

fn tuning_word(t: Tuning) -> &'static str {
    match t {
        Tuning::Common => "common",
        Tuning::Best => "best",
    }
}

fn rows_csv(b: &Benchmark) -> String {
    let mut out = String::from("case,controller,tuning,eps_s,runs,survival,steps,rms_output_rad,rms_ed_nm,rms_compensation_error_nm,peak_torque_nm,torque_noise_nm\n");
    for r in &b.rows {
        out.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{}\n",
            r.case,
            label(&r.controller),
            tuning_word(r.tuning),
            opt(r.eps),
            r.runs,
            r.survival,
            r.steps,
            r.rms_output,
            opt(r.rms_ed),
            opt(r.rms_compensation_error),
            r.peak_torque,
            opt(r.torque_noise)
        ));
    }
    out
}

fn tuning_csv(b: &Benchmark) -> String {
    let mut out = String::from("controller,eps_s,backward_n,forward_n\n");
    for p in &b.tuning {
        out.push_str(&format!(
            "{},{},{},{}\n",
            label(&p.controller),
            opt(p.eps),
            p.backward,
            p.forward
        ));
    }
    out
}

fn print_benchmark(b: &Benchmark) {
    let s = &b.settings;
    println!(
        "observers' benchmark on gait {} (common ε = {} s; best ε by backward push tolerance over {:?} s):",
        s.gait, s.eps, s.eps_grid
    );
    for (o, e) in &b.best_eps {
        println!("  best ε of {}: {e} s", label(o));
    }
    println!("push tolerance (N, backward / forward):");
    for p in &b.tuning {
        println!(
            "  {:<8} ε {:>6}  {:>6} / {:>6}",
            label(&p.controller),
            p.eps.map_or("-".into(), |e| e.to_string()),
            p.backward,
            p.forward
        );
    }
    println!(
        "{:<22} {:<8} {:<6} {:>8} {:>9} {:>10} {:>10} {:>10} {:>9}",
        "case",
        "control",
        "tuning",
        "survival",
        "RMS ‖y‖",
        "RMS e_d",
        "RMS Π_d e",
        "peak ‖u‖",
        "u noise"
    );
    let n = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.3}"));
    for r in &b.rows {
        println!(
            "{:<22} {:<8} {:<6} {:>8.3} {:>9.2e} {:>10} {:>10} {:>10.2} {:>9}",
            r.case,
            label(&r.controller),
            tuning_word(r.tuning),
            r.survival,
            r.rms_output,
            n(r.rms_ed),
            n(r.rms_compensation_error),
            r.peak_torque,
            n(r.torque_noise)
        );
    }
    for c in &b.cost {
        println!(
            "  one controller call, {}: {:.2} µs",
            label(&c.controller),
            c.micros_per_call
        );
    }
}

const COLORS: [RGBColor; 7] = [
    RGBColor(0, 0, 0),
    RGBColor(30, 80, 200),
    RGBColor(0, 150, 60),
    RGBColor(200, 120, 0),
    RGBColor(140, 60, 170),
    RGBColor(0, 160, 170),
    RGBColor(200, 60, 30),
];

/// Push tolerance against ε (backward and forward), survival and the compensation error per
/// case (common ε).
fn panels(b: &Benchmark) -> Vec<Panel> {
    let tolerance = |backward: bool| {
        let series = (OBSERVERS.iter().zip(&COLORS[1..6]))
            .map(|(o, c)| Series {
                label: label(o).into(),
                color: *c,
                points: (b.tuning.iter())
                    .filter(|p| p.controller == *o)
                    .map(|p| {
                        let v = if backward { p.backward } else { p.forward };
                        (p.eps.unwrap_or(f64::NAN), v)
                    })
                    .collect(),
            })
            .collect();
        Panel {
            title: format!(
                "push tolerance {} (nominal {} N, ideal {} N)",
                if backward { "backward" } else { "forward" },
                pick(b, "none", backward),
                pick(b, "ideal", backward)
            ),
            x_label: "observer ε (s)".into(),
            y_label: "largest push survived (N)".into(),
            series,
            log: (true, false),
            ..Panel::default()
        }
    };
    let cases: Vec<String> = {
        let mut c: Vec<String> = b.rows.iter().map(|r| r.case.clone()).collect();
        c.dedup();
        c
    };
    let x_label = (cases.iter().enumerate())
        .map(|(i, c)| format!("{} {}", i + 1, short(c)))
        .collect::<Vec<_>>()
        .join(" · ");
    let per_case = |value: &dyn Fn(&hzd_ndob::analysis::benchmark::BenchRow) -> f64| {
        (CONTROLLERS.iter().zip(COLORS))
            .map(|(k, color)| Series {
                label: label(k).into(),
                color,
                points: (cases.iter().enumerate())
                    .filter_map(|(i, c)| {
                        (b.rows.iter())
                            .find(|r| {
                                &r.case == c && r.controller == *k && r.tuning == Tuning::Common
                            })
                            .map(|r| ((i + 1) as f64, value(r)))
                    })
                    .collect(),
            })
            .collect::<Vec<_>>()
    };
    vec![
        tolerance(true),
        tolerance(false),
        Panel {
            title: "survival (common ε)".into(),
            x_label: x_label.clone(),
            y_label: "fraction walked".into(),
            series: per_case(&|r| r.survival),
            ..Panel::default()
        },
        Panel {
            title: "RMS compensation error ‖Π_d(d̂ − d)‖ (common ε)".into(),
            x_label,
            y_label: "N·m".into(),
            series: per_case(&|r| r.rms_compensation_error.unwrap_or(f64::NAN)),
            log: (false, true),
            ..Panel::default()
        },
    ]
}

fn pick(b: &Benchmark, kind: &str, backward: bool) -> f64 {
    (b.tuning.iter())
        .find(|p| p.controller == kind)
        .map_or(f64::NAN, |p| if backward { p.backward } else { p.forward })
}

/// A case's name short enough for an axis label.
fn short(case: &str) -> &str {
    match case {
        "paper push" => "paper",
        "links +20 %" => "+20 %",
        "links −20 %" => "−20 %",
        "sensor noise" => "noise",
        "1 kHz, 1 ms delay" => "delay",
        c if c.starts_with("quantisation") => "quantised",
        c if c.starts_with("random") => "random",
        c if c.starts_with("ground") => "ground",
        c => c,
    }
}
