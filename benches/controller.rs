//! The controller component's per-call cost (`hzd_ndob::runtime::HzdController::step`):
//! `cargo bench --bench controller`. One call = the HZD controller (M, h, the outputs, the
//! decoupling matrix) and, with the NDOB, its exact discrete update (the action of
//! `exp(−hX⁻¹M⁻¹)`) and the projection; the calls walk along the orbit's first step at 1 kHz.

use divan::{black_box, Bencher};
use hzd_ndob::gait::{analyze, builtin, GaitFile};
use hzd_ndob::model::*;
use hzd_ndob::observer::nu2_over_gait;
use hzd_ndob::runtime::*;

fn main() {
    divan::main();
}

fn setup(ndob: bool) -> (HzdController<5>, Vec<Measurement<5>>) {
    let AnyModel::N5(m) = AnyModel::load("rabbit").unwrap() else {
        unreachable!()
    };
    let g = GaitFile::parse(builtin::gait_text("rabbit").unwrap(), "rabbit")
        .unwrap()
        .to_gait(&m, "rabbit")
        .unwrap();
    let zd = analyze(&m, &g, 0.0).unwrap();
    let s = if ndob {
        ControllerSettings::ndob(0.1, 0.1, nu2_over_gait(&m, &g)).unwrap()
    } else {
        ControllerSettings::nominal(0.1).unwrap()
    };
    let (q0, qd0) = zd.orbit_start();
    let states = (0..400)
        .map(|k| {
            let t = k as f64 * 1e-3;
            Measurement::new(t, q0 + qd0 * t, qd0)
        })
        .collect();
    (HzdController::new(&m, &g, s).unwrap(), states)
}

fn run(b: Bencher, ndob: bool) {
    let (c, states) = setup(ndob);
    b.with_inputs(|| c.clone()).bench_local_refs(|c| {
        // 400 calls per iteration; divan reports the iteration: divide by 400.
        for s in &states {
            black_box(c.step(black_box(s)).unwrap());
        }
    });
}

/// 400 calls of `u_n − Π_d d̂` with the exact discrete NDOB (÷ 400 for one call).
#[divan::bench(sample_count = 50)]
fn step_ndob_400_calls(b: Bencher) {
    run(b, true);
}

/// 400 calls of the nominal controller `u_n` (÷ 400 for one call).
#[divan::bench(sample_count = 50)]
fn step_nominal_400_calls(b: Bencher) {
    run(b, false);
}
