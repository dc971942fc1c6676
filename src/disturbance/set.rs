//! The disturbances acting during a run, with their state: where each force acts now and when
//! each profile's clock started. The set owns what happens to them over a run — evaluation,
//! rates, the profiles' corners, the onsets timed by step and phase, and the relocation of a
//! force's point of application at each leg swap — so the simulator only asks.

use super::kind::{relocate, Active, Disturbance};
use crate::gait::Gait;
use crate::model::{Data, Model, VecN};
use nalgebra::Vector2;

/// When disturbances act, up to time `until`: the interval from the earliest start to the latest
/// end of the supports of the disturbances `defs` whose clocks started at `onsets` (simulation
/// time; `None`: not started, ignored), each support clipped to `[0, until]`; `None` when no
/// support starts before `until`.
pub fn support_window<const N: usize>(
    defs: &[Disturbance<N>],
    onsets: impl IntoIterator<Item = Option<f64>>,
    until: f64,
) -> Option<(f64, f64)> {
    let mut w: Option<(f64, f64)> = None;
    for (d, t_on) in defs.iter().zip(onsets) {
        let Some(t0) = t_on else { continue };
        let (a, b) = d.profile().support();
        let (a, b) = ((t0 + a).max(0.0), (t0 + b).min(until));
        if a < b {
            w = Some(w.map_or((a, b), |(x, y)| (x.min(a), y.max(b))));
        }
    }
    w
}

/// The disturbances of a run and their [`Active`] states.
#[derive(Debug, Clone)]
pub struct Disturbances<'a, const N: usize> {
    defs: &'a [Disturbance<N>],
    active: Vec<Active>,
}

impl<'a, const N: usize> Disturbances<'a, N> {
    /// Their states at the start of a run (which starts step 1 at phase 0) on the robot `plant`.
    pub fn start(defs: &'a [Disturbance<N>], plant: &Model<N>) -> Self {
        Disturbances {
            defs,
            active: defs.iter().map(|d| d.start(plant)).collect(),
        }
    }

    /// The disturbances in given states (one per disturbance, in order; a disturbance without
    /// a state does not act).
    pub fn with_states(defs: &'a [Disturbance<N>], active: Vec<Active>) -> Self {
        Disturbances { defs, active }
    }

    /// The disturbances.
    pub fn defs(&self) -> &'a [Disturbance<N>] {
        self.defs
    }

    /// Their states.
    pub fn active(&self) -> &[Active] {
        &self.active
    }

    /// When each profile's clock started (`None`: its onset was never reached).
    pub fn onsets(&self) -> Vec<Option<f64>> {
        self.active.iter().map(|a| a.t_on).collect()
    }

    /// When the disturbances act, up to time `until`: see [`support_window`].
    pub fn window(&self, until: f64) -> Option<(f64, f64)> {
        support_window(self.defs, self.active.iter().map(|a| a.t_on), until)
    }

    /// The disturbances whose clocks have started by simulation time t, each with its state and
    /// its profile's time.
    #[inline]
    fn started(&self, t: f64) -> impl Iterator<Item = (&'a Disturbance<N>, &Active, f64)> + '_ {
        self.defs
            .iter()
            .zip(&self.active)
            .filter_map(move |(d, a)| a.local_time(t).map(|tl| (d, a, tl)))
    }

    /// The sum of the disturbances `d(t, q)`; `data` must hold the kinematics of q.
    #[inline]
    pub fn total(&self, model: &Model<N>, data: &Data<N>, t: f64) -> VecN<N> {
        let mut d = VecN::<N>::zeros();
        for (dist, a, tl) in self.started(t) {
            d += dist.generalised(model, data, &a.at, tl);
        }
        d
    }

    /// The sum of the disturbances' rates `ḋ(t, q, q̇)`; `data` must hold the kinematics of q.
    #[inline]
    pub fn total_rate(&self, model: &Model<N>, data: &Data<N>, t: f64, qd: &VecN<N>) -> VecN<N> {
        let mut d = VecN::<N>::zeros();
        for (dist, a, tl) in self.started(t) {
            d += dist.generalised_rate(model, data, &a.at, tl, qd);
        }
        d
    }

    /// The sum of the external forces (world frame) at simulation time t.
    pub fn total_force(&self, t: f64) -> Vector2<f64> {
        self.started(t).map(|(d, _, tl)| d.force(tl)).sum()
    }

    /// The first profile breakpoint ([`Profile::next_breakpoint`](super::Profile::next_breakpoint))
    /// of the started disturbances later than simulation time `t` (by more than 1 ns, so that a
    /// stop at a breakpoint moves on).
    pub fn next_breakpoint(&self, t: f64) -> Option<f64> {
        self.started(t)
            .filter_map(|(d, a, tl)| Some(a.t_on? + d.profile().next_breakpoint(tl + 1e-9)?))
            .reduce(f64::min)
    }

    /// The phase variable θ at which the earliest phase-timed onset still pending in step
    /// `step` (1-based) is due, if any (those at phase 0 start at the impact instead).
    pub fn onset_theta(&self, gait: &Gait<N>, step: usize) -> Option<f64> {
        self.defs
            .iter()
            .zip(&self.active)
            .filter_map(|(d, a)| d.pending_phase(a, step))
            .filter(|&s| s > 0.0)
            .map(|s| gait.theta_at_phase(s))
            .reduce(f64::min)
    }

    /// The onset event of step `step`: start the clocks of the disturbances due by phase
    /// variable `theta`, at time `t`. (With an observer their profiles are 0 at their start,
    /// so the observer's state is continuous.)
    pub fn start_due(&mut self, gait: &Gait<N>, step: usize, t: f64, theta: f64) {
        for (d, a) in self.defs.iter().zip(self.active.iter_mut()) {
            if d.pending_phase(a, step)
                .is_some_and(|s| gait.theta_at_phase(s) <= theta + 1e-9)
            {
                a.t_on = Some(t);
            }
        }
    }

    /// The jump at an impact at time `t` that starts step `new_step` (1-based): each force's
    /// point of application follows the leg swap from `q_minus` to `q_plus` on `plant`, and the
    /// clocks of those timed from phase 0 of the new step start.
    pub fn on_impact(
        &mut self,
        plant: &Model<N>,
        data: &mut Data<N>,
        q_minus: &VecN<N>,
        q_plus: &VecN<N>,
        t: f64,
        new_step: usize,
    ) {
        for (d, a) in self.defs.iter().zip(self.active.iter_mut()) {
            if let Disturbance::Force { .. } = d {
                a.at = relocate(plant, data, &a.at, q_minus, q_plus);
            }
            if d.pending_phase(a, new_step) == Some(0.0) {
                a.t_on = Some(t);
            }
        }
    }
}
