//! Load RABBIT, evaluate its dynamics at a walking posture, and apply the impact map.
//!
//! `cargo run --release --example model_basics`

use hzd_ndob::model::*;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let AnyModel::N5(m) = AnyModel::load("rabbit")? else {
        return Err("RABBIT has five joints".into());
    };
    let mut data = Data::new(&m);
    // Legs spread by ±0.25 rad, torso upright: the swing foot touches the ground ahead.
    let q = VecN::<5>::from_column_slice(&[0.25, 0.0, -0.25, -0.25, 0.0]);
    let qd = VecN::<5>::from_column_slice(&[1.2, 0.0, -1.2, -0.5, 0.8]);
    let qdd = *forward_dynamics(&m, &mut data, &q, &qd, &m.actuation(&[0.0; 4]))?;
    println!("M(q) =\n{:.4}", data.m);
    println!("free-fall accelerations q̈ = {:.4?}", qdd.as_slice());
    let foot = swing_foot(&m, &mut data, &q);
    println!(
        "swing foot at x = {:.4} m, height = {:.2e} m",
        foot[0], foot[1]
    );
    let r = impact_map(&m, &mut data, &q, &qd)?;
    println!(
        "impulse [tangential, normal] = {:.4?} N·s",
        r.impulse.as_slice()
    );
    println!(
        "q⁺ = {:.4?}\nq̇⁺ = {:.4?}",
        r.q_plus.as_slice(),
        r.qd_plus.as_slice()
    );
    for p in r.problems() {
        println!("not a walking impact: {p}");
    }
    Ok(())
}
