//! Scalar time profiles: the shapes a disturbance takes over time.

use super::DisturbanceError;
use serde::{Deserialize, Serialize};

/// A scalar time profile (multiplies a force direction or a generalised-force vector).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Profile {
    /// 0 until `start`, linear to `magnitude` at `full`, held to `hold_end`, linear to 0 at `end`.
    Trapezoid {
        /// Start of the profile (s of its clock).
        start: f64,
        /// When it reaches its magnitude, s.
        full: f64,
        /// When it starts back to 0, s.
        hold_end: f64,
        /// When it is back at 0 (or ends), s.
        end: f64,
        /// Its value when full.
        magnitude: f64,
    },
    /// 0 until `start`, linear to `magnitude` at `end`, then held.
    Ramp {
        /// Start of the profile (s of its clock).
        start: f64,
        /// When it is back at 0 (or ends), s.
        end: f64,
        /// Its value when full.
        magnitude: f64,
    },
    /// `magnitude` from `time` on (a jump).
    Step {
        /// When it jumps, s.
        time: f64,
        /// Its value after the jump.
        magnitude: f64,
    },
    /// `magnitude` on `[start, end)` (two jumps).
    Pulse {
        /// Start of the profile (s of its clock).
        start: f64,
        /// When it is back at 0 (or ends), s.
        end: f64,
        /// Its value when full.
        magnitude: f64,
    },
    /// `amplitude · sin(2π frequency (t − start) + phase)` from `start` on.
    Sinusoid {
        /// Amplitude.
        amplitude: f64,
        /// Frequency, Hz.
        frequency: f64,
        /// Phase at `start`, rad.
        phase: f64,
        /// Start of the profile (s of its clock).
        start: f64,
    },
    /// The sum of several profiles.
    Sum {
        /// The profiles added.
        parts: Vec<Profile>,
    },
}

pub use crate::limits::{MAX_DISTURBANCE, MAX_TIME};
/// The largest sinusoid frequency accepted, Hz (2π f t stays far from overflow over any run).
pub const MAX_FREQUENCY: f64 = 1e6;

/// A number as messages echo it: in scientific notation when it is huge or tiny (`1e308`, not
/// its 309 digits), else as written.
pub fn num(v: f64) -> String {
    if v.is_finite() && v != 0.0 && !(1e-6..1e9).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

impl Profile {
    /// The profile's numbers with their names and the largest size accepted for each.
    fn numbers(&self) -> Vec<(&'static str, f64, f64)> {
        let (m, t, f) = (MAX_DISTURBANCE, MAX_TIME, MAX_FREQUENCY);
        match self {
            Profile::Trapezoid {
                start,
                full,
                hold_end,
                end,
                magnitude,
            } => vec![
                ("start", *start, t),
                ("full", *full, t),
                ("hold_end", *hold_end, t),
                ("end", *end, t),
                ("magnitude", *magnitude, m),
            ],
            Profile::Ramp {
                start,
                end,
                magnitude,
            }
            | Profile::Pulse {
                start,
                end,
                magnitude,
            } => vec![
                ("start", *start, t),
                ("end", *end, t),
                ("magnitude", *magnitude, m),
            ],
            Profile::Step { time, magnitude } => {
                vec![("time", *time, t), ("magnitude", *magnitude, m)]
            }
            Profile::Sinusoid {
                amplitude,
                frequency,
                phase,
                start,
            } => vec![
                ("amplitude", *amplitude, m),
                ("frequency", *frequency, f),
                ("phase", *phase, 1e9),
                ("start", *start, t),
            ],
            Profile::Sum { .. } => Vec::new(),
        }
    }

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

    /// Set its magnitude (a sinusoid's amplitude), as the key `profile.magnitude` does; `false`
    /// for a sum, which has no one magnitude.
    pub fn set_magnitude(&mut self, value: f64) -> bool {
        match self {
            Profile::Trapezoid { magnitude, .. }
            | Profile::Ramp { magnitude, .. }
            | Profile::Pulse { magnitude, .. }
            | Profile::Step { magnitude, .. } => *magnitude = value,
            Profile::Sinusoid { amplitude, .. } => *amplitude = value,
            Profile::Sum { .. } => return false,
        }
        true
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
        // Finite is not enough: 1e308 × a direction, or 2π f t over a run, overflows to NaN.
        for (what, v, limit) in self.numbers() {
            if !v.is_finite() {
                return bad(format!("{what} = {v} must be a finite number"));
            }
            if v.abs() > limit {
                return bad(format!(
                    "{what} = {} is out of range: at most {} in size",
                    num(v),
                    num(limit)
                ));
            }
        }
        match self {
            Profile::Trapezoid {
                start,
                full,
                hold_end,
                end,
                ..
            } => {
                if !(start < full && full <= hold_end && hold_end < end) {
                    return bad(format!("trapezoid times must satisfy start < full ≤ hold_end < end, got {start}, {full}, {hold_end}, {end}"));
                }
            }
            Profile::Ramp { start, end, .. } | Profile::Pulse { start, end, .. } => {
                if start >= end {
                    return bad(format!("start {start} must be before end {end}"));
                }
            }
            Profile::Step { .. } => {}
            Profile::Sinusoid { frequency, .. } => {
                if *frequency < 0.0 {
                    return bad(format!("sinusoid: frequency {frequency} must be ≥ 0"));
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
