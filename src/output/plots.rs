//! Figures (PNG and SVG) drawn with plotters; text uses an embedded DejaVu Sans font, so no
//! system fonts are needed.

use plotters::coord::Shift;
use plotters::prelude::*;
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
    pub label: String,
    pub color: RGBColor,
    pub points: Vec<(f64, f64)>,
}

/// One panel of a figure.
#[derive(Debug, Clone, Default)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// An x interval to shade (e.g. the push).
    pub shade: Option<(f64, f64)>,
    /// Points to mark with a cross and a label (e.g. a fall).
    pub marks: Vec<(f64, f64, String)>,
}

fn range(panel: &Panel) -> ((f64, f64), (f64, f64)) {
    let mut xr = (f64::INFINITY, f64::NEG_INFINITY);
    let mut yr = (f64::INFINITY, f64::NEG_INFINITY);
    for s in &panel.series {
        for &(x, y) in &s.points {
            if x.is_finite() && y.is_finite() {
                xr = (xr.0.min(x), xr.1.max(x));
                yr = (yr.0.min(y), yr.1.max(y));
            }
        }
    }
    if !xr.0.is_finite() {
        xr = (0.0, 1.0);
        yr = (0.0, 1.0);
    }
    let pad = 0.05 * (yr.1 - yr.0).max(1e-9);
    ((xr.0, xr.1.max(xr.0 + 1e-9)), (yr.0 - pad, yr.1 + pad))
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    panels: &[Panel],
    layout: (usize, usize),
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let areas = root.split_evenly(layout);
    for (area, panel) in areas.iter().zip(panels) {
        let ((x0, x1), (y0, y1)) = range(panel);
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(panel.x_label.as_str())
            .y_desc(panel.y_label.as_str())
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|e| e.to_string())?;
        if let Some((a, b)) = panel.shade {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(a.max(x0), y0), (b.min(x1), y1)],
                    RGBColor(255, 200, 120).mix(0.3).filled(),
                )))
                .map_err(|e| e.to_string())?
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
            for (k, seg) in segments.enumerate() {
                let drawn = chart
                    .draw_series(LineSeries::new(seg.iter().copied(), color.stroke_width(2)))
                    .map_err(|e| e.to_string())?;
                if k == 0 {
                    drawn.label(s.label.as_str()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                    });
                }
            }
        }
        for (x, y, label) in &panel.marks {
            chart
                .draw_series(std::iter::once(Cross::new(
                    (*x, *y),
                    8,
                    RED.stroke_width(3),
                )))
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(std::iter::once(Text::new(
                    label.clone(),
                    (*x, *y),
                    ("sans-serif", 14).into_font().color(&RED),
                )))
                .map_err(|e| e.to_string())?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())
}

/// Write `<base>.png` and `<base>.svg` with the panels laid out as `(rows, columns)`.
pub fn write_figure(
    base: &Path,
    panels: &[Panel],
    layout: (usize, usize),
    size: (u32, u32),
) -> Result<(), String> {
    register_font();
    let png = base.with_extension("png");
    let svg = base.with_extension("svg");
    draw(
        BitMapBackend::new(&png, size).into_drawing_area(),
        panels,
        layout,
    )
    .map_err(|e| format!("{}: {e}", png.display()))?;
    draw(
        SVGBackend::new(&svg, size).into_drawing_area(),
        panels,
        layout,
    )
    .map_err(|e| format!("{}: {e}", svg.display()))?;
    Ok(())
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

/// The figures of one run, each as `<name>.png` + `<name>.svg` in `dir`: `joint_angles`,
/// `torques`, `outputs`, `disturbance` (d against d̂ per joint), `phase_portrait` (θ, θ̇; curves
/// break at impacts) and `ground_reaction`. `shade`: the interval the disturbances act in.
/// Returns the names written.
pub fn write_run_figures<const N: usize>(
    dir: &Path,
    joints: &[String],
    r: &crate::sim::walker::SimResult<N>,
    shade: Option<(f64, f64)>,
) -> Result<Vec<String>, String> {
    use crate::sim::walker::Sample;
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
    let mut written = Vec::new();
    let mut put = |name: &str, panels: &[Panel], layout, size| -> Result<(), String> {
        write_figure(&dir.join(name), panels, layout, size)?;
        written.push(name.to_string());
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
            ..panel(&joints[i], "N·m", Vec::new())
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
            title: "phase portrait".into(),
            x_label: "θ (rad)".into(),
            y_label: "θ̇ (rad/s)".into(),
            series: vec![Series {
                label: "θ, θ̇".into(),
                color: BLACK,
                points,
            }],
            shade: None,
            marks,
        }],
        (1, 1),
        (800, 600),
    )?;
    put(
        "ground_reaction",
        &[panel(
            "stance ground reaction",
            "N",
            vec![
                series("tangential".into(), PALETTE[0], &|s| s.grf[0]),
                series("normal".into(), PALETTE[1], &|s| s.grf[1]),
            ],
        )],
        (1, 1),
        (1000, 500),
    )?;
    Ok(written)
}
