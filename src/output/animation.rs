//! Animation of a run: the walking stick figure with the push drawn as an arrow and the
//! observer's estimate of it beside it, as a self-contained HTML page (a canvas player, no
//! external files) that any browser plays.

use super::OutputError;
use crate::disturbance::{Attachment, Disturbance};
use crate::model::{forward_kinematics, point_jacobian, Data, Model, ROOT};
use crate::sim::{LoopConfig, SimResult};
use nalgebra::Vector2;
use serde::Serialize;
use std::io::Write;
use std::path::Path;

/// The drawing of one run, frame by frame, in world coordinates (x forward, z up, metres).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Frames {
    /// The title shown above the player.
    pub title: String,
    /// Seconds between frames.
    pub dt: f64,
    /// Point pairs drawn as links (indices into each frame's points).
    pub links: Vec<(usize, usize)>,
    /// Which points are feet/joints to dot, and the torso link (drawn thicker) if any.
    pub torso_link: Option<usize>,
    /// Each link's role: `"stance"` (the stance leg's chain from the contact to the hip),
    /// `"swing"` (its mirror), or `"body"` (torso and the rest); drawn in their own colours.
    pub roles: Vec<&'static str>,
    /// When and why the run fell, if it did (marked on the last frame).
    pub fall: Option<(f64, String)>,
    /// The frames.
    pub frames: Vec<Frame>,
    /// Largest force magnitude (N) over the run, for the arrow scale.
    pub force_max: f64,
    /// Whether the run had an observer (draws F̂).
    pub estimate: bool,
}

/// One frame.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Frame {
    /// Time, s.
    pub t: f64,
    /// Impacts before it.
    pub step: usize,
    /// Body origins, then the model's frames.
    pub points: Vec<[f64; 2]>,
    /// Where the push acts, the applied force and its estimate `F̂ = argmin ‖Jᵀ F − d̂‖`.
    pub at: [f64; 2],
    /// The applied force, N (world frame).
    pub force: [f64; 2],
    /// The observer's estimate of that force, N (zero without an observer).
    pub estimate: [f64; 2],
}

fn round(x: f64, per_unit: f64) -> f64 {
    (x * per_unit).round() / per_unit
}

/// Where the first force disturbance of a closed loop acts at the start (for [`frames`]).
pub fn push_point<const N: usize>(cfg: &LoopConfig<N>, plant: &Model<N>) -> Option<Attachment> {
    cfg.disturbances
        .iter()
        .find(|d| matches!(d, Disturbance::Force { .. }))
        .map(|d| d.attachment(plant))
}

/// Build the frames at `fps` from a run's time series. `push` is the disturbance's point of
/// application at the start (it moves with the leg swap, as in the simulation); without one the
/// arrows are drawn at the hip.
pub fn frames<const N: usize>(
    model: &Model<N>,
    r: &SimResult<N>,
    push: Option<Attachment>,
    observer: bool,
    fps: f64,
    title: &str,
) -> Frames {
    let mut links = Vec::new();
    for b in 0..N {
        if model.parent[b] != ROOT {
            links.push((model.parent[b], b));
        }
    }
    for (k, f) in model.frames.iter().enumerate() {
        if f.offset.norm() > 1e-9 {
            links.push((f.body, N + k));
        }
    }
    links.sort_unstable();
    links.dedup();
    let torso_link = model.torso.and_then(|tb| {
        links
            .iter()
            .position(|&(a, b)| b >= N && a == tb && model.frames[b - N].offset.norm() > 1e-9)
    });
    // A link is drawn from its body's origin (a joint) to a child's origin or a frame: it shows
    // that body. The stance leg: the bodies from the contact up to the hip (the torso aside);
    // the swing leg: their mirrors.
    let mut stance = vec![false; N];
    let mut b = model.frames[model.hip].body;
    while b != ROOT {
        stance[b] = Some(b) != model.torso;
        b = model.parent[b];
    }
    let roles = links
        .iter()
        .map(|&(a, _)| {
            if stance[a] {
                "stance"
            } else if (0..N).any(|s| stance[s] && model.mirror[s] == a && s != a) {
                "swing"
            } else {
                "body"
            }
        })
        .collect();
    let hip = &model.frames[model.hip];
    let base = push.unwrap_or(Attachment {
        body: hip.body,
        offset: hip.offset,
    });
    let mut data = Data::new(model);
    let mut out = Vec::new();
    // Every k-th sample of the fixed-rate time series, k as close to the frame period as the
    // samples allow (so that the player's clock is the simulation's).
    let dt_sample = match r.samples.as_slice() {
        [a, b, ..] => b.t - a.t,
        _ => 1.0 / fps,
    };
    let stride = ((1.0 / fps) / dt_sample).round().max(1.0) as usize;
    let mut force_max: f64 = 0.0;
    for s in r.samples.iter().step_by(stride) {
        forward_kinematics(model, &mut data, &s.q);
        // The stance foot's world x: the sample's hip x less the hip's x relative to the foot.
        let hip_rel = crate::model::frame_position(model, &data, model.hip);
        let foot_x = s.hip[0] - hip_rel[0];
        // 0.1 mm and 1 mN are finer than any screen shows (and keep the page small).
        let w = |p: Vector2<f64>| [round(foot_x + p[0], 1e4), round(p[1], 1e4)];
        let mut points: Vec<[f64; 2]> = (0..N).map(|b| w(data.origin[b])).collect();
        for k in 0..model.frames.len() {
            points.push(w(crate::model::frame_position(model, &data, k)));
        }
        // The point of application alternates between mirrored bodies at every impact.
        let at = Attachment {
            body: if s.step % 2 == 1 {
                model.mirror[base.body]
            } else {
                base.body
            },
            offset: base.offset,
        };
        let p = at.position(&data);
        let j = point_jacobian(model, &data, at.body, &p);
        let jjt = j * j.transpose();
        let fh = jjt
            .try_inverse()
            .map_or(Vector2::zeros(), |inv| inv * (j * s.dhat));
        force_max = force_max.max(s.force.norm()).max(fh.norm());
        out.push(Frame {
            t: round(s.t, 1e4),
            step: s.step,
            points,
            at: w(p),
            force: [round(s.force[0], 1e3), round(s.force[1], 1e3)],
            estimate: [round(fh[0], 1e3), round(fh[1], 1e3)],
        });
    }
    Frames {
        title: title.to_string(),
        dt: dt_sample * stride as f64,
        links,
        torso_link,
        roles,
        fall: r
            .fall_time
            .map(|t| (t, r.fall_reason.clone().unwrap_or_default())),
        frames: out,
        force_max,
        estimate: observer,
    }
}

/// Write the frames as a self-contained HTML page with a canvas player (play/pause, time
/// slider, speed).
pub fn write_html(path: &Path, f: &Frames) -> std::io::Result<()> {
    let data = serde_json::to_string(f).map_err(std::io::Error::other)?;
    let title = f
        .title
        .replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;");
    super::write_atomic(path, |w| {
        write!(
            w,
            "{}",
            PAGE.replace("__TITLE__", &title).replace("__DATA__", &data)
        )
    })
}

const PAGE: &str = r##"<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>__TITLE__</title>
<style>
body { font-family: sans-serif; margin: 16px; color: #222; }
canvas { border: 1px solid #ccc; display: block; margin-bottom: 8px; }
#bar { display: flex; gap: 10px; align-items: center; }
#time { width: 520px; }
.key span { display: inline-block; margin-right: 16px; }
</style></head><body>
<h3>__TITLE__</h3>
<canvas id="c" width="960" height="420"></canvas>
<div id="bar">
<button id="play">pause</button>
<input id="time" type="range" min="0" value="0" step="1">
<select id="speed"><option value="0.25">0.25×</option><option value="0.5">0.5×</option>
<option value="1" selected>1×</option><option value="2">2×</option></select>
<span id="label"></span>
</div>
<p class="key"><span style="color:#2e7d32">&#9632; stance leg</span>
<span style="color:#e08a00">&#9632; swing leg</span>
<span style="color:#d62728">&#9632; applied force F</span>
<span id="estimate-key" style="color:#1f77b4">&#9632; estimate F&#770; = argmin<sub>F</sub> &#8214;J&#7488;F &minus; d&#770;&#8214; at the same point: the force there that best explains the observer's d&#770; (while the push ramps up d&#770; lags and holds other terms, so F&#770; can point down and back)</span>
<span id="scale-key"></span></p>
<script>
const A = __DATA__;
const c = document.getElementById('c'), g = c.getContext('2d');
const slider = document.getElementById('time'), label = document.getElementById('label');
const play = document.getElementById('play'), speed = document.getElementById('speed');
slider.max = Math.max(0, A.frames.length - 1);
const scale = 260;                       // pixels per metre
const fscale = A.force_max > 0 ? 0.5 / A.force_max : 0;   // metres per newton: the largest is 0.5 m
document.getElementById('scale-key').textContent =
  'arrow length 0.5 m = ' + A.force_max.toFixed(1) + ' N';
if (!A.estimate) document.getElementById('estimate-key').style.display = 'none';
const COLORS = { stance: '#2e7d32', swing: '#e08a00', body: '#444' };
let k = 0, playing = true, last = null, acc = 0;
// Open at a time: animation.html#t=4.0 shows the frame nearest 4.0 s, paused.
function fromHash() {
  const m = /(?:^#|&)t=([0-9.eE+-]+)/.exec(location.hash);
  if (!m || !A.frames.length) return;
  const t = parseFloat(m[1]);
  let best = 0;
  A.frames.forEach((f, i) => { if (Math.abs(f.t - t) < Math.abs(A.frames[best].t - t)) best = i; });
  k = best; playing = false; play.textContent = 'play';
}
fromHash();
window.addEventListener('hashchange', () => { fromHash(); draw(); });
function arrow(x0, z0, fx, fz, color, dz, toX, toY) {
  const x1 = x0 - fx * fscale, z1 = z0 - fz * fscale;
  if (Math.hypot(fx, fz) * fscale < 0.005) return;
  // The arrow points along the force and ends at the point it pushes.
  const a = [toX(x1), toY(z1 + dz)], b = [toX(x0), toY(z0 + dz)];
  g.strokeStyle = color; g.fillStyle = color; g.lineWidth = 4;
  g.beginPath(); g.moveTo(a[0], a[1]); g.lineTo(b[0], b[1]); g.stroke();
  const ang = Math.atan2(b[1] - a[1], b[0] - a[0]);
  g.beginPath(); g.moveTo(b[0], b[1]);
  g.lineTo(b[0] - 14 * Math.cos(ang - 0.4), b[1] - 14 * Math.sin(ang - 0.4));
  g.lineTo(b[0] - 14 * Math.cos(ang + 0.4), b[1] - 14 * Math.sin(ang + 0.4));
  g.closePath(); g.fill();
}
function draw() {
  const f = A.frames[k];
  if (!f) return;
  g.clearRect(0, 0, c.width, c.height);
  const cx = f.at[0];
  const toX = x => c.width / 2 + (x - cx) * scale, toY = z => c.height - 40 - z * scale;
  // Ground with a tick every 0.25 m, so that the walking shows against it.
  g.strokeStyle = '#444'; g.lineWidth = 2;
  g.beginPath(); g.moveTo(0, toY(0)); g.lineTo(c.width, toY(0)); g.stroke();
  g.lineWidth = 1; g.strokeStyle = '#999'; g.fillStyle = '#666'; g.font = '12px sans-serif';
  const x0 = Math.floor((cx - c.width / 2 / scale) * 4) / 4;
  for (let x = x0; x < cx + c.width / 2 / scale; x += 0.25) {
    g.beginPath(); g.moveTo(toX(x), toY(0)); g.lineTo(toX(x), toY(0) + 8); g.stroke();
    // (A label that would run past either edge is left out.)
    if (Math.abs(x - Math.round(x)) < 1e-6 && toX(x) >= 0 && toX(x) + 40 <= c.width)
      g.fillText(x.toFixed(0) + ' m', toX(x) + 3, toY(0) + 22);
  }
  A.links.forEach(([i, j], n) => {
    g.strokeStyle = COLORS[A.roles[n]] || '#444';
    g.lineWidth = n === A.torso_link ? 9 : 6; g.lineCap = 'round';
    g.beginPath(); g.moveTo(toX(f.points[i][0]), toY(f.points[i][1]));
    g.lineTo(toX(f.points[j][0]), toY(f.points[j][1])); g.stroke();
  });
  g.fillStyle = '#000';
  f.points.forEach(p => { g.beginPath(); g.arc(toX(p[0]), toY(p[1]), 4, 0, 7); g.fill(); });
  arrow(f.at[0], f.at[1], f.force[0], f.force[1], '#d62728', 0.04, toX, toY);
  if (A.estimate) arrow(f.at[0], f.at[1], f.estimate[0], f.estimate[1], '#1f77b4', -0.04, toX, toY);
  const n = v => Math.hypot(v[0], v[1]).toFixed(2);
  label.textContent = 't = ' + f.t.toFixed(2) + ' s, step ' + (f.step + 1) + ', |F| = ' + n(f.force) +
    ' N' + (A.estimate ? ', |F\u0302| = ' + n(f.estimate) + ' N' : '');
  // The last frame of a run that fell: a cross at the hip and the reason.
  if (A.fall && k === A.frames.length - 1) {
    const hx = toX(f.at[0]), hz = toY(f.at[1]);
    g.strokeStyle = '#b00020'; g.lineWidth = 5;
    g.beginPath(); g.moveTo(hx - 18, hz - 18); g.lineTo(hx + 18, hz + 18);
    g.moveTo(hx + 18, hz - 18); g.lineTo(hx - 18, hz + 18); g.stroke();
    g.fillStyle = '#b00020'; g.font = 'bold 15px sans-serif';
    g.fillText('fell at ' + A.fall[0].toFixed(3) + ' s: ' + A.fall[1], 12, 24);
  }
  slider.value = k;
}
function tick(ts) {
  if (last !== null && playing) {
    acc += (ts - last) / 1000 * parseFloat(speed.value);
    while (acc >= A.dt) { acc -= A.dt; k = k + 1 < A.frames.length ? k + 1 : 0; }
    draw();
  }
  last = ts;
  requestAnimationFrame(tick);
}
play.onclick = () => { playing = !playing; play.textContent = playing ? 'pause' : 'play'; };
slider.oninput = () => { k = parseInt(slider.value); draw(); };
draw();
requestAnimationFrame(tick);
</script></body></html>
"##;

/// The 256-colour palette of the GIF: a 6×6×6 colour cube and 40 greys.
fn palette() -> Vec<u8> {
    let mut p = Vec::with_capacity(768);
    for r in 0..6u32 {
        for g in 0..6u32 {
            for b in 0..6u32 {
                p.extend([r * 51, g * 51, b * 51].map(|v| v as u8));
            }
        }
    }
    for k in 0..40u32 {
        let v = (k * 255 / 39) as u8;
        p.extend([v, v, v]);
    }
    p
}

/// Palette index of an opaque pixel: greys on the grey ramp (smooth anti-aliased lines), the
/// rest on the cube.
fn index_of(r: u8, g: u8, b: u8) -> u8 {
    let (mx, mn) = (r.max(g).max(b), r.min(g).min(b));
    if mx - mn < 12 {
        let v = (r as u32 + g as u32 + b as u32) / 3;
        return 216 + ((v * 39 + 127) / 255) as u8;
    }
    let q = |v: u8| ((v as u32 + 25) / 51) as u8;
    q(r) * 36 + q(g) * 6 + q(b)
}

/// Text drawn with the embedded DejaVu Sans (no system fonts), dark grey on the pixmap.
fn draw_text(pm: &mut tiny_skia::Pixmap, font: &ab_glyph::FontRef, text: &str, x: f32, y: f32) {
    use ab_glyph::{Font, ScaleFont};
    let scale = ab_glyph::PxScale::from(16.0);
    let sf = font.as_scaled(scale);
    let (w, h) = (pm.width() as i32, pm.height() as i32);
    let data = pm.data_mut();
    let mut pen = x;
    for c in text.chars() {
        let id = font.glyph_id(c);
        let g = id.with_scale_and_position(scale, ab_glyph::point(pen, y));
        pen += sf.h_advance(id);
        let Some(o) = font.outline_glyph(g) else {
            continue;
        };
        let bb = o.px_bounds();
        o.draw(|gx, gy, cov| {
            let (px, py) = (bb.min.x as i32 + gx as i32, bb.min.y as i32 + gy as i32);
            if px < 0 || py < 0 || px >= w || py >= h {
                return;
            }
            let i = 4 * (py * w + px) as usize;
            for ch in 0..3 {
                let v = data[i + ch] as f32;
                data[i + ch] = (v + (40.0 - v) * cov.min(1.0)).round() as u8;
            }
        });
    }
}

/// Write the frames as an animated GIF (`size` pixels; looped), drawn with tiny-skia.
pub fn write_gif(path: &Path, f: &Frames, size: (u32, u32)) -> Result<(), OutputError> {
    use tiny_skia::Pixmap;
    let (w, h) = size;
    let font = ab_glyph::FontRef::try_from_slice(dejavu::sans::regular())
        .map_err(|e| OutputError::draw(path, format!("the embedded font: {e}")))?;
    let (tmp, file) = super::TempFile::create(path).map_err(|e| OutputError::file(path, e))?;
    let err = |e: gif::EncodingError| OutputError::file(path, e);
    let pal = palette();
    let mut enc = gif::Encoder::new(file, w as u16, h as u16, &pal).map_err(err)?;
    enc.set_repeat(gif::Repeat::Infinite).map_err(err)?;
    let delay = (f.dt * 100.0).round().max(2.0) as u16;
    let scale = 0.5 * h as f32; // pixels per metre: the robot (~1.4 m) fills most of the height
    let fscale = if f.force_max > 0.0 {
        0.5 / f.force_max
    } else {
        0.0
    };
    let mut pm = Pixmap::new(w, h).ok_or_else(|| OutputError::draw(path, "empty image size"))?;
    let mut indices = vec![0u8; (w * h) as usize];
    for fr in &f.frames {
        draw_frame(&mut pm, &font, f, fr, scale, fscale);
        for (k, px) in pm.data().chunks_exact(4).enumerate() {
            indices[k] = index_of(px[0], px[1], px[2]);
        }
        let frame = gif::Frame {
            width: w as u16,
            height: h as u16,
            delay,
            buffer: std::borrow::Cow::Borrowed(&indices),
            ..gif::Frame::default()
        };
        enc.write_frame(&frame).map_err(err)?;
    }
    let file = enc.into_inner().map_err(|e| OutputError::file(path, e))?;
    tmp.persist(file).map_err(|e| OutputError::file(path, e))
}
/// One animation frame drawn on `pm`: the ground with its ticks, the links (stance leg green,
/// swing leg orange), the joints, the push `F` (red, above) and the estimate `F̂` (blue,
/// below) as arrows ending at the point they push, the labels, and the fall on the last frame.
fn draw_frame(
    pm: &mut tiny_skia::Pixmap,
    font: &ab_glyph::FontRef,
    f: &Frames,
    fr: &Frame,
    scale: f32,
    fscale: f64,
) {
    use tiny_skia::{Color, FillRule, LineCap, Paint, PathBuilder, Pixmap, Stroke, Transform};
    let (w, h) = (pm.width(), pm.height());
    let paint = |r: u8, g: u8, b: u8| {
        let mut p = Paint::default();
        p.set_color_rgba8(r, g, b, 255);
        p.anti_alias = true;
        p
    };
    let stroke = |width: f32| Stroke {
        width,
        line_cap: LineCap::Round,
        ..Stroke::default()
    };
    pm.fill(Color::WHITE);
    let cx = fr.at[0];
    let to = |p: [f64; 2]| {
        (
            w as f32 / 2.0 + ((p[0] - cx) as f32) * scale,
            h as f32 - 30.0 - (p[1] as f32) * scale,
        )
    };
    let line = |pm: &mut Pixmap, a: (f32, f32), b: (f32, f32), p: &Paint, width: f32| {
        let mut pb = PathBuilder::new();
        pb.move_to(a.0, a.1);
        pb.line_to(b.0, b.1);
        if let Some(path) = pb.finish() {
            pm.stroke_path(&path, p, &stroke(width), Transform::identity(), None);
        }
    };
    // Ground, with a tick every 0.25 m.
    let gy = to([0.0, 0.0]).1;
    line(pm, (0.0, gy), (w as f32, gy), &paint(70, 70, 70), 2.0);
    let half = w as f64 / 2.0 / scale as f64;
    let mut x = ((cx - half) * 4.0).floor() / 4.0;
    while x < cx + half {
        let px = to([x, 0.0]).0;
        line(pm, (px, gy), (px, gy + 7.0), &paint(150, 150, 150), 1.0);
        x += 0.25;
    }
    for (n, &(i, j)) in f.links.iter().enumerate() {
        let torso = Some(n) == f.torso_link;
        let p = match f.roles.get(n).copied() {
            Some("stance") => paint(46, 125, 50),
            Some("swing") => paint(224, 138, 0),
            _ => paint(68, 68, 68),
        };
        line(
            pm,
            to(fr.points[i]),
            to(fr.points[j]),
            &p,
            if torso { 9.0 } else { 6.0 },
        );
    }
    for p in &fr.points {
        let (x, y) = to(*p);
        if let Some(c) = PathBuilder::from_circle(x, y, 3.5) {
            pm.fill_path(
                &c,
                &paint(0, 0, 0),
                FillRule::Winding,
                Transform::identity(),
                None,
            );
        }
    }
    // The force arrows point along the force and end at the point it pushes; F above, F̂
    // below.
    let mut arrow = |v: [f64; 2], dz: f64, rgb: (u8, u8, u8)| {
        let len = (v[0].hypot(v[1]) * fscale) as f32 * scale;
        if len < 2.0 {
            return;
        }
        let tip = to([fr.at[0], fr.at[1] + dz]);
        let tail = to([fr.at[0] - v[0] * fscale, fr.at[1] + dz - v[1] * fscale]);
        let p = paint(rgb.0, rgb.1, rgb.2);
        line(pm, tail, tip, &p, 4.0);
        let ang = (tip.1 - tail.1).atan2(tip.0 - tail.0);
        let mut pb = PathBuilder::new();
        pb.move_to(tip.0, tip.1);
        for s in [-0.4f32, 0.4] {
            pb.line_to(
                tip.0 - 13.0 * (ang + s).cos(),
                tip.1 - 13.0 * (ang + s).sin(),
            );
        }
        pb.close();
        if let Some(path) = pb.finish() {
            pm.fill_path(&path, &p, FillRule::Winding, Transform::identity(), None);
        }
    };
    arrow(fr.force, 0.04, (214, 39, 40));
    if f.estimate {
        arrow(fr.estimate, -0.04, (31, 119, 180));
    }
    let n = |v: [f64; 2]| v[0].hypot(v[1]);
    let mut label = format!(
        "t = {:.2} s   step {}   push {:.1} N (red)",
        fr.t,
        fr.step + 1,
        n(fr.force)
    );
    if f.estimate {
        label.push_str(&format!("   estimate {:.1} N (blue)", n(fr.estimate)));
    }
    draw_text(pm, font, &label, 10.0, 22.0);
    draw_text(pm, font, &f.title, 10.0, 44.0);
    if let (Some((t, why)), true) = (&f.fall, std::ptr::eq(fr, f.frames.last().unwrap_or(fr))) {
        draw_text(pm, font, &format!("fell at {t:.3} s: {why}"), 10.0, 66.0);
    }
}
