//! The animation: its geometry against the model, the arrows against the run, and the files.

mod common;
use common::*;
use hzd_ndob::control::Controller;
use hzd_ndob::disturbance::*;
use hzd_ndob::gait::*;
use hzd_ndob::model::*;
use hzd_ndob::observer::*;
use hzd_ndob::output::animation::{frames, push_point, write_gif, write_html, Frames};
use hzd_ndob::sim::*;

fn ndob_push_run() -> (Model<5>, Frames, SimResult<5>) {
    let m = rabbit();
    let g = shipped_gait(&m);
    let zd = analyze(&m, &g, 0.0).unwrap();
    let (q0, qd0) = zd.orbit_start();
    let push = Disturbance::horizontal_force(&m, "hip", Profile::paper_push(-10.0)).unwrap();
    let ndob = Ndob::new(0.1, nu2_over_gait(&m, &g), JumpMap::Paper).unwrap();
    let cfg = LoopConfig::new(Compensation::Ndob(ndob), Some(push));
    let settings = SimSettings {
        duration: 8.0,
        ..SimSettings::default()
    };
    let ctrl = Controller::from_time_constant(0.1).unwrap();
    let r = simulate_loop(&m, &g, &ctrl, &cfg, &q0, &qd0, &settings, zd.step_time);
    let f = frames(&m, &r, push_point(&cfg, &m), true, 20.0, "test");
    (m, f, r)
}

#[test]
fn frames_keep_the_robot_rigid_on_the_ground_and_the_arrows_on_the_push() {
    let (m, f, r) = ndob_push_run();
    assert!(!r.fell);
    // 200 Hz samples, 20 frames per second: every 10th sample, dt = 50 ms.
    assert!((f.dt - 0.05).abs() < 1e-12, "{}", f.dt);
    assert_eq!(f.frames.len(), r.samples.len().div_ceil(10));
    let len = |fr: &hzd_ndob::output::animation::Frame, (i, j): (usize, usize)| {
        let (a, b) = (fr.points[i], fr.points[j]);
        (a[0] - b[0]).hypot(a[1] - b[1])
    };
    let first = &f.frames[0];
    let mut last_foot = f64::NEG_INFINITY;
    for fr in &f.frames {
        // Every link keeps its length (rounding to 0.1 mm aside).
        for &l in &f.links {
            assert!(
                (len(fr, l) - len(first, l)).abs() < 3e-4,
                "link {l:?} at {}",
                fr.t
            );
        }
        // The stance foot is on the ground and never moves back.
        let foot = fr.points[0];
        assert!(foot[1].abs() < 1e-4);
        assert!(foot[0] >= last_foot - 1e-9);
        last_foot = foot[0];
        // The arrows are drawn at the hip (where the push acts).
        let hip = fr.points[5 + m.hip];
        assert!((hip[0] - fr.at[0]).abs() < 1e-9 && (hip[1] - fr.at[1]).abs() < 1e-9);
    }
    // The links are the model's: the tibia is 0.4 m.
    let tibia = f.links.iter().position(|&(a, b)| (a, b) == (0, 1)).unwrap();
    assert!((len(first, f.links[tibia]) - 0.4).abs() < 2e-4);
    // The applied force is the run's, and with the push held (4–6 s) the estimate has
    // converged on it: F̂ = argmin ‖Jᵀ F − d̂‖ recovers the 10 N push.
    for fr in f.frames.iter().filter(|fr| fr.t > 4.0 && fr.t < 6.0) {
        assert!((fr.force[0] + 10.0).abs() < 1e-3 && fr.force[1] == 0.0);
        let e = (fr.estimate[0] - fr.force[0]).hypot(fr.estimate[1] - fr.force[1]);
        assert!(e < 1.0, "t = {}: F̂ = {:?}", fr.t, fr.estimate);
    }
    assert!((f.force_max - 10.0).abs() < 1.0);
}

#[test]
fn the_html_page_and_the_gif_hold_every_frame() {
    let (_, f, _) = ndob_push_run();
    let dir = std::env::temp_dir().join(format!("hzd-ndob-anim-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let html = dir.join("a.html");
    write_html(&html, &f).unwrap();
    let page = std::fs::read_to_string(&html).unwrap();
    assert!(page.starts_with("<!DOCTYPE html>") && !page.contains("__DATA__"));
    assert!(!page.contains("src=\"http"), "self-contained");
    let json = page.split("const A = ").nth(1).unwrap();
    let json = &json[..json.find(";\n").unwrap()];
    let back: serde_json::Value = serde_json::from_str(json).unwrap();
    assert_eq!(back["frames"].as_array().unwrap().len(), f.frames.len());
    let gif = dir.join("a.gif");
    write_gif(&gif, &f, (360, 180)).unwrap();
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut d = opts.read_info(std::fs::File::open(&gif).unwrap()).unwrap();
    let mut n = 0;
    let mut dark_ground = true;
    while let Some(fr) = d.read_next_frame().unwrap() {
        assert_eq!((fr.width, fr.height, fr.delay), (360, 180, 5));
        // The ground line (150 px from the top here) is drawn dark across the picture.
        let row = 180 - 30;
        let px = &fr.buffer[4 * (row * 360 + 7)..4 * (row * 360 + 7) + 3];
        dark_ground &= px.iter().all(|&c| c < 160);
        n += 1;
    }
    assert_eq!(n, f.frames.len());
    assert!(dark_ground);
    std::fs::remove_dir_all(&dir).ok();
}
