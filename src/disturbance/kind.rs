//! What a disturbance is: a force on a body point, mapped to the joints by `d = Jᵀ(q) F`, or a
//! generalised force; when its profile's clock starts; and its state during a run.

use super::profile::Profile;
use super::DisturbanceError;
use crate::model::perp;
use crate::model::{forward_kinematics, frame_position, point_jacobian, Data, Model, VecN};
use nalgebra::Vector2;

/// When a disturbance's profile clock starts.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Onset {
    /// The profile's times are simulation times.
    #[default]
    Time,
    /// The profile's times count from the instant step `step` (1 = the run's first step)
    /// reaches the normalised gait phase `phase` ∈ [0, 1) (0: at the impact that starts it).
    Phase {
        /// The step, 1 = the run's first.
        step: usize,
        /// The normalised gait phase s ∈ [0, 1).
        phase: f64,
    },
}

/// Where a disturbance acts.
#[derive(Debug, Clone, PartialEq)]
pub enum Disturbance<const N: usize> {
    /// A force `direction · profile(t)` (world frame, N) on a body point (a frame of the model).
    Force {
        /// The frame (index into the model's frames) the force acts at.
        frame: usize,
        /// The force per unit of the profile, world frame.
        direction: Vector2<f64>,
        /// Its time profile.
        profile: Profile,
        /// When the profile's clock starts.
        onset: Onset,
    },
    /// A generalised force `vector · profile(t)` on the joints.
    Generalised {
        /// The generalised force per unit of the profile.
        vector: VecN<N>,
        /// Its time profile.
        profile: Profile,
        /// When the profile's clock starts.
        onset: Onset,
    },
}

/// The body point a force acts on; relocated at each leg swap so that it stays on the same
/// physical point of the robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attachment {
    /// The body it is fixed on.
    pub body: usize,
    /// Its position in the body's frame, m.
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

    /// Its time profile.
    pub fn profile(&self) -> &Profile {
        match self {
            Disturbance::Force { profile, .. } | Disturbance::Generalised { profile, .. } => {
                profile
            }
        }
    }

    /// When its profile's clock starts.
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

/// A disturbance's state during a run: the body point it acts on now, and the simulation time
/// its profile's clock started (`None`: not yet, it is zero).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Active {
    /// Where a force acts now (followed through the leg swaps).
    pub at: Attachment,
    /// When its profile's clock started (`None`: not yet).
    pub t_on: Option<f64>,
}

impl Active {
    /// The profile's time at simulation time t (`None` before the onset).
    pub fn local_time(&self, t: f64) -> Option<f64> {
        self.t_on.map(|t0| t - t0)
    }
}
