//! Shared test helpers: the built-in models, seeded random states, an RK4 integrator, the
//! command-line binary.
#![allow(dead_code)]

use hzd_ndob::model::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub fn rabbit() -> Model<5> {
    match AnyModel::load("rabbit").expect("built-in RABBIT loads") {
        AnyModel::N5(m) => m,
        _ => panic!("RABBIT has 5 joints"),
    }
}

/// The default RABBIT gait (`models/gaits/rabbit.toml`).
pub fn shipped_gait(m: &Model<5>) -> hzd_ndob::gait::Gait<5> {
    builtin_gait(m, "rabbit")
}

/// A built-in gait by name for model `m`.
pub fn builtin_gait<const N: usize>(m: &Model<N>, name: &str) -> hzd_ndob::gait::Gait<N> {
    hzd_ndob::gait::GaitFile::parse(hzd_ndob::gait::builtin::gait_text(name).unwrap(), name)
        .unwrap()
        .to_gait(m, name)
        .unwrap()
}

pub fn three_link() -> Model<3> {
    match AnyModel::load("three-link").expect("built-in three-link loads") {
        AnyModel::N3(m) => m,
        _ => panic!("the three-link walker has 3 joints"),
    }
}

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

pub fn random_vec<const N: usize>(r: &mut ChaCha8Rng, scale: f64) -> VecN<N> {
    VecN::<N>::from_fn(|_, _| r.random_range(-scale..scale))
}

/// Classical fourth-order Runge–Kutta on `(q, q̇)` with generalised force `tau`.
pub fn rk4<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    q: &mut VecN<N>,
    qd: &mut VecN<N>,
    tau: &VecN<N>,
    dt: f64,
    steps: usize,
) {
    let mut f = |q: &VecN<N>, qd: &VecN<N>| *forward_dynamics(model, data, q, qd, tau).unwrap();
    for _ in 0..steps {
        let a1 = f(q, qd);
        let (q2, v2) = (*q + 0.5 * dt * *qd, *qd + 0.5 * dt * a1);
        let a2 = f(&q2, &v2);
        let (q3, v3) = (*q + 0.5 * dt * v2, *qd + 0.5 * dt * a2);
        let a3 = f(&q3, &v3);
        let (q4, v4) = (*q + dt * v3, *qd + dt * a3);
        let a4 = f(&q4, &v4);
        *q += dt / 6.0 * (*qd + 2.0 * v2 + 2.0 * v3 + v4);
        *qd += dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
    }
}

/// Total energy.
pub fn energy<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    q: &VecN<N>,
    qd: &VecN<N>,
) -> f64 {
    kinetic_energy(model, data, q, qd) + potential_energy(model, data, q)
}

/// The `hzd-ndob` binary, to be run in the crate's directory.
pub fn bin() -> std::process::Command {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_hzd-ndob"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

/// Run `hzd-ndob args…` to completion.
pub fn run(args: &[&str]) -> std::process::Output {
    bin().args(args).output().unwrap()
}

/// Property tests' seed and number of cases: the seed fixed (`seed`) so CI sees the same
/// cases, `HZD_NDOB_PROPTEST_SEED=random` (or a number) to explore others,
/// `HZD_NDOB_PROPTEST_CASES` for the cases per property (`cases` by default).
pub fn proptest_config(seed: u64, cases: u32) -> proptest::test_runner::Config {
    use proptest::test_runner::{Config, RngSeed};
    let seed = match std::env::var("HZD_NDOB_PROPTEST_SEED").as_deref() {
        Err(_) => seed,
        Ok("random") => std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(1, |d| d.as_nanos() as u64),
        Ok(s) => s
            .parse()
            .expect("HZD_NDOB_PROPTEST_SEED: a number or \"random\""),
    };
    let cases = std::env::var("HZD_NDOB_PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(cases);
    eprintln!("HZD_NDOB_PROPTEST_SEED={seed} HZD_NDOB_PROPTEST_CASES={cases}");
    Config {
        cases,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        ..Config::default()
    }
}

/// The paper's horizontal push at the hip: 0 → `force` N over 2–3 s, held to 6 s, 0 at 7 s.
pub fn paper_push(m: &Model<5>, force: f64) -> hzd_ndob::disturbance::Disturbance<5> {
    let profile = hzd_ndob::disturbance::Profile::paper_push(force);
    hzd_ndob::disturbance::Disturbance::horizontal_force(m, "hip", profile).unwrap()
}

/// The text of `examples/scenarios/paper-ndob-push.toml` (the paper's push, the NDOB) with its
/// `[observer]` table replaced by `observer` and its `[controller]` table by `controller`
/// (each a whole table, header included).
pub fn paper_file_with(observer: &str, controller: &str) -> String {
    let path = format!(
        "{}/examples/scenarios/paper-ndob-push.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let mut text = std::fs::read_to_string(&path).unwrap();
    for (header, table) in [("[observer]", observer), ("[controller]", controller)] {
        let start = text.find(header).unwrap();
        let end = start + text[start..].find("\n[").unwrap();
        text = format!("{}{table}{}", &text[..start], &text[end..]);
    }
    text
}
