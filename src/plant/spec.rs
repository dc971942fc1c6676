//! The ground as a user writes it (a scenario's `[plant]` table, the Python API's keywords):
//! typed and checked once here, into a [`Ground`].

use super::{
    CompliantContact, FloatingError, Ground, GroundContact, Method, RigidContact, SoftContact,
};
use serde::{Deserialize, Serialize};

/// The contact law and its parameters, as written: `law = "mujoco"` (MuJoCo's soft contact,
/// MuJoCo's defaults for what is left out) or `law = "compliant"` (Hunt–Crossley and LuGre,
/// [`CompliantContact::stiff`]'s values for what is left out) or `law = "rigid"` (rigid ground
/// with Coulomb friction). `mu` left out: the model's.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(tag = "law", rename_all = "snake_case", deny_unknown_fields)]
pub enum ContactSpec {
    /// MuJoCo's soft contact.
    Mujoco {
        /// `[time constant (s), damping ratio]`.
        #[serde(default = "default_solref")]
        solref: [f64; 2],
        /// `[d_min, d_max, width (m), midpoint, power]`.
        #[serde(default = "default_solimp")]
        solimp: [f64; 5],
        /// Friction coefficient.
        mu: Option<f64>,
        /// The foot spheres' radius, m.
        #[serde(default = "default_radius")]
        foot_radius: f64,
    },
    /// Hunt–Crossley normal force and LuGre bristle friction.
    Compliant {
        /// N/mⁿ.
        stiffness: Option<f64>,
        /// n.
        exponent: Option<f64>,
        /// s/m.
        damping: Option<f64>,
        /// Friction coefficient.
        mu: Option<f64>,
        /// σ₀, N/m.
        bristle_stiffness: Option<f64>,
        /// σ₁, N·s/m.
        bristle_damping: Option<f64>,
        /// σ₂, N·s/m.
        viscous: Option<f64>,
    },
    /// Rigid ground with Coulomb friction.
    Rigid {
        /// Friction coefficient.
        mu: Option<f64>,
    },
}

impl ContactSpec {
    /// The integration step a law gets when `dt` is left out, s: MuJoCo's step of the
    /// project's MJCF (0.5 ms) for `mujoco`, 0.1 ms for the stiff `compliant` ground, 1 ms (a
    /// robot's 1 kHz clock; its events are located within the step) for `rigid`.
    pub fn default_dt(&self) -> f64 {
        match self {
            ContactSpec::Mujoco { .. } => 5e-4,
            ContactSpec::Compliant { .. } => 1e-4,
            ContactSpec::Rigid { .. } => 1e-3,
        }
    }
}

fn default_solref() -> [f64; 2] {
    [0.02, 1.0]
}

fn default_solimp() -> [f64; 5] {
    [0.9, 0.95, 0.001, 0.5, 2.0]
}

fn default_radius() -> f64 {
    0.005
}

impl Default for ContactSpec {
    fn default() -> Self {
        ContactSpec::Mujoco {
            solref: default_solref(),
            solimp: default_solimp(),
            mu: None,
            foot_radius: default_radius(),
        }
    }
}

/// The floating plant's ground as written: the contact, the step (default
/// [`ContactSpec::default_dt`]), the controller's period
/// (default: every step) and the method (default RK4).
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct GroundSpec {
    /// The contact law.
    #[serde(default)]
    pub contact: ContactSpec,
    /// The integration step, s.
    pub dt: Option<f64>,
    /// The controller's period, s.
    pub control_period: Option<f64>,
    /// `"rk4"` or `"semi_implicit_euler"`.
    #[serde(default)]
    pub method: Method,
}

impl GroundSpec {
    /// The [`Ground`] this describes for a model of friction coefficient `model_mu`, checked
    /// (every parameter with its key and range).
    pub fn ground(&self, model_mu: f64) -> Result<Ground, FloatingError> {
        let contact = match self.contact {
            ContactSpec::Mujoco {
                solref,
                solimp,
                mu,
                foot_radius,
            } => GroundContact::Soft(SoftContact {
                timeconst: solref[0],
                dampratio: solref[1],
                solimp,
                mu: mu.unwrap_or(model_mu),
                foot_radius,
            }),
            ContactSpec::Compliant {
                stiffness,
                exponent,
                damping,
                mu,
                bristle_stiffness,
                bristle_damping,
                viscous,
            } => {
                let d = CompliantContact::stiff();
                GroundContact::Compliant(CompliantContact {
                    stiffness: stiffness.unwrap_or(d.stiffness),
                    exponent: exponent.unwrap_or(d.exponent),
                    damping: damping.unwrap_or(d.damping),
                    mu: mu.unwrap_or(model_mu),
                    bristle_stiffness: bristle_stiffness.unwrap_or(d.bristle_stiffness),
                    bristle_damping: bristle_damping.unwrap_or(d.bristle_damping),
                    viscous: viscous.unwrap_or(d.viscous),
                })
            }
            ContactSpec::Rigid { mu } => GroundContact::Rigid(RigidContact {
                mu: mu.unwrap_or(model_mu),
            }),
        };
        let dt = self.dt.unwrap_or(self.contact.default_dt());
        let g = Ground {
            contact,
            dt,
            control_period: self.control_period.unwrap_or(dt),
            method: self.method,
        };
        g.check()?;
        Ok(g)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ground_is_read_with_mujocos_defaults_and_checked_with_its_key() {
        let g: GroundSpec = serde_json::from_str(r#"{"contact": {"law": "mujoco"}}"#).unwrap();
        let ground = g.ground(0.8).unwrap();
        assert_eq!(ground.dt, 5e-4);
        assert_eq!(ground.control_period, 5e-4);
        assert_eq!(
            ground.contact,
            GroundContact::Soft(SoftContact {
                mu: 0.8,
                ..SoftContact::mujoco_default(1.0)
            })
        );
        let g: GroundSpec = serde_json::from_str(
            r#"{"contact": {"law": "mujoco", "solref": [0.0005, 1]}, "method": "semi_implicit_euler"}"#,
        )
        .unwrap();
        assert_eq!(
            g.ground(1.0).unwrap_err().to_string(),
            "contact.solref[0]: 0.0005 is not allowed: it must be a time constant ≥ twice the \
             integration step"
        );
        let e = serde_json::from_str::<GroundSpec>(
            r#"{"contact": {"law": "mujoco", "solrf": [0.02, 1]}}"#,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("solrf"), "{e}");
        let e = serde_json::from_str::<GroundSpec>(r#"{"contact": {"law": "rubber"}}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("rubber") && e.contains("mujoco"), "{e}");
        let g: GroundSpec =
            serde_json::from_str(r#"{"contact": {"law": "compliant", "stiffness": -1}}"#).unwrap();
        assert!(g
            .ground(1.0)
            .unwrap_err()
            .to_string()
            .starts_with("contact.stiffness"));
    }
}
