//! Gait files (TOML): self-describing and readable by a person.
//!
//! ```toml
//! [gait]
//! model = "rabbit"           # the model it was designed for
//! degree = 5                 # Bézier degree M
//! theta_plus = -0.2          # θ⁺ = c0 q⁺
//! theta_minus = 0.2          # θ⁻ = c0 q⁻
//! c0 = [1.0, 0.5, 0.0, 0.0, 0.0]
//! H0 = [[0.0, 1.0, 0.0, 0.0, 0.0], ...]   # N−1 rows
//! alpha = [[...], ...]       # N−1 rows of M+1 Bézier coefficients
//! [design]                   # the settings it came from (free-form, for the record)
//! ```

use super::{invariance_defect, Gait, GaitError};
use crate::model::Model;
use serde::{Deserialize, Serialize};

/// Invariance defect above which a gait file is rejected.
pub const INVARIANCE_TOL: f64 = 1e-9;

/// The `[gait]` table.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GaitSection {
    pub model: String,
    pub degree: usize,
    pub theta_plus: f64,
    pub theta_minus: f64,
    pub c0: Vec<f64>,
    #[serde(rename = "H0")]
    pub h0: Vec<Vec<f64>>,
    pub alpha: Vec<Vec<f64>>,
}

/// A whole gait file.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GaitFile {
    /// The `[gait]` table: model, coordinates, Bézier coefficients.
    pub gait: GaitSection,
    /// The `[design]` table: the settings and command the gait came from.
    pub design: Option<toml::Table>,
}

impl GaitFile {
    /// Parse TOML text; `path` names the file in errors.
    pub fn parse(text: &str, path: &str) -> Result<Self, GaitError> {
        toml::from_str(text).map_err(|e| GaitError::File {
            path: path.to_string(),
            reason: e.to_string().trim().replace('\n', " "),
        })
    }

    /// Read a file.
    pub fn read(path: &str) -> Result<Self, GaitError> {
        let text = std::fs::read_to_string(path).map_err(|e| GaitError::File {
            path: path.to_string(),
            reason: e.to_string(),
        })?;
        Self::parse(&text, path)
    }

    /// Build the gait for `model`, checking the model name, sizes and values, but not invariance.
    pub fn to_gait_unchecked<const N: usize>(
        &self,
        model: &Model<N>,
        path: &str,
    ) -> Result<Gait<N>, GaitError> {
        let g = &self.gait;
        let bad = |reason: String| GaitError::File {
            path: path.to_string(),
            reason,
        };
        if g.model != model.name {
            return Err(GaitError::WrongModel {
                gait: g.model.clone(),
                model: model.name.clone(),
            });
        }
        if g.c0.len() != N {
            return Err(bad(format!(
                "gait.c0 has {} entries; model '{}' has {N} joints",
                g.c0.len(),
                model.name
            )));
        }
        if g.h0.len() != N - 1 || g.h0.iter().any(|r| r.len() != N) {
            return Err(bad(format!(
                "gait.H0 must have {} rows of {N} entries",
                N - 1
            )));
        }
        if g.alpha.len() != N - 1 {
            return Err(bad(format!(
                "gait.alpha has {} rows; there are {} outputs",
                g.alpha.len(),
                N - 1
            )));
        }
        if !(3..=super::bezier::MAX_DEGREE).contains(&g.degree) {
            return Err(bad(format!(
                "gait.degree = {}: must be from 3 to {}",
                g.degree,
                super::bezier::MAX_DEGREE
            )));
        }
        for (i, r) in g.alpha.iter().enumerate() {
            if r.len() != g.degree + 1 {
                return Err(bad(format!(
                    "gait.alpha row {} has {} coefficients; degree {} needs {}",
                    i + 1,
                    r.len(),
                    g.degree,
                    g.degree + 1
                )));
            }
        }
        let all =
            g.c0.iter()
                .chain(g.h0.iter().flatten())
                .chain(g.alpha.iter().flatten())
                .chain([&g.theta_plus, &g.theta_minus]);
        if all.into_iter().any(|x| !x.is_finite()) {
            return Err(bad("every number must be finite".into()));
        }
        let mut gait = Gait::new(
            &g.model,
            &g.h0,
            &g.c0,
            &g.alpha,
            g.theta_plus,
            g.theta_minus,
        )
        .map_err(|e| match e {
            GaitError::File { reason, .. } => bad(reason),
            e => e,
        })?;
        gait.design = self.design.clone();
        Ok(gait)
    }

    /// Build the gait for `model` and require hybrid invariance.
    pub fn to_gait<const N: usize>(
        &self,
        model: &Model<N>,
        path: &str,
    ) -> Result<Gait<N>, GaitError> {
        let gait = self.to_gait_unchecked(model, path)?;
        let defect = invariance_defect(model, &gait)?;
        if defect > INVARIANCE_TOL {
            return Err(GaitError::NotInvariant {
                path: path.to_string(),
                defect,
                tol: INVARIANCE_TOL,
            });
        }
        Ok(gait)
    }

    /// The file for a gait.
    pub fn from_gait<const N: usize>(gait: &Gait<N>) -> Self {
        GaitFile {
            gait: GaitSection {
                model: gait.model.clone(),
                degree: gait.degree(),
                theta_plus: gait.theta_plus,
                theta_minus: gait.theta_minus,
                c0: gait.c0(),
                h0: gait.h0(),
                alpha: gait.alpha(),
            },
            design: gait.design.clone(),
        }
    }

    /// TOML text with a header comment.
    pub fn to_toml(&self) -> String {
        let body = toml::to_string(self).expect("gait serialises");
        format!(
            "# hzd-ndob gait: Bézier virtual constraints y = H0 q − h_d(θ), θ = c0 q, s = (θ − θ⁺)/(θ⁻ − θ⁺).\n# alpha: one row per output (row i of H0), degree + 1 coefficients.\n{body}"
        )
    }
}
