//! Gait files (TOML): self-describing and readable by a person.
//!
//! ```toml
//! [gait]
//! model = "rabbit"           # the model it was designed for (its name)
//! model_file = "../tallbot.toml"   # its description file, relative to this file (absent for
//!                            # a built-in model)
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
use std::path::{Component, Path, PathBuf};

/// Invariance defect above which a gait file is rejected.
pub const INVARIANCE_TOL: f64 = 1e-9;

/// The `[gait]` table.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GaitSection {
    /// The name of the model it was designed for.
    pub model: String,
    /// The model's description (or URDF) file, relative to the gait file; `None` for a
    /// built-in model.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model_file: Option<String>,
    /// Bézier degree.
    pub degree: usize,
    /// θ⁺ = c0 q⁺.
    pub theta_plus: f64,
    /// θ⁻ = c0 q⁻.
    pub theta_minus: f64,
    /// The phase variable's row, θ = c0 q.
    pub c0: Vec<f64>,
    /// The controlled quantities' rows, N−1 of them.
    #[serde(rename = "H0")]
    pub h0: Vec<Vec<f64>>,
    /// Bézier coefficients: a row of degree + 1 per output.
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
            reason: crate::input::toml_error(text, &e),
        })
    }

    /// Read a file.
    pub fn read(path: &str) -> Result<Self, GaitError> {
        let text = crate::input::read_text(Path::new(path), crate::input::MAX_TEXT_FILE).map_err(
            |reason| GaitError::File {
                path: path.to_string(),
                reason,
            },
        )?;
        Self::parse(&text, path)
    }

    /// The model this gait is for, as [`crate::model::AnyModel::load`] takes it: its recorded
    /// description file resolved against the directory of the gait file at `gait_path`, else
    /// its model name (a built-in model).
    pub fn model_source(&self, gait_path: &str) -> String {
        match &self.gait.model_file {
            Some(f) if Path::new(f).is_absolute() => f.clone(),
            Some(f) => Path::new(gait_path)
                .parent()
                .unwrap_or(Path::new(""))
                .join(f)
                .to_string_lossy()
                .into_owned(),
            None => self.gait.model.clone(),
        }
    }

    /// Record `model` (a built-in name or a file path, as given to
    /// [`crate::model::AnyModel::load`]) as this gait's model for a gait file to be written at
    /// `gait_path`: a file becomes a path relative to the gait file's directory.
    pub fn record_model_source(&mut self, model: &str, gait_path: &str) {
        self.gait.model_file = if crate::model::builtin::is_builtin(model) {
            None
        } else {
            let dir = Path::new(gait_path).parent().unwrap_or(Path::new(""));
            Some(relative_path(dir, Path::new(model)))
        };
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
                model_file: None,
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

/// `to` relative to the directory `from` (both taken from the current directory when
/// relative), with `/` separators; `to` made absolute if the two share no root.
fn relative_path(from: &Path, to: &Path) -> String {
    // A bare file name's directory is the empty path: the current one.
    let from = if from.as_os_str().is_empty() {
        Path::new(".")
    } else {
        from
    };
    let abs = |p: &Path| {
        let p = std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
        // Drop `.` and resolve `..` lexically.
        let mut out = PathBuf::new();
        for c in p.components() {
            match c {
                Component::CurDir => {}
                Component::ParentDir => {
                    out.pop();
                }
                c => out.push(c),
            }
        }
        out
    };
    let (from, to) = (abs(from), abs(to));
    let (f, t): (Vec<_>, Vec<_>) = (from.components().collect(), to.components().collect());
    if f.first() != t.first() {
        return to.to_string_lossy().into_owned();
    }
    let common = f.iter().zip(&t).take_while(|(a, b)| a == b).count();
    let mut parts: Vec<String> = vec!["..".to_string(); f.len() - common];
    parts.extend(
        t[common..]
            .iter()
            .map(|c| c.as_os_str().to_string_lossy().into_owned()),
    );
    parts.join("/")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn model_files_are_recorded_relative_to_the_gait_file() {
        assert_eq!(
            relative_path(Path::new("/a/gaits"), Path::new("/a/models/bot.toml")),
            "../models/bot.toml"
        );
        assert_eq!(
            relative_path(Path::new("/a/b/./c/.."), Path::new("/a/b/bot.toml")),
            "bot.toml"
        );
        let mut f =
            GaitFile::parse(super::super::builtin::gait_text("rabbit").unwrap(), "g").unwrap();
        f.record_model_source("rabbit", "out/g.toml");
        assert_eq!(f.gait.model_file, None);
        // `--out g.toml`: the gait file's directory is the current one (issue 31: it was
        // recorded as an absolute path).
        assert_eq!(
            relative_path(Path::new(""), Path::new("robots/bot.toml")),
            "robots/bot.toml"
        );
        let mut bare = f.clone();
        bare.record_model_source("robots/bot.toml", "g.toml");
        assert_eq!(bare.gait.model_file.as_deref(), Some("robots/bot.toml"));
        assert_eq!(f.model_source("out/g.toml"), "rabbit");
        f.record_model_source("robots/bot.toml", "out/gaits/g.toml");
        assert_eq!(f.gait.model_file.as_deref(), Some("../../robots/bot.toml"));
        assert_eq!(
            f.model_source("out/gaits/g.toml"),
            "out/gaits/../../robots/bot.toml"
        );
        // The text round-trips with the new key, and a file without it still reads.
        let back = GaitFile::parse(&f.to_toml(), "g").unwrap();
        assert_eq!(back, f);
    }
}
