//! `hzd-ndob gait design|analyze`.

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use hzd_ndob::analysis::ground::{ground_margins, GroundChoice, GroundMargins};
use hzd_ndob::gait::design::{check, design, DesignSettings};
use hzd_ndob::gait::start::first_gait;
use hzd_ndob::gait::*;
use hzd_ndob::limits;
use hzd_ndob::model::*;
use hzd_ndob::observer::JumpMap;
use hzd_ndob::output::report::{gait_report, MapSettings};
use hzd_ndob::with_model;
use serde_json::json;

#[derive(Subcommand)]
pub enum GaitCommand {
    /// Design a gait by optimisation (SLSQP) on the zero-dynamics orbit.
    Design(DesignArgs),
    /// Report a gait: invariance, zero dynamics, orbit, Poincaré eigenvalues, push limits.
    Analyze(AnalyzeArgs),
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
pub struct DesignArgs {
    /// Built-in model name or model file.
    #[arg(long, default_value = "rabbit")]
    pub(super) model: String,
    /// Target average speed, m/s.
    #[arg(long, default_value_t = 0.75, value_parser = |s: &str| limits::SPEED.parse(s))]
    pub(super) speed: f64,
    /// The same as --sustained-push -F,0: the backward side only (N).
    #[arg(long, value_name = "F", conflicts_with = "sustained_push")]
    min_sustained_push: Option<f64>,
    /// Under sustained hip pushes from BACK to FWD N (e.g. -10,10) the orbit must exist and the
    /// ground carry it (normal force, friction within --friction-fraction of μ).
    #[arg(long, value_name = "BACK,FWD", value_parser = parse_range, allow_hyphen_values = true)]
    pub(super) sustained_push: Option<[f64; 2]>,
    /// Friction may use at most this fraction of μ (during the step, at impact, under pushes).
    #[arg(long, default_value_t = 0.9)]
    friction_fraction: f64,
    /// Bézier degree (with the built-in starting gaits).
    #[arg(long, default_value_t = 5)]
    degree: usize,
    /// Start from this gait file instead of the built-in starting gait.
    #[arg(long)]
    start: Option<String>,
    /// Swing-foot clearance required at mid-step, m.
    #[arg(long, default_value_t = 0.04, value_parser = |s: &str| limits::CLEARANCE.parse(s))]
    mid_clearance: f64,
    /// Do not require swing-foot clearance (straight-legged walkers).
    #[arg(long)]
    no_clearance: bool,
    /// Knees stay bent by at least this much, rad.
    #[arg(long, default_value_t = 0.05, value_parser = |s: &str| limits::KNEE_MARGIN.parse(s))]
    knee_margin: f64,
    /// Controller time constant at which the designed gait's closed loop is checked (the
    /// full-order Poincaré map), s.
    #[arg(long, default_value_t = 0.1, value_parser = |s: &str| limits::EPS_C.parse(s))]
    pub(super) eps_c: f64,
    /// SLSQP evaluations per optimiser run (the design makes a few runs).
    #[arg(long, default_value_t = 300, value_parser = parse_evaluations)]
    max_evaluations: usize,
    /// Design for a contrast on this ground (as `push-tolerance --ground`: mujoco,
    /// mujoco-<τ>, rigid or a [plant] file): with --contrast, a scan of designs whose push
    /// margins are measured there.
    #[arg(long, requires = "contrast")]
    pub(super) ground: Option<String>,
    /// The push the contrast is for, N (negative: backward): on --ground the NDOB must survive
    /// the paper's trapezoid of this magnitude plus --contrast-margin, the nominal controller
    /// not even this magnitude less it. The scan raises the sustained backward push the
    /// designs carry from |push| by --contrast-step up to --contrast-reach.
    #[arg(long, requires = "ground", value_parser = |s: &str| limits::FORCE.parse(s))]
    pub(super) contrast: Option<f64>,
    /// How far each controller's margin must be from the push, N.
    #[arg(long, default_value_t = 2.0)]
    pub(super) contrast_margin: f64,
    /// Target speeds the contrast scan designs for, comma separated, m/s [default: --speed].
    #[arg(long)]
    pub(super) speeds: Option<String>,
    /// The scan's step in the sustained backward push, N.
    #[arg(long, default_value_t = 1.0)]
    pub(super) contrast_step: f64,
    /// How far above |push| the scan's sustained backward push goes, N.
    #[arg(long, default_value_t = 12.0)]
    pub(super) contrast_reach: f64,
    /// The spacing of the grid on which a design whose bisected margins meet the contrast is
    /// checked, N (every push from |push| − margin to |push| + margin for the NDOB, to |push|
    /// for the nominal controller): a window of survival narrower than it can be missed.
    #[arg(long, default_value_t = hzd_ndob::analysis::contrast::DEFAULT_GRID)]
    pub(super) contrast_grid: f64,
    /// Write the gait file here.
    #[arg(long)]
    pub(super) out: Option<String>,
    /// Print the result as JSON.
    #[arg(long)]
    pub(super) json: bool,
}

fn parse_evaluations(s: &str) -> Result<usize, String> {
    let n: usize = s
        .trim()
        .parse()
        .map_err(|_| format!("'{s}' is not a whole number"))?;
    limits::DESIGN_EVALUATIONS.check(n as f64)?;
    Ok(n)
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
pub struct AnalyzeArgs {
    /// Gait: built-in name (rabbit, rabbit-efficient, rabbit-mujoco, rabbit-mujoco-strict, rabbit-mujoco-stiff, three-link) or a gait file.
    gait: String,
    /// Model (default: the one the gait file records).
    #[arg(long)]
    model: Option<String>,
    /// Controller time constant for the full-order Poincaré map, s.
    #[arg(long, default_value_t = 0.1, value_parser = |s: &str| limits::EPS_C.parse(s))]
    eps_c: f64,
    /// The hybrid NDOB's ε for the extended Poincaré map (Proposition 6: the robot and the
    /// observer's estimate together), s.
    #[arg(long, default_value_t = 0.1, value_parser = |s: &str| limits::OBSERVER_EPS.parse(s))]
    eps: f64,
    /// The NDOB's jump map for the extended map.
    #[arg(long, value_enum, default_value_t = JumpMap::Paper)]
    jump: JumpMap,
    /// Skip the full-order Poincaré maps (the robot's simulates 4N+1 steps; the extended
    /// one's search for the stable range of ε, a few hundred).
    #[arg(long)]
    no_poincare: bool,
    /// Also predict the push margins on these grounds, beside the rigid model's (as
    /// `push-tolerance --ground`: rigid, mujoco, mujoco-<τ> or a [plant] file; comma separated)
    /// at --eps-c, bisected to 0.1 N.
    #[arg(long)]
    ground: Option<String>,
    #[arg(long)]
    json: bool,
}

/// `BACK,FWD` in N: a backward push (≤ 0) and a forward one (≥ 0).
fn parse_range(s: &str) -> Result<[f64; 2], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let [b, f] = parts[..] else {
        return Err(format!("'{s}': give two forces, BACK,FWD (e.g. -10,10)"));
    };
    let num = |x: &str| limits::FORCE.parse(x).map_err(|e| format!("'{x}': {e}"));
    let (b, f) = (num(b)?, num(f)?);
    if b > 0.0 || f < 0.0 {
        return Err(format!(
            "'{s}': the range runs from a backward push (≤ 0) to a forward one (≥ 0)"
        ));
    }
    Ok([b, f])
}

pub fn run(cmd: GaitCommand) -> Result<i32> {
    match cmd {
        GaitCommand::Design(a) => {
            let model = AnyModel::load(&a.model)?;
            with_model!(&model, m => design_cmd(m, &a))
        }
        GaitCommand::Analyze(a) => {
            let (file, path) = super::load_gait_file(&a.gait)?;
            let model =
                AnyModel::load(&a.model.clone().unwrap_or_else(|| file.model_source(&path)))?;
            with_model!(&model, m => analyze_cmd(m, &file, &path, &a))
        }
    }
}

fn start_gait<const N: usize>(m: &Model<N>, a: &DesignArgs) -> Result<Gait<N>> {
    if let Some(p) = &a.start {
        let (f, path) = super::load_gait_file(p)?;
        return Ok(f.to_gait(m, &path)?);
    }
    Ok(first_gait(m, a.degree)?)
}

fn design_cmd<const N: usize>(m: &Model<N>, a: &DesignArgs) -> Result<i32> {
    let max = hzd_ndob::gait::bezier::MAX_DEGREE;
    if !(3..=max).contains(&a.degree) {
        bail!(
            "--degree {}: the Bézier degree must be from 3 to {max}",
            a.degree
        );
    }
    if let Some(out) = &a.out {
        // Before the design, which takes seconds.
        hzd_ndob::output::check_writable(std::path::Path::new(out))?;
    }
    let start = start_gait(m, a)?;
    let settings = DesignSettings {
        speed: a.speed,
        mid_clearance: a.mid_clearance,
        require_clearance: !a.no_clearance,
        knee_margin: a.knee_margin,
        sustained_push: a
            .sustained_push
            .or(a.min_sustained_push.map(|f| [-f.abs(), 0.0])),
        friction_fraction: a.friction_fraction,
        max_evaluations: a.max_evaluations,
        ..DesignSettings::default()
    };
    if let Some(push) = a.contrast {
        return super::contrast_cmd::run(m, a, &start, settings, push);
    }
    let t0 = std::time::Instant::now();
    let mut r = design(m, &start, &settings)?;
    let wall = t0.elapsed().as_secs_f64();
    let cmd = design_command();
    let degree = r.gait.degree() as i64;
    if let Some(d) = r.gait.design.as_mut() {
        d.insert("command".into(), cmd.into());
        d.insert("degree".into(), degree.into());
    }
    let mut file = GaitFile::from_gait(&r.gait);
    file.record_model_source(&a.model, a.out.as_deref().unwrap_or("./gait.toml"));
    let text = file.to_toml();
    let closed_loop = closed_loop(m, &r.gait, a.eps_c)?;
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(
                &json!({"metrics": r.metrics, "violations": r.violations, "status": r.status, "evaluations": r.evaluations, "wall_seconds": wall, "closed_loop": closed_loop})
            )?
        );
    } else if !r.metrics.speed.is_finite() {
        // No orbit anywhere the optimiser looked: no speed, cost or torques to report.
        println!(
            "found no walking gait for {} in {:.2} s ({} evaluations): the gaits tried have no periodic orbit",
            m.name, wall, r.evaluations
        );
        println!("  optimiser: {}", r.status);
    } else {
        if r.violations.is_empty() {
            println!(
                "designed a {} gait at {:.4} m/s in {:.2} s ({} evaluations)",
                m.name, r.metrics.speed, wall, r.evaluations
            );
        } else {
            println!(
                "found no feasible {} gait in {:.2} s ({} evaluations); the point kept walks at {:.4} m/s",
                m.name, wall, r.evaluations, r.metrics.speed
            );
        }
        println!("  optimiser: {}", r.status);
        println!(
            "  cost ∫‖u‖²dt/L = {:.2}, peak torques {:.1?} N·m, δ²_zero = {:.4}",
            r.metrics.cost, r.metrics.peak_torque, r.metrics.delta2_zero
        );
        if let Some(c) = &closed_loop {
            println!("  closed loop: {}", c.words());
        }
    }
    if !r.violations.is_empty() {
        bail!("the design is not feasible: {}", r.violations.join("; "));
    }
    write_gait(a, &text)?;
    let _ = check(m, &r.gait, &settings)?;
    Ok(0)
}

/// The command that designed a gait, as its `[design]` table records it (without `--out` and
/// `--json`).
pub(super) fn design_command() -> String {
    let command: Vec<String> = std::env::args().skip(1).filter(|x| x != "--json").collect();
    let mut cmd = format!("hzd-ndob {}", command.join(" "));
    if let Some(i) = cmd.find(" --out") {
        cmd.truncate(i);
    }
    cmd
}

/// Write a designed gait's text to `--out` (atomically), or print it.
pub(super) fn write_gait(a: &DesignArgs, text: &str) -> Result<()> {
    if let Some(out) = &a.out {
        hzd_ndob::output::write_atomic(std::path::Path::new(out), |w| {
            std::io::Write::write_all(w, text.as_bytes())
        })
        .with_context(|| format!("writing {out}"))?;
        if !a.json {
            println!("wrote {out}");
        }
    } else if !a.json {
        print!("{text}");
    }
    Ok(())
}

/// The designed gait's closed-loop stability at `eps_c` (`None` without an orbit).
fn closed_loop<const N: usize>(
    m: &Model<N>,
    gait: &Gait<N>,
    eps_c: f64,
) -> Result<Option<hzd_ndob::analysis::poincare::ClosedLoopStability>> {
    Ok(hzd_ndob::analysis::poincare::closed_loop_of(
        m, gait, eps_c,
    )?)
}

/// The push margins of the analysed gait on the rigid model and on `grounds`, at `--eps-c`.
fn ground_margins_of(
    a: &AnalyzeArgs,
    file: &GaitFile,
    path: &str,
    grounds: &str,
) -> Result<Vec<GroundMargins>> {
    let mut list =
        GroundChoice::parse_list(grounds).map_err(|e| anyhow::anyhow!("--ground: {e}"))?;
    if !list.iter().any(GroundChoice::is_rigid) {
        list.insert(0, GroundChoice::rigid());
    }
    let model = a.model.clone().unwrap_or_else(|| file.model_source(path));
    let models = hzd_ndob::scenario::ModelCache::default();
    let base = hzd_ndob::analysis::tolerance::tolerance_scenario(&model, &a.gait, &models)?;
    Ok(ground_margins(
        &base,
        &models,
        &list,
        &[a.eps_c],
        0.1,
        60.0,
        None,
    )?)
}

/// The margins in a line per ground.
fn print_margins(eps_c: f64, margins: &[GroundMargins]) {
    println!("  largest trapezoid hip push survived (2→3 s, held to 6 s, 0 at 7 s; 15 s runs; ε_c = {eps_c}), backward / forward:");
    for g in margins {
        let u = &g.unpushed;
        let walk = match (u.walks, u.speed, u.step_time) {
            (true, Some(v), Some(t)) => format!("walks {v:.3} m/s, step {t:.3} s"),
            _ => format!(
                "does not walk unpushed ({})",
                u.why.as_deref().unwrap_or("fell")
            ),
        };
        let sides: Vec<String> = g
            .rows
            .iter()
            .map(|r| {
                let label = hzd_ndob::analysis::tolerance::label(&r.observer);
                format!("{label} {:.1} / {:.1} N", r.backward, r.forward)
            })
            .collect();
        println!("    {:<14} {walk}; {}", g.ground, sides.join(", "));
    }
}

fn analyze_cmd<const N: usize>(
    m: &Model<N>,
    file: &GaitFile,
    path: &str,
    a: &AnalyzeArgs,
) -> Result<i32> {
    let maps = MapSettings {
        eps_c: a.eps_c,
        eps: a.eps,
        jump: a.jump,
        poincare: !a.no_poincare,
    };
    let r = gait_report(m, file, path, maps)?;
    let margins = match &a.ground {
        None => None,
        Some(g) => Some(ground_margins_of(a, file, path, g)?),
    };
    let (defect, metrics, back, fwd, violations) = (
        r.invariance_defect,
        &r.metrics,
        r.sustained_push_backward,
        r.sustained_push_forward,
        &r.violations,
    );
    let mut v = serde_json::to_value(&r)?;
    if let Some(g) = &margins {
        v["ground_margins"] = serde_json::to_value(g)?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(0);
    }
    println!("gait {path} for model {}", m.name);
    println!("  hybrid invariance defect   {defect:.2e}");
    println!(
        "  θ⁺ = {:.5} rad, θ⁻ = {:.5} rad",
        r.theta_plus, r.theta_minus
    );
    println!(
        "  δ²_zero = {:.5}, V_zero(θ⁻) = {:.4} J, ζ* = {:.4} J, orbit exists: {}",
        r.delta2_zero, r.v_zero_minus, r.zeta_star, r.orbit_exists
    );
    println!(
        "  step time {:.5} s, step length {:.5} m, speed {:.5} m/s",
        r.step_time, r.step_length, r.speed
    );
    println!("  peak torque per joint {:.2?} N·m", metrics.peak_torque);
    println!("  min normal force {:.2} N, max friction ratio {:.4} (μ = {}), impact friction ratio {:.4}", metrics.min_normal_force, metrics.max_friction_ratio, m.mu, metrics.impact_friction_ratio);
    println!(
        "  swing-foot clearance: min {:.4} m over 0.1 ≤ s ≤ 0.9, {:.4} m at mid-step",
        metrics.min_clearance, metrics.mid_clearance
    );
    println!("  cost ∫‖u‖²dt / step length = {:.2}", metrics.cost);
    println!(
        "  restricted Poincaré eigenvalue δ²_zero = {:.5}",
        r.delta2_zero
    );
    if let (Some(eig), Some(radius)) = (&r.full_order_poincare_eigenvalues, r.spectral_radius) {
        let list: Vec<String> = eig
            .iter()
            .map(|[re, im]| {
                if im.abs() > 1e-9 {
                    format!("{re:.4}{im:+.4}i")
                } else {
                    format!("{re:.4}")
                }
            })
            .collect();
        println!(
            "  full-order Poincaré eigenvalues (ε_c = {}): {}",
            a.eps_c,
            list.join(", ")
        );
        println!("    (spectral radius {radius:.5}; one ≈ 0 is the time-shift direction)");
        if r.closed_loop_stable == Some(false) {
            let range = match r.stable_eps_c_below {
                Some(e) => format!("it is stable for ε_c up to {e:.4} s (--eps-c to analyse there; a scenario's controller.eps_c to walk)"),
                None => format!("no ε_c down to {:.4} s makes it stable", a.eps_c / 64.0),
            };
            println!(
                "  UNSTABLE at ε_c = {}: the closed loop leaves this orbit (spectral radius {radius:.4} ≥ 1), so the robot cannot walk this gait with this controller; {range}",
                a.eps_c
            );
        }
    }
    if let Some(o) = &r.observer_stability {
        println!("  {}", o.words());
    }
    let fwd_text = if fwd.is_finite() {
        format!("{fwd:.2} N forward")
    } else {
        "no forward limit (a forward push only adds energy to the zero dynamics)".to_string()
    };
    println!("  sustained hip push with a periodic orbit: {back:.2} N backward, {fwd_text}");
    let ground = |l: &hzd_ndob::gait::sustained::GroundLimit| match l.limited_by {
        Some(c) => format!("{:.2} N (then {})", l.force, c.words()),
        None => format!("≥ {:.0} N", l.force),
    };
    println!(
        "  sustained hip push the ground carries (μ = {}): {} backward, {} forward",
        m.mu,
        ground(&r.ground_limit_backward),
        ground(&r.ground_limit_forward)
    );
    if let Some(g) = &margins {
        print_margins(a.eps_c, g);
    }
    let observer_unstable = r.observer_stability.as_ref().is_some_and(|o| !o.stable);
    if violations.is_empty() && r.closed_loop_stable == Some(false) {
        println!(
            "  the design's constraints hold, but the closed loop is unstable at ε_c = {} (above)",
            a.eps_c
        );
    } else if violations.is_empty() && observer_unstable {
        println!(
            "  the design's constraints hold, but the closed loop with the NDOB is unstable at ε = {} (above)",
            a.eps
        );
    } else if violations.is_empty() {
        println!("  all constraints hold");
    } else {
        for x in violations {
            println!("  constraint violated: {x}");
        }
    }
    Ok(0)
}
