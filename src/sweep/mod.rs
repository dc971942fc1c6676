//! Sweeps: one scenario run many times with some of its fields varied — on a grid, or at
//! seeded random samples — in parallel, into one table (one row per run) and survival maps.
//!
//! ```toml
//! name = "push-magnitude-duration"
//! scenario = "../scenarios/paper-ndob-push.toml"   # the base scenario, relative to this file
//!
//! [[axis]]
//! key = "observer.kind"                            # any scenario field, by its key path
//! values = ["none", "hybrid"]
//!
//! [[axis]]
//! name = "magnitude_N"
//! key = "disturbance[0].profile.magnitude"
//! from = -1.0
//! to = -20.0
//! n = 20                                           # a grid: n values from `from` to `to`
//!
//! [[axis]]
//! name = "hold_s"                                  # one parameter, several fields:
//! from = 0.0                                       # each gets offset + scale · value
//! to = 4.5
//! n = 10
//! set = [ { key = "disturbance[0].profile.hold_end", offset = 3.0 },
//!         { key = "disturbance[0].profile.end", offset = 4.0 } ]
//!
//! [heatmap]
//! x = "hold_s"
//! y = "magnitude_N"
//! facet = "observer.kind"                          # side-by-side panels
//! ```
//!
//! With `[sample] n = 200, seed = 1`, the axes given as ranges (`from`, `to`, no `n`) are
//! sampled uniformly instead, 200 draws, each crossed with every combination of the list axes
//! (so the controllers meet the same pushes). Fields that take whole numbers
//! (`disturbance[i].onset.step`, `noise.seed`) get whole numbers from a range: a grid must step
//! by whole numbers, and draws are uniform over the whole numbers from `from` to `to`. Every run is a pure function of the sweep file,
//! its scenario and its run index: the table does not depend on the number of threads, and
//! `--shard i/n` computes a contiguous slice of it that [`merge`] puts back together.

use crate::output::plots::SurvivalPanel;
use crate::output::OutputError;
use crate::scenario::keys::{get_key, parse_key, set_key, whole_number, KeySeg};
use crate::scenario::{locate_in, toml_error_place, ModelCache, Scenario, ScenarioError, Seg};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use thiserror::Error;

mod journal;
pub use crate::output::column_name;
pub use journal::{Journal, Resumed};

/// A sweep that cannot be read or run as written, or shards that do not fit together.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SweepError {
    /// A problem at a place in the sweep file (line and column 1-based; 0 when unknown).
    #[error("{path}:{line}:{column}: {key}: {message}")]
    At {
        /// The sweep file.
        path: String,
        /// Line, 1-based (0: unknown).
        line: usize,
        /// Column, 1-based (0: unknown).
        column: usize,
        /// The field.
        key: String,
        /// What is wrong, in words.
        message: String,
    },
    #[error("{path}: {message}")]
    /// A file that cannot be read.
    File {
        /// The file.
        path: String,
        /// What is wrong, in words.
        message: String,
    },
    /// The base scenario itself is invalid.
    #[error("{0}")]
    Scenario(ScenarioError),
    #[error("{0}")]
    /// Shards that do not fit together, in words.
    Merge(String),
    /// A `--shard` that is not `i/n` with 1 ≤ i ≤ n ≤ 1,000,000.
    #[error("--shard '{0}': give i/n with 1 ≤ i ≤ n ≤ 1000000, e.g. 3/8")]
    Shard(String),
}

/// `[[axis]]`: one swept parameter.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AxisSection {
    /// The column name in the table: letters, digits and `_`, starting with a letter, as
    /// MATLAB and pandas take it (default: the key so written, `observer.kind` →
    /// `observer_kind`).
    pub name: Option<String>,
    /// The axis' label in figures (default: from the name, `push_N` → "push (N)").
    pub label: Option<String>,
    /// The scenario field it sets (or use `set` for several).
    pub key: Option<String>,
    /// Several fields set from this axis' value.
    pub set: Option<Vec<SetSection>>,
    /// Explicit values (numbers, strings or booleans).
    pub values: Option<Vec<toml::Value>>,
    /// A range: `n` values on a grid, or (with `[sample]`) uniform draws.
    pub from: Option<f64>,
    /// End of the range.
    pub to: Option<f64>,
    /// Values on the grid (or draws with `[sample]`).
    pub n: Option<usize>,
}

/// One field an axis sets: `offset + scale · value`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SetSection {
    /// The scenario field, e.g. `disturbance[0].profile.magnitude`.
    pub key: String,
    #[serde(default = "crate::scenario::one")]
    /// Factor on the axis' value.
    pub scale: f64,
    #[serde(default)]
    /// Offset added to it.
    pub offset: f64,
}

/// `[sample]`: seeded uniform draws for the range axes.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SampleSection {
    /// Runs drawn.
    pub n: usize,
    /// The random seed.
    pub seed: u64,
}

/// `[heatmap]`: which axes the survival map shows.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct HeatmapSection {
    /// The axis on x.
    pub x: String,
    /// The axis on y (left out: a one-row map over x).
    pub y: Option<String>,
    /// One panel per value of this axis (e.g. `observer.kind`).
    pub facet: Option<String>,
}

/// The whole sweep file.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    /// The sweep's name (default: the file's stem).
    pub name: Option<String>,
    /// Free text, for the reader.
    pub description: Option<String>,
    /// The base scenario file, relative to the sweep file.
    pub scenario: String,
    #[serde(rename = "axis")]
    /// The `[[axis]]` entries.
    pub axes: Vec<AxisSection>,
    /// `[sample]`: random draws instead of a grid.
    pub sample: Option<SampleSection>,
    /// `[heatmap]`: the survival map's axes.
    pub heatmap: Option<HeatmapSection>,
}

/// How an axis gets its value for a run.
#[derive(Debug, Clone, PartialEq)]
enum Values {
    List(Vec<toml::Value>),
    /// Uniform draws in `[from, to]` (sample mode).
    Draw {
        from: f64,
        to: f64,
    },
}

impl Values {
    /// Every value is a number (draws always are).
    fn is_numeric(&self) -> bool {
        match self {
            Values::List(v) => v
                .iter()
                .all(|x| matches!(x, toml::Value::Float(_) | toml::Value::Integer(_))),
            Values::Draw { .. } => true,
        }
    }
}

/// A checked axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Its column name (an identifier: [`column_name`]).
    pub name: String,
    /// Its label in figures.
    pub label: String,
    targets: Vec<SetSection>,
    values: Values,
    /// Every field it sets takes whole numbers (a step count, a seed: one of
    /// [`crate::scenario::INTEGER_FIELDS`], or an integer in the base scenario): its grid
    /// values must be whole and its random draws are whole numbers.
    integer: bool,
}

/// A contiguous slice of a sweep's runs: shard `index` (1-based) of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard, 1-based.
    pub index: usize,
    /// Shards in all.
    pub count: usize,
}

/// Most runs in one sweep (the grid's product times the draws): a million, about 100 MB of
/// plan and table. (A grid of 1e8 values aborted on its allocation before.)
pub const MAX_RUNS: usize = 1_000_000;

impl Shard {
    /// The whole sweep.
    pub const ALL: Shard = Shard { index: 1, count: 1 };

    /// The most shards a sweep is split into.
    pub const MAX_COUNT: usize = 1_000_000;

    /// Parse `i/n` (1 ≤ i ≤ n ≤ [`Shard::MAX_COUNT`]).
    pub fn parse(s: &str) -> Result<Self, SweepError> {
        let bad = || SweepError::Shard(s.to_string());
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (i, n): (usize, usize) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if n == 0 || i == 0 || i > n || n > Self::MAX_COUNT {
            return Err(bad());
        }
        Ok(Shard { index: i, count: n })
    }

    /// The run indices of this shard among `total` (in 128 bits: no overflow for any size).
    pub fn range(&self, total: usize) -> std::ops::Range<usize> {
        let at = |k: usize| (k as u128 * total as u128 / self.count.max(1) as u128) as usize;
        at(self.index - 1)..at(self.index)
    }
}

/// A read and checked sweep.
#[derive(Debug)]
pub struct Sweep {
    /// The file as read.
    pub file: SweepFile,
    /// Where it came from.
    pub path: String,
    text: String,
    /// The checked axes.
    pub axes: Vec<Axis>,
    /// The base scenario (checked) and its text.
    pub base: Scenario,
    base_text: toml::Table,
    models: ModelCache,
    /// One entry per run: the value of every axis.
    plan: Vec<Vec<toml::Value>>,
}

/// The table of a sweep: a header and one row per run, all as text.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SweepTable {
    /// The header.
    pub columns: Vec<String>,
    /// One row per run.
    pub rows: Vec<Vec<String>>,
}

/// The result columns after the run index and the axes.
pub const RESULT_COLUMNS: [&str; 12] = [
    "fell",
    "fall_time",
    "fall_kind",
    "fall_reason",
    "steps",
    "distance",
    "average_speed",
    "peak_torque_norm",
    "rms_output_norm",
    "rms_ed_during_push",
    "rhs_evaluations",
    "error",
];

/// The smallest and largest whole numbers between `from` and `to` (either order), if any.
fn whole_range(from: f64, to: f64) -> Option<(i64, i64)> {
    let (lo, hi) = (from.min(to).ceil(), from.max(to).floor());
    (lo <= hi).then_some((lo as i64, hi as i64))
}

/// A hash of a table's rows (every cell, in order).
fn rows_hash(t: &SweepTable) -> String {
    let cells: Vec<&str> = t
        .rows
        .iter()
        .flat_map(|r| r.iter().map(String::as_str).chain(std::iter::once("\n")))
        .collect();
    fingerprint(&cells)
}

/// FNV-1a, to tell whether shards come from the same sweep.
fn fingerprint(parts: &[&str]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in parts {
        for b in p.bytes().chain(std::iter::once(0)) {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    format!("{h:016x}")
}

/// A value as a table cell: strings bare, numbers as Rust prints them (shortest round trip).
fn cell(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

fn num(x: f64) -> String {
    format!("{x}")
}

impl Sweep {
    /// Read and check a sweep file, its base scenario, and every axis value.
    pub fn read(path: &str) -> Result<Self, SweepError> {
        let text = crate::input::read_text(std::path::Path::new(path), crate::input::MAX_TEXT_FILE)
            .map_err(|message| SweepError::File {
                path: path.to_string(),
                message,
            })?;
        Self::parse(&text, path)
    }

    /// Parse and check; `path` names the file and anchors the scenario path.
    pub fn parse(text: &str, path: &str) -> Result<Self, SweepError> {
        let file: SweepFile = toml::from_str(text).map_err(|e| {
            let (line, column, key, message) = toml_error_place(text, &e);
            SweepError::At {
                path: path.to_string(),
                line,
                column,
                key,
                message,
            }
        })?;
        let at = |key: String, message: String| error_at(text, path, key, message);
        if let Some(name) = &file.name {
            crate::limits::check_name(name).map_err(|m| at("name".into(), m))?;
        }
        let dir = std::path::Path::new(path)
            .parent()
            .unwrap_or(std::path::Path::new(""));
        let scenario_path = dir.join(&file.scenario).to_string_lossy().into_owned();
        let base_src = crate::input::read_text(
            std::path::Path::new(&scenario_path),
            crate::input::MAX_TEXT_FILE,
        )
        .map_err(|e| {
            at(
                "scenario".into(),
                format!("cannot read {scenario_path}: {e}"),
            )
        })?;
        let models = ModelCache::default();
        let base = Scenario::parse_with(&base_src, &scenario_path, &models)
            .map_err(SweepError::Scenario)?;
        let base_text = base.table().clone();
        if file.axes.is_empty() {
            return Err(at(
                "axis".into(),
                "a sweep needs at least one [[axis]]".into(),
            ));
        }
        let sample = file.sample.as_ref();
        if let Some(s) = sample {
            if s.n == 0 {
                return Err(at("sample.n".into(), "draw at least one sample".into()));
            }
            if s.n > MAX_RUNS {
                return Err(at(
                    "sample.n".into(),
                    format!("{} draws is too many: a sweep has at most {MAX_RUNS} runs (split it into several sweeps)", s.n),
                ));
            }
        }
        let mut axes = Vec::new();
        for (i, a) in file.axes.iter().enumerate() {
            let axis = axis_of(i, a, sample, &axes, &base_text, &at)?;
            axes.push(axis);
        }
        // The runs in all, before the plan is made (a product of axes can exceed any memory).
        let runs = axes
            .iter()
            .filter_map(|a| match &a.values {
                Values::List(v) => Some(v.len()),
                _ => None,
            })
            .chain(sample.map(|s| s.n))
            .try_fold(1usize, |acc, k| {
                acc.checked_mul(k).filter(|&r| r <= MAX_RUNS)
            });
        if runs.is_none() {
            return Err(at(
                "axis".into(),
                format!(
                    "the axes' values make more than {MAX_RUNS} runs: split the sweep into several"
                ),
            ));
        }
        let mut sw = Sweep {
            path: path.to_string(),
            text: text.to_string(),
            axes,
            base,
            base_text,
            models,
            plan: Vec::new(),
            file,
        };
        sw.plan = sw.make_plan();
        sw.check_axis_values(&at)?;
        sw.check_heatmap(&at)?;
        Ok(sw)
    }

    /// Every axis value makes a valid scenario — applied alone to the base scenario, or else with
    /// the other axes at their first values: mistakes show here, before anything runs, at the
    /// axis that makes them.
    fn check_axis_values(
        &self,
        at: &impl Fn(String, String) -> SweepError,
    ) -> Result<(), SweepError> {
        for (i, a) in self.axes.iter().enumerate() {
            let probes: Vec<toml::Value> = match &a.values {
                Values::List(v) => v.clone(),
                Values::Draw { from, to } if a.integer => {
                    let (lo, hi) = whole_range(*from, *to).expect("checked above");
                    vec![toml::Value::Integer(lo), toml::Value::Integer(hi)]
                }
                Values::Draw { from, to } => {
                    vec![toml::Value::Float(*from), toml::Value::Float(*to)]
                }
            };
            for v in probes {
                let alone: Vec<Option<toml::Value>> = (0..self.axes.len())
                    .map(|j| (j == i).then(|| v.clone()))
                    .collect();
                let mut vals: Vec<Option<toml::Value>> =
                    self.plan[0].iter().cloned().map(Some).collect();
                vals[i] = Some(v.clone());
                let key = if a.targets.len() == 1 && self.file.axes[i].key.is_some() {
                    format!("axis[{i}].key")
                } else {
                    format!("axis[{i}].set")
                };
                let Err(e) = self.scenario_for(&alone) else {
                    continue;
                };
                self.scenario_for(&vals).map_err(|_| {
                    at(
                        key.clone(),
                        format!("with {} = {}: {}", a.name, cell(&v), scenario_message(&e)),
                    )
                })?;
            }
        }
        Ok(())
    }

    /// `[heatmap]` names axes it can draw.
    fn check_heatmap(&self, at: &impl Fn(String, String) -> SweepError) -> Result<(), SweepError> {
        if let Some(h) = &self.file.heatmap {
            for (k, name) in [
                ("x", Some(&h.x)),
                ("y", h.y.as_ref()),
                ("facet", h.facet.as_ref()),
            ] {
                let Some(name) = name else { continue };
                let Some(ax) = self.axis(name) else {
                    return Err(at(
                        format!("heatmap.{k}"),
                        format!(
                            "'{name}' is not an axis; axes are: {}",
                            self.axes
                                .iter()
                                .map(|a| a.name.as_str())
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    ));
                };
                if k != "facet" && !ax.values.is_numeric() && self.file.sample.is_some() {
                    return Err(at(
                        format!("heatmap.{k}"),
                        format!("'{name}' has non-numeric values: with [sample] it can be the facet, not an axis of the map (a grid sweep draws it as categories)"),
                    ));
                }
                if k == "facet" && matches!(ax.values, Values::Draw { .. }) {
                    return Err(at(
                        "heatmap.facet".into(),
                        format!("'{name}' is drawn at random: a facet needs a list of values"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Each column of the table with its unit ("" for counts, names and flags): the results'
    /// fixed units, an axis' from its name's unit suffix (`push_N` → N), else "".
    pub fn column_units(&self) -> Vec<(String, &'static str)> {
        const RESULTS: [&str; 12] = ["", "s", "", "", "", "m", "m/s", "N·m", "rad", "N·m", "", ""];
        std::iter::once(("run".to_string(), ""))
            .chain(
                self.axes
                    .iter()
                    .map(|a| (a.name.clone(), name_unit(&a.name).unwrap_or(""))),
            )
            .chain(
                RESULT_COLUMNS
                    .iter()
                    .zip(RESULTS)
                    .map(|(c, u)| (c.to_string(), u)),
            )
            .collect()
    }

    /// The axis of this name, or whose (first) key this is.
    pub fn axis(&self, name_or_key: &str) -> Option<&Axis> {
        self.axes
            .iter()
            .find(|a| a.name == name_or_key)
            .or_else(|| self.axes.iter().find(|a| a.targets[0].key == name_or_key))
    }

    /// The sweep's name: `name`, else the file stem.
    pub fn name(&self) -> String {
        self.file.name.clone().unwrap_or_else(|| {
            std::path::Path::new(&self.path)
                .file_stem()
                .map_or("sweep".into(), |s| s.to_string_lossy().into_owned())
        })
    }

    /// Number of runs.
    pub fn len(&self) -> usize {
        self.plan.len()
    }

    /// Whether the sweep has no runs (never, once checked).
    pub fn is_empty(&self) -> bool {
        self.plan.is_empty()
    }

    /// Identifies the sweep file and its base scenario (shards must agree on it).
    pub fn fingerprint(&self) -> String {
        // The model (every parameter) and the gait (its file as read) too: a shard computed
        // with other model or gait files is another sweep.
        fingerprint(&[
            &self.text,
            &toml::to_string(&self.base_text).unwrap_or_default(),
            &format!("{:?}", self.base.model()),
            &self.base.gait_text().unwrap_or_default(),
        ])
    }

    /// The table's columns: run, the axes, then [`RESULT_COLUMNS`].
    pub fn columns(&self) -> Vec<String> {
        std::iter::once("run".to_string())
            .chain(self.axes.iter().map(|a| a.name.clone()))
            .chain(RESULT_COLUMNS.iter().map(|s| s.to_string()))
            .collect()
    }

    /// The axis values of run `i`.
    pub fn values(&self, i: usize) -> &[toml::Value] {
        &self.plan[i]
    }

    fn make_plan(&self) -> Vec<Vec<toml::Value>> {
        // The list axes as a grid (the first axis varies slowest), the draws innermost.
        let mut plan: Vec<Vec<toml::Value>> = vec![Vec::new()];
        for a in &self.axes {
            if let Values::List(vals) = &a.values {
                plan = plan
                    .into_iter()
                    .flat_map(|p| {
                        vals.iter().map(move |v| {
                            let mut q = p.clone();
                            q.push(v.clone());
                            q
                        })
                    })
                    .collect();
            } else {
                plan.iter_mut()
                    .for_each(|p| p.push(toml::Value::Float(f64::NAN)));
            }
        }
        let Some(s) = &self.file.sample else {
            return plan;
        };
        let mut out = Vec::with_capacity(plan.len() * s.n);
        for p in &plan {
            for k in 0..s.n {
                let mut q = p.clone();
                for (ai, a) in self.axes.iter().enumerate() {
                    if let Values::Draw { from, to } = a.values {
                        let u = crate::sim::noise::uniform(s.seed, ai as u64, k as u64);
                        q[ai] = if a.integer {
                            // Uniform over the whole numbers in [from, to].
                            let (lo, hi) = whole_range(from, to).expect("checked at parse");
                            let n = (hi - lo + 1) as f64;
                            toml::Value::Integer(lo + (n * u).floor().min(n - 1.0) as i64)
                        } else {
                            toml::Value::Float(from + (to - from) * u)
                        };
                    }
                }
                out.push(q);
            }
        }
        out
    }

    /// The scenario with the axes' values `vals` (`None`: the base's value), checked.
    fn scenario_for(&self, vals: &[Option<toml::Value>]) -> Result<Scenario, ScenarioError> {
        let mut t = self.base_text.clone();
        for (a, v) in self.axes.iter().zip(vals) {
            let Some(v) = v else { continue };
            for target in &a.targets {
                let at_key = |message| ScenarioError::At {
                    path: self.base.path.clone(),
                    line: 0,
                    column: 0,
                    key: target.key.clone(),
                    message,
                };
                let v = if target.scale != 1.0 || target.offset != 0.0 {
                    let x = v.as_float().or(v.as_integer().map(|i| i as f64));
                    toml::Value::Float(target.offset + target.scale * x.unwrap_or(f64::NAN))
                } else {
                    v.clone()
                };
                let v = if a.integer {
                    whole_number(&target.key, &v).map_err(|e| at_key(e.to_string()))?
                } else {
                    v
                };
                set_key(&mut t, &target.key, v).map_err(|e| at_key(e.to_string()))?;
            }
        }
        Scenario::from_table(&t, &self.base.path, &self.models)
    }

    /// Run `i`: its table row.
    pub fn run_one(&self, i: usize) -> Vec<String> {
        let vals = &self.plan[i];
        let mut row: Vec<String> = std::iter::once(i.to_string())
            .chain(vals.iter().map(cell))
            .collect();
        let vals: Vec<Option<toml::Value>> = vals.iter().cloned().map(Some).collect();
        let result = self
            .scenario_for(&vals)
            .and_then(|sc| crate::with_model!(sc.model(), m => sc.run_stats(m)));
        match result {
            Ok(s) => {
                let r = &s.run;
                row.extend([
                    r.fell.to_string(),
                    r.fall_time.map(num).unwrap_or_default(),
                    r.fall_kind.unwrap_or_default().to_string(),
                    r.fall_reason.clone().unwrap_or_default(),
                    r.steps.to_string(),
                    num(r.distance),
                    num(r.average_speed),
                    num(s.peak_torque_norm),
                    num(s.rms_output_norm),
                    num(s.rms_ed_during_push),
                    r.rhs_evaluations.to_string(),
                    String::new(),
                ]);
            }
            Err(e) => {
                row.extend(std::iter::repeat_n(String::new(), RESULT_COLUMNS.len() - 1));
                row.push(scenario_message(&e));
            }
        }
        row
    }

    /// Run a shard of the sweep on `threads` threads (`None`: all cores), calling `progress`
    /// after each run. Rows come in run order whatever the threads.
    pub fn run(
        &self,
        shard: Shard,
        threads: Option<usize>,
        progress: &(dyn Fn() + Sync),
    ) -> Result<SweepTable, SweepError> {
        self.run_with(shard, threads, &BTreeMap::new(), &|_| {
            progress();
            Ok(())
        })
    }

    /// [`Sweep::run`], taking the rows in `done` (by run index, e.g. from a [`Journal`]) as
    /// they are and calling `finished` with each row computed, as soon as it is (from the
    /// worker threads); an error from `finished` (e.g. the journal cannot be written) stops
    /// the sweep.
    pub fn run_with(
        &self,
        shard: Shard,
        threads: Option<usize>,
        done: &BTreeMap<usize, Vec<String>>,
        finished: &(dyn Fn(&[String]) -> Result<(), SweepError> + Sync),
    ) -> Result<SweepTable, SweepError> {
        use rayon::prelude::*;
        let mut b = rayon::ThreadPoolBuilder::new();
        if let Some(t) = threads {
            b = b.num_threads(t);
        }
        let pool = b
            .build()
            .map_err(|e| SweepError::Merge(format!("cannot start the worker threads: {e}")))?;
        let rows = pool.install(|| {
            shard
                .range(self.len())
                .into_par_iter()
                .map(|i| match done.get(&i) {
                    Some(r) => Ok(r.clone()),
                    None => {
                        let r = self.run_one(i);
                        finished(&r).map(|_| r)
                    }
                })
                .collect::<Result<Vec<_>, SweepError>>()
        })?;
        Ok(SweepTable {
            columns: self.columns(),
            rows,
        })
    }

    /// Survival panels for the `[heatmap]` (one per facet value), from a table of this sweep.
    /// A numeric axis is placed by its values, another (a grid's list of names) by its
    /// categories in the order the table gives them; without `y`, one row over x.
    pub fn survival_panels(&self, table: &SweepTable) -> Option<Vec<SurvivalPanel>> {
        let h = self.file.heatmap.as_ref()?;
        let xa = self.axis(&h.x)?;
        let ya = match &h.y {
            Some(y) => Some(self.axis(y)?),
            None => None,
        };
        let fa = h.facet.as_ref().and_then(|f| self.axis(f));
        let col = |n: &str| table.columns.iter().position(|c| c == n);
        let xi = col(&xa.name)?;
        let yi = match ya {
            Some(a) => Some(col(&a.name)?),
            None => None,
        };
        let fi = fa.and_then(|a| col(&a.name));
        let fell = col("fell")?;
        let grid = self.file.sample.is_none();
        // The values of column `i` in the order of the rows (its axis' order).
        let in_order = |i: usize| {
            let mut v: Vec<String> = Vec::new();
            for r in &table.rows {
                if !v.contains(&r[i]) {
                    v.push(r[i].clone());
                }
            }
            v
        };
        let names = |a: &Axis, i: usize| match a.values.is_numeric() {
            true => Vec::new(),
            false => in_order(i),
        };
        let x_names = names(xa, xi);
        let y_names = match (ya, yi) {
            (Some(a), Some(i)) => names(a, i),
            _ => vec![String::new()],
        };
        let coord = |r: &[String], i: Option<usize>, names: &[String]| match i {
            None => Some(0.0),
            Some(i) if names.is_empty() => r[i].parse::<f64>().ok(),
            Some(i) => names.iter().position(|n| *n == r[i]).map(|p| p as f64),
        };
        let facets = fi.map_or_else(|| vec![String::new()], in_order);
        let mut panels = Vec::new();
        for f in facets {
            // (x, y) → (walked, runs)
            let mut cells: BTreeMap<(u64, u64), (f64, f64, usize, usize)> = BTreeMap::new();
            let (mut walked, mut total) = (0, 0);
            for r in table.rows.iter().filter(|r| fi.is_none_or(|i| r[i] == f)) {
                let (Some(x), Some(y)) = (coord(r, Some(xi), &x_names), coord(r, yi, &y_names))
                else {
                    continue;
                };
                if r[fell].is_empty() {
                    continue; // a run that could not start (its `error` says why)
                }
                let ok = r[fell] == "false";
                let e = cells
                    .entry((x.to_bits(), y.to_bits()))
                    .or_insert((x, y, 0, 0));
                e.2 += ok as usize;
                e.3 += 1;
                walked += ok as usize;
                total += 1;
            }
            let title = match fa {
                Some(a) => format!("{}: {f} ({walked} of {total} runs walk)", a.label),
                None => format!("{walked} of {total} runs walk"),
            };
            panels.push(SurvivalPanel {
                title,
                x_label: xa.label.clone(),
                y_label: ya.map(|a| a.label.clone()).unwrap_or_default(),
                cells: cells
                    .values()
                    .map(|&(x, y, w, n)| (x, y, w as f64 / n as f64))
                    .collect(),
                grid,
                x_names: x_names.clone(),
                y_names: y_names.clone(),
            });
        }
        Some(panels)
    }
}

/// A column name as a figure's label: `_` as spaces, a last part that is a unit in
/// parentheses (`push_N` → "push (N)", `hold_s` → "hold (s)", `observer_kind` → "observer
/// kind").
pub fn readable(name: &str) -> String {
    let words = |n: &str| {
        n.split('_')
            .filter(|p| !p.is_empty())
            .collect::<Vec<_>>()
            .join(" ")
    };
    match (name_unit(name), name.rsplit_once('_')) {
        (Some(unit), Some((rest, _))) => format!("{} ({unit})", words(rest)),
        _ => words(name),
    }
}

/// Name suffixes that are units, and the units they stand for.
const NAME_UNITS: [(&str, &str); 9] = [
    ("N", "N"),
    ("Nm", "N·m"),
    ("s", "s"),
    ("ms", "ms"),
    ("Hz", "Hz"),
    ("m", "m"),
    ("rad", "rad"),
    ("kg", "kg"),
    ("deg", "deg"),
];

/// The unit a column name ends in (`push_N` → N): its last `_` part, if that is a unit and
/// something comes before it.
fn name_unit(name: &str) -> Option<&'static str> {
    let (rest, last) = name.rsplit_once('_')?;
    if rest.trim_matches('_').is_empty() {
        return None;
    }
    NAME_UNITS.iter().find(|(s, _)| *s == last).map(|(_, u)| *u)
}

/// A scenario error without the generated file's place (a run's scenario is not a file).
fn scenario_message(e: &ScenarioError) -> String {
    match e {
        ScenarioError::At { key, message, .. } => format!("{key}: {message}"),
        ScenarioError::File { message, .. } => message.clone(),
    }
}

/// Line and column of the deepest part of a key path like `axis[1].key` in the sweep file.
fn locate(text: &str, key: &str) -> (usize, usize) {
    let Ok(segs) = parse_key(key) else {
        return (0, 0);
    };
    let path: Vec<Seg> = segs
        .iter()
        .map(|s| match s {
            KeySeg::Key(k) => Seg::Key(k.as_str()),
            KeySeg::Index(i) => Seg::Index(*i),
        })
        .collect();
    locate_in(text, &path)
}

impl SweepTable {
    /// Write as CSV (fields quoted where needed).
    pub fn write_csv(&self, path: &std::path::Path) -> Result<(), OutputError> {
        crate::output::write_atomic(path, |f| {
            let mut w = csv::Writer::from_writer(f);
            w.write_record(&self.columns)?;
            for r in &self.rows {
                w.write_record(r)?;
            }
            w.flush()
        })
        .map_err(|e: std::io::Error| OutputError::file(path, e))
    }

    /// Read a CSV written by [`SweepTable::write_csv`].
    pub fn read_csv(path: &std::path::Path) -> Result<Self, OutputError> {
        let err = |e: csv::Error| OutputError::file(path, e);
        let mut r = csv::Reader::from_path(path).map_err(err)?;
        let columns = r.headers().map_err(err)?.iter().map(String::from).collect();
        let mut rows = Vec::new();
        for rec in r.records() {
            let rec = rec.map_err(err)?;
            rows.push(rec.iter().map(String::from).collect());
        }
        Ok(SweepTable { columns, rows })
    }
}

/// What a shard wrote beside its table, so that [`merge`] can check the pieces fit.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ShardInfo {
    /// The sweep's name.
    pub sweep: String,
    /// A hash of everything that determines the runs.
    pub fingerprint: String,
    /// Runs in the whole sweep.
    pub total_runs: usize,
    /// This shard, 1-based.
    pub shard: usize,
    /// Shards in all.
    pub shards: usize,
    /// A hash of the shard's rows as written: merging checks it, so rows edited afterwards are
    /// refused.
    #[serde(default)]
    pub rows_hash: String,
}

impl Sweep {
    /// The record a shard's table is written with.
    pub fn shard_info(&self, shard: Shard, table: &SweepTable) -> ShardInfo {
        ShardInfo {
            sweep: self.name(),
            fingerprint: self.fingerprint(),
            total_runs: self.len(),
            shard: shard.index,
            shards: shard.count,
            rows_hash: rows_hash(table),
        }
    }
}

/// Put shards' tables back together: they must come from this sweep (same fingerprint and
/// columns) and cover every run exactly once. Rows come out in run order.
pub fn merge(sweep: &Sweep, parts: &[(ShardInfo, SweepTable)]) -> Result<SweepTable, SweepError> {
    let fp = sweep.fingerprint();
    let columns = sweep.columns();
    let mut rows: Vec<Option<Vec<String>>> = vec![None; sweep.len()];
    for (info, t) in parts {
        if info.fingerprint != fp {
            return Err(SweepError::Merge(format!(
                "shard {}/{} is from a different sweep or scenario (fingerprint {} ≠ {fp}): rerun it with the current files",
                info.shard, info.shards, info.fingerprint
            )));
        }
        if t.columns != columns {
            return Err(SweepError::Merge(format!(
                "shard {}/{} has columns {:?}, expected {:?}",
                info.shard, info.shards, t.columns, columns
            )));
        }
        if info.rows_hash != rows_hash(t) {
            return Err(SweepError::Merge(format!(
                "shard {}/{}: its rows are not the ones it was written with (content hash {} ≠ {}): rerun it",
                info.shard,
                info.shards,
                rows_hash(t),
                if info.rows_hash.is_empty() { "none" } else { &info.rows_hash }
            )));
        }
        for r in &t.rows {
            // A run index exactly as written (no sign, no leading zeros).
            let i: usize = r
                .first()
                .and_then(|s| s.parse::<usize>().ok().filter(|i| i.to_string() == *s))
                .filter(|&i| i < rows.len())
                .ok_or_else(|| {
                    SweepError::Merge(format!(
                        "shard {}/{}: a row has no valid run index: {:?}",
                        info.shard,
                        info.shards,
                        r.first()
                    ))
                })?;
            if rows[i].is_some() {
                return Err(SweepError::Merge(format!(
                    "run {i} appears twice (shard {}/{} overlaps another)",
                    info.shard, info.shards
                )));
            }
            rows[i] = Some(r.clone());
        }
    }
    let missing: Vec<usize> = rows
        .iter()
        .enumerate()
        .filter(|(_, r)| r.is_none())
        .map(|(i, _)| i)
        .collect();
    if !missing.is_empty() {
        return Err(SweepError::Merge(format!(
            "{} of {} runs are missing (first: run {}): is a shard left out?",
            missing.len(),
            sweep.len(),
            missing[0]
        )));
    }
    Ok(SweepTable {
        columns,
        rows: rows.into_iter().flatten().collect(),
    })
}

/// The error at `key` of the sweep file `path` (text `text`), located at its line.
fn error_at(text: &str, path: &str, key: String, message: String) -> SweepError {
    let (line, column) = locate(text, &key);
    SweepError::At {
        path: path.to_string(),
        line,
        column,
        key,
        message,
    }
}

/// The fields axis `i` sets (its `key`, or its `set`), each key checked.
fn axis_targets(
    i: usize,
    a: &AxisSection,
    at: &impl Fn(String, String) -> SweepError,
) -> Result<Vec<SetSection>, SweepError> {
    let here = |k: &str| format!("axis[{i}].{k}");
    let targets = match (&a.key, &a.set) {
        (Some(k), None) => vec![SetSection {
            key: k.clone(),
            scale: 1.0,
            offset: 0.0,
        }],
        (None, Some(s)) if !s.is_empty() => s.clone(),
        (Some(_), Some(_)) => {
            return Err(at(here("set"), "give `key` or `set`, not both".into()))
        }
        _ => {
            return Err(at(
                format!("axis[{i}]"),
                "an axis needs `key = \"…\"` (the scenario field) or `set = [{ key = \"…\", offset = …, scale = … }]`".into(),
            ))
        }
    };
    for t in &targets {
        parse_key(&t.key).map_err(|e| at(here("key"), e.to_string()))?;
    }
    Ok(targets)
}

/// `[[axis]]` number `i` (`a`) as an axis: its targets, name, label and values (a grid, a list
/// or a range drawn with `[sample]`), whole numbers where its key takes them. `axes` are the
/// axes before it, `base_text` the base scenario's table, `at` makes an error at a key.
fn axis_of(
    i: usize,
    a: &AxisSection,
    sample: Option<&SampleSection>,
    axes: &[Axis],
    base_text: &toml::Table,
    at: &impl Fn(String, String) -> SweepError,
) -> Result<Axis, SweepError> {
    let here = |k: &str| format!("axis[{i}].{k}");
    let targets = axis_targets(i, a, at)?;
    let name = match &a.name {
        Some(n) if column_name(n) == *n => n.clone(),
        Some(n) => {
            return Err(at(
                here("name"),
                format!(
                    "'{n}' is not a column name MATLAB and pandas take: use letters, digits and _, starting with a letter (e.g. '{}')",
                    column_name(n)
                ),
            ))
        }
        None => column_name(&targets[0].key),
    };
    let label = a.label.clone().unwrap_or_else(|| readable(&name));
    if axes.iter().any(|x: &Axis| x.name == name) || name == "run" {
        return Err(at(
            here("name"),
            format!("'{name}' is used twice: give each axis its own `name`"),
        ));
    }
    let mut values = match (&a.values, a.from, a.to, a.n) {
        (Some(v), None, None, None) => {
            if v.is_empty() {
                return Err(at(here("values"), "give at least one value".into()));
            }
            Values::List(v.clone())
        }
        (None, Some(from), Some(to), n) => {
            if !(from.is_finite() && to.is_finite()) {
                return Err(at(here("from"), "the range must be finite".into()));
            }
            if n.is_some_and(|n| n > MAX_RUNS) {
                return Err(at(
                        here("n"),
                        format!("{} values is too many: a sweep has at most {MAX_RUNS} runs (split it into several sweeps)", n.unwrap_or(0)),
                    ));
            }
            match (sample, n) {
                (None, Some(n)) if n >= 1 => Values::List(
                    (0..n)
                        .map(|k| {
                            let x = if n == 1 {
                                from
                            } else {
                                from + (to - from) * k as f64 / (n - 1) as f64
                            };
                            toml::Value::Float(x)
                        })
                        .collect(),
                ),
                (None, _) => {
                    return Err(at(
                        here("n"),
                        "a grid axis needs `n` ≥ 1 values (or add [sample] to draw them at random)"
                            .into(),
                    ))
                }
                (Some(_), None) => Values::Draw { from, to },
                (Some(_), Some(_)) => {
                    return Err(at(
                        here("n"),
                        "with [sample] a range is drawn at random: `n` is [sample].n".into(),
                    ))
                }
            }
        }
        _ => {
            return Err(at(
                format!("axis[{i}]"),
                "give `values = [...]` or a range `from`, `to` (and `n` for a grid)".into(),
            ))
        }
    };
    if !values.is_numeric() && targets.iter().any(|t| t.scale != 1.0 || t.offset != 0.0) {
        return Err(at(
            here("set"),
            "`scale` and `offset` need numeric values".into(),
        ));
    }
    let integer = targets.iter().all(|t| {
        let segs = parse_key(&t.key).unwrap_or_default();
        let names: Vec<&str> = segs
            .iter()
            .filter_map(|s| match s {
                KeySeg::Key(k) => Some(k.as_str()),
                KeySeg::Index(_) => None,
            })
            .collect();
        crate::scenario::INTEGER_FIELDS.contains(&names.as_slice())
            || matches!(get_key(base_text, &t.key), Some(toml::Value::Integer(_)))
    });
    if let (true, Values::Draw { from, to }) = (integer, &values) {
        if whole_range(*from, *to).is_none() {
            return Err(at(
                here("from"),
                format!(
                    "'{}' takes whole numbers; there is none from {from} to {to}",
                    targets[0].key
                ),
            ));
        }
    }
    if integer {
        if let Values::List(v) = &mut values {
            for x in v.iter_mut() {
                *x = whole_number(&targets[0].key, x).map_err(|e| {
                    at(
                        here(if a.values.is_some() { "values" } else { "n" }),
                        format!("{e}: choose `from`, `to` and `n` so that the grid steps by whole numbers, or list the values"),
                    )
                })?;
            }
        }
    }
    Ok(Axis {
        name,
        label,
        targets,
        values,
        integer,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_tile_the_runs() {
        for total in [0, 1, 7, 400, 1001] {
            for n in 1..6 {
                let mut next = 0;
                for i in 1..=n {
                    let r = Shard { index: i, count: n }.range(total);
                    assert_eq!(r.start, next);
                    next = r.end;
                }
                assert_eq!(next, total);
            }
        }
        assert!(Shard::parse("0/3").is_err() && Shard::parse("4/3").is_err());
        assert_eq!(Shard::parse("2/3"), Ok(Shard { index: 2, count: 3 }));
    }
}
