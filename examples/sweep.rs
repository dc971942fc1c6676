//! A sweep from code — the library side of `hzd-ndob sweep`: push magnitude × controller time
//! constant × (nominal, NDOB) on the paper's experiment, run in parallel, read back as a table, drawn as a survival map.
//! Run with `cargo run --release --example sweep`.

use hzd_ndob::output::plots::write_survival_map;
use hzd_ndob::sweep::{Shard, Sweep};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let scenario = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/scenarios/paper-nominal-push.toml"
    );
    // The same TOML a sweep file holds; the scenario path is relative to the sweep's `path`
    // (absolute here).
    let text = format!(
        r#"
        scenario = "{scenario}"
        [[axis]]
        key = "observer.kind"
        values = ["none", "hybrid"]
        [[axis]]
        name = "push_N"
        key = "disturbance[0].profile.magnitude"
        from = -6.0
        to = -14.0
        n = 9
        [[axis]]
        key = "controller.eps_c"
        values = [0.1, 0.2]
        [heatmap]
        x = "push_N"
        y = "controller.eps_c"
        facet = "observer.kind"
    "#
    );
    // Every check (the sweep, its scenario, every axis value) happens here.
    let sweep = Sweep::parse(&text, "from-code.toml")?;
    println!("{} runs", sweep.len());
    // All cores; the closure is called after each run (a progress bar, for instance).
    let table = sweep.run(Shard::ALL, None, &|| {})?;
    let col = |name: &str| table.columns.iter().position(|c| c == name).unwrap();
    let (kind, push, eps, fell, reason) = (
        col("observer.kind"),
        col("push_N"),
        col("controller.eps_c"),
        col("fell"),
        col("fall_reason"),
    );
    for r in &table.rows {
        println!(
            "{:>7} ε_c = {} {:>6} N: {}",
            r[kind],
            r[eps],
            r[push],
            if r[fell] == "true" {
                format!("stops — {}", r[reason])
            } else {
                "walks to the end".into()
            }
        );
    }
    let out = std::env::temp_dir().join("hzd-ndob-example-sweep");
    std::fs::create_dir_all(&out)?;
    table.write_csv(&out.join("runs.csv"))?;
    if let Some(panels) = sweep.survival_panels(&table) {
        write_survival_map(&out.join("survival"), &panels)?;
    }
    println!(
        "wrote {}/{{runs.csv, survival.png, survival.svg}}",
        out.display()
    );
    Ok(())
}
