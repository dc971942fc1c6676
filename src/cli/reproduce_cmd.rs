//! `hzd-ndob reproduce`: the paper's push-recovery experiment (Section VI) on RABBIT.

use anyhow::Result;
use clap::Args;
use hzd_ndob::analysis::paper::PaperSettings;
use hzd_ndob::limits;
use hzd_ndob::observer::{JumpMap, NdobSettings};
use hzd_ndob::output::paper::reproduce;
use hzd_ndob::sim::Integrator;
use std::path::PathBuf;

#[derive(Args)]
#[command(allow_negative_numbers = true)]
pub struct ReproduceArgs {
    /// Output directory.
    #[arg(long, default_value = "out/reproduce")]
    out: PathBuf,
    /// Gait (built-in name or file); the default is RABBIT's default gait (designed for sustained pushes both ways).
    #[arg(long, default_value = "rabbit")]
    gait: String,
    /// Push magnitude, N (negative pushes backward).
    #[arg(long, default_value_t = -10.0, value_parser = |s: &str| limits::FORCE.parse(s))]
    push: f64,
    /// Observer ε.
    #[arg(long, default_value_t = 0.1, value_parser = |s: &str| limits::OBSERVER_EPS.parse(s))]
    eps: f64,
    /// Controller time constant ε_c, s.
    #[arg(long, default_value_t = 0.1, value_parser = |s: &str| limits::EPS_C.parse(s))]
    eps_c: f64,
    /// Observer jump map at impacts.
    #[arg(long, value_enum, default_value_t = JumpMap::Paper)]
    jump: JumpMap,
    /// Swing-phase integrator: auto (DOPRI5 without the observer, the implicit–explicit ARK
    /// with it), or one of them for every run.
    #[arg(long, value_enum, default_value_t = Integrator::Auto)]
    integrator: Integrator,
}

pub fn run(a: ReproduceArgs) -> Result<i32> {
    let settings = PaperSettings {
        gait: a.gait.clone(),
        push: a.push,
        eps_c: a.eps_c,
        observer: NdobSettings {
            eps: a.eps,
            jump: a.jump,
        },
        integrator: a.integrator,
        ..PaperSettings::default()
    };
    let rep = reproduce(&a.out, &settings)?;
    let (path, ids, jumps, compute) = (
        &rep.gait_path,
        &rep.identities,
        &rep.jump_maps,
        rep.compute_seconds,
    );
    println!(
        "{}, gait {path}, push {} N at the hip (2→3 s ramp, held to 6 s, 0 at 7 s), ε = {}, ε_c = {} s, ν2 = {:.2}",
        rep.model, a.push, a.eps, a.eps_c, rep.nu2
    );
    println!(
        "{:<18} {:>6} {:>9} {:>6} {:>9} {:>9} {:>10} {:>10} {:>11}",
        "run", "fell", "fall t s", "steps", "dist m", "v m/s", "peak‖u‖", "RMS‖y‖", "RMS‖e_d‖ push"
    );
    for s in &rep.runs {
        println!(
            "{:<18} {:>6} {:>9} {:>6} {:>9.3} {:>9.4} {:>10.2} {:>10.2e} {:>11.3}",
            s.name,
            if s.run.fell { "yes" } else { "no" },
            s.run
                .fall_time
                .map(|t| format!("{t:.3}"))
                .unwrap_or_else(|| "-".into()),
            s.run.steps,
            s.run.distance,
            s.run.average_speed,
            s.peak_torque_norm,
            s.rms_output_norm,
            s.rms_ed_during_push
        );
    }
    for s in &rep.runs {
        if let Some(why) = &s.run.fall_reason {
            println!("  {}: {why}", s.name);
        }
    }
    println!(
        "identities: max‖d̂⁺ − d̂⁻‖ = {:.2e}, max‖e_d⁺ − (e_d⁻ − Δd)‖ = {:.2e}, output error dynamics (26) residual {:.2e}",
        ids.dhat_jump, ids.ed_jump, ids.output_error_dynamics
    );
    println!("jump maps (NDOB, push): ‖e_d‖ just after impacts during the push, RMS over the 50 ms after them");
    for j in jumps {
        let stats = match (j.max_ed_at_impact, j.rms_ed_after_impacts) {
            (Some(m), Some(r)) => format!("max {m:>8.3}  RMS {r:>8.3}"),
            _ => format!("{:<27}", "no impact during the push"),
        };
        println!(
            "  {:<18} {stats}  {}",
            format!("{:?}", j.jump),
            match (j.fall_time, &j.fall_reason) {
                (Some(t), Some(w)) => format!("fell at {t:.3} s: {w}"),
                _ => "walked on".to_string(),
            }
        );
    }
    println!(
        "computed in {compute:.2} s; wrote {}/{{fig5,fig6}}.{{png,svg}}, animation.html, *.csv, summary.json",
        a.out.display()
    );
    Ok(0)
}
