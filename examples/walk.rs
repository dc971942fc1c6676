//! Design a RABBIT gait, check it, and walk 10 s on it.
//!
//! `cargo run --release --example walk`

use hzd_ndob::control::Controller;
use hzd_ndob::gait::design::{design, DesignSettings};
use hzd_ndob::gait::start::five_link_start;
use hzd_ndob::gait::{analyze, invariance_defect};
use hzd_ndob::model::AnyModel;
use hzd_ndob::sim::{simulate, SimSettings};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let AnyModel::N5(m) = AnyModel::load("rabbit")? else {
        return Err("RABBIT has five joints".into());
    };
    let start = five_link_start(&m, 0.2, 0.1, 0.15, 0.4, 5)?;
    let r = design(
        &m,
        &start,
        &DesignSettings {
            speed: 0.8,
            ..DesignSettings::default()
        },
    )?;
    println!(
        "designed: {:.4} m/s, cost {:.1}, violations {:?}",
        r.metrics.speed, r.metrics.cost, r.violations
    );
    println!("invariance defect {:.1e}", invariance_defect(&m, &r.gait)?);
    let zd = analyze(&m, &r.gait, 0.0)?;
    println!(
        "δ²_zero = {:.4}, step time {:.4} s, step length {:.4} m",
        zd.delta2, zd.step_time, zd.step_length
    );
    let ctrl = Controller::from_time_constant(0.1)?;
    let walk = simulate(
        &m,
        &r.gait,
        &ctrl,
        &zd.orbit_start().0,
        &zd.orbit_start().1,
        &SimSettings::default(),
        zd.step_time,
    );
    println!(
        "walked {} steps, {:.3} m, {:.4} m/s, fell: {:?}",
        walk.steps, walk.distance, walk.average_speed, walk.fall_reason
    );
    Ok(())
}
