//! The switching surface (eq. 5) and the jump at touch-down: the impact map and leg swap
//! (eq. 6) on the plant, then each component's own jump — the disturbances' points of
//! application and onsets, the observer's estimate (eq. 29 or another map).

use super::closed_loop::{observer_offset, unpack, LoopRhs, Observed};
use super::config::ImpactDetection;
use super::fall::Fall;
use super::ode::Event;
use crate::gait::Gait;
use crate::model::*;
use crate::observer::{ImpactContext, Noisy};
use nalgebra::Vector2;

/// One impact.
#[derive(Debug, Clone, Copy)]
pub struct ImpactRecord<const N: usize> {
    /// Time, s.
    pub t: f64,
    /// Index of the step that ended.
    pub step: usize,
    /// Positions just before the impact.
    pub q_minus: VecN<N>,
    /// Velocities just before the impact.
    pub qd_minus: VecN<N>,
    /// Positions just after, relabelled.
    pub q_plus: VecN<N>,
    /// Velocities just after, relabelled.
    pub qd_plus: VecN<N>,
    /// The ground impulse `[tangential, normal]`, N·s.
    pub impulse: Vector2<f64>,
    /// The step's length (swing foot ahead of the stance foot), m.
    pub step_length: f64,
    /// The step's duration, s.
    pub step_time: f64,
    /// θ̇ just before the impact, rad/s.
    pub theta_dot_minus: f64,
    /// d and d̂ just before and just after the impact (after relabelling).
    pub d_minus: VecN<N>,
    /// d just after the impact (relabelled).
    pub d_plus: VecN<N>,
    /// d̂ just before the impact.
    pub dhat_minus: VecN<N>,
    /// d̂ just after the impact (relabelled).
    pub dhat_plus: VecN<N>,
}

/// The switching surface (swing-foot height, or `θ⁻ − θ` for a model with a phase touchdown),
/// or, while a phase-timed disturbance waits for its onset, the earlier of touch-down and `θ`
/// reaching `onset_theta` (`min` of the two).
pub(crate) struct SwitchingSurface<'a, const N: usize> {
    pub model: &'a Model<N>,
    pub gait: &'a Gait<N>,
    pub data: Data<N>,
    pub onset_theta: Option<f64>,
    /// The last `(q, touch-down function)` computed: a segment starts where the last ended.
    last: Option<(VecN<N>, f64)>,
}

impl<'a, const N: usize> SwitchingSurface<'a, N> {
    /// The surface of `model` walking `gait` (no onset pending).
    pub fn new(model: &'a Model<N>, gait: &'a Gait<N>) -> Self {
        SwitchingSurface {
            model,
            gait,
            data: Data::new(model),
            onset_theta: None,
            last: None,
        }
    }

    /// `(touch-down function, θ_onset − θ)` at a state: the swing-foot height, or with a phase
    /// touchdown `θ⁻ − θ`.
    pub fn parts(&mut self, x: &[f64]) -> (f64, f64) {
        let q = VecN::<N>::from_column_slice(&x[..N]);
        let h = match self.last {
            Some((lq, h)) if lq == q => h,
            _ => {
                let h = match self.model.touchdown {
                    Touchdown::Foot => swing_foot(self.model, &mut self.data, &q)[1],
                    Touchdown::Phase => self.gait.theta_minus - self.gait.theta(&q),
                };
                self.last = Some((q, h));
                h
            }
        };
        let g = self
            .onset_theta
            .map_or(f64::INFINITY, |th| th - self.gait.theta(&q));
        (h, g)
    }
}

impl<const N: usize> Event for SwitchingSurface<'_, N> {
    fn value(&mut self, _t: f64, x: &[f64]) -> f64 {
        let (h, g) = self.parts(x);
        h.min(g)
    }
    /// Two touch-downs less than 2 ms apart are not a walking motion: sample steps at 2 ms.
    fn resolution(&self) -> f64 {
        2e-3
    }
    /// Only the positions.
    fn reads(&self) -> usize {
        N
    }
}

/// The discrete part of the hybrid state: the steps taken so far.
#[derive(Debug, Clone, Default)]
pub(crate) struct Walk<const N: usize> {
    /// Impacts so far (the current step is `step + 1`).
    pub step: usize,
    pub step_start: f64,
    /// The stance foot's distance from the start, m.
    pub foot_x: f64,
    pub impacts: Vec<ImpactRecord<N>>,
}

/// The jump at a touch-down at `te` with the state `x` (replaced by the state after it):
/// checks that the touch-down is one (not a scuff, not a missed phase touchdown, a physical
/// impulse), applies the impact map and leg swap to the plant, and lets the disturbances and
/// the observer apply theirs, as the controller's model and measurements see the impact.
pub(crate) fn jump<const N: usize>(
    sys: &mut LoopRhs<N>,
    walk: &mut Walk<N>,
    te: f64,
    x: &mut [f64],
) -> Result<(), Fall> {
    let (q, qd, err_minus) = unpack::<N>(x);
    let (model, gait, plant) = (sys.lp.model, sys.lp.gait, sys.lp.plant());
    let foot = swing_foot(plant, &mut sys.data, &q);
    let s = gait.phase(gait.theta(&q));
    if plant.touchdown == Touchdown::Phase {
        if foot[1].abs() > PHASE_TOUCHDOWN_TOLERANCE {
            return Err(Fall::MissedTouchdown {
                height: foot[1],
                tolerance: PHASE_TOUCHDOWN_TOLERANCE,
            });
        }
    } else if foot[0] <= 0.0 || s < 0.5 {
        return Err(Fall::Scuff {
            s,
            distance: foot[0].abs(),
            behind: foot[0] <= 0.0,
        });
    }
    let controller = |when| move |error| Fall::Controller { when, error };
    let before = sys
        .at(te, &q, &qd, &err_minus)
        .map_err(controller(" at impact"))?;
    let r = impact_map(plant, &mut sys.data, &q, &qd).map_err(|e| Fall::ImpactMap {
        reason: e.to_string(),
    })?;
    let problems = r.problems();
    if !problems.is_empty() {
        return Err(Fall::InvalidImpact {
            step: walk.step + 1,
            problems,
        });
    }
    sys.lp
        .dist
        .on_impact(plant, &mut sys.data, &q, &r.q_plus, te, walk.step + 2);
    // What the observer sees of the impact: the measured state before it and the measured
    // velocities after it (the same noise sample: the impact is instantaneous). It applies the
    // jump to those, so the paper's map keeps the estimate it computes continuous, `d̂⁺ = d̂⁻`
    // (30), whatever its model's impact map would predict.
    let noise = sys.lp.cfg.noise.as_ref().map(|n| n.at(te));
    let (q_minus, qd_minus, q_plus, qd_plus) = match noise {
        Some((nq, nqd)) => {
            let qm = q + nq;
            (qm, qd + nqd, relabel(model, &qm), r.qd_plus + nqd)
        }
        None => (q, qd, r.q_plus, r.qd_plus),
    };
    let dhat_plus = match sys.lp.observer.as_mut() {
        None => VecN::<N>::zeros(),
        Some(o) => o
            .jump(&mut ImpactContext {
                t: te,
                model,
                data: &mut sys.data,
                q_minus,
                qd_minus,
                q_plus,
                qd_plus,
                dhat_minus: before.dhat,
            })
            .map_err(|e| Fall::ObserverImpact {
                step: walk.step + 1,
                reason: e.to_string(),
            })?,
    };
    // A digital controller: the motors keep their torques through the leg swap; with a contact
    // switch the controller samples now, with the state after the impact.
    let dhat_plus = match sys.lp.digital.as_mut() {
        None => dhat_plus,
        Some(dg) => {
            dg.on_impact();
            if dg.clock.impact == ImpactDetection::ContactSwitch {
                sys.lp
                    .sample(&mut sys.data, te, &r.q_plus, &r.qd_plus, false)?;
            }
            sys.lp.digital.as_ref().map_or(dhat_plus, |dg| dg.dhat)
        }
    };
    let after = sys
        .lp
        .eval(
            &mut sys.data,
            te,
            &r.q_plus,
            &r.qd_plus,
            Observed::Estimate(dhat_plus),
        )
        .map_err(controller(" after impact"))?;
    walk.impacts.push(ImpactRecord {
        t: te,
        step: walk.step,
        q_minus: q,
        qd_minus: qd,
        q_plus: r.q_plus,
        qd_plus: r.qd_plus,
        impulse: r.impulse,
        step_length: foot[0],
        step_time: te - walk.step_start,
        theta_dot_minus: gait.theta(&qd),
        d_minus: before.d,
        d_plus: after.d,
        dhat_minus: before.dhat,
        dhat_plus,
    });
    walk.foot_x += foot[0];
    x[..N].copy_from_slice(r.q_plus.as_slice());
    x[N..2 * N].copy_from_slice(r.qd_plus.as_slice());
    if let Some(o) = &sys.lp.observer {
        // The state is the estimate's error without its measurement noise X⁻¹ n_q̇ (which the
        // evaluations add back).
        let q_measured = noise.map(|n| r.q_plus + n.0);
        let noisy = noise.as_ref().zip(q_measured.as_ref()).map(|(n, q)| Noisy {
            t: te,
            qd: &n.1,
            q,
            m: &after.terms.m,
            m_inv: &after.terms.m_inv,
            terms: &after.terms,
        });
        let e_plus = o.error(&dhat_plus, &after.d, noisy.as_ref());
        x[observer_offset::<N>()..].copy_from_slice(e_plus.as_slice());
    }
    walk.step += 1;
    walk.step_start = te;
    Ok(())
}
