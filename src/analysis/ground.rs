//! Push margins on a given ground (issue 33): the largest paper-shaped push each controller
//! survives on the floating plant's contact — MuJoCo's soft contact at a time constant, or a
//! ground of the user's — next to the rigid model's, with the gait's unpushed walk on that
//! ground (its speed and step time: a compliant impact loses more energy than the rigid
//! impact map the gait was designed with).
//!
//! A ground is named (`rigid`, `mujoco`, `mujoco-0.005`) or a TOML file holding a scenario's
//! `[plant]` table ([`GroundChoice::parse`]); it replaces the base scenario's plant and
//! nothing else, so the margins differ from the rigid model's by the ground alone.

pub use super::ground_error::GroundError;
use super::paper::ExperimentError;
use super::tolerance::{tolerance_table, ToleranceRow};
use crate::plant::{ContactSpec, Method};
use crate::scenario::{ModelCache, PlantImpact, PlantKind, PlantSection, Scenario};
use serde::{Deserialize, Serialize};

/// MuJoCo's step in the project's MJCF, s: the built-in MuJoCo grounds run at it, with
/// MuJoCo's semi-implicit Euler, as a MuJoCo user's simulation does.
pub const MUJOCO_STEP: f64 = 5e-4;

/// MuJoCo's default contact time constant (`solref[0]`), s.
pub const MUJOCO_TIMECONST: f64 = 0.02;

/// A ground to predict margins on: its name as the user gave it and the `[plant]` table it
/// stands for (`kind = "pinned"`: the paper's rigid model).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GroundChoice {
    /// The name given (a built-in name or the file's path).
    pub name: String,
    /// The plant the runs use.
    pub plant: PlantSection,
}

/// A ground file: a `[plant]` table, as in a scenario.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct GroundFile {
    plant: PlantSection,
}

impl GroundChoice {
    /// The paper's model: the stance foot pinned, rigid impacts.
    pub fn rigid() -> Self {
        GroundChoice {
            name: "rigid".into(),
            plant: PlantSection::default(),
        }
    }

    /// MuJoCo's soft contact at time constant `timeconst` s (damping ratio 1, MuJoCo's
    /// default `solimp`, 5 mm foot spheres, the model's μ) run as MuJoCo runs the project's
    /// MJCF: semi-implicit Euler at [`MUJOCO_STEP`], the controller every step, the observer
    /// held through each compliant impact.
    pub fn mujoco(timeconst: f64) -> Self {
        let name = if timeconst == MUJOCO_TIMECONST {
            "mujoco".to_string()
        } else {
            format!("mujoco-{timeconst}")
        };
        let ContactSpec::Mujoco {
            solimp,
            foot_radius,
            ..
        } = ContactSpec::default()
        else {
            unreachable!("the default contact is MuJoCo's")
        };
        GroundChoice {
            name,
            plant: PlantSection {
                kind: PlantKind::Floating,
                contact: Some(ContactSpec::Mujoco {
                    solref: [timeconst, 1.0],
                    solimp,
                    mu: None,
                    foot_radius,
                }),
                dt: Some(MUJOCO_STEP),
                method: Some(Method::SemiImplicitEuler),
                impact: Some(PlantImpact::Hold),
            },
        }
    }

    /// A ground as the user names it: `rigid`, `mujoco` (MuJoCo's default contact, 0.02 s),
    /// `mujoco-<τ>` (its time constant τ in s, e.g. `mujoco-0.005`), or a TOML file holding
    /// a `[plant]` table as a scenario's (`kind = "floating"`, `[plant.contact]`, …; checked
    /// when the runs are set up, with the file named).
    pub fn parse(given: &str) -> Result<Self, GroundError> {
        let s = given.trim();
        match s {
            "rigid" => return Ok(Self::rigid()),
            "mujoco" => return Ok(Self::mujoco(MUJOCO_TIMECONST)),
            _ => {}
        }
        if let Some(t) = s.strip_prefix("mujoco-") {
            let (min, max) = (2.0 * MUJOCO_STEP, 1.0);
            return match t.parse::<f64>() {
                Ok(tau) if (min..=max).contains(&tau) => Ok(Self::mujoco(tau)),
                _ => Err(GroundError::TimeConstant {
                    given: s.into(),
                    min,
                    max,
                }),
            };
        }
        let path = std::path::Path::new(s);
        if !s.ends_with(".toml") && !path.exists() {
            return Err(GroundError::Unknown { given: s.into() });
        }
        let file = |message: String| GroundError::File {
            path: s.into(),
            message,
        };
        let text = crate::input::read_text(path, crate::input::MAX_TEXT_FILE).map_err(file)?;
        let g: GroundFile = toml::from_str(&text).map_err(|e| {
            file(format!(
                "{} (a ground file holds one [plant] table, as a scenario's)",
                crate::input::toml_error(&text, &e)
            ))
        })?;
        Ok(GroundChoice {
            name: s.into(),
            plant: g.plant,
        })
    }

    /// A comma-separated list of grounds ([`GroundChoice::parse`] each).
    pub fn parse_list(given: &str) -> Result<Vec<Self>, GroundError> {
        given.split(',').map(Self::parse).collect()
    }

    /// `list` with the rigid model first (added if it is not there): margins are read beside
    /// the rigid model's.
    pub fn beside_rigid(mut list: Vec<Self>) -> Vec<Self> {
        if !list.iter().any(Self::is_rigid) {
            list.insert(0, Self::rigid());
        }
        list
    }

    /// Whether this is the paper's rigid model.
    pub fn is_rigid(&self) -> bool {
        self.plant.kind == PlantKind::Pinned
    }

    /// The ground in words, for reports.
    pub fn words(&self) -> String {
        let p = &self.plant;
        if self.is_rigid() {
            return "the paper's model: stance foot pinned, rigid impacts".into();
        }
        let contact = match p.contact.unwrap_or_default() {
            ContactSpec::Mujoco { solref, .. } => {
                format!(
                    "MuJoCo's soft contact, solref [{}, {}]",
                    solref[0], solref[1]
                )
            }
            ContactSpec::Compliant { .. } => "Hunt–Crossley and LuGre contact".into(),
            ContactSpec::Rigid { .. } => "rigid ground with Coulomb friction".into(),
        };
        let method = match p.method.unwrap_or_default() {
            Method::Rk4 => "RK4",
            Method::SemiImplicitEuler => "semi-implicit Euler",
        };
        let dt = p.dt.unwrap_or(p.contact.unwrap_or_default().default_dt());
        format!("floating plant on {contact}, {method} at {} ms", dt * 1e3)
    }

    /// `base` on this ground: its `[plant]` replaced and, on a floating plant, the torques
    /// saturated at the model's limits (a robot's motors saturate, as the project's MJCF's
    /// actuators do: unsaturated, a falling robot's torques reach 1e4 N·m and the run ends as
    /// a numerical failure, not a fall). An error in the ground's settings names the ground.
    pub fn apply(&self, base: &Scenario, models: &ModelCache) -> Result<Scenario, ExperimentError> {
        let floating = !self.is_rigid();
        base.derive(
            |f| {
                f.plant = self.plant;
                if floating {
                    // The pinned model's integrator settings mean nothing on the floating
                    // plant (its step and method are the ground's); its motors saturate.
                    f.integrator = Default::default();
                    f.controller.saturate = true;
                }
            },
            models,
        )
        .map_err(|e| match e {
            crate::scenario::ScenarioError::At { key, message, .. }
                if key.starts_with("plant") || key.starts_with("controller.rate") =>
            {
                ExperimentError::Ground(GroundError::File {
                    path: self.name.clone(),
                    message: format!("{key}: {message}"),
                })
            }
            e => e.into(),
        })
    }
}

/// The gait's unpushed walk on a ground, with the nominal controller: over the second half
/// of a run of the base scenario's duration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct UnpushedWalk {
    /// Whether the robot walks to the end unpushed.
    pub walks: bool,
    /// Mean speed over the steps of the run's second half, m/s (`None`: too few steps).
    pub speed: Option<f64>,
    /// Mean step time over the same steps, s.
    pub step_time: Option<f64>,
    /// Steps taken.
    pub steps: usize,
    /// Why it did not walk to the end.
    pub why: Option<String>,
}

/// The mean speed and step time over the second half of the steps `(step_time, step_length)`
/// (`None` with fewer than two steps there).
fn steady(steps: &[(f64, f64)]) -> Option<(f64, f64)> {
    let late = &steps[steps.len() / 2..];
    if late.len() < 2 {
        return None;
    }
    let (t, l) = late
        .iter()
        .fold((0.0, 0.0), |(t, l), &(dt, dl)| (t + dt, l + dl));
    (t > 0.0).then(|| (l / t, t / late.len() as f64))
}

/// The unpushed walk of `base` (its first disturbance set to zero) with the nominal
/// controller at `eps_c`.
pub fn unpushed_walk(
    base: &Scenario,
    models: &ModelCache,
    eps_c: f64,
) -> Result<UnpushedWalk, ExperimentError> {
    let sc = super::tolerance::variant(base, models, eps_c, "none", 0.0)?;
    crate::with_model!(sc.model(), m => {
        let (steps, fell, why, n) = if sc.is_floating() {
            let r = sc.run_floating(m)?.run;
            let s: Vec<_> = r.touchdowns.iter().map(|t| (t.step_time, t.step_length)).collect();
            (s, r.fell, r.why, r.steps)
        } else {
            let r = sc.run(m)?.result;
            let s: Vec<_> = r.impacts.iter().map(|t| (t.step_time, t.step_length)).collect();
            (s, r.fell, r.fall_reason, r.steps)
        };
        let st = steady(&steps);
        Ok(UnpushedWalk {
            walks: !fell,
            speed: st.map(|s| s.0),
            step_time: st.map(|s| s.1),
            steps: n,
            why,
        })
    })
}

/// The margins on one ground: the unpushed walk there and the tolerance table.
#[derive(Debug, Clone, Serialize)]
pub struct GroundMargins {
    /// The ground's name.
    pub ground: String,
    /// The ground in words.
    pub description: String,
    /// The gait's unpushed walk there (nominal controller, at the first ε_c).
    pub unpushed: UnpushedWalk,
    /// The largest pushes each compensation survives, per ε_c.
    pub rows: Vec<ToleranceRow>,
}

/// The margins of `base` (a tolerance scenario: its first disturbance is the push) on each of
/// `grounds`, for ε_c ∈ `eps_cs`, bisected to `tol` N up to `max` N, and with `grid` checked
/// on that grid too ([`super::tolerance::grid_check`]) (`models`: where the runs find the
/// base's model and gait).
pub fn ground_margins(
    base: &Scenario,
    models: &ModelCache,
    grounds: &[GroundChoice],
    eps_cs: &[f64],
    tol: f64,
    max: f64,
    grid: Option<f64>,
) -> Result<Vec<GroundMargins>, ExperimentError> {
    grounds
        .iter()
        .map(|g| {
            let sc = g.apply(base, models)?;
            Ok(GroundMargins {
                ground: g.name.clone(),
                description: g.words(),
                unpushed: unpushed_walk(&sc, models, eps_cs[0])?,
                rows: tolerance_table(&sc, models, eps_cs, tol, max, grid)?,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grounds_are_named_or_read_from_a_plant_table_and_bad_ones_are_said() {
        assert!(GroundChoice::parse("rigid").unwrap().is_rigid());
        let g = GroundChoice::parse("mujoco").unwrap();
        assert_eq!(g, GroundChoice::mujoco(0.02));
        assert_eq!(g.name, "mujoco");
        let g = GroundChoice::parse(" mujoco-0.005").unwrap();
        assert_eq!(g.name, "mujoco-0.005");
        assert!(matches!(
            g.plant.contact,
            Some(ContactSpec::Mujoco {
                solref: [0.005, 1.0],
                ..
            })
        ));
        assert_eq!(
            g.words(),
            "floating plant on MuJoCo's soft contact, solref [0.005, 1], semi-implicit Euler at 0.5 ms"
        );
        for bad in ["mujoco-0.0001", "mujoco-x", "mujoco-"] {
            let e = GroundChoice::parse(bad).unwrap_err();
            assert!(matches!(e, GroundError::TimeConstant { .. }), "{bad}: {e}");
            assert!(e.to_string().contains("[0.001, 1]"), "{e}");
        }
        let e = GroundChoice::parse("mujuco").unwrap_err().to_string();
        assert!(e.contains("'mujuco'") && e.contains("mujoco-0.005"), "{e}");
        assert_eq!(GroundChoice::parse_list("rigid,mujoco").unwrap().len(), 2);

        let d = std::env::temp_dir().join(format!("hzd-ndob-ground-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let ok = d.join("stiff.toml");
        std::fs::write(
            &ok,
            "[plant]\nkind = \"floating\"\nmethod = \"rk4\"\ndt = 0.00025\n[plant.contact]\nlaw = \"mujoco\"\nsolref = [0.005, 1.0]\n",
        )
        .unwrap();
        let g = GroundChoice::parse(ok.to_str().unwrap()).unwrap();
        assert_eq!(g.plant.method, Some(Method::Rk4));
        assert!(g.words().ends_with("RK4 at 0.25 ms"), "{}", g.words());
        let typo = d.join("typo.toml");
        std::fs::write(&typo, "[plant]\nkind = \"floating\"\nsolrf = 1\nSECRET=1\n").unwrap();
        let e = GroundChoice::parse(typo.to_str().unwrap())
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 3") && e.contains("solrf"), "{e}");
        assert!(!e.contains("SECRET"), "{e}");
        let missing = d.join("missing.toml");
        let e = GroundChoice::parse(missing.to_str().unwrap()).unwrap_err();
        assert!(matches!(e, GroundError::File { .. }), "{e}");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn the_steady_walk_is_the_second_half_of_the_steps() {
        assert_eq!(steady(&[(0.5, 0.3), (0.4, 0.3)]), None);
        let s = steady(&[(9.0, 0.0), (0.5, 0.3), (0.5, 0.3), (0.4, 0.3)]).unwrap();
        assert!((s.0 - 0.6 / 0.9).abs() < 1e-12 && (s.1 - 0.45).abs() < 1e-12);
    }
}
