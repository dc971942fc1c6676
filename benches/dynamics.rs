//! Benchmarks of the multibody core: `cargo bench --bench dynamics`.

use divan::black_box;
use hzd_ndob::model::*;

fn main() {
    divan::main();
}

fn rabbit() -> Model<5> {
    match AnyModel::load("rabbit").unwrap() {
        AnyModel::N5(m) => m,
        _ => unreachable!(),
    }
}

const Q: [f64; 5] = [0.2, 0.3, -0.4, -0.3, 0.4];
const QD: [f64; 5] = [-0.8, 0.5, 0.4, 1.0, -1.5];

/// M + h + Cholesky solve: one forward-dynamics call for RABBIT.
#[divan::bench]
fn forward_dynamics_rabbit(b: divan::Bencher) {
    let m = rabbit();
    let mut data = Data::new(&m);
    let q = VecN::<5>::from_column_slice(&Q);
    let qd = VecN::<5>::from_column_slice(&QD);
    let tau = m.actuation(&[1.0, -2.0, 3.0, -4.0]);
    b.bench_local(|| {
        *forward_dynamics(
            &m,
            &mut data,
            black_box(&q),
            black_box(&qd),
            black_box(&tau),
        )
        .unwrap()
    });
}

/// CRBA alone (with kinematics).
#[divan::bench]
fn crba_rabbit(b: divan::Bencher) {
    let m = rabbit();
    let mut data = Data::new(&m);
    let q = VecN::<5>::from_column_slice(&Q);
    b.bench_local(|| *crba(&m, &mut data, black_box(&q)));
}

/// RNEA with q̈ = 0 (h = C q̇ + G) alone (with kinematics).
#[divan::bench]
fn nonlinear_effects_rabbit(b: divan::Bencher) {
    let m = rabbit();
    let mut data = Data::new(&m);
    let q = VecN::<5>::from_column_slice(&Q);
    let qd = VecN::<5>::from_column_slice(&QD);
    b.bench_local(|| *nonlinear_effects(&m, &mut data, black_box(&q), black_box(&qd)));
}

/// The rigid impact map with relabelling.
#[divan::bench]
fn impact_map_rabbit(b: divan::Bencher) {
    let m = rabbit();
    let mut data = Data::new(&m);
    let q = VecN::<5>::from_column_slice(&[0.25, 0.0, -0.25, -0.25, 0.0]);
    let qd = VecN::<5>::from_column_slice(&[1.2, 0.0, -1.2, -0.5, 0.8]);
    b.bench_local(|| {
        impact_map(&m, &mut data, black_box(&q), black_box(&qd))
            .unwrap()
            .qd_plus
    });
}

/// Forward kinematics alone.
#[divan::bench]
fn forward_kinematics_rabbit(b: divan::Bencher) {
    let m = rabbit();
    let mut data = Data::new(&m);
    let q = VecN::<5>::from_column_slice(&Q);
    b.bench_local(|| {
        forward_kinematics(&m, &mut data, black_box(&q));
        data.origin[4]
    });
}

/// Five `sin_cos` calls: the floor of any kinematics pass.
#[divan::bench]
fn five_sin_cos(b: divan::Bencher) {
    b.bench_local(|| {
        let mut s = 0.0;
        for x in black_box(Q) {
            let (a, c) = x.sin_cos();
            s += a + c;
        }
        s
    });
}
