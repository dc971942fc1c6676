//! The animation in a real browser (issue 19): headless Chromium opens `animation.html#t=4.0`
//! and takes a screenshot, which must show that the page drew — a canvas that is not blank,
//! the push arrow's red, the stance and swing legs' colours — and a run that fell shows its
//! fall marker on the last frame. Skipped where no browser is installed, unless
//! `HZD_NDOB_BROWSER_TESTS=1` (CI sets it, after installing Debian's `chromium`).

mod common;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn browser() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    [
        "chromium",
        "chromium-browser",
        "google-chrome",
        "google-chrome-stable",
    ]
    .iter()
    .flat_map(|name| std::env::split_paths(&path).map(move |d| d.join(name)))
    .find(|p| p.is_file())
}

fn required() -> bool {
    std::env::var("HZD_NDOB_BROWSER_TESTS").as_deref() == Ok("1")
}

/// Run the example scenario `name` (with edits) for its animation; the folder it wrote.
fn animate(dir: &Path, name: &str, edits: &[(&str, &str)]) -> PathBuf {
    let mut text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("examples/scenarios/{name}.toml")),
    )
    .unwrap()
    .replacen("plots = true", "plots = false", 1);
    for (from, to) in edits {
        assert!(text.contains(from), "{from}");
        text = text.replacen(from, to, 1);
    }
    let sc = dir.join("s.toml");
    std::fs::write(&sc, text).unwrap();
    let out = dir.join("out");
    let o = common::bin()
        .args(["run", sc.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

/// A screenshot of `page` (with its fragment) as RGB pixels.
fn screenshot(browser: &Path, page: &Path, fragment: &str, dir: &Path) -> (Vec<u8>, u32, u32) {
    let png = dir.join(format!(
        "shot-{}.png",
        fragment.replace(['#', '=', '.'], "_")
    ));
    let url = format!("file://{}{fragment}", page.display());
    let mut child = std::process::Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            "--window-size=1000,700",
        ])
        .arg(format!("--user-data-dir={}", dir.join("profile").display()))
        .arg(format!("--screenshot={}", png.display()))
        .arg(&url)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed() > Duration::from_secs(90) {
            let _ = child.kill();
            panic!("the browser did not finish within 90 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let decoder = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(&png).expect("the browser wrote a screenshot"),
    ));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let rgb = buf[..info.buffer_size()]
        .chunks(channels)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    (rgb, info.width, info.height)
}

/// Pixels within 24 of `color` in every channel.
fn count(rgb: &[u8], color: [u8; 3]) -> usize {
    rgb.chunks(3)
        .filter(|p| (0..3).all(|i| (p[i] as i32 - color[i] as i32).abs() <= 24))
        .count()
}

#[test]
fn the_animation_draws_in_a_headless_browser() {
    let Some(browser) = browser() else {
        assert!(
            !required(),
            "HZD_NDOB_BROWSER_TESTS=1 but no chromium on PATH"
        );
        eprintln!("skipped: no chromium on PATH");
        return;
    };
    let dir = std::env::temp_dir().join(format!("hzd-ndob-browser-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // The NDOB run with the paper's push, 6 s: at 4.0 s the push is held at −10 N.
    let out = animate(
        &dir,
        "paper-ndob-push",
        &[("duration = 15.0", "duration = 6.0")],
    );
    let (rgb, w, h) = screenshot(&browser, &out.join("animation.html"), "#t=4.0", &dir);
    let drawn = rgb.chunks(3).filter(|p| p.iter().any(|&v| v < 200)).count();
    assert!(
        drawn > (w * h / 100) as usize,
        "the page is nearly blank: {drawn} dark pixels"
    );
    assert!(count(&rgb, [214, 39, 40]) > 50, "no push arrow (red)");
    assert!(count(&rgb, [46, 125, 50]) > 50, "no stance leg (green)");
    assert!(count(&rgb, [224, 138, 0]) > 50, "no swing leg (orange)");
    assert!(
        count(&rgb, [31, 119, 180]) > 50,
        "no estimate arrow or key (blue)"
    );
    // The nominal controller under the same push stops walking: its last frame says so.
    let dir2 = dir.join("fell");
    std::fs::create_dir_all(&dir2).unwrap();
    let out = animate(
        &dir2,
        "paper-nominal-push",
        &[("duration = 15.0", "duration = 6.0")],
    );
    let (rgb, _, _) = screenshot(&browser, &out.join("animation.html"), "#t=100", &dir2);
    assert!(
        count(&rgb, [176, 0, 32]) > 100,
        "no fall marker on the last frame"
    );
    assert!(
        count(&rgb, [31, 119, 180]) < 20,
        "an estimate is drawn or keyed without an observer"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
