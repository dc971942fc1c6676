//! The ranges the settings are held to — one table for scenario keys, command-line flags and
//! Python, so that a value refused in one place is refused in all, with the same words.
//!
//! Each [`Limit`] says what the number is and its interval; [`Limit::check`] gives the error
//! text (the caller adds where the value came from: a file's line and key, or a flag).

/// The largest disturbance magnitude, amplitude or direction entry accepted, N or N·m.
pub const MAX_DISTURBANCE: f64 = 1e9;
/// The largest profile time (start, end, …) and simulated time accepted, s.
pub const MAX_TIME: f64 = 1e9;
/// The largest observer ε accepted, s. (At ε = 1e5 the paper's push run takes 14.7k
/// evaluations, at 0.1 26k; at 1e12 and beyond the evaluations exploded.)
pub const MAX_EPS: f64 = 1e6;

/// A number as the messages write it: plain for 0.001 ≤ |v| < 10⁴, else `1e-6`, `1e9`.
pub fn fmt(v: f64) -> String {
    if v.is_finite() && v != 0.0 && !(1e-3..1e4).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// A measured value as the messages write it: 4 decimals, or 4 significant digits in
/// scientific notation from 10⁴ on (a diverged phase of 4e149 is "4.100e149", not 150 digits).
pub fn fmt4(v: f64) -> String {
    if v.is_finite() && v.abs() >= 1e4 {
        format!("{v:.3e}")
    } else {
        format!("{v:.4}")
    }
}

/// An interval a setting must lie in, with the setting's name in words.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limit {
    /// What the number is, in words (with its unit).
    pub what: &'static str,
    /// The lower end.
    pub min: f64,
    /// Whether the lower end itself is allowed.
    pub min_allowed: bool,
    /// The upper end.
    pub max: f64,
    /// Whether the upper end itself is allowed.
    pub max_allowed: bool,
}

impl Limit {
    const fn open_closed(what: &'static str, min: f64, max: f64) -> Self {
        Limit {
            what,
            min,
            min_allowed: false,
            max,
            max_allowed: true,
        }
    }

    const fn closed(what: &'static str, min: f64, max: f64) -> Self {
        Limit {
            what,
            min,
            min_allowed: true,
            max,
            max_allowed: true,
        }
    }

    /// Whether `v` lies in the interval (NaN never does).
    pub fn contains(&self, v: f64) -> bool {
        let above = if self.min_allowed {
            v >= self.min
        } else {
            v > self.min
        };
        let below = if self.max_allowed {
            v <= self.max
        } else {
            v < self.max
        };
        above && below
    }

    /// The interval as written in messages, e.g. `(0, 1e9]`.
    pub fn interval(&self) -> String {
        format!(
            "{}{}, {}{}",
            if self.min_allowed { '[' } else { '(' },
            fmt(self.min),
            fmt(self.max),
            if self.max_allowed { ']' } else { ')' }
        )
    }

    /// `v` if it lies in the interval, else what is wrong in words.
    pub fn check(&self, v: f64) -> Result<f64, String> {
        if self.contains(v) {
            Ok(v)
        } else {
            Err(format!(
                "{} is not allowed: {} must be in {}",
                fmt(v),
                self.what,
                self.interval()
            ))
        }
    }

    /// Parse a command-line value and [`check`](Limit::check) it (for clap's `value_parser`).
    pub fn parse(&self, s: &str) -> Result<f64, String> {
        let v: f64 = s.trim().parse().map_err(|_| {
            format!(
                "'{s}' is not a number: {} must be in {}",
                self.what,
                self.interval()
            )
        })?;
        self.check(v)
    }
}

/// Simulated time, s.
pub const DURATION: Limit = Limit::closed("the simulated time (s)", 1e-6, MAX_TIME);
/// The controller's output error time constant ε_c, s (`Kp = 1/ε_c²`, `Kd = 2/ε_c`). The
/// integration's cost grows as 1/ε_c (the output dynamics' stiffness): measured on the paper's
/// push (3 s, `hzd-ndob run`), 10.3k evaluations at 0.03, 24k at 0.01, 151k (0.24 s) at 1e-3,
/// 957k (1.5 s) at 1e-4. Below 1e-3 s (Kp = 1e6) no actuator follows; the bound keeps a 15 s
/// run near a second. (Before, any positive value was taken: 1e-300 made Kp infinite.)
pub const EPS_C: Limit = Limit::closed("the controller time constant ε_c (s)", 1e-3, 100.0);
/// The observer's ε, s (`X = (ε/ν2) I`).
pub const OBSERVER_EPS: Limit = Limit::closed("the observer's ε (s)", 1e-6, MAX_EPS);
/// The extended Kalman filter's encoder angle noise σ_q, rad (its measurement covariance must
/// be positive definite; 1 rad is no encoder).
pub const EKF_Q_NOISE: Limit = Limit::closed("the angle noise σ_q (rad)", 1e-9, 1.0);
/// The extended Kalman filter's velocity noise σ_q̇, rad/s.
pub const EKF_QD_NOISE: Limit = Limit::closed("the velocity noise σ_q̇ (rad/s)", 1e-9, 10.0);
/// The extended Kalman filter's disturbance standard deviations (at the start, per impact),
/// N·m.
pub const EKF_DISTURBANCE_STD: Limit =
    Limit::closed("the disturbance's standard deviation (N·m)", 0.0, 1e6);
/// The integrator's relative tolerance (below 1e-13 the error estimate is rounding).
pub const RTOL: Limit = Limit {
    what: "the relative tolerance",
    min: 1e-13,
    min_allowed: true,
    max: 1e-2,
    max_allowed: false,
};
/// The integrator's absolute tolerance.
pub const ATOL: Limit = Limit::closed("the absolute tolerance", 1e-16, 1.0);
/// The weight of the observer's error in the integrator's error norm. Its cost grows as the
/// weighted tolerance nears rounding: measured on the paper's push (3 s, rtol 1e-8), 6.4k
/// evaluations at 1e-2, 31k at 1e-6 (73.5k, 0.1 s, at rtol 1e-13), 169k at 1e-9, 956k at 1e-10
/// (and 96 s at 1e-12, issue 32). The bound 1e-6 keeps every rtol within ~10× the default's
/// cost.
pub const OBSERVER_ERROR_WEIGHT: Limit = Limit::closed("the observer's error weight", 1e-6, 1e6);
/// The time series' rate, Hz (0: none).
pub const OUTPUT_RATE: Limit = Limit::closed("the output rate (Hz; 0: no time series)", 0.0, 1e6);
/// A controller clock's rate, Hz.
pub const CONTROLLER_RATE: Limit = Limit::open_closed("the controller rate (Hz)", 0.0, 1e5);
/// Sensor noise's sampling rate, Hz.
pub const NOISE_RATE: Limit = Limit::open_closed("the noise's sampling rate (Hz)", 0.0, 1e5);
/// A sensor noise's standard deviation, rad or rad/s.
pub const NOISE_STD: Limit = Limit::closed("a noise standard deviation (rad, rad/s)", 0.0, 100.0);
/// The design's SLSQP evaluations per run (whole numbers).
pub const DESIGN_EVALUATIONS: Limit = Limit::closed(
    "the design's evaluations per optimiser run",
    20.0,
    100_000.0,
);
/// A gait's average walking speed, m/s.
pub const SPEED: Limit = Limit::open_closed("the walking speed (m/s)", 0.0, 10.0);
/// A factor on the orbit's phase rate at the start.
pub const SPEED_FACTOR: Limit = Limit::open_closed("the speed factor", 0.0, 10.0);
/// A clearance of the swing foot, m.
pub const CLEARANCE: Limit = Limit::closed("the swing-foot clearance (m)", 0.0, 1.0);
/// How bent the knees stay at least, rad.
pub const KNEE_MARGIN: Limit = Limit::closed("the knee margin (rad)", 0.0, 1.5);
/// A force or torque magnitude, N or N·m.
pub const FORCE: Limit =
    Limit::closed("the force magnitude (N)", -MAX_DISTURBANCE, MAX_DISTURBANCE);

/// Gravity in a model description, m/s² (the Moon 1.6, Jupiter 24.8).
pub const GRAVITY: Limit = Limit::open_closed("gravity (m/s²)", 0.0, 1e3);
/// The foot–ground friction coefficient μ.
pub const FRICTION: Limit = Limit::open_closed("the friction coefficient μ", 0.0, 100.0);
/// An actuator's torque limit, N·m.
pub const TORQUE_LIMIT: Limit = Limit::open_closed("the torque limit (N·m)", 0.0, 1e9);
/// A joint's reflected rotor inertia, kg·m².
pub const ROTOR_INERTIA: Limit = Limit::closed("the rotor inertia (kg·m²)", 0.0, 1e6);

/// The most worker threads a sweep may ask for: 4 × the cores (more only add overhead; 10,000
/// threads on a 20-run sweep took minutes against 0.3 s on one).
pub fn max_threads() -> usize {
    4 * std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The longest name accepted (a scenario's or a sweep's), in characters.
pub const MAX_NAME: usize = 100;

/// A name that may become a folder's name (a scenario's or sweep's `name`, the default
/// `out/<name>`): one path component — not empty, at most [`MAX_NAME`] characters, no `/` or
/// `\`, no control character (a newline), not `.` or `..` and not starting with `.`. Else what
/// is wrong in words. A name is a name, never a path.
pub fn check_name(name: &str) -> Result<&str, String> {
    let why = if name.trim().is_empty() {
        "is empty"
    } else if name.chars().count() > MAX_NAME {
        "is longer than 100 characters"
    } else if name.contains(['/', '\\']) {
        "contains a '/' or '\\': a name is not a path (give the folder with --out)"
    } else if name.chars().any(char::is_control) {
        "contains a control character (a newline, a tab)"
    } else if name.starts_with('.') {
        "starts with '.' (a hidden or parent folder)"
    } else {
        return Ok(name);
    };
    Err(format!(
        "{:?} {why}",
        name.chars().take(MAX_NAME + 1).collect::<String>()
    ))
}

/// A thread count if it is from 1 to [`max_threads`], else what is wrong in words.
pub fn check_threads(n: usize) -> Result<usize, String> {
    let max = max_threads();
    if (1..=max).contains(&n) {
        Ok(n)
    } else {
        Err(format!(
            "{n} threads is not allowed: from 1 to {max} (4 × the {} cores here)",
            max / 4
        ))
    }
}

/// Parse a `--threads` value and [`check_threads`] it.
pub fn parse_threads(s: &str) -> Result<usize, String> {
    let n: usize = s
        .trim()
        .parse()
        .map_err(|_| format!("'{s}' is not a whole number of threads"))?;
    check_threads(n)
}

#[cfg(test)]
mod tests {
    #[test]
    fn measured_values_stay_short() {
        assert_eq!(super::fmt4(0.123456), "0.1235");
        assert_eq!(super::fmt4(-529.24351), "-529.2435");
        assert_eq!(super::fmt4(4.1e149), "4.100e149");
        assert_eq!(super::fmt4(f64::NAN), "NaN");
    }

    use super::*;

    #[test]
    fn limits_say_their_interval_and_refuse_nan() {
        assert_eq!(RTOL.interval(), "[1e-13, 0.01)");
        assert_eq!(OBSERVER_EPS.interval(), "[1e-6, 1e6]");
        assert_eq!(
            FORCE.check(1e308).unwrap_err(),
            "1e308 is not allowed: the force magnitude (N) must be in [-1e9, 1e9]"
        );
        assert!(RTOL.check(1e-8).is_ok() && RTOL.check(0.01).is_err());
        assert!(RTOL.check(f64::NAN).is_err());
        let e = DURATION.check(-1.0).unwrap_err();
        assert_eq!(
            e,
            "-1 is not allowed: the simulated time (s) must be in [1e-6, 1e9]"
        );
        assert_eq!(OUTPUT_RATE.parse(" 0 "), Ok(0.0));
        assert!(OUTPUT_RATE
            .parse("fast")
            .unwrap_err()
            .contains("not a number"));
        assert!(check_threads(0).is_err() && check_threads(1).is_ok());
        assert!(check_threads(max_threads() + 1).is_err());
    }
}
