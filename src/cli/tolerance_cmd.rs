//! `hzd-ndob push-tolerance`: the largest push each controller survives, on the rigid model
//! and on the grounds given (issue 33).

use anyhow::{bail, Context, Result};
use clap::Args;
use hzd_ndob::analysis::ground::{ground_margins, GroundChoice, GroundMargins};
use hzd_ndob::analysis::poincare::ClosedLoopStability;
use hzd_ndob::analysis::tolerance::{tolerance_scenario, Ending, GridCheck, ToleranceRow};
use hzd_ndob::output::write_json;
use hzd_ndob::scenario::{ModelCache, Scenario};
use hzd_ndob::with_model;
use serde_json::json;
use std::path::PathBuf;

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
    /// Grounds to predict the margins on, comma separated, each beside the rigid model's:
    /// rigid, mujoco (MuJoCo's default contact, solref 0.02 s), mujoco-<τ> (its time constant,
    /// e.g. mujoco-0.005), or a TOML file with a scenario's [plant] table. The built-in MuJoCo
    /// grounds run as MuJoCo runs the project's MJCF: semi-implicit Euler at 0.5 ms, the
    /// observer held through each compliant impact. On a floating ground the torques are
    /// saturated at the model's limits.
    #[arg(long)]
    ground: Option<String>,
    /// Controller time constants ε_c, comma separated.
    #[arg(long, default_value = "0.05,0.1,0.2")]
    eps_c: String,
    /// Bisection tolerance, N.
    #[arg(long, default_value_t = 0.1)]
    tol: f64,
    /// Search bound, N.
    #[arg(long, default_value_t = 60.0)]
    max: f64,
    /// Also run every push of this spacing (N) up to --max, each way, and report the first
    /// push not survived and the largest survived on that grid: the bisection finds one edge,
    /// and near a fall survival need not be monotone in the push.
    #[arg(long)]
    grid: Option<f64>,
    /// Also write the table as JSON here.
    #[arg(long)]
    out: Option<PathBuf>,
}

/// The closed loop's stability on the base scenario's gait at each ε_c (the pinned model's
/// full-order Poincaré map).
fn closed_loop_at(base: &Scenario, eps: &[f64]) -> Result<Vec<ClosedLoopStability>> {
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

/// The settings, checked: the ε_c list and the grounds (the rigid model first when grounds
/// are given; `None`: the base scenario's own plant).
fn settings(a: &ToleranceArgs) -> Result<(Vec<f64>, Option<Vec<GroundChoice>>)> {
    let eps: Vec<f64> = a
        .eps_c
        .split(',')
        .map(|x| {
            x.trim()
                .parse::<f64>()
                .map_err(|_| anyhow::anyhow!("--eps-c: '{x}' is not a number"))
        })
        .collect::<Result<_>>()?;
    // The library names the settings as Python does (eps_c, tol, max); here they are flags.
    hzd_ndob::analysis::tolerance::check_search(&eps, a.tol, a.max).map_err(|e| {
        let e = e.replacen("eps_c:", "eps-c:", 1);
        let e = e.replacen("below max, max", "below --max, --max", 1);
        anyhow::anyhow!("--{e}")
    })?;
    if let Some(g) = a.grid {
        hzd_ndob::analysis::tolerance::check_grid(g, a.max)
            .map_err(|e| anyhow::anyhow!("--{}", e.replace(" max", " --max")))?;
    }
    let grounds = match &a.ground {
        None => None,
        Some(g) => Some(GroundChoice::beside_rigid(
            GroundChoice::parse_list(g).map_err(|e| anyhow::anyhow!("--ground: {e}"))?,
        )),
    };
    Ok((eps, grounds))
}

/// The base scenario of each gait (the paper's, or `--scenario`'s with the gait replaced),
/// with the gait's name as reported.
fn bases(a: &ToleranceArgs, models: &ModelCache) -> Result<Vec<(String, Scenario, String)>> {
    let given = match &a.scenario {
        None => None,
        Some(p) => {
            let sc = Scenario::read(p)?;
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
    gaits
        .split(',')
        .map(|g| {
            let g = g.trim();
            Ok(match &given {
                None => {
                    let (file, path) = super::load_gait_file(g)?;
                    let model = a.model.clone().unwrap_or_else(|| file.model_source(&path));
                    (g.to_string(), tolerance_scenario(&model, g, models)?, path)
                }
                Some(sc) => {
                    let base = sc.derive(
                        |f| {
                            f.gait.file = g.to_string();
                            f.output.rate = 0.0;
                            if let Some(m) = &a.model {
                                f.model =
                                    Some(hzd_ndob::scenario::ModelSection { name: m.clone() });
                            }
                        },
                        models,
                    )?;
                    let path = base.gait_path();
                    (g.to_string(), base, path)
                }
            })
        })
        .collect()
}

/// The rule that ended the weakest push not survived ("—" if the bound was).
fn why(e: &Option<Ending>) -> &'static str {
    e.as_ref().map_or("—", |e| e.kind)
}

/// Print one row of the table and, where a side survived nothing, why.
fn print_row(
    a: &ToleranceArgs,
    gait: &str,
    ground: &str,
    r: &ToleranceRow,
    stability: &[ClosedLoopStability],
) {
    let cap = |v: f64| {
        if v >= a.max {
            format!("≥ {}", a.max)
        } else {
            format!("{v:.1} N")
        }
    };
    println!(
        "{:<20} {:<14} {:>6} {:<8} {:>10} {:<16} {:>10} {:<16} {:>5}",
        gait,
        ground,
        r.eps_c,
        hzd_ndob::analysis::tolerance::label(&r.observer),
        cap(r.backward),
        why(&r.backward_ended_by),
        cap(r.forward),
        why(&r.forward_ended_by),
        r.runs
    );
    let check = match stability.iter().find(|c| c.eps_c == r.eps_c) {
        Some(c) if !c.stable => format!("the closed loop is {}", c.words()),
        _ => format!(
            "`hzd-ndob gait analyze {gait} --eps-c {}` reports the closed loop's spectral radius and the stable ε_c",
            r.eps_c
        ),
    };
    if r.backward == 0.0 && r.forward == 0.0 {
        println!(
            "  no push survived either way: the robot does not walk unpushed to the end at ε_c = {} ({}); is its closed loop stable there? {check}",
            r.eps_c,
            why(&r.backward_ended_by)
        );
        return;
    }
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
    for (side, g) in [("backward", &r.backward_grid), ("forward", &r.forward_grid)] {
        if let Some(g) = g {
            println!("  {}", grid_words(side, g));
        }
    }
}

/// A grid check in a line: where the first fall and the last walk are, and any windows.
fn grid_words(side: &str, g: &GridCheck) -> String {
    let n = |v: Option<f64>| v.map_or_else(|| "none".into(), |v| format!("{v} N"));
    let windows = match g.walks_above_first_fall {
        0 => "every push of the grid above it falls".to_string(),
        k => format!("{k} push(es) of the grid above it walk"),
    };
    match g.first_fall {
        None => format!(
            "{side}, every {} N: every push up to {} walks",
            g.step,
            n(g.last_walk)
        ),
        Some(_) => format!(
            "{side}, every {} N: first fall {}, last walk {} ({windows})",
            g.step,
            n(g.first_fall),
            n(g.last_walk)
        ),
    }
}

/// The unpushed walk on each ground, in a line each.
fn print_walks(gait: &str, margins: &[GroundMargins]) {
    for g in margins {
        let u = &g.unpushed;
        let pace = match (u.speed, u.step_time) {
            (Some(v), Some(t)) => format!("{v:.3} m/s, step {t:.3} s"),
            _ => format!("{} steps", u.steps),
        };
        let verdict = if u.walks {
            format!("walks unpushed at {pace}")
        } else {
            format!(
                "does not walk unpushed ({}; {pace})",
                u.why.as_deref().unwrap_or("fell")
            )
        };
        println!("  {gait} on {} ({}): {verdict}", g.ground, g.description);
    }
}

pub fn tolerance(a: ToleranceArgs) -> Result<i32> {
    let (eps, grounds) = settings(&a)?;
    if let Some(out) = &a.out {
        // Before the runs.
        hzd_ndob::output::check_writable(out)?;
    }
    let t0 = std::time::Instant::now();
    let models = ModelCache::default();
    let bases = bases(&a, &models)?;
    let header = || {
        match &a.scenario {
            None => println!("largest trapezoid hip push survived (2→3 s, held to 6 s, 0 at 7 s; 15 s runs), bisection to {} N:", a.tol),
            Some(p) => println!("largest magnitude of {p}'s first disturbance survived, bisection to {} N:", a.tol),
        }
        println!(
            "{:<20} {:<14} {:>6} {:<8} {:>10} {:<16} {:>10} {:<16} {:>5}",
            "gait",
            "ground",
            "ε_c",
            "control",
            "backward",
            "ended by",
            "forward",
            "ended by",
            "runs"
        );
    };
    let mut all = Vec::new();
    for (g, base, path) in &bases {
        let own = [GroundChoice {
            name: if base.is_floating() {
                "scenario's"
            } else {
                "rigid"
            }
            .into(),
            plant: base.file.plant,
        }];
        let margins = ground_margins(
            base,
            &models,
            grounds.as_deref().unwrap_or(&own),
            &eps,
            a.tol,
            a.max,
            a.grid,
        )?;
        let stability = closed_loop_at(base, &eps)?;
        if all.is_empty() {
            // After the first gait's runs: a ground that cannot be set up is said alone.
            header();
        }
        for m in &margins {
            for r in &m.rows {
                print_row(&a, g, &m.ground, r, &stability);
            }
        }
        print_walks(g, &margins);
        for c in &stability {
            println!("  {g}: closed loop (rigid model) {}", c.words());
        }
        all.push(json!({"gait": path, "rows": margins[0].rows, "grounds": margins, "closed_loop": stability}));
    }
    println!("computed in {:.1} s", t0.elapsed().as_secs_f64());
    if let Some(out) = &a.out {
        write_json(
            out,
            &json!({"tolerance": a.tol, "max": a.max, "grid": a.grid, "tables": all}),
        )
        .with_context(|| format!("writing {}", out.display()))?;
    }
    Ok(0)
}
