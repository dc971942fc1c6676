//! Build a scenario in code, run it, and read the trajectory and summary — the library side of
//! `hzd-ndob run`. Run with `cargo run --release --example scenario`.

use hzd_ndob::scenario::Scenario;
use hzd_ndob::with_model;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // The same TOML a scenario file holds (here: the paper's push with the hybrid NDOB, and a
    // second, phase-timed shove at mid-stance of step 20).
    let text = r#"
        name = "from-code"
        duration = 15.0
        [model]
        name = "rabbit"
        [gait]
        file = "rabbit"
        [observer]
        kind = "hybrid"
        eps = 0.1
        [[disturbance]]
        kind = "force"
        frame = "hip"
        profile = { kind = "trapezoid", start = 2.0, full = 3.0, hold_end = 6.0, end = 7.0, magnitude = -10.0 }
        [[disturbance]]
        kind = "force"
        frame = "hip"
        profile = { kind = "trapezoid", start = 0.0, full = 0.05, hold_end = 0.1, end = 0.15, magnitude = 6.0 }
        onset = { step = 20, phase = 0.5 }
    "#;
    // Every check happens here: a typo would be an error naming its line and key.
    let sc = Scenario::parse(text, "<example>")?;
    with_model!(sc.model(), m => {
        let run = sc.run(m)?;
        let r = &run.result;
        println!(
            "{}: {} steps, {:.3} m, fell: {}; RMS ‖e_d‖ while pushed {:.3}",
            sc.name(), r.steps, r.distance, r.fell, run.stats.rms_ed_during_push
        );
        println!("the second push started at t = {:?} s", r.onsets[1]);
        // The recorded trajectory (200 Hz by default): the estimate against the truth.
        if let Some(s) = r.samples.iter().find(|s| s.t >= 4.0) {
            println!("at t = {:.2} s: d = {:.3?}, d̂ = {:.3?}", s.t, s.d.as_slice(), s.dhat.as_slice());
        }
    });
    Ok(())
}
