//! `hzd-ndob gait design --ground G --contrast F`: a gait on which, on ground G, the NDOB
//! survives the paper's trapezoid of F N with a margin and the nominal controller does not
//! (issue 33, item 3; [`hzd_ndob::analysis::contrast`]).

use super::gait_cmd::DesignArgs;
use anyhow::{bail, Result};
use hzd_ndob::analysis::contrast::{design_for_contrast, ContrastDesign, ContrastSettings};
use hzd_ndob::analysis::ground::GroundChoice;
use hzd_ndob::gait::design::DesignSettings;
use hzd_ndob::gait::{Gait, GaitFile};
use hzd_ndob::limits;
use hzd_ndob::model::Model;
use serde_json::json;

/// The scan's settings from the flags, checked.
fn settings(a: &DesignArgs, design: DesignSettings, push: f64) -> Result<ContrastSettings> {
    let ground = GroundChoice::parse(a.ground.as_deref().unwrap_or_default())
        .map_err(|e| anyhow::anyhow!("--ground: {e}"))?;
    let speeds = match &a.speeds {
        None => vec![a.speed],
        Some(list) => list
            .split(',')
            .map(|x| {
                limits::SPEED
                    .parse(x)
                    .map_err(|e| anyhow::anyhow!("--speeds: {e}"))
            })
            .collect::<Result<_>>()?,
    };
    let s = ContrastSettings {
        ground,
        push,
        margin: a.contrast_margin,
        speeds,
        eps_c: a.eps_c,
        forward: a.sustained_push.map_or(10.0, |r| r[1]),
        reach: a.contrast_reach,
        step: a.contrast_step,
        tol: 0.1,
        grid: a.contrast_grid,
        design,
    };
    // The library names the settings as Python's keywords; here they are flags.
    s.check().map_err(|e| {
        let (key, rest) = e.split_once(' ').unwrap_or((&e, ""));
        anyhow::anyhow!("--{} {rest}", key.trim_end_matches(':').replace('_', "-"))
    })?;
    Ok(s)
}

/// The scan as a table, the kept gait marked (→) and the Pareto front (*).
fn print_scan<const N: usize>(s: &ContrastSettings, r: &ContrastDesign<N>) {
    let f = s.push.abs();
    println!(
        "designs for a contrast under the paper's trapezoid of {} N on {} ({}), ε_c = {}: NDOB ≥ {} N, nominal ≤ {} N",
        s.push, s.ground.name, s.ground.words(), s.eps_c, f + s.margin, f - s.margin
    );
    println!("     speed  sustained       cost  peak u    NDOB  nominal   slack  (grid: the verdicts every {} N within the margins)", s.grid);
    for (i, c) in r.candidates.iter().enumerate() {
        let mark = match (r.chosen == Some(i), c.pareto) {
            (true, _) => "→",
            (false, true) => "*",
            _ => " ",
        };
        match &c.failed {
            Some(why) => println!(
                "  {mark} {:>6} {:>6.1},{:<4} design failed: {why}",
                c.speed, -c.sustained_backward, s.forward
            ),
            None => println!(
                "  {mark} {:>6} {:>6.1},{:<4} {:>8.1} {:>7.1} {:>7.2} {:>8.2} {:>+7.2}  {}",
                c.speed,
                -c.sustained_backward,
                s.forward,
                c.cost,
                c.peak_torque,
                c.ndob_margin,
                c.nominal_margin,
                c.slack,
                match (c.slack >= 0.0, c.exceptions.is_empty()) {
                    (false, _) => String::new(),
                    (true, true) => "grid: holds".to_string(),
                    (true, false) => format!("grid: {}", c.exceptions.join(", ")),
                }
            ),
        }
    }
    println!("  (→ kept; * on the Pareto front: faster, cheaper, larger NDOB margin, smaller nominal margin)");
}

pub fn run<const N: usize>(
    m: &Model<N>,
    a: &DesignArgs,
    start: &Gait<N>,
    design: DesignSettings,
    push: f64,
) -> Result<i32> {
    let s = settings(a, design, push)?;
    let t0 = std::time::Instant::now();
    let r = design_for_contrast(m, &a.model, start, &s)?;
    let wall = t0.elapsed().as_secs_f64();
    let (Some(i), Some(gait)) = (
        r.chosen,
        r.kept_gait(&s, &super::gait_cmd::design_command()),
    ) else {
        print_scan(&s, &r);
        bail!("no design of the scan is feasible (each says why above)");
    };
    let c = &r.candidates[i];
    let mut file = GaitFile::from_gait(&gait);
    file.record_model_source(&a.model, a.out.as_deref().unwrap_or("./gait.toml"));
    let text = file.to_toml();
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&json!({
                "ground": s.ground.name, "push": s.push, "margin": s.margin, "eps_c": s.eps_c,
                "met": r.met(), "chosen": i, "candidates": r.candidates, "wall_seconds": wall,
            }))?
        );
    } else {
        print_scan(&s, &r);
        if r.met() {
            println!(
                "kept: {} m/s, sustained -{},{} N: on {} the NDOB survives {:.2} N and the nominal controller {:.2} N (the contrast by {:+.2} N beyond the {} N asked), in {wall:.1} s",
                c.speed, c.sustained_backward, s.forward, s.ground.name, c.ndob_margin, c.nominal_margin, c.slack, s.margin
            );
        } else {
            println!(
                "no gait of the scan meets both margins; the closest kept: {} m/s, sustained -{},{} N: NDOB {:.2} N, nominal {:.2} N ({:+.2} N short); the Pareto front (*) shows what can be reached; {wall:.1} s",
                c.speed, c.sustained_backward, s.forward, c.ndob_margin, c.nominal_margin, c.slack
            );
        }
    }
    super::gait_cmd::write_gait(a, &text)?;
    Ok(0)
}
