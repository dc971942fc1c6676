//! The C ABI from C: `tests/smoke.c` compiled with the system's C compiler against
//! `include/hzd_ndob.h` and linked to the built `libhzd_ndob_c` cdylib; its torques equal the
//! Rust component's to the bit, and each error comes back as its code with its message.

use hzd::gait::{analyze, builtin};
use hzd::model::AnyModel;
use hzd::runtime::{
    AnyController, ControllerOptions, ControllerSettings, HzdController, Measurement,
};
use std::path::PathBuf;
use std::process::Command;

#[test]
fn a_c_program_links_the_controller_and_gets_the_rust_torques() {
    let here = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    // The cdylib cargo built for this test: next to it in target/<profile>/deps (a test build
    // does not copy it up to target/<profile>, `cargo build` does).
    let exe = std::env::current_exe().unwrap();
    let name = format!(
        "{}hzd_ndob_c{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    );
    let lib_dir = exe
        .ancestors()
        .skip(1)
        .take(2)
        .find(|d| d.join(&name).exists())
        .unwrap_or_else(|| panic!("{name} not built next to {}", exe.display()))
        .to_path_buf();
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let bin = std::env::temp_dir().join(format!("hzd-ndob-smoke-{}", std::process::id()));
    let o = Command::new(&cc)
        .arg(here.join("tests/smoke.c"))
        .arg("-I")
        .arg(here.join("include"))
        .arg("-L")
        .arg(&lib_dir)
        .args(["-lhzd_ndob_c", "-lm", "-Wall", "-Wextra", "-Werror", "-o"])
        .arg(&bin)
        .output()
        .unwrap_or_else(|e| panic!("the C compiler `{cc}` did not run: {e}"));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let AnyModel::N5(m) = AnyModel::load("rabbit").unwrap() else {
        unreachable!()
    };
    let (file, path) = builtin::load("rabbit", "rabbit").unwrap();
    let g = file.to_gait(&m, &path).unwrap();
    let zd = analyze(&m, &g, 0.0).unwrap();
    let (q0, qd0) = zd.orbit_start();
    let args: Vec<String> = q0
        .iter()
        .chain(qd0.iter())
        .map(|v| format!("{v:.17e}"))
        .collect();
    let o = Command::new(&bin)
        .args(&args)
        .env("LD_LIBRARY_PATH", &lib_dir)
        .env("DYLD_LIBRARY_PATH", &lib_dir)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(o.status.success(), "exit {:?}: {out}", o.status.code());
    // The same calls in Rust, from the numbers the C program parsed.
    let parse = |s: &String| s.parse::<f64>().unwrap();
    let q0 = nalgebra::SVector::<f64, 5>::from_iterator(args[..5].iter().map(parse));
    let qd0 = nalgebra::SVector::<f64, 5>::from_iterator(args[5..].iter().map(parse));
    let nu2 = hzd::observer::nu2_over_gait(&m, &g);
    // The component's defaults: torques clamped to the model's limits (150 N·m for RABBIT).
    let mut settings = ControllerSettings::ndob(0.1, 0.1, nu2).unwrap();
    settings.controller.saturate = true;
    let mut c = HzdController::new(&m, &g, settings).unwrap();
    let rows: Vec<&str> = out.lines().filter(|l| l.starts_with("u ")).collect();
    assert_eq!(rows.len(), 200);
    for (k, row) in rows.iter().enumerate() {
        let t = k as f64 * 1e-3;
        let u = c.step(&Measurement::new(t, q0 + qd0 * t, qd0)).unwrap();
        let from_c: Vec<f64> = row[2..].split(' ').map(|x| x.parse().unwrap()).collect();
        assert_eq!(from_c, u.as_slice()[..4].to_vec(), "call {k}");
    }
    // The momentum, extended-state, Kalman and extended Kalman observers by their options text: C's torques are the
    // Rust component's.
    for (tag, text) in [
        ("m ", "observer = \"momentum\"\neps = 0.1\nreset = true"),
        ("e ", "observer = \"eso\"\neps = 0.1\nat_impact = \"hold\""),
        ("k ", "observer = \"kalman\"\neps = 0.1\nprior = 10.0"),
        ("x ", "observer = \"ekf\"\neps = 0.1\nqd_noise = 1e-3"),
    ] {
        let opts = ControllerOptions::parse(text).unwrap();
        let mut any = AnyController::build("rabbit", "rabbit", &opts).unwrap();
        let rows: Vec<&str> = out.lines().filter(|l| l.starts_with(tag)).collect();
        assert_eq!(rows.len(), 200, "{tag}");
        for (k, row) in rows.iter().enumerate() {
            let t = k as f64 * 1e-3;
            let q = q0 + qd0 * t;
            let mut u = [0.0; 4];
            any.step_slices(t, q.as_slice(), qd0.as_slice(), false, None, None, &mut u)
                .unwrap();
            let from_c: Vec<f64> = row[2..].split(' ').map(|x| x.parse().unwrap()).collect();
            assert_eq!(from_c, u.to_vec(), "{tag}call {k}");
        }
    }
    for (tag, want) in [
        ("options error:", "unknown field `epss`"),
        ("nan 3", "q[2] = NaN is not a finite number"),
        ("size 2", "q has 4 entries, the model needs 5"),
        ("behind 5", "ahead"),
        ("null 1", ""),
    ] {
        let line = out.lines().find(|l| l.starts_with(tag));
        assert!(line.is_some_and(|l| l.contains(want)), "{tag}: {out}");
    }
    let _ = std::fs::remove_file(bin);
}
