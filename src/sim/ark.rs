//! Additive (implicit–explicit) Runge–Kutta integration for systems with a stiff linear part:
//! Kennedy & Carpenter's ARK5(4)8L\[2\]SA (Appl. Numer. Math. 44, 2003), with an adaptive step,
//! Hermite dense output (quintic in the positions of a second-order system) and the same event location as [`Dopri5`](super::ode::Dopri5).
//!
//! The system is split `x' = f_E(t, x) + f_I(t, x)` where the stiff part is zero on the "slow"
//! components and affine in the "fast" ones, `f_I = [0; J(t, x_slow) x_fast + a(t, x_slow)]`.
//! The explicit 8-stage method integrates `f_E`, the L-stable, stiffly accurate ESDIRK
//! integrates `f_I`. Since `f_I` does not move the slow components, a stage's slow components
//! are explicit and final before its implicit solve, so `J` and `a` are taken at the stage
//! itself and every implicit stage is one *linear* solve, which the system provides
//! ([`SplitSystem::solve_stage`]).
//! This is how the disturbance observer's fast estimation error (rates up to ~3000 s⁻¹ for
//! RABBIT) is integrated with steps sized by the robot's motion.

#![allow(clippy::needless_range_loop)] // index loops read like the tableau

use super::integration::{
    event_probe, locate, DenseStep, Event, Interp, OdeError, Outcome, Tolerances,
};
pub use super::stepper::SplitSystem;
use super::stepper::{drive, AdaptiveMethod, Stepper};

const S: usize = 8;
const GAMMA: f64 = 41.0 / 200.0;

/// `c`, shared by both tableaus.
const C: [f64; S] = [
    0.0,
    41.0 / 100.0,
    2935347310677.0 / 11292855782101.0,
    1426016391358.0 / 7196633302097.0,
    92.0 / 100.0,
    24.0 / 100.0,
    3.0 / 5.0,
    1.0,
];

/// The explicit tableau ARK5(4)8L[2]SA-ERK.
const AE: [[f64; S]; S] = [
    [0.0; S],
    [41.0 / 100.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [
        367902744464.0 / 2072280473677.0,
        677623207551.0 / 8224143866563.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        1268023523408.0 / 10340822734521.0,
        0.0,
        1029933939417.0 / 13636558850479.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        14463281900351.0 / 6315353703477.0,
        0.0,
        66114435211212.0 / 5879490589093.0,
        -54053170152839.0 / 4284798021562.0,
        0.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        14090043504691.0 / 34967701212078.0,
        0.0,
        15191511035443.0 / 11219624916014.0,
        -18461159152457.0 / 12425892160975.0,
        -281667163811.0 / 9011619295870.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        19230459214898.0 / 13134317526959.0,
        0.0,
        21275331358303.0 / 2942455364971.0,
        -38145345988419.0 / 4862620318723.0,
        -1.0 / 8.0,
        -1.0 / 8.0,
        0.0,
        0.0,
    ],
    [
        -19977161125411.0 / 11928030595625.0,
        0.0,
        -40795976796054.0 / 6384907823539.0,
        177454434618887.0 / 12078138498510.0,
        782672205425.0 / 8267701900261.0,
        -69563011059811.0 / 9646580694205.0,
        7356628210526.0 / 4942186776405.0,
        0.0,
    ],
];

/// The implicit tableau ARK5(4)8L[2]SA-ESDIRK (diagonal γ = 41/200, first stage explicit).
const AI: [[f64; S]; S] = [
    [0.0; S],
    [41.0 / 200.0, GAMMA, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [
        41.0 / 400.0,
        -567603406766.0 / 11931857230679.0,
        GAMMA,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        683785636431.0 / 9252920307686.0,
        0.0,
        -110385047103.0 / 1367015193373.0,
        GAMMA,
        0.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        3016520224154.0 / 10081342136671.0,
        0.0,
        30586259806659.0 / 12414158314087.0,
        -22760509404356.0 / 11113319521817.0,
        GAMMA,
        0.0,
        0.0,
        0.0,
    ],
    [
        218866479029.0 / 1489978393911.0,
        0.0,
        638256894668.0 / 5436446318841.0,
        -1179710474555.0 / 5321154724896.0,
        -60928119172.0 / 8023461067671.0,
        GAMMA,
        0.0,
        0.0,
    ],
    [
        1020004230633.0 / 5715676835656.0,
        0.0,
        25762820946817.0 / 25263940353407.0,
        -2161375909145.0 / 9755907335909.0,
        -211217309593.0 / 5846859502534.0,
        -4269925059573.0 / 7827059040749.0,
        GAMMA,
        0.0,
    ],
    [
        -872700587467.0 / 9133579230613.0,
        0.0,
        0.0,
        22348218063261.0 / 9555858737531.0,
        -1143369518992.0 / 8141816002931.0,
        -39379526789629.0 / 19018526304540.0,
        32727382324388.0 / 42900044865799.0,
        GAMMA,
    ],
];

/// 5th-order weights, shared by both parts (the ESDIRK is stiffly accurate: `b` is its last row).
const B: [f64; S] = AI[S - 1];

/// Embedded 4th-order weights.
const BHAT: [f64; S] = [
    -975461918565.0 / 9796059967033.0,
    0.0,
    0.0,
    78070527104295.0 / 32432590147079.0,
    -548382580838.0 / 3424219808633.0,
    -33438840321285.0 / 15594753105479.0,
    3629800801594.0 / 4656183773603.0,
    4035322873751.0 / 18575991585200.0,
];

/// The tableaus, for tests of their order conditions: `(c, A_E, A_I, b, b̂)`.
#[doc(hidden)]
#[allow(clippy::type_complexity)]
pub fn tableau() -> ([f64; S], [[f64; S]; S], [[f64; S]; S], [f64; S], [f64; S]) {
    (C, AE, AI, B, BHAT)
}

/// The integrator with its preallocated buffers for a state of fixed dimension.
pub struct Ark548 {
    /// Tolerances and step limits.
    pub tol: Tolerances,
    n: usize,
    /// Explicit and implicit stage derivatives.
    fe: [Vec<f64>; S],
    fi: [Vec<f64>; S],
    z: Vec<f64>,
    /// Step start, trial result, accepted step end.
    x0: Vec<f64>,
    x1: Vec<f64>,
    xe: Vec<f64>,
    /// f and f_I at the end of the accepted step (the next step's first stage).
    f1: Vec<f64>,
    fi1: Vec<f64>,
    /// f and f_I at the step start.
    f0: Vec<f64>,
    fi0: Vec<f64>,
    probe: Vec<f64>,
    /// Step size proposal carried between calls.
    pub h: f64,
    /// Right-hand-side evaluations so far.
    pub evaluations: usize,
    /// Linear stiff solves so far.
    pub solves: usize,
    /// Accepted steps so far.
    pub accepted: usize,
    /// Rejected steps so far.
    pub rejected: usize,
    /// For a second-order system `x = [q; q̇; …]` (`q' = q̇`), the number of positions: the
    /// dense output is then quintic in q. 0 (the default): cubic Hermite throughout.
    pub second_order: usize,
    /// The first of the fast components: [`SplitSystem::eval`] returns `f_I = 0` and
    /// [`SplitSystem::solve_stage`] leaves the state unchanged before it. 0 (the default):
    /// any component may be fast.
    pub fast: usize,
}

fn rhs_err(t: f64, e: impl std::fmt::Display) -> OdeError {
    OdeError::Rhs {
        t,
        reason: e.to_string(),
    }
}

impl Ark548 {
    /// An integrator for states of dimension `n`.
    pub fn new(n: usize, tol: Tolerances) -> Self {
        let v = || vec![0.0; n];
        Ark548 {
            tol,
            n,
            fe: std::array::from_fn(|_| v()),
            fi: std::array::from_fn(|_| v()),
            z: v(),
            x0: v(),
            x1: v(),
            xe: v(),
            f1: v(),
            fi1: v(),
            f0: v(),
            fi0: v(),
            probe: v(),
            h: 0.0,
            evaluations: 0,
            solves: 0,
            accepted: 0,
            rejected: 0,
            second_order: 0,
            fast: 0,
        }
    }

    /// One trial step of size `h` from `(t, x0)` with `fe[0]`, `fi[0]` at `x0`: fills `x1`
    /// and returns the scaled error norm of the embedded 4th-order solution.
    fn trial<Y: SplitSystem + ?Sized>(
        &mut self,
        sys: &mut Y,
        t: f64,
        x0: &[f64],
        h: f64,
    ) -> Result<f64, OdeError> {
        let n = self.n;
        // f_I vanishes on the components before `fast` (the system's contract), so the
        // implicit stages are combined and differenced on the fast block only.
        let fast = self.fast.min(n);
        let hg = h * GAMMA;
        for i in 1..S {
            // The explicit combination z, built in the x1 buffer (its fast block kept in `z`).
            self.x1.copy_from_slice(x0);
            for j in 0..i {
                let (ae, ai) = (h * AE[i][j], h * AI[i][j]);
                if ae != 0.0 {
                    for (z, fe) in self.x1.iter_mut().zip(&self.fe[j]) {
                        *z += ae * fe;
                    }
                }
                if ai != 0.0 {
                    for (z, fi) in self.x1[fast..].iter_mut().zip(&self.fi[j][fast..]) {
                        *z += ai * fi;
                    }
                }
            }
            let ti = t + C[i] * h;
            let fe_i = &mut self.fe[i];
            // x_i = z + hγ f_I(x_i): the stiff solve, in place.
            self.z[fast..].copy_from_slice(&self.x1[fast..]);
            sys.solve_stage(ti, hg, &mut self.x1)
                .map_err(|e| rhs_err(ti, e))?;
            self.solves += 1;
            let inv_hg = 1.0 / hg;
            for (fi, (x, z)) in self.fi[i][fast..]
                .iter_mut()
                .zip(self.x1[fast..].iter().zip(&self.z[fast..]))
            {
                *fi = (x - z) * inv_hg;
            }
            sys.eval(ti, &self.x1, fe_i, None)
                .map_err(|e| rhs_err(ti, e))?;
            self.evaluations += 1;
            for (fe, fi) in fe_i[fast..].iter_mut().zip(&self.fi[i][fast..]) {
                *fe -= fi;
            }
        }
        self.x1.copy_from_slice(x0);
        self.z.fill(0.0);
        for i in 0..S {
            let (b, e) = (h * B[i], h * (B[i] - BHAT[i]));
            if b == 0.0 && e == 0.0 {
                continue;
            }
            for (k, (fe, fi)) in self.fe[i].iter().zip(&self.fi[i]).enumerate() {
                let f = fe + fi;
                self.x1[k] += b * f;
                self.z[k] += e * f;
            }
        }
        let mut s = 0.0;
        for k in 0..n {
            let sc = sys.error_scale(&self.tol, x0, &self.x1, k);
            let e = self.z[k] / sc;
            s += e * e;
        }
        Ok((s / n as f64).sqrt())
    }

    /// Evaluate `f` and `f_I` at `(t, x)` into `f1`, `fi1`.
    fn eval_end<Y: SplitSystem + ?Sized>(
        &mut self,
        sys: &mut Y,
        t: f64,
        x: &[f64],
    ) -> Result<(), OdeError> {
        sys.eval(t, x, &mut self.f1, Some(&mut self.fi1))
            .map_err(|e| rhs_err(t, e))?;
        self.evaluations += 1;
        Ok(())
    }

    /// Load stage 1 (`f_E`, `f_I` at the step start) from `f1`, `fi1`.
    fn load_first_stage(&mut self) {
        for k in 0..self.n {
            self.fi[0][k] = self.fi1[k];
            self.fe[0][k] = self.f1[k] - self.fi1[k];
            self.f0[k] = self.f1[k];
            self.fi0[k] = self.fi1[k];
        }
    }

    /// Integrate from `t0` until `t_end` or the first accepted event crossing, as
    /// [`Dopri5::integrate`](super::ode::Dopri5::integrate). The state at an event is the
    /// result of a true step to the event time, which is refined (secant on the stepped state)
    /// until the event function there is below 1e-12.
    pub fn integrate<Y, V, O>(
        &mut self,
        sys: &mut Y,
        t0: f64,
        x: &mut [f64],
        t_end: f64,
        event: Option<&mut V>,
        observer: &mut O,
    ) -> Result<(f64, Outcome), OdeError>
    where
        Y: SplitSystem + ?Sized,
        V: Event + ?Sized,
        O: FnMut(&DenseStep) -> bool,
    {
        self.integrate_system(sys, t0, x, t_end, event, &mut |s, _| observer(s))
    }
}

impl Stepper for Ark548 {
    fn integrate_system<Y, V, O>(
        &mut self,
        sys: &mut Y,
        t0: f64,
        x: &mut [f64],
        t_end: f64,
        event: Option<&mut V>,
        observer: &mut O,
    ) -> Result<(f64, Outcome), OdeError>
    where
        Y: SplitSystem + ?Sized,
        V: Event + ?Sized,
        O: FnMut(&DenseStep, &mut Y) -> bool,
    {
        drive(self, sys, t0, x, t_end, event, observer)
    }

    fn evaluations(&self) -> usize {
        self.evaluations
    }
}

/// The ARK's part of the shared loop: the IMEX stages from the step start `x0` (with f and
/// f_I at the step end as the next first stage), the embedded error, the Hermite dense output,
/// and an event landed by a true step refined by secant.
impl AdaptiveMethod for Ark548 {
    fn dim(&self) -> usize {
        self.n
    }

    fn tolerances(&self) -> &Tolerances {
        &self.tol
    }

    fn step_size(&mut self) -> &mut f64 {
        &mut self.h
    }

    fn start<Y: SplitSystem + ?Sized>(
        &mut self,
        sys: &mut Y,
        t: f64,
        x: &[f64],
    ) -> Result<(), OdeError> {
        self.eval_end(sys, t, x)?;
        self.x0.copy_from_slice(x);
        Ok(())
    }

    fn first_rate(&self) -> &[f64] {
        &self.f1
    }

    /// (From `x0`, which is `x` at every step start.)
    fn trial_step<Y: SplitSystem + ?Sized>(
        &mut self,
        sys: &mut Y,
        t: f64,
        _x: &[f64],
        h: f64,
    ) -> Result<f64, OdeError> {
        self.load_first_stage();
        let x0 = std::mem::take(&mut self.x0);
        let err = self.trial(sys, t, &x0, h);
        self.x0 = x0;
        err
    }

    fn count(&mut self, accepted: bool) {
        match accepted {
            true => self.accepted += 1,
            false => self.rejected += 1,
        }
    }

    fn build_output<Y: SplitSystem + ?Sized>(
        &mut self,
        sys: &mut Y,
        _x: &[f64],
        t1: f64,
        _h: f64,
    ) -> Result<(), OdeError> {
        // f at the step end: for the Hermite dense output and the next step's first stage.
        std::mem::swap(&mut self.x1, &mut self.xe);
        let xe = std::mem::take(&mut self.xe);
        let r = self.eval_end(sys, t1, &xe);
        self.xe = xe;
        r
    }

    fn find_event<Y: SplitSystem + ?Sized, V: Event + ?Sized>(
        &mut self,
        sys: &mut Y,
        ev: &mut V,
        t: f64,
        t1: f64,
        g0: f64,
        _x: &[f64],
    ) -> Result<(Option<f64>, Option<f64>), OdeError> {
        let (x0, f0, xe, f1) = (
            std::mem::take(&mut self.x0),
            std::mem::take(&mut self.f0),
            std::mem::take(&mut self.xe),
            std::mem::take(&mut self.f1),
        );
        let interp = Interp::Hermite {
            x0: &x0,
            f0: &f0,
            x1: &xe,
            f1: &f1,
            nq: self.second_order,
        };
        let mut probe = std::mem::take(&mut self.probe);
        let (found, g1) = locate(ev, &interp, t, t1, g0, &mut probe);
        self.probe = probe;
        let landed = found.map(|te| self.land(sys, ev, &interp, t, t1, &x0, &f0, te));
        (self.x0, self.f0, self.xe, self.f1) = (x0, f0, xe, f1);
        // The quintic/cubic Hermite is exactly `xe` at t1, so `g1` is the event's value at the
        // step end: the next step's start.
        Ok((landed.transpose()?, Some(g1)))
    }

    fn interp(&self) -> Interp<'_> {
        Interp::Hermite {
            x0: &self.x0,
            f0: &self.f0,
            x1: &self.xe,
            f1: &self.f1,
            nq: self.second_order,
        }
    }

    fn end_state(&self) -> &[f64] {
        &self.xe
    }

    /// (`land` leaves the state at the event in `x1`.)
    fn event_state(&self) -> &[f64] {
        &self.x1
    }

    fn advance(&mut self) {
        std::mem::swap(&mut self.x0, &mut self.xe);
    }
}

impl Ark548 {
    /// Step from `(t, x0)` exactly to the event located at `te` on the interpolant, then
    /// correct `te` by secant steps on the stepped state's event value. Leaves the state in `x1`.
    #[allow(clippy::too_many_arguments)]
    fn land<Y: SplitSystem + ?Sized, V: Event + ?Sized>(
        &mut self,
        sys: &mut Y,
        ev: &mut V,
        interp: &Interp,
        t: f64,
        t1: f64,
        x0: &[f64],
        f0: &[f64],
        te: f64,
    ) -> Result<f64, OdeError> {
        const TOL: f64 = 1e-12;
        let mut te = te;
        // The slope of the event function on the interpolant, for the secant's first step.
        let slope = {
            let d = 1e-7 * (t1 - t).max(1e-12);
            let (a, b) = ((te - d).max(t), (te + d).min(t1));
            let probe = event_probe(ev, &mut self.probe);
            interp.eval(t, t1, a, probe);
            let ga = ev.value(a, probe);
            interp.eval(t, t1, b, probe);
            let gb = ev.value(b, probe);
            if b > a {
                (gb - ga) / (b - a)
            } else {
                0.0
            }
        };
        let mut prev: Option<(f64, f64)> = None;
        for _ in 0..4 {
            self.step_to(sys, t, x0, f0, te)?;
            let g = ev.value(te, &self.x1);
            if g.abs() <= TOL || !g.is_finite() {
                break;
            }
            let s = match prev {
                Some((tp, gp)) if tp != te && gp != g => (g - gp) / (te - tp),
                _ => slope,
            };
            if s == 0.0 || !s.is_finite() {
                break;
            }
            prev = Some((te, g));
            let next = (te - g / s).clamp(t, t1);
            if next == te {
                break;
            }
            te = next;
        }
        Ok(te)
    }

    /// A single step from `(t, x0)` to `te` (the stages of `x0` reloaded), result in `x1`.
    fn step_to<Y: SplitSystem + ?Sized>(
        &mut self,
        sys: &mut Y,
        t: f64,
        x0: &[f64],
        f0: &[f64],
        te: f64,
    ) -> Result<(), OdeError> {
        let he = te - t;
        if he <= 0.0 {
            self.x1.copy_from_slice(x0);
            return Ok(());
        }
        // The first stage again: `f0` and `f_I` at the step start (`fi0`, kept since).
        for k in 0..self.n {
            self.fi[0][k] = self.fi0[k];
            self.fe[0][k] = f0[k] - self.fi0[k];
        }
        self.trial(sys, t, x0, he)?;
        Ok(())
    }
}
