//! A run's time integrals and peak, accumulated on every accepted step ([`RunIntegrals`],
//! `Tally`), from the closed loop's values at a state (`StatPoint`).

use serde::Serialize;

/// A run's time integrals and peak, accumulated on every accepted integrator step from its dense
/// output (Simpson's rule on the step's start, middle and end), so that they do not depend on the
/// output rate (`[output] rate = 0` records no samples and changes none of them).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct RunIntegrals {
    /// The largest ‖u‖ at the start, middle and end of every accepted step, N·m (the instants
    /// just before and after an impact or a controller sample are a step's end and start, so a
    /// torque jump there is seen exactly).
    pub peak_torque_norm: f64,
    /// `∫‖y‖² dt` over the run, rad²·s.
    pub output_norm_sq: f64,
    /// The time integrated, s (the run's simulated time).
    pub time: f64,
    /// `∫‖d̂ − d‖² dt` over `window`, (N·m)²·s.
    pub ed_norm_sq: f64,
    /// When the disturbances act ([`crate::disturbance::support_window`], clipped to the run):
    /// from the earliest start to the latest end of their supports.
    pub window: Option<(f64, f64)>,
}

/// What the statistics need at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct StatPoint {
    /// ‖u‖.
    pub u: f64,
    /// ‖y‖².
    pub y2: f64,
    /// ‖d̂ − d‖².
    pub e2: f64,
}

impl StatPoint {
    /// The point of a closed-loop evaluation.
    pub fn of<const N: usize>(e: &super::eval::LoopEval<N>) -> Self {
        StatPoint {
            u: e.u.norm(),
            y2: e.terms.outputs.y.norm_squared(),
            e2: (e.dhat - e.d).norm_squared(),
        }
    }
}

/// Accumulates [`RunIntegrals`] step by step.
#[derive(Debug, Clone, Default)]
pub(crate) struct Tally {
    pub out: RunIntegrals,
    /// The point at the end of the last step, reused as the next one's start within a segment
    /// (nothing jumps between the two).
    last: Option<(f64, StatPoint)>,
    /// `∫‖d̂ − d‖² dt` from the window's start to the last step's end.
    e_total: f64,
}

/// Simpson's rule: `∫ f` over an interval of length `h` from `f` at its start, middle and end.
fn simpson(h: f64, f0: f64, fm: f64, f1: f64) -> f64 {
    h / 6.0 * (f0 + 4.0 * fm + f1)
}

impl Tally {
    /// A segment of the flow starts (after an event, a sample or a disturbance's corner): the
    /// last step's end point may no longer hold.
    pub fn begin_segment(&mut self) {
        self.last = None;
    }

    /// Add the accepted step `[t0, t1]`; `window` is when the disturbances act, up to `t1`
    /// ([`crate::disturbance::Disturbances::window`]); `at(t)` evaluates a point of the step
    /// (`None`: the loop cannot be evaluated there, and the step adds nothing).
    pub fn add(
        &mut self,
        t0: f64,
        t1: f64,
        window: Option<(f64, f64)>,
        mut at: impl FnMut(f64) -> Option<StatPoint>,
    ) {
        let h = t1 - t0;
        if h <= 0.0 || h.is_nan() {
            return;
        }
        let p0 = match self.last {
            Some((t, p)) if t == t0 => Some(p),
            _ => at(t0),
        };
        let (Some(p0), Some(pm), Some(p1)) = (p0, at(t0 + 0.5 * h), at(t1)) else {
            self.last = None;
            return;
        };
        let o = &mut self.out;
        o.peak_torque_norm = o.peak_torque_norm.max(p0.u).max(pm.u).max(p1.u);
        o.output_norm_sq += simpson(h, p0.y2, pm.y2, p1.y2);
        o.time += h;
        if let Some((ws, we)) = window {
            // ‖d̂ − d‖² over [lo, hi] ⊂ [t0, t1] (new points unless it is the whole step).
            let mut e = |lo: f64, hi: f64| {
                if lo == t0 && hi == t1 {
                    Some(simpson(h, p0.e2, pm.e2, p1.e2))
                } else {
                    let (a, m, b) = (at(lo)?, at(0.5 * (lo + hi))?, at(hi)?);
                    Some(simpson(hi - lo, a.e2, m.e2, b.e2))
                }
            };
            let lo = t0.max(ws);
            if lo < t1 {
                let before = self.e_total;
                self.e_total += e(lo, t1).unwrap_or(0.0);
                if we >= t1 {
                    self.out.ed_norm_sq = self.e_total;
                } else if we > lo {
                    self.out.ed_norm_sq = before + e(lo, we).unwrap_or(0.0);
                }
            }
        }
        self.last = Some((t1, p1));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Simpson's rule is exact for cubics; the window's integral stops at its end, also inside
    /// a step; the end point is reused only within a segment.
    #[test]
    fn tally_integrates_cubics_exactly_and_clips_to_the_window() {
        let f = |t: f64| 1.0 + t - 2.0 * t * t + 0.5 * t * t * t; // ∫0^2 = 2 + 2 - 16/3 + 2
        let mut calls = 0;
        let mut tally = Tally::default();
        let steps: [(f64, f64); 4] = [(0.0, 0.3), (0.3, 1.1), (1.1, 1.5), (1.5, 2.0)];
        for (t0, t1) in steps {
            // The window [0.5, 1.3] (clipped to the step's end, as the set reports it).
            let w = (t1 > 0.5).then_some((0.5, t1.min(1.3)));
            tally.add(t0, t1, w, |t| {
                calls += 1;
                Some(StatPoint {
                    u: f(t).abs(),
                    y2: f(t),
                    e2: t * t * t,
                })
            });
        }
        let o = tally.out;
        let exact = 2.0 + 2.0 - 16.0 / 3.0 + 2.0;
        assert!(
            (o.output_norm_sq - exact).abs() < 1e-13,
            "{}",
            o.output_norm_sq
        );
        assert!((o.time - 2.0).abs() < 1e-15);
        let e = (1.3f64.powi(4) - 0.5f64.powi(4)) / 4.0;
        assert!((o.ed_norm_sq - e).abs() < 1e-13, "{} vs {e}", o.ed_norm_sq);
        // 4 steps × 2 points + 1 start, plus 3 for [0.5, 1.1] and 3 for [1.1, 1.3].
        assert_eq!(calls, 9 + 3 + 3);
        // A new segment re-evaluates its start.
        let mut n = 0;
        tally.begin_segment();
        tally.add(2.0, 2.5, None, |_| {
            n += 1;
            Some(StatPoint {
                u: 40.0,
                y2: 0.0,
                e2: 0.0,
            })
        });
        assert_eq!(n, 3);
        assert_eq!(tally.out.peak_torque_norm, 40.0);
        // A point that cannot be evaluated adds nothing.
        let before = tally.out;
        tally.add(2.5, 3.0, None, |t| {
            (t < 2.6).then_some(StatPoint {
                u: 1e3,
                y2: 1.0,
                e2: 1.0,
            })
        });
        assert_eq!(tally.out, before);
    }
}
