//! `hzd-ndob reproduce`: the paper's push-recovery experiment (Section VI) on RABBIT.

use anyhow::{bail, Context, Result};
use clap::Args;
use hzd_ndob::analysis::paper::PaperSettings;
use hzd_ndob::limits;
use hzd_ndob::observer::{JumpMap, NdobSettings};
use hzd_ndob::output::paper::reproduce;
use hzd_ndob::output::write_json;
use hzd_ndob::sim::Integrator;
use hzd_ndob::with_model;
use serde_json::json;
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

#[derive(Args)]
pub struct ToleranceArgs {
    /// Model (built-in name or description file; default: the one each gait file records).
    #[arg(long)]
    model: Option<String>,
    /// Gaits (built-in names or files), comma separated [default: rabbit,rabbit-efficient, or
    /// the scenario's].
    #[arg(long)]
    gaits: Option<String>,
    /// A base scenario instead of the paper's: its first disturbance is the push whose
    /// magnitude is bisected (its profile's shape, frame and direction kept), its duration and
    /// plant (the floating plant too) are the runs'. Gaits given with --gaits are then built-in
    /// names or paths relative to the scenario's file.
    #[arg(long)]
    scenario: Option<String>,
    /// Controller time constants ε_c, comma separated.
    #[arg(long, default_value = "0.05,0.1,0.2")]
    eps_c: String,
    /// Bisection tolerance, N.
    #[arg(long, default_value_t = 0.1)]
    tol: f64,
    /// Search bound, N.
    #[arg(long, default_value_t = 60.0)]
    max: f64,
    /// Also write the table as JSON here.
    #[arg(long)]
    out: Option<PathBuf>,
}

/// The closed loop's stability on the base scenario's gait at each ε_c (the pinned model's
/// full-order Poincaré map).
fn closed_loop_at(
    base: &hzd_ndob::scenario::Scenario,
    eps: &[f64],
) -> Result<Vec<hzd_ndob::analysis::poincare::ClosedLoopStability>> {
    with_model!(base.model(), m => {
        let gait = base.build(m)?.gait;
        let zd = hzd_ndob::gait::analyze(m, &gait, 0.0)?;
        if !zd.exists {
            return Ok(Vec::new());
        }
        eps.iter()
            .map(|&e| Ok(hzd_ndob::analysis::poincare::closed_loop_stability(m, &gait, &zd, e)?))
            .collect()
    })
}

/// How the table names a compensation.
fn observer_label(o: &str) -> &str {
    match o {
        "none" => "nominal",
        "hybrid" => "NDOB",
        other => other,
    }
}

pub fn tolerance(a: ToleranceArgs) -> Result<i32> {
    use hzd_ndob::analysis::tolerance::{tolerance_scenario, tolerance_table};
    use hzd_ndob::scenario::ModelCache;
    let eps: Vec<f64> = a
        .eps_c
        .split(',')
        .map(|x| {
            x.trim()
                .parse::<f64>()
                .map_err(|_| anyhow::anyhow!("--eps-c: '{x}' is not a number"))
        })
        .collect::<Result<_>>()?;
    for &e in &eps {
        limits::EPS_C
            .check(e)
            .map_err(|m| anyhow::anyhow!("--eps-c: {m}"))?;
    }
    if !(a.tol > 0.0 && a.max > a.tol && a.max <= hzd_ndob::disturbance::MAX_DISTURBANCE) {
        bail!(
            "--tol must be positive and below --max, --max at most {}",
            hzd_ndob::disturbance::num(hzd_ndob::disturbance::MAX_DISTURBANCE)
        );
    }
    if let Some(out) = &a.out {
        // Before the runs.
        hzd_ndob::output::check_writable(out)?;
    }
    let t0 = std::time::Instant::now();
    let mut all = Vec::new();
    match &a.scenario {
        None => println!("largest trapezoid hip push survived (2→3 s, held to 6 s, 0 at 7 s; 15 s runs), bisection to {} N:", a.tol),
        Some(p) => println!("largest magnitude of {p}'s first disturbance survived, bisection to {} N:", a.tol),
    }
    println!(
        "{:<20} {:>6} {:<8} {:>10} {:<16} {:>10} {:<16} {:>5}",
        "gait", "ε_c", "control", "backward", "ended by", "forward", "ended by", "runs"
    );
    let models = ModelCache::default();
    let given = match &a.scenario {
        None => None,
        Some(p) => {
            let sc = hzd_ndob::scenario::Scenario::read(p)?;
            if sc.file.disturbances.is_empty() {
                bail!("--scenario {p}: it has no [[disturbance]]: the first one is the push the search varies");
            }
            Some(sc)
        }
    };
    let gaits = match (&a.gaits, &given) {
        (Some(g), _) => g.clone(),
        (None, Some(sc)) => sc.file.gait.file.clone(),
        (None, None) => "rabbit,rabbit-efficient".into(),
    };
    for g in gaits.split(',') {
        let (base, path) = match &given {
            None => {
                let (file, path) = super::load_gait_file(g.trim())?;
                let model = a.model.clone().unwrap_or_else(|| file.model_source(&path));
                (tolerance_scenario(&model, g.trim(), &models)?, path)
            }
            Some(sc) => {
                let base = sc.derive(
                    |f| {
                        f.gait.file = g.trim().to_string();
                        f.output.rate = 0.0;
                        if let Some(m) = &a.model {
                            f.model = Some(hzd_ndob::scenario::ModelSection { name: m.clone() });
                        }
                    },
                    &models,
                )?;
                let path = base.gait_path();
                (base, path)
            }
        };
        let rows = tolerance_table(&base, &eps, a.tol, a.max)?;
        let stability = closed_loop_at(&base, &eps)?;
        for r in &rows {
            let cap = |v: f64| {
                if v >= a.max {
                    format!("≥ {}", a.max)
                } else {
                    format!("{v:.1} N")
                }
            };
            // The rule that ended the weakest push not survived ("—" if the bound was).
            let why = |e: &Option<hzd_ndob::analysis::tolerance::Ending>| {
                e.as_ref().map_or("—", |e| e.kind)
            };
            println!(
                "{:<20} {:>6} {:<8} {:>10} {:<16} {:>10} {:<16} {:>5}",
                g.trim(),
                r.eps_c,
                observer_label(&r.observer),
                cap(r.backward),
                why(&r.backward_ended_by),
                cap(r.forward),
                why(&r.forward_ended_by),
                r.runs
            );
            let check = match stability.iter().find(|c| c.eps_c == r.eps_c) {
                Some(c) if !c.stable => format!("the closed loop is {}", c.words()),
                _ => format!(
                    "`hzd-ndob gait analyze {} --eps-c {}` reports the closed loop's spectral radius and the stable ε_c",
                    g.trim(),
                    r.eps_c
                ),
            };
            if r.backward == 0.0 && r.forward == 0.0 {
                println!(
                    "  no push survived either way: the robot does not walk 15 s unpushed at ε_c = {} ({}); is its closed loop stable there? {check}",
                    r.eps_c,
                    why(&r.backward_ended_by)
                );
            } else {
                for (side, v, e) in [
                    ("backward", r.backward, &r.backward_ended_by),
                    ("forward", r.forward, &r.forward_ended_by),
                ] {
                    if v == 0.0 {
                        println!(
                            "  {side}: even a {:.2} N push ends the walk ({}); on an unstable closed loop any disturbance grows: {check}",
                            e.as_ref().map_or(a.tol, |e| e.force.abs()),
                            why(e)
                        );
                    }
                }
            }
        }
        for c in &stability {
            println!("  {}: closed loop (rigid model) {}", g.trim(), c.words());
        }
        all.push(json!({"gait": path, "rows": rows, "closed_loop": stability}));
    }
    println!("computed in {:.1} s", t0.elapsed().as_secs_f64());
    if let Some(out) = &a.out {
        write_json(
            out,
            &json!({"tolerance": a.tol, "max": a.max, "tables": all}),
        )
        .with_context(|| format!("writing {}", out.display()))?;
    }
    Ok(0)
}
