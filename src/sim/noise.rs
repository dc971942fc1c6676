//! Sensor noise on the measured joint positions and velocities: what the controller and the
//! observer see is `q + n_q(t)`, `q̇ + n_q̇(t)`, while the robot moves with its true state.
//!
//! The noise is Gaussian white noise sampled at `rate` (a sensor's sampling rate) and
//! interpolated linearly between samples, so that the adaptive integrator can step through it
//! (a sample-and-hold signal would jump at every sample); the simulator also ends its steps
//! on the samples, where the slope changes. Each sample is a pure function of
//! `(seed, channel, sample index)` (a counter-based generator), so a run is the same for a
//! given seed whatever the order of evaluations, threads or integrator steps.

use crate::model::VecN;

/// Sensor noise: standard deviations per joint and a seed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorNoise<const N: usize> {
    /// Standard deviation of the position noise per joint, rad.
    pub q_std: VecN<N>,
    /// Standard deviation of the velocity noise per joint, rad/s.
    pub qd_std: VecN<N>,
    /// Samples per second (> 0).
    pub rate: f64,
    /// The random seed: the same seed gives the same noise.
    pub seed: u64,
}

/// SplitMix64's finaliser: a bijective 64-bit mix.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A uniform number in (0, 1) from 53 random bits.
fn unit(bits: u64) -> f64 {
    ((bits >> 11) as f64 + 0.5) / (1u64 << 53) as f64
}

/// One uniform sample in (0, 1) for `(seed, channel, k)`: the same counter-based generator.
pub fn uniform(seed: u64, channel: u64, k: u64) -> f64 {
    unit(mix(
        seed ^ mix(channel.wrapping_mul(0xA24B_AED4_963E_E407) ^ k)
    ))
}

/// One standard normal sample for `(seed, channel, k)` (Box–Muller on two mixed counters).
pub fn gaussian(seed: u64, channel: u64, k: i64) -> f64 {
    let base = mix(seed ^ mix(channel.wrapping_mul(0xD1B5_4A32_D192_ED03) ^ k as u64));
    let u1 = unit(mix(base));
    let u2 = unit(mix(base ^ 0x5851_F42D_4C95_7F2D));
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Invalid sensor-noise settings.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum NoiseError {
    /// The sampling rate is not a positive number.
    #[error("the noise sampling rate {0} Hz must be a positive number")]
    Rate(f64),
    /// A standard deviation is negative or not finite.
    #[error("noise standard deviations must be finite and ≥ 0")]
    Deviation,
}

impl<const N: usize> SensorNoise<N> {
    /// `(n_q(t), n_q̇(t))`.
    pub fn at(&self, t: f64) -> (VecN<N>, VecN<N>) {
        let s = t * self.rate;
        let k = s.floor();
        let w = s - k;
        let k = k as i64;
        let sample = |c: usize| {
            let a = gaussian(self.seed, c as u64, k);
            let b = gaussian(self.seed, c as u64, k + 1);
            a + w * (b - a)
        };
        let mut nq = VecN::<N>::zeros();
        let mut nqd = VecN::<N>::zeros();
        for j in 0..N {
            if self.q_std[j] != 0.0 {
                nq[j] = self.q_std[j] * sample(j);
            }
            if self.qd_std[j] != 0.0 {
                nqd[j] = self.qd_std[j] * sample(N + j);
            }
        }
        (nq, nqd)
    }

    /// The first sample time after `t` (more than a picosecond after it).
    pub fn next_sample_after(&self, t: f64) -> f64 {
        let k = (t * self.rate + 1e-9).floor() + 1.0;
        k / self.rate
    }

    /// Check the settings: finite, non-negative deviations and a positive rate.
    pub fn validate(&self) -> Result<(), NoiseError> {
        if !(self.rate.is_finite() && self.rate > 0.0) {
            return Err(NoiseError::Rate(self.rate));
        }
        if self
            .q_std
            .iter()
            .chain(self.qd_std.iter())
            .any(|v| !(v.is_finite() && *v >= 0.0))
        {
            return Err(NoiseError::Deviation);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaussian_has_unit_moments_and_is_reproducible() {
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|k| gaussian(7, 3, k)).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        let kurt = xs.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / n as f64 / var.powi(2);
        // Standard errors: mean 1/√n ≈ 0.0022, variance √(2/n) ≈ 0.0032, kurtosis √(24/n) ≈ 0.011.
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.015, "variance {var}");
        assert!((kurt - 3.0).abs() < 0.06, "kurtosis {kurt}");
        // Neighbouring samples and channels are uncorrelated.
        let lag: f64 = (0..n - 1)
            .map(|k| xs[k as usize] * xs[k as usize + 1])
            .sum::<f64>()
            / n as f64;
        let cross: f64 = (0..n)
            .map(|k| xs[k as usize] * gaussian(7, 4, k))
            .sum::<f64>()
            / n as f64;
        assert!(lag.abs() < 0.01 && cross.abs() < 0.01, "{lag} {cross}");
        assert_eq!(gaussian(7, 3, 12345), xs[12345]);
        assert_ne!(gaussian(8, 3, 12345), xs[12345]);
    }

    #[test]
    fn noise_interpolates_between_samples() {
        let nz = SensorNoise::<3> {
            q_std: VecN::<3>::new(0.0, 0.01, 0.02),
            qd_std: VecN::<3>::new(0.1, 0.0, 0.0),
            rate: 1000.0,
            seed: 1,
        };
        let (a, _) = nz.at(0.002);
        let (b, _) = nz.at(0.003);
        let (m, md) = nz.at(0.0025);
        assert_eq!(a[0], 0.0);
        assert_eq!(md[1], 0.0);
        assert!(((a[1] + b[1]) / 2.0 - m[1]).abs() < 1e-15);
        assert!((a[2] / 0.02 - gaussian(1, 2, 2)).abs() < 1e-12);
        assert!(nz.validate().is_ok());
        assert!(SensorNoise { rate: 0.0, ..nz }.validate().is_err());
    }
}
