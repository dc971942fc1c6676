//! `HzdController::step` allocates nothing (a counting global allocator, in a test binary of
//! its own): 3,000 calls across impacts, with the NDOB and its hold rule; and 3,000 with the
//! extended Kalman filter (its 3N × 3N buffers allocated once, when it is built). One test
//! function runs both, since the counter is global (another test thread would count).

mod common;
use common::*;
use hzd_ndob::gait::analyze;
use hzd_ndob::observer::nu2_over_gait;
use hzd_ndob::runtime::*;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// 300 states along the orbit's first step at 1 kHz, extrapolated from its start.
fn orbit_states(
    zd: &hzd_ndob::gait::ZeroDynamics<5>,
) -> Vec<(hzd_ndob::model::VecN<5>, hzd_ndob::model::VecN<5>)> {
    let (q0, qd0) = zd.orbit_start();
    (0..300)
        .map(|k| (q0 + qd0 * (k as f64 * 0.001), qd0))
        .collect()
}

#[test]
fn a_control_step_allocates_nothing() {
    the_ndob_step_allocates_nothing();
    the_extended_kalman_filters_step_allocates_nothing();
}

fn the_ndob_step_allocates_nothing() {
    let m = rabbit();
    let g = shipped_gait(&m);
    let zd = analyze(&m, &g, 0.0).unwrap();
    let mut s = ControllerSettings::ndob(0.1, 0.1, nu2_over_gait(&m, &g)).unwrap();
    if let Some(o) = s.observer.as_mut() {
        o.impact = ImpactHandling::Hold(HoldRule::default());
    }
    s.switch = SwitchRule::FootHeight {
        height: 0.0,
        min_phase: 0.5,
    };
    let mut c = HzdController::new(&m, &g, s).unwrap();
    let swap = LegSwap::new(&m).unwrap();
    // States along the orbit's first step, extrapolated, in the labelling of either leg, so
    // that the foot-height rule switches and the hold runs; the touch-downs signalled at a
    // step's start are refused (the swing foot is behind), and the errors allocate nothing
    // either.
    let states = orbit_states(&zd);
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let mut t = 0.0;
    let mut switches = 0;
    for round in 0..10 {
        for (q, qd) in &states {
            let stance = if round % 2 == 0 {
                Leg::First
            } else {
                Leg::Second
            };
            let (qa, qda) = swap.from_stance(stance, q, qd);
            let mut meas = Measurement::new(t, qa, qda);
            meas.touchdown = round > 0 && q == &states[0].0 && c.stance() != stance;
            t += 0.001;
            if c.step(&meas).is_ok() && c.status().switched {
                switches += 1;
            }
        }
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert_eq!(
        after - before,
        0,
        "{} allocations in 3,000 calls",
        after - before
    );
    assert!(switches > 0, "the calls crossed no switch");
}

fn the_extended_kalman_filters_step_allocates_nothing() {
    let m = rabbit();
    let g = shipped_gait(&m);
    let zd = analyze(&m, &g, 0.0).unwrap();
    let opts = ControllerOptions::parse("observer = \"ekf\"\neps = 0.1").unwrap();
    let mut c = AnyController::build("rabbit", "rabbit", &opts).unwrap();
    let (q0, qd0) = zd.orbit_start();
    let states = orbit_states(&zd);
    let mut u = [0.0; 4];
    // The first call builds nothing more, but start the count after it anyway.
    c.step_slices(
        0.0,
        q0.as_slice(),
        qd0.as_slice(),
        false,
        None,
        None,
        &mut u,
    )
    .unwrap();
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let mut t = 0.0;
    for _ in 0..10 {
        for (q, qd) in &states {
            t += 0.001;
            c.step_slices(t, q.as_slice(), qd.as_slice(), false, None, None, &mut u)
                .unwrap();
        }
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert_eq!(
        after - before,
        0,
        "{} allocations in 3,000 calls",
        after - before
    );
    assert!(u.iter().all(|x| x.is_finite()));
}
