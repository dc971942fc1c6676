//! Figures (PNG and SVG) drawn with plotters; text uses an embedded DejaVu Sans font, so no
//! system fonts are needed.

use super::OutputError;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::io::Write;
use std::path::Path;
use std::sync::Once;

static FONT: Once = Once::new();

fn register_font() {
    FONT.call_once(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular())
            .map_err(|_| ())
            .expect("the embedded DejaVu Sans font is valid");
    });
}

/// One curve.
#[derive(Debug, Clone)]
pub struct Series {
    /// Its legend entry.
    pub label: String,
    /// Its colour.
    pub color: RGBColor,
    /// Its points `(x, y)` (a NaN y breaks the curve).
    pub points: Vec<(f64, f64)>,
}

/// One panel of a figure.
#[derive(Debug, Clone, Default)]
pub struct Panel {
    /// The panel's title.
    pub title: String,
    /// The x axis' label.
    pub x_label: String,
    /// The y axis' label.
    pub y_label: String,
    /// The curves.
    pub series: Vec<Series>,
    /// An x interval to shade (e.g. the push).
    pub shade: Option<(f64, f64)>,
    /// Points to mark with a cross and a label (e.g. a fall).
    pub marks: Vec<(f64, f64, String)>,
    /// Logarithmic axes `(x, y)`: the values must then be positive (others are not drawn).
    pub log: (bool, bool),
}

/// A value on a logarithmic axis: its log10, NaN (not drawn) if it is not positive.
fn log_of(v: f64, on: bool) -> f64 {
    match on {
        false => v,
        true if v > 0.0 => v.log10(),
        true => f64::NAN,
    }
}

/// A tick label of a logarithmic axis at log10 value `v`: the number itself, to 3 digits.
fn log_tick(v: f64) -> String {
    let x = 10f64.powf(v);
    if !(1e-3..1e5).contains(&x) {
        return format!("{x:.1e}");
    }
    let digits = x.log10().floor() as i32 + 1;
    let decimals = (3 - digits).max(0) as usize;
    let s = format!("{x:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// Labels for a logarithmic axis from log10 value `a` to `b`: about one a decade.
fn decades(a: f64, b: f64) -> usize {
    ((b - a).floor() as usize + 1).clamp(2, 10)
}

/// Where the legend covers the fewest data points: of the four corners and the middle of the
/// right and left edges, the one whose box (a fraction of the plot, grown with the number of
/// entries) holds the fewest points of the curves (ties: the order listed, upper right first).
fn legend_position(panel: &Panel, xr: (f64, f64), yr: (f64, f64)) -> SeriesLabelPosition {
    use SeriesLabelPosition::*;
    let entries = panel.series.len() + usize::from(panel.shade.is_some());
    let (w, h) = (0.28, (0.07 * entries as f64 + 0.04).min(0.9));
    let candidates = [
        (UpperRight, (1.0 - w, 1.0 - h)),
        (UpperLeft, (0.0, 1.0 - h)),
        (LowerRight, (1.0 - w, 0.0)),
        (LowerLeft, (0.0, 0.0)),
        (MiddleRight, (1.0 - w, 0.5 - h / 2.0)),
        (MiddleLeft, (0.0, 0.5 - h / 2.0)),
    ];
    let (sx, sy) = ((xr.1 - xr.0).max(1e-300), (yr.1 - yr.0).max(1e-300));
    let mut counts = [0usize; 6];
    for s in &panel.series {
        for &(x, y) in &s.points {
            let (u, v) = ((x - xr.0) / sx, (y - yr.0) / sy);
            if !(u.is_finite() && v.is_finite()) {
                continue;
            }
            for (k, (_, (u0, v0))) in candidates.iter().enumerate() {
                if u >= *u0 && u <= u0 + w && v >= *v0 && v <= v0 + h {
                    counts[k] += 1;
                }
            }
        }
    }
    let best = (0..candidates.len())
        .min_by_key(|&k| counts[k])
        .unwrap_or(0);
    candidates.into_iter().nth(best).map_or(UpperRight, |c| c.0)
}

/// A linear axis' tick label (plotters' default, without "-0").
fn linear_tick(v: f64) -> String {
    let s = format!("{v}");
    let s = if s.len() > 8 { format!("{v:.4}") } else { s };
    let s = if s.contains('.') && !s.contains('e') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    };
    if s == "-0" {
        "0".into()
    } else {
        s
    }
}

/// The panel in the coordinates it is drawn in: log10 of the values on logarithmic axes.
fn drawn(panel: &Panel) -> std::borrow::Cow<'_, Panel> {
    let (lx, ly) = panel.log;
    if !lx && !ly {
        return std::borrow::Cow::Borrowed(panel);
    }
    let mut p = panel.clone();
    for s in &mut p.series {
        for pt in &mut s.points {
            *pt = (log_of(pt.0, lx), log_of(pt.1, ly));
        }
    }
    for m in &mut p.marks {
        (m.0, m.1) = (log_of(m.0, lx), log_of(m.1, ly));
    }
    p.shade = p.shade.map(|(a, b)| (log_of(a, lx), log_of(b, lx)));
    std::borrow::Cow::Owned(p)
}

fn range(panel: &Panel) -> ((f64, f64), (f64, f64)) {
    let mut xr = (f64::INFINITY, f64::NEG_INFINITY);
    let mut yr = (f64::INFINITY, f64::NEG_INFINITY);
    let marks = panel.marks.iter().map(|m| (m.0, m.1));
    for (x, y) in panel
        .series
        .iter()
        .flat_map(|s| s.points.iter().copied())
        .chain(marks)
    {
        if x.is_finite() && y.is_finite() {
            xr = (xr.0.min(x), xr.1.max(x));
            yr = (yr.0.min(y), yr.1.max(y));
        }
    }
    if !xr.0.is_finite() {
        xr = (0.0, 1.0);
        yr = (0.0, 1.0);
    }
    let pad = 0.05 * (yr.1 - yr.0).max(1e-9);
    ((xr.0, xr.1.max(xr.0 + 1e-9)), (yr.0 - pad, yr.1 + pad))
}

/// At most ~2 points per pixel column: each run of consecutive points that shares a column
/// keeps its first, lowest, highest and last point (in order), so the drawn line is the same at
/// the figure's resolution; short series pass unchanged.
fn decimate(points: &[(f64, f64)], columns: usize) -> std::borrow::Cow<'_, [(f64, f64)]> {
    let n = points.len();
    let buckets = columns.max(1);
    if n <= 4 * buckets {
        return std::borrow::Cow::Borrowed(points);
    }
    let per = n.div_ceil(buckets);
    let mut out = Vec::with_capacity(4 * buckets);
    for chunk in points.chunks(per) {
        let (mut lo, mut hi) = (0, 0);
        for (i, p) in chunk.iter().enumerate() {
            if p.1 < chunk[lo].1 {
                lo = i;
            }
            if p.1 > chunk[hi].1 {
                hi = i;
            }
        }
        let mut keep = [0, lo.min(hi), lo.max(hi), chunk.len() - 1];
        keep.sort_unstable();
        let mut last = usize::MAX;
        for i in keep {
            if i != last {
                out.push(chunk[i]);
                last = i;
            }
        }
    }
    std::borrow::Cow::Owned(out)
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    panels: &[Panel],
    layout: (usize, usize),
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let areas = root.split_evenly(layout);
    for (area, panel) in areas.iter().zip(panels) {
        let panel = &*drawn(panel);
        let ((x0, x1), (y0, y1)) = range(panel);
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            // Logarithmic axes: a label a decade (plotters' default is 10 labels).
            .x_labels(if panel.log.0 { decades(x0, x1) } else { 10 })
            .y_labels(if panel.log.1 { decades(y0, y1) } else { 10 })
            .x_label_formatter(if panel.log.0 {
                &|v: &f64| log_tick(*v)
            } else {
                &|v: &f64| linear_tick(*v)
            })
            .y_label_formatter(if panel.log.1 {
                &|v: &f64| log_tick(*v)
            } else {
                &|v: &f64| linear_tick(*v)
            })
            .x_desc(panel.x_label.as_str())
            .y_desc(panel.y_label.as_str())
            .label_style(("sans-serif", 13))
            .draw()?;
        if let Some((a, b)) = panel.shade {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(a.max(x0), y0), (b.min(x1), y1)],
                    RGBColor(255, 200, 120).mix(0.3).filled(),
                )))?
                .label("push")
                .legend(|(x, y)| {
                    Rectangle::new(
                        [(x, y - 5), (x + 15, y + 5)],
                        RGBColor(255, 200, 120).mix(0.5).filled(),
                    )
                });
        }
        for s in &panel.series {
            let color = s.color;
            // A non-finite point breaks the curve (e.g. at impacts in a phase portrait).
            let segments = s
                .points
                .split(|p| !(p.0.is_finite() && p.1.is_finite()))
                .filter(|seg| !seg.is_empty());
            let columns = area.dim_in_pixel().0 as usize;
            for (k, seg) in segments.enumerate() {
                let seg = decimate(seg, columns);
                let drawn = chart
                    .draw_series(LineSeries::new(seg.iter().copied(), color.stroke_width(2)))?;
                if k == 0 {
                    drawn.label(s.label.as_str()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                    });
                }
            }
        }
        for (x, y, label) in &panel.marks {
            chart.draw_series(std::iter::once(Cross::new(
                (*x, *y),
                8,
                RED.stroke_width(3),
            )))?;
            chart.draw_series(std::iter::once(Text::new(
                label.clone(),
                (*x, *y),
                ("sans-serif", 14).into_font().color(&RED),
            )))?;
        }
        chart
            .configure_series_labels()
            .position(legend_position(panel, (x0, x1), (y0, y1)))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()?;
    }
    root.present()
}

/// An RGB buffer as a PNG file (fast compression).
fn write_png(path: &Path, rgb: &[u8], size: (u32, u32)) -> Result<(), OutputError> {
    let err = std::io::Error::other;
    super::write_atomic(path, |file| {
        let mut enc = png::Encoder::new(file, size.0, size.1);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Fast);
        enc.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
        let mut w = enc.write_header().map_err(err)?;
        w.write_image_data(rgb).map_err(err)?;
        w.finish().map_err(err)
    })
    .map_err(|e| OutputError::file(path, e))
}

/// Write `<base>.png` and `<base>.svg` with the panels laid out as `(rows, columns)`.
pub fn write_figure(
    base: &Path,
    panels: &[Panel],
    layout: (usize, usize),
    size: (u32, u32),
) -> Result<(), OutputError> {
    register_font();
    let svg = base.with_extension("svg");
    let mut text = String::new();
    draw(
        SVGBackend::with_string(&mut text, size).into_drawing_area(),
        panels,
        layout,
    )
    .map_err(|e| OutputError::draw(&svg, e))?;
    write_svg_and_png(base, &text, size)
}

/// The embedded font, as the SVG rasteriser looks fonts up.
fn font_database() -> std::sync::Arc<resvg::usvg::fontdb::Database> {
    static DB: std::sync::OnceLock<std::sync::Arc<resvg::usvg::fontdb::Database>> =
        std::sync::OnceLock::new();
    DB.get_or_init(|| {
        let mut db = resvg::usvg::fontdb::Database::new();
        db.load_font_data(dejavu::sans::regular().to_vec());
        db.set_sans_serif_family("DejaVu Sans");
        std::sync::Arc::new(db)
    })
    .clone()
}

/// Write `<base>.svg` and `<base>.png`, the PNG rasterised from the SVG (one drawing path:
/// the two show the same, the PNG anti-aliased), on white.
pub(crate) fn write_svg_and_png(
    base: &Path,
    svg: &str,
    size: (u32, u32),
) -> Result<(), OutputError> {
    let (svg_path, png_path) = (base.with_extension("svg"), base.with_extension("png"));
    super::write_atomic(&svg_path, |f| f.write_all(svg.as_bytes()))
        .map_err(|e| OutputError::file(&svg_path, e))?;
    let rgb = rasterise(svg, size).map_err(|e| OutputError::draw(&png_path, e))?;
    write_png(&png_path, &rgb, size)
}

/// An SVG's pixels (RGB, on white) at `size`.
pub fn rasterise(svg: &str, size: (u32, u32)) -> Result<Vec<u8>, String> {
    use resvg::{tiny_skia, usvg};
    let opt = usvg::Options {
        fontdb: font_database(),
        font_family: "DejaVu Sans".into(),
        ..usvg::Options::default()
    };
    let tree = usvg::Tree::from_str(svg, &opt).map_err(|e| e.to_string())?;
    let mut pixmap =
        tiny_skia::Pixmap::new(size.0, size.1).ok_or_else(|| format!("empty size {size:?}"))?;
    pixmap.fill(tiny_skia::Color::WHITE);
    let t = tree.size();
    let transform =
        tiny_skia::Transform::from_scale(size.0 as f32 / t.width(), size.1 as f32 / t.height());
    resvg::render(&tree, transform, &mut pixmap.as_mut());
    // Opaque (on white): the premultiplied RGBA is the RGB.
    Ok(pixmap
        .data()
        .chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect())
}

/// Distinguishable line colours (Tableau 10).
pub const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// The names of the figures [`write_run_figures`] writes.
pub const RUN_FIGURES: [&str; 6] = [
    "joint_angles",
    "torques",
    "outputs",
    "disturbance",
    "phase_portrait",
    "ground_reaction",
];

/// The figures of one run, each as `<name>.png` + `<name>.svg` in `dir`: `joint_angles`,
/// `torques`, `outputs`, `disturbance` (d against d̂ per joint), `phase_portrait` (θ, θ̇; curves
/// break at impacts) and `ground_reaction`. `shade`: the interval the disturbances act in.
/// `joints` names the coordinates in legends: they are relabelled at every impact, so by their
/// role ([`Model::role_names`](crate::model::Model::role_names)). Returns the names written.
pub fn write_run_figures<const N: usize>(
    dir: &Path,
    joints: &[String],
    r: &crate::sim::SimResult<N>,
    shade: Option<(f64, f64)>,
) -> Result<Vec<String>, OutputError> {
    use crate::sim::Sample;
    let series = |label: String, color: RGBColor, f: &dyn Fn(&Sample<N>) -> f64| Series {
        label,
        color,
        points: r.samples.iter().map(|s| (s.t, f(s))).collect(),
    };
    let panel = |title: &str, y: &str, series: Vec<Series>| Panel {
        title: title.into(),
        x_label: "t (s)".into(),
        y_label: y.into(),
        series,
        shade,
        marks: Vec::new(),
        log: (false, false),
    };
    let per_joint = |title: &str, y: &str, from: usize, f: &dyn Fn(&Sample<N>, usize) -> f64| {
        panel(
            title,
            y,
            (from..N)
                .map(|i| series(joints[i].clone(), PALETTE[i % PALETTE.len()], &|s| f(s, i)))
                .collect(),
        )
    };
    // The figures are independent: collected here, drawn in parallel at the end.
    let mut figures: Vec<Figure> = Vec::new();
    let mut put = |name: &'static str, panels: &[Panel], layout, size| -> Result<(), OutputError> {
        figures.push((name, panels.to_vec(), layout, size));
        Ok(())
    };
    put(
        "joint_angles",
        &[per_joint("joint angles", "q (rad)", 0, &|s, i| s.q[i])],
        (1, 1),
        (1000, 500),
    )?;
    put(
        "torques",
        &[per_joint("motor torques", "u (N·m)", 1, &|s, i| {
            s.u[i - 1]
        })],
        (1, 1),
        (1000, 500),
    )?;
    let outputs = Panel {
        series: (0..N - 1)
            .map(|i| {
                series(format!("y{}", i + 1), PALETTE[i % PALETTE.len()], &|s| {
                    s.y[i]
                })
            })
            .collect(),
        ..panel("virtual-constraint outputs", "y (rad)", Vec::new())
    };
    put("outputs", &[outputs], (1, 1), (1000, 500))?;
    let dist: Vec<Panel> = (0..N)
        .map(|i| Panel {
            series: vec![
                series("d".into(), BLACK, &|s| s.d[i]),
                series("d̂".into(), PALETTE[3], &|s| s.dhat[i]),
            ],
            ..panel(&joints[i], "d, d̂ (N·m)", Vec::new())
        })
        .collect();
    put("disturbance", &dist, (N, 1), (1000, 220 * N as u32))?;
    let mut points = Vec::new();
    let mut step = usize::MAX;
    for s in &r.samples {
        if s.step != step && step != usize::MAX {
            points.push((f64::NAN, f64::NAN));
        }
        step = s.step;
        points.push((s.theta, s.theta_dot));
    }
    let marks = match (r.fall_time, r.samples.last()) {
        (Some(t), Some(s)) => vec![(s.theta, s.theta_dot, format!("   fell at {t:.2} s"))],
        _ => Vec::new(),
    };
    put(
        "phase_portrait",
        &[Panel {
            title: "phase portrait of the phase variable θ (a curve a step; impacts jump)".into(),
            x_label: "θ (rad)".into(),
            y_label: "θ̇ (rad/s)".into(),
            series: vec![Series {
                label: format!("the run, {} steps", r.steps),
                color: BLACK,
                points,
            }],
            shade: None,
            marks,
            log: (false, false),
        }],
        (1, 1),
        (800, 600),
    )?;
    put(
        "ground_reaction",
        &[panel(
            "stance ground reaction",
            "force (N)",
            vec![
                series("tangential".into(), PALETTE[0], &|s| s.grf[0]),
                series("normal".into(), PALETTE[1], &|s| s.grf[1]),
            ],
        )],
        (1, 1),
        (1000, 500),
    )?;
    write_figures(dir, &figures)
}

/// A figure to draw: its name, panels, layout `(rows, columns)` and size in pixels.
pub(crate) type Figure = (&'static str, Vec<Panel>, (usize, usize), (u32, u32));

/// Draw independent figures in parallel, each as `<name>.png` + `<name>.svg` in `dir`; returns
/// their names.
pub(crate) fn write_figures(dir: &Path, figures: &[Figure]) -> Result<Vec<String>, OutputError> {
    use rayon::prelude::*;
    figures
        .par_iter()
        .map(|(name, panels, layout, size)| {
            write_figure(&dir.join(name), panels, *layout, *size).map(|_| name.to_string())
        })
        .collect()
}

/// One panel of a survival map: the fraction of runs that walked to the end at each point.
#[derive(Debug, Clone, PartialEq)]
pub struct SurvivalPanel {
    /// The panel's title.
    pub title: String,
    /// The x axis' label.
    pub x_label: String,
    /// The y axis' label.
    pub y_label: String,
    /// `(x, y, fraction walked)`.
    pub cells: Vec<(f64, f64, f64)>,
    /// Cells of a grid (drawn as tiles), else scattered samples (drawn as dots).
    pub grid: bool,
    /// The x axis' category names, its values' indices in the cells (empty: numeric values).
    pub x_names: Vec<String>,
    /// The same for y (one empty name: a one-row map).
    pub y_names: Vec<String>,
}

/// Red (none walked) through yellow to green (all walked).
fn survival_color(f: f64) -> RGBColor {
    let f = f.clamp(0.0, 1.0);
    let (a, b, t) = if f < 0.5 {
        ((215.0, 48.0, 39.0), (254.0, 224.0, 139.0), f / 0.5)
    } else {
        ((254.0, 224.0, 139.0), (26.0, 152.0, 80.0), (f - 0.5) / 0.5)
    };
    let mix = |x: f64, y: f64| (x + (y - x) * t).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Tile edges for sorted distinct grid values: midway between neighbours.
fn edges(v: &[f64]) -> Vec<f64> {
    if v.len() == 1 {
        return vec![v[0] - 0.5, v[0] + 0.5];
    }
    let mut e = vec![v[0] - (v[1] - v[0]) / 2.0];
    for w in v.windows(2) {
        e.push((w[0] + w[1]) / 2.0);
    }
    let n = v.len();
    e.push(v[n - 1] + (v[n - 1] - v[n - 2]) / 2.0);
    e
}

/// A swept value as a tick label: whole numbers without decimals, others in their shortest
/// form (0.05, 2.5, 1e-6).
fn value_label(v: f64) -> String {
    if v == v.round() && v.abs() < 1e15 {
        format!("{}", v as i64)
    } else {
        format!("{v}")
    }
}

fn distinct(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v.dedup();
    v
}

fn draw_survival<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    panels: &[SurvivalPanel],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (main, legend) = root.split_horizontally(root.dim_in_pixel().0.saturating_sub(90));
    let areas = main.split_evenly((1, panels.len().max(1)));
    for (area, p) in areas.iter().zip(panels) {
        let xs = distinct(p.cells.iter().map(|c| c.0).collect());
        let ys = distinct(p.cells.iter().map(|c| c.1).collect());
        if xs.is_empty() {
            continue;
        }
        if p.grid {
            // A grid's axes are categories: one tile per value run, of equal width whatever
            // the spacing (a list such as 0.05, 0.1, 0.2), ticked with the values themselves.
            let (nx, ny) = (xs.len(), ys.len());
            let mut chart = ChartBuilder::on(area)
                .caption(&p.title, ("sans-serif", 16))
                .margin(12)
                .x_label_area_size(44)
                .y_label_area_size(64)
                .build_cartesian_2d(-0.5..nx as f64 - 0.5, -0.5..ny as f64 - 0.5)?;
            let category = |v: &[f64], names: &[String], at: f64| {
                let i = at.round();
                if (at - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < v.len() {
                    let value = v[i as usize];
                    match names.get(value as usize) {
                        Some(name) if !names.is_empty() => name.clone(),
                        _ => value_label(value),
                    }
                } else {
                    String::new()
                }
            };
            let fx = |x: &f64| category(&xs, &p.x_names, *x);
            let fy = |y: &f64| category(&ys, &p.y_names, *y);
            chart
                .configure_mesh()
                .disable_mesh()
                .x_labels(nx.min(12))
                .y_labels(if p.y_names == [""] { 0 } else { ny.min(12) })
                .x_label_formatter(&fx)
                .y_label_formatter(&fy)
                .x_desc(p.x_label.as_str())
                .y_desc(p.y_label.as_str())
                .label_style(("sans-serif", 13))
                .draw()?;
            let at = |v: &[f64], x: f64| v.iter().position(|&a| a == x).unwrap_or(0) as f64;
            chart.draw_series(p.cells.iter().map(|&(x, y, f)| {
                let (i, j) = (at(&xs, x), at(&ys, y));
                Rectangle::new(
                    [(i - 0.5, j - 0.5), (i + 0.5, j + 0.5)],
                    survival_color(f).filled(),
                )
            }))?;
        } else {
            let (xe, ye) = (edges(&xs), edges(&ys));
            let (x0, x1) = (xe[0].min(xe[xe.len() - 1]), xe[0].max(xe[xe.len() - 1]));
            let (y0, y1) = (ye[0].min(ye[ye.len() - 1]), ye[0].max(ye[ye.len() - 1]));
            let mut chart = ChartBuilder::on(area)
                .caption(&p.title, ("sans-serif", 16))
                .margin(12)
                .x_label_area_size(44)
                .y_label_area_size(64)
                .build_cartesian_2d(x0..x1, y0..y1)?;
            chart
                .configure_mesh()
                .disable_mesh()
                .x_desc(p.x_label.as_str())
                .y_desc(p.y_label.as_str())
                .label_style(("sans-serif", 13))
                .draw()?;
            chart.draw_series(
                p.cells
                    .iter()
                    .map(|&(x, y, f)| Circle::new((x, y), 4, survival_color(f).filled())),
            )?;
        }
    }
    // The colour bar: the fraction of runs that walk to the end, 0 to 1, ticked.
    let font = ("sans-serif", 13).into_font();
    legend.draw(&Text::new("fraction", (8, 14), font.clone()))?;
    legend.draw(&Text::new("walking", (8, 29), font.clone()))?;
    let key = legend.margin(48, 40, 8, 30);
    let (w, h) = key.dim_in_pixel();
    let h = h.max(2) as i32;
    for k in 0..h {
        let f = 1.0 - k as f64 / (h - 1) as f64;
        key.draw(&Rectangle::new(
            [(0, k), (18, k + 1)],
            survival_color(f).filled(),
        ))?;
    }
    key.draw(&Rectangle::new([(0, 0), (18, h)], BLACK.stroke_width(1)))?;
    for f in [0.0, 0.25, 0.5, 0.75, 1.0] {
        let y = ((1.0 - f) * (h - 1) as f64).round() as i32;
        key.draw(&PathElement::new(vec![(18, y), (23, y)], BLACK))?;
        key.draw(&Text::new(
            value_label(f),
            (26.min(w as i32), y - 7),
            font.clone(),
        ))?;
    }
    root.present()
}

/// Write a survival map as `<base>.png` + `<base>.svg`, the panels side by side.
pub fn write_survival_map(base: &Path, panels: &[SurvivalPanel]) -> Result<(), OutputError> {
    register_font();
    let size = (480 * panels.len().max(1) as u32 + 90, 460);
    let svg = base.with_extension("svg");
    let mut text = String::new();
    draw_survival(
        SVGBackend::with_string(&mut text, size).into_drawing_area(),
        panels,
    )
    .map_err(|e| OutputError::draw(&svg, e))?;
    write_svg_and_png(base, &text, size)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_legend_goes_where_it_covers_the_fewest_points() {
        // A curve rising to the upper right and staying there: the legend is not put there.
        let points: Vec<(f64, f64)> = (0..1000)
            .map(|i| {
                let x = i as f64 / 1000.0;
                (x, if x > 0.5 { 1.0 } else { 2.0 * x })
            })
            .collect();
        let panel = Panel {
            series: vec![Series {
                label: "a".into(),
                color: RGBColor(0, 0, 0),
                points,
            }],
            ..Panel::default()
        };
        // (Upper left and lower right are empty; upper left comes first.)
        let p = legend_position(&panel, (0.0, 1.0), (0.0, 1.0));
        assert!(matches!(p, SeriesLabelPosition::UpperLeft));
        // The same curve mirrored (falling from the upper left): upper right.
        let mut mirrored = panel.clone();
        for pt in &mut mirrored.series[0].points {
            pt.0 = 1.0 - pt.0;
        }
        let p = legend_position(&mirrored, (0.0, 1.0), (0.0, 1.0));
        assert!(matches!(p, SeriesLabelPosition::UpperRight));
    }

    #[test]
    fn the_png_is_the_svg_rasterised() {
        // A curve with a jump far outside its neighbours (as at an impact) and a NaN break.
        let dir = std::env::temp_dir().join(format!("hzd-ndob-fig-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let points: Vec<(f64, f64)> = (0..2000)
            .map(|i| {
                let t = i as f64 / 100.0;
                let y = if i == 1000 {
                    f64::NAN
                } else {
                    (t * 3.0).sin().abs() + if i > 1000 { 50.0 } else { 0.0 }
                };
                (t, y)
            })
            .collect();
        let panel = Panel {
            title: "test".into(),
            x_label: "t (s)".into(),
            y_label: "‖e_d‖ (N·m)".into(),
            series: vec![Series {
                label: "curve".into(),
                color: RGBColor(0, 0, 0),
                points,
            }],
            shade: Some((2.0, 7.0)),
            marks: vec![(5.0, 1.0, "mark".into())],
            log: (false, false),
        };
        let base = dir.join("f");
        write_figure(&base, &[panel], (1, 1), (400, 300)).unwrap();
        let svg = std::fs::read_to_string(base.with_extension("svg")).unwrap();
        let decoder = png::Decoder::new(std::io::BufReader::new(
            std::fs::File::open(base.with_extension("png")).unwrap(),
        ));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (400, 300));
        let rgb = rasterise(&svg, (400, 300)).unwrap();
        assert_eq!(
            &buf[..info.buffer_size()],
            &rgb[..],
            "the PNG differs from the SVG"
        );
        // Drawn: dark pixels (the curve, the text) and anti-aliasing (grey levels between).
        let dark = rgb.chunks(3).filter(|p| p.iter().all(|&c| c < 60)).count();
        let grey = rgb
            .chunks(3)
            .filter(|p| p.iter().all(|&c| (80..200).contains(&c)))
            .count();
        assert!(dark > 500 && grey > 200, "dark {dark}, grey {grey}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn decimation_keeps_each_column_s_extremes_in_order() {
        let pts: Vec<(f64, f64)> = (0..10_000)
            .map(|i| (i as f64, ((i * 7919) % 1000) as f64))
            .collect();
        assert_eq!(
            decimate(&pts[..300], 100).len(),
            300,
            "short series pass unchanged"
        );
        let d = decimate(&pts, 500);
        assert!(d.len() <= 4 * 500 && d.len() > 500);
        assert_eq!((d[0], d[d.len() - 1]), (pts[0], pts[9999]));
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0), "in order");
        for chunk in pts.chunks(20) {
            let (lo, hi) = chunk
                .iter()
                .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
            let kept: Vec<_> = d
                .iter()
                .filter(|p| p.0 >= chunk[0].0 && p.0 <= chunk[chunk.len() - 1].0)
                .collect();
            assert!(kept.iter().any(|p| p.1 == lo) && kept.iter().any(|p| p.1 == hi));
        }
    }
}
