//! The paper's push at the hip, with and without the hybrid NDOB, on the shipped gait.
//!
//! `cargo run --release --example push_recovery`

use hzd_ndob::control::Controller;
use hzd_ndob::disturbance::{Disturbance, Profile};
use hzd_ndob::gait::{analyze, builtin, GaitFile};
use hzd_ndob::model::AnyModel;
use hzd_ndob::observer::{nu2_over_gait, JumpMap, Ndob};
use hzd_ndob::sim::{simulate_loop, Compensation, LoopConfig, SimSettings};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let AnyModel::N5(m) = AnyModel::load("rabbit")? else {
        return Err("RABBIT has five joints".into());
    };
    let gait = GaitFile::parse(builtin::gait_text("rabbit").ok_or("no gait")?, "rabbit")?
        .to_gait(&m, "rabbit")?;
    let zd = analyze(&m, &gait, 0.0)?;
    let ctrl = Controller::from_time_constant(0.1)?;
    let push = Disturbance::horizontal_force(&m, "hip", Profile::paper_push(-10.0))?;
    let ndob = Ndob::new(0.1, nu2_over_gait(&m, &gait), JumpMap::Paper)?;
    for (name, compensation) in [
        ("nominal", Compensation::None),
        ("NDOB", Compensation::Ndob(ndob)),
    ] {
        let cfg = LoopConfig {
            plant: None,
            noise: None,
            compensation,
            disturbances: vec![push.clone()],
            clock: None,
        };
        cfg.validate()?;
        let settings = SimSettings {
            duration: 15.0,
            ..SimSettings::default()
        };
        let r = simulate_loop(
            &m,
            &gait,
            &ctrl,
            &cfg,
            &zd.orbit_start().0,
            &zd.orbit_start().1,
            &settings,
            zd.step_time,
        );
        match (&r.fall_reason, r.fall_time) {
            (Some(why), Some(t)) => println!("{name}: fell at {t:.3} s: {why}"),
            _ => println!("{name}: walked {} steps, {:.2} m", r.steps, r.distance),
        }
    }
    Ok(())
}
