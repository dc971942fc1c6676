//! Property tests (issue 17): generated scenario, gait, URDF and model-description inputs —
//! the shipped files with numbers replaced by hostile values (NaN, ±inf, ±1e308, 5e-324, huge
//! integers, strings, random floats), lines deleted or doubled — never panic, never run past a
//! time bound, and never put a NaN in a result without an error.
//!
//! The seed is fixed, so CI sees the same cases each time; `HZD_NDOB_PROPTEST_SEED=random`
//! (or a number) explores others, `HZD_NDOB_PROPTEST_CASES` sets the cases per property.

mod common;
use hzd_ndob::gait::{analyze, GaitFile};
use hzd_ndob::model::*;
use hzd_ndob::scenario::{ModelCache, Scenario};
use proptest::prelude::*;
use proptest::sample::Index;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// How long one case may take (the runs are cut to 0.3 s of simulated time).
const BOUND: Duration = Duration::from_secs(20);

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Byte spans of the numbers in a TOML or XML text.
fn number_spans(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts =
            b[i].is_ascii_digit() || (b[i] == b'-' && i + 1 < b.len() && b[i + 1].is_ascii_digit());
        let after_word = i > 0 && (b[i - 1].is_ascii_alphanumeric() || b"_.".contains(&b[i - 1]));
        if !starts || after_word {
            i += 1;
            continue;
        }
        let s = i;
        i += 1;
        while i < b.len()
            && (b[i].is_ascii_digit()
                || b".eE".contains(&b[i])
                || (b"+-".contains(&b[i]) && b"eE".contains(&b[i - 1])))
        {
            i += 1;
        }
        spans.push((s, i));
    }
    spans
}

/// A hostile value for a number's place.
fn value() -> impl Strategy<Value = String> {
    prop_oneof![
        prop::sample::select(vec![
            "0",
            "-0.0",
            "nan",
            "inf",
            "-inf",
            "1e308",
            "-1e308",
            "5e-324",
            "1e12",
            "-1",
            "1e-300",
            "99999999999999999999",
            "\"x\"",
            "[]",
            "0.5",
            "2",
            "1e6",
        ])
        .prop_map(String::from),
        (-1e3f64..1e3).prop_map(|v| format!("{v:?}")),
        any::<f64>().prop_map(|v| format!("{v:?}")),
    ]
}

/// One edit of a text.
#[derive(Debug, Clone)]
enum Edit {
    /// Replace a number with a value.
    Number(Index, String),
    /// Delete a line.
    Delete(Index),
    /// Write a line twice.
    Double(Index),
}

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    let edit = prop_oneof![
        6 => (any::<Index>(), value()).prop_map(|(i, v)| Edit::Number(i, v)),
        1 => any::<Index>().prop_map(Edit::Delete),
        1 => any::<Index>().prop_map(Edit::Double),
    ];
    prop::collection::vec(edit, 1..4)
}

fn apply(text: &str, edits: &[Edit]) -> String {
    let mut t = text.to_string();
    for e in edits {
        match e {
            Edit::Number(i, v) => {
                let spans = number_spans(&t);
                if !spans.is_empty() {
                    let (a, b) = spans[i.index(spans.len())];
                    t.replace_range(a..b, v);
                }
            }
            Edit::Delete(i) | Edit::Double(i) => {
                let mut lines: Vec<&str> = t.lines().collect();
                let k = i
                    .index(lines.len().max(1))
                    .min(lines.len().saturating_sub(1));
                if lines.is_empty() {
                    continue;
                }
                if matches!(e, Edit::Delete(_)) {
                    lines.remove(k);
                } else {
                    lines.insert(k, lines[k]);
                }
                t = lines.join("\n") + "\n";
            }
        }
    }
    t
}

fn finite<const N: usize>(v: &VecN<N>) -> bool {
    v.iter().all(|x| x.is_finite())
}

const SCENARIOS: [&str; 8] = [
    "paper-ndob-push",
    "paper-nominal-push",
    "ideal-compensation",
    "mid-stance-kicks",
    "perturbed-start",
    "sampled-1khz",
    "sensor-noise",
    "torso-mismatch",
];

proptest! {
    #![proptest_config(common::proptest_config(17, 160))]

    /// A scenario either is refused with an error or runs (cut to 0.3 s) to a result whose
    /// statistics and samples are finite, within the bound.
    #[test]
    fn scenarios_are_refused_or_run_to_finite_results(which in 0..SCENARIOS.len(), e in edits()) {
        let path = root().join(format!("examples/scenarios/{}.toml", SCENARIOS[which]));
        let text = apply(&std::fs::read_to_string(&path).unwrap(), &e);
        let path = path.to_string_lossy();
        let Ok(sc) = Scenario::parse(&text, &path) else { return Ok(()) };
        let models = ModelCache::default();
        let cut = [
            ("duration", toml::Value::Float(sc.file.duration.min(0.3))),
            ("output.rate", toml::Value::Float(sc.file.output.rate.min(500.0))),
        ];
        let Ok(sc) = sc.with_changes(&cut, &models) else { return Ok(()) };
        trace(&text);
        let t0 = Instant::now();
        let run = hzd_ndob::with_model!(sc.model(), m => sc.run(m).map(|r| {
            let s = &r.stats;
            let stats = [s.peak_torque_norm, s.rms_output_norm, s.rms_ed_during_push,
                s.run.distance, s.run.average_speed, s.run.simulated_time];
            let samples = r.result.samples.iter().all(|x| {
                finite(&x.q) && finite(&x.qd) && finite(&x.u) && finite(&x.d) && finite(&x.dhat)
            });
            (stats, samples, r.result.fall_reason.clone())
        }));
        prop_assert!(t0.elapsed() < BOUND, "{:?} for {text}", t0.elapsed());
        if let Ok((stats, samples, fall)) = run {
            prop_assert!(stats.iter().all(|v| v.is_finite()), "{stats:?} ({fall:?}) for {text}");
            prop_assert!(samples, "a NaN sample ({fall:?}) for {text}");
        }
    }

    /// A gait file is refused or gives a gait whose zero dynamics are computed or refused.
    #[test]
    fn gait_files_are_refused_or_analysed(e in edits()) {
        let path = root().join("models/gaits/rabbit.toml");
        let text = apply(&std::fs::read_to_string(&path).unwrap(), &e);
        let m = common::rabbit();
        trace(&text);
        let t0 = Instant::now();
        if let Ok(f) = GaitFile::parse(&text, "g.toml") {
            if let Ok(g) = f.to_gait(&m, "g.toml") {
                if let Ok(zd) = analyze(&m, &g, 0.0) {
                    prop_assert!(zd.delta_zero.is_finite(), "{text}");
                }
            }
        }
        prop_assert!(t0.elapsed() < BOUND);
    }

    /// A URDF (RABBIT's, rooted at the foot, or the torso-rooted walker's) or its description
    /// is refused or loads a model whose dynamics are finite or refused.
    #[test]
    fn urdfs_and_descriptions_are_refused_or_load(
        walker in any::<bool>(),
        in_description in any::<bool>(),
        e in edits(),
    ) {
        let (urdf, desc) = if walker {
            ("examples/own-robot/walker.urdf", "examples/own-robot/walker.toml")
        } else {
            ("models/rabbit.urdf", "models/rabbit.toml")
        };
        let (mut u, mut d) = (
            std::fs::read_to_string(root().join(urdf)).unwrap(),
            std::fs::read_to_string(root().join(desc)).unwrap(),
        );
        if in_description { d = apply(&d, &e) } else { u = apply(&u, &e) }
        let dir = case_dir();
        let name = |p: &str| Path::new(p).file_name().unwrap().to_owned();
        std::fs::write(dir.join(name(urdf)), &u).unwrap();
        std::fs::write(dir.join(name(desc)), &d).unwrap();
        trace(&format!("{u}\n----\n{d}"));
        let t0 = Instant::now();
        let loaded = AnyModel::load(dir.join(name(desc)).to_str().unwrap());
        if let Ok(model) = &loaded {
            hzd_ndob::with_model!(model, m => {
                let mut data = Data::new(m);
                let q = VecN::from_fn(|i, _| 0.1 * i as f64);
                let qd = VecN::from_element(0.5);
                if let Ok(qdd) = forward_dynamics(m, &mut data, &q, &qd, &VecN::zeros()) {
                    prop_assert!(finite(qdd), "{u}\n{d}");
                }
            });
        }
        prop_assert!(t0.elapsed() < BOUND);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// With `HZD_NDOB_PROPTEST_TRACE=file`, the case about to run is written there (to find a
/// case that does not end).
fn trace(text: &str) {
    if let Ok(p) = std::env::var("HZD_NDOB_PROPTEST_TRACE") {
        std::fs::write(p, text).unwrap();
    }
}

/// A fresh folder for one case's files.
fn case_dir() -> PathBuf {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static N: AtomicUsize = AtomicUsize::new(0);
    let d = std::env::temp_dir().join(format!(
        "hzd-ndob-prop-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn the_edits_find_the_numbers() {
    let t = "a = 1.5\nb = [-2e-3, 4]\nx1 = 7\n<origin xyz=\"0 0.5 -1\"/>\n";
    let spans: Vec<&str> = number_spans(t).iter().map(|&(a, b)| &t[a..b]).collect();
    assert_eq!(spans, ["1.5", "-2e-3", "4", "7", "0", "0.5", "-1"]);
}
