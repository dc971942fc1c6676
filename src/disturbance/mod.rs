//! Disturbances: time profiles, forces on body points mapped to joints by `d = Jᵀ(q) F`, and
//! generalised-force disturbances.

use crate::model::perp;
use crate::model::{forward_kinematics, frame_position, point_jacobian, Data, Model, VecN};
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Invalid disturbance settings.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DisturbanceError {
    #[error("unknown frame '{name}' for the push; frames are: {available}")]
    UnknownFrame { name: String, available: String },
    #[error("the profile jumps at t = {0} s, mid-step: the NDOB's assumption DH1 allows jumps only at impacts (use a ramp)")]
    JumpsMidStep(f64),
    #[error("invalid profile: {0}")]
    Profile(String),
    #[error("generalised disturbance has {got} entries; the model has {n} joints")]
    Size { got: usize, n: usize },
    #[error("sensor noise: {0}")]
    Noise(String),
}

/// A scalar time profile (multiplies a force direction or a generalised-force vector).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Profile {
    /// 0 until `start`, linear to `magnitude` at `full`, held to `hold_end`, linear to 0 at `end`.
    Trapezoid {
        start: f64,
        full: f64,
        hold_end: f64,
        end: f64,
        magnitude: f64,
    },
    /// 0 until `start`, linear to `magnitude` at `end`, then held.
    Ramp {
        start: f64,
        end: f64,
        magnitude: f64,
    },
    /// `magnitude` from `time` on (a jump).
    Step { time: f64, magnitude: f64 },
    /// `magnitude` on `[start, end)` (two jumps).
    Pulse {
        start: f64,
        end: f64,
        magnitude: f64,
    },
    /// `amplitude · sin(2π frequency (t − start) + phase)` from `start` on.
    Sinusoid {
        amplitude: f64,
        frequency: f64,
        phase: f64,
        start: f64,
    },
    /// The sum of several profiles.
    Sum { parts: Vec<Profile> },
}

impl Profile {
    /// The paper's push: 0 → `magnitude` from 2 s to 3 s, held to 6 s, back to 0 at 7 s.
    pub fn paper_push(magnitude: f64) -> Self {
        Profile::Trapezoid {
            start: 2.0,
            full: 3.0,
            hold_end: 6.0,
            end: 7.0,
            magnitude,
        }
    }

    /// The first time after `t` where the profile or its slope changes abruptly (a corner of
    /// a trapezoid or ramp, a jump, a sinusoid's start), if any. The integrators stop there
    /// rather than step across it.
    pub fn next_breakpoint(&self, t: f64) -> Option<f64> {
        let first_after = |times: &[f64]| times.iter().copied().filter(|&b| b > t).reduce(f64::min);
        match self {
            Profile::Trapezoid {
                start,
                full,
                hold_end,
                end,
                ..
            } => first_after(&[*start, *full, *hold_end, *end]),
            Profile::Ramp { start, end, .. } | Profile::Pulse { start, end, .. } => {
                first_after(&[*start, *end])
            }
            Profile::Step { time, .. } => first_after(&[*time]),
            Profile::Sinusoid { start, .. } => first_after(&[*start]),
            Profile::Sum { parts } => parts
                .iter()
                .filter_map(|p| p.next_breakpoint(t))
                .reduce(f64::min),
        }
    }

    /// Value at time t.
    pub fn value(&self, t: f64) -> f64 {
        match self {
            Profile::Trapezoid {
                start,
                full,
                hold_end,
                end,
                magnitude,
            } => {
                if t <= *start || t >= *end {
                    0.0
                } else if t < *full {
                    magnitude * (t - start) / (full - start)
                } else if t <= *hold_end {
                    *magnitude
                } else {
                    magnitude * (end - t) / (end - hold_end)
                }
            }
            Profile::Ramp {
                start,
                end,
                magnitude,
            } => {
                if t <= *start {
                    0.0
                } else if t >= *end {
                    *magnitude
                } else {
                    magnitude * (t - start) / (end - start)
                }
            }
            Profile::Step { time, magnitude } => {
                if t >= *time {
                    *magnitude
                } else {
                    0.0
                }
            }
            Profile::Pulse {
                start,
                end,
                magnitude,
            } => {
                if t >= *start && t < *end {
                    *magnitude
                } else {
                    0.0
                }
            }
            Profile::Sinusoid {
                amplitude,
                frequency,
                phase,
                start,
            } => {
                if t < *start {
                    0.0
                } else {
                    amplitude * (std::f64::consts::TAU * frequency * (t - start) + phase).sin()
                }
            }
            Profile::Sum { parts } => parts.iter().map(|p| p.value(t)).sum(),
        }
    }

    /// Time derivative at t (right-sided at kinks; jumps contribute nothing).
    pub fn rate(&self, t: f64) -> f64 {
        match self {
            Profile::Trapezoid {
                start,
                full,
                hold_end,
                end,
                magnitude,
            } => {
                if t < *start || t >= *end {
                    0.0
                } else if t < *full {
                    magnitude / (full - start)
                } else if t < *hold_end {
                    0.0
                } else {
                    -magnitude / (end - hold_end)
                }
            }
            Profile::Ramp {
                start,
                end,
                magnitude,
            } => {
                if t >= *start && t < *end {
                    magnitude / (end - start)
                } else {
                    0.0
                }
            }
            Profile::Step { .. } | Profile::Pulse { .. } => 0.0,
            Profile::Sinusoid {
                amplitude,
                frequency,
                phase,
                start,
            } => {
                if t < *start {
                    0.0
                } else {
                    let w = std::f64::consts::TAU * frequency;
                    amplitude * w * (w * (t - start) + phase).cos()
                }
            }
            Profile::Sum { parts } => parts.iter().map(|p| p.rate(t)).sum(),
        }
    }

    /// The interval outside which the profile is zero (`end` may be infinite).
    pub fn support(&self) -> (f64, f64) {
        match self {
            Profile::Trapezoid { start, end, .. } | Profile::Pulse { start, end, .. } => {
                (*start, *end)
            }
            Profile::Ramp { start, .. } | Profile::Sinusoid { start, .. } => {
                (*start, f64::INFINITY)
            }
            Profile::Step { time, .. } => (*time, f64::INFINITY),
            Profile::Sum { parts } => parts
                .iter()
                .map(|p| p.support())
                .fold((f64::INFINITY, f64::NEG_INFINITY), |a, b| {
                    (a.0.min(b.0), a.1.max(b.1))
                }),
        }
    }

    /// Times where the profile jumps.
    pub fn jumps(&self) -> Vec<f64> {
        match self {
            Profile::Step { time, magnitude } if *magnitude != 0.0 => vec![*time],
            Profile::Pulse {
                start,
                end,
                magnitude,
            } if *magnitude != 0.0 => vec![*start, *end],
            Profile::Sinusoid {
                amplitude,
                phase,
                start,
                ..
            } if amplitude * phase.sin() != 0.0 => vec![*start],
            Profile::Sum { parts } => parts.iter().flat_map(|p| p.jumps()).collect(),
            _ => Vec::new(),
        }
    }

    /// Check the numbers (finite, ordered times).
    pub fn validate(&self) -> Result<(), DisturbanceError> {
        let bad = |s: String| Err(DisturbanceError::Profile(s));
        let all_finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        match self {
            Profile::Trapezoid {
                start,
                full,
                hold_end,
                end,
                magnitude,
            } => {
                if !all_finite(&[*start, *full, *hold_end, *end, *magnitude]) {
                    return bad("trapezoid: every number must be finite".into());
                }
                if !(start < full && full <= hold_end && hold_end < end) {
                    return bad(format!("trapezoid times must satisfy start < full ≤ hold_end < end, got {start}, {full}, {hold_end}, {end}"));
                }
            }
            Profile::Ramp {
                start,
                end,
                magnitude,
            }
            | Profile::Pulse {
                start,
                end,
                magnitude,
            } => {
                if !all_finite(&[*start, *end, *magnitude]) || start >= end {
                    return bad(format!(
                        "start {start} must be before end {end}, all finite"
                    ));
                }
            }
            Profile::Step { time, magnitude } => {
                if !all_finite(&[*time, *magnitude]) {
                    return bad("step: every number must be finite".into());
                }
            }
            Profile::Sinusoid {
                amplitude,
                frequency,
                phase,
                start,
            } => {
                if !all_finite(&[*amplitude, *frequency, *phase, *start]) || *frequency < 0.0 {
                    return bad("sinusoid: finite numbers, frequency ≥ 0".into());
                }
            }
            Profile::Sum { parts } => {
                for p in parts {
                    p.validate()?;
                }
            }
        }
        Ok(())
    }
}

/// When a disturbance's profile clock starts.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Onset {
    /// The profile's times are simulation times.
    #[default]
    Time,
    /// The profile's times count from the instant step `step` (1 = the run's first step)
    /// reaches the normalised gait phase `phase` ∈ [0, 1) (0: at the impact that starts it).
    Phase { step: usize, phase: f64 },
}

/// Where a disturbance acts.
#[derive(Debug, Clone, PartialEq)]
pub enum Disturbance<const N: usize> {
    /// A force `direction · profile(t)` (world frame, N) on a body point (a frame of the model).
    Force {
        frame: usize,
        direction: Vector2<f64>,
        profile: Profile,
        onset: Onset,
    },
    /// A generalised force `vector · profile(t)` on the joints.
    Generalised {
        vector: VecN<N>,
        profile: Profile,
        onset: Onset,
    },
}

/// A disturbance's state during a run: the body point it acts on now, and the simulation time
/// its profile's clock started (`None`: not yet, it is zero).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Active {
    pub at: Attachment,
    pub t_on: Option<f64>,
}

impl Active {
    /// The profile's time at simulation time t (`None` before the onset).
    pub fn local_time(&self, t: f64) -> Option<f64> {
        self.t_on.map(|t0| t - t0)
    }
}

/// The sum of the disturbances `d(t, q)`; `data` must hold the kinematics of q.
#[inline]
pub fn total<const N: usize>(
    dists: &[Disturbance<N>],
    active: &[Active],
    model: &Model<N>,
    data: &Data<N>,
    t: f64,
) -> VecN<N> {
    let mut d = VecN::<N>::zeros();
    for (dist, a, tl) in started(dists, active, t) {
        d += dist.generalised(model, data, &a.at, tl);
    }
    d
}

/// The disturbances whose clocks have started by simulation time t, each with its state and
/// its profile's time.
#[inline]
fn started<'a, const N: usize>(
    dists: &'a [Disturbance<N>],
    active: &'a [Active],
    t: f64,
) -> impl Iterator<Item = (&'a Disturbance<N>, &'a Active, f64)> {
    dists
        .iter()
        .zip(active)
        .filter_map(move |(d, a)| a.local_time(t).map(|tl| (d, a, tl)))
}

/// The sum of the disturbances' rates `ḋ(t, q, q̇)`; `data` must hold the kinematics of q.
#[inline]
pub fn total_rate<const N: usize>(
    dists: &[Disturbance<N>],
    active: &[Active],
    model: &Model<N>,
    data: &Data<N>,
    t: f64,
    qd: &VecN<N>,
) -> VecN<N> {
    let mut d = VecN::<N>::zeros();
    for (dist, a, tl) in started(dists, active, t) {
        d += dist.generalised_rate(model, data, &a.at, tl, qd);
    }
    d
}

/// The first profile breakpoint ([`Profile::next_breakpoint`]) of the started disturbances
/// later than simulation time `t` (by more than 1 ns, so that a stop at a breakpoint moves on).
pub fn next_breakpoint<const N: usize>(
    dists: &[Disturbance<N>],
    active: &[Active],
    t: f64,
) -> Option<f64> {
    started(dists, active, t)
        .filter_map(|(d, a, tl)| Some(a.t_on? + d.profile().next_breakpoint(tl + 1e-9)?))
        .reduce(f64::min)
}

/// The sum of the external forces (world frame) at simulation time t.
pub fn total_force<const N: usize>(
    dists: &[Disturbance<N>],
    active: &[Active],
    t: f64,
) -> Vector2<f64> {
    started(dists, active, t)
        .map(|(d, _, tl)| d.force(tl))
        .sum()
}

/// The body point a force acts on; relocated at each leg swap so that it stays on the same
/// physical point of the robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attachment {
    pub body: usize,
    pub offset: Vector2<f64>,
}

impl Attachment {
    /// World position of the point (after forward kinematics into `data`).
    pub fn position<const N: usize>(&self, data: &Data<N>) -> Vector2<f64> {
        let cs = data.cs[self.body];
        data.origin[self.body]
            + Vector2::new(
                cs[0] * self.offset[0] - cs[1] * self.offset[1],
                cs[1] * self.offset[0] + cs[0] * self.offset[1],
            )
    }
}

impl<const N: usize> Disturbance<N> {
    /// A horizontal force on a named frame (the paper: the hip).
    pub fn horizontal_force(
        model: &Model<N>,
        frame: &str,
        profile: Profile,
    ) -> Result<Self, DisturbanceError> {
        let f = model
            .frame_id(frame)
            .ok_or_else(|| DisturbanceError::UnknownFrame {
                name: frame.to_string(),
                available: model.frame_list(),
            })?;
        profile.validate()?;
        Ok(Disturbance::Force {
            frame: f,
            direction: Vector2::new(1.0, 0.0),
            profile,
            onset: Onset::Time,
        })
    }

    pub fn profile(&self) -> &Profile {
        match self {
            Disturbance::Force { profile, .. } | Disturbance::Generalised { profile, .. } => {
                profile
            }
        }
    }

    pub fn onset(&self) -> Onset {
        match self {
            Disturbance::Force { onset, .. } | Disturbance::Generalised { onset, .. } => *onset,
        }
    }

    /// Its state at the start of a run (which starts step 1 at phase 0).
    pub fn start(&self, model: &Model<N>) -> Active {
        Active {
            at: self.attachment(model),
            t_on: match self.onset() {
                Onset::Time => Some(0.0),
                Onset::Phase { step, phase } => (step == 1 && phase == 0.0).then_some(0.0),
            },
        }
    }

    /// The gait phase at which this disturbance, in state `a`, is due to start during step
    /// `step` (1-based), if it is still waiting for an onset in that step.
    pub fn pending_phase(&self, a: &Active, step: usize) -> Option<f64> {
        match self.onset() {
            Onset::Phase { step: k, phase } if a.t_on.is_none() && k == step => Some(phase),
            _ => None,
        }
    }

    /// The initial attachment (for forces).
    pub fn attachment(&self, model: &Model<N>) -> Attachment {
        match self {
            Disturbance::Force { frame, .. } => Attachment {
                body: model.frames[*frame].body,
                offset: model.frames[*frame].offset,
            },
            Disturbance::Generalised { .. } => Attachment {
                body: 0,
                offset: Vector2::zeros(),
            },
        }
    }

    /// The force (world frame) at time t, zero for generalised disturbances.
    pub fn force(&self, t: f64) -> Vector2<f64> {
        match self {
            Disturbance::Force {
                direction, profile, ..
            } => direction * profile.value(t),
            Disturbance::Generalised { .. } => Vector2::zeros(),
        }
    }

    /// Generalised disturbance `d(t, q)`; `data` must hold the kinematics of q.
    pub fn generalised(
        &self,
        model: &Model<N>,
        data: &Data<N>,
        at: &Attachment,
        t: f64,
    ) -> VecN<N> {
        match self {
            Disturbance::Force {
                direction, profile, ..
            } => {
                let f = direction * profile.value(t);
                if f == Vector2::zeros() {
                    return VecN::<N>::zeros();
                }
                point_jacobian(model, data, at.body, &at.position(data)).transpose() * f
            }
            Disturbance::Generalised {
                vector, profile, ..
            } => vector * profile.value(t),
        }
    }
}

impl<const N: usize> Disturbance<N> {
    /// `ḋ(t, q, q̇) = J̇ᵀ F + Jᵀ Ḟ` (force) or `vector · profile'(t)`; `data` must hold the
    /// kinematics of q. For a planar chain column k of J is `s_k (p − o_k)^⊥`, so column k of J̇
    /// is `s_k (ṗ − ȯ_k)^⊥`.
    pub fn generalised_rate(
        &self,
        model: &Model<N>,
        data: &Data<N>,
        at: &Attachment,
        t: f64,
        qd: &VecN<N>,
    ) -> VecN<N> {
        match self {
            Disturbance::Force {
                direction, profile, ..
            } => {
                let (f, fd) = (direction * profile.value(t), direction * profile.rate(t));
                if f == Vector2::zeros() && fd == Vector2::zeros() {
                    return VecN::<N>::zeros();
                }
                let b = at.body;
                let p = at.position(data);
                let j = point_jacobian(model, data, b, &p);
                let pd = j * qd;
                let mut out = j.transpose() * fd;
                for k in 0..N {
                    if !model.ancestor[b][k] {
                        continue;
                    }
                    // Velocity of joint k's origin.
                    let ok = data.origin[k];
                    let mut vk = Vector2::zeros();
                    for i in 0..N {
                        if model.ancestor[k][i] {
                            vk += perp(ok - data.origin[i]) * (model.sign[i] * qd[i]);
                        }
                    }
                    out[k] += model.sign[k] * perp(pd - vk).dot(&f);
                }
                out
            }
            Disturbance::Generalised {
                vector, profile, ..
            } => vector * profile.rate(t),
        }
    }
}

/// Relocate a body point across the leg swap: `q_minus` before, `q_plus` after relabelling.
pub fn relocate<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    at: &Attachment,
    q_minus: &VecN<N>,
    q_plus: &VecN<N>,
) -> Attachment {
    forward_kinematics(model, data, q_minus);
    let foot = frame_position(model, data, model.swing_foot);
    let p = at.position(data) - foot;
    // New body b' is physically old body mirror[b']; the mirror map is an involution.
    let nb = model.mirror[at.body];
    forward_kinematics(model, data, q_plus);
    let r = p - data.origin[nb];
    let cs = data.cs[nb];
    Attachment {
        body: nb,
        offset: Vector2::new(cs[0] * r[0] + cs[1] * r[1], -cs[1] * r[0] + cs[0] * r[1]),
    }
}
