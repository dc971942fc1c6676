//! `hzd-ndob sweep <sweep.toml>` and `hzd-ndob merge-shards <sweep.toml> <shard.csv>...`.

use anyhow::{Context, Result};
use clap::Args;
use hzd_ndob::output::plots::write_survival_map;
use hzd_ndob::output::{write_json, OutputDir};
use hzd_ndob::sweep::{merge, Journal, Shard, ShardInfo, Sweep, SweepError, SweepTable};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde_json::json;
use std::path::PathBuf;

#[derive(Args)]
pub struct SweepArgs {
    /// The sweep file (see examples/sweeps/).
    sweep: String,
    /// Output directory (default: out/<sweep name>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Run only slice i of n (1 ≤ i ≤ n), e.g. from a cluster array job; merge the slices'
    /// tables with `merge-shards`.
    #[arg(long)]
    shard: Option<String>,
    /// Worker threads (default: all cores; at most 4 × the cores).
    #[arg(long, value_parser = hzd_ndob::limits::parse_threads)]
    threads: Option<usize>,
    /// Go on with an interrupted sweep into the same folder: the runs its journal
    /// (runs.partial.csv) holds are kept, the others run.
    #[arg(long)]
    resume: bool,
}

#[derive(Args)]
pub struct MergeArgs {
    /// The sweep file the shards ran.
    sweep: String,
    /// The shards' tables (runs.shard-I-of-N.csv; their .json beside them).
    #[arg(required = true)]
    shards: Vec<PathBuf>,
    /// Output directory (default: out/<sweep name>).
    #[arg(long)]
    out: Option<PathBuf>,
}

fn out_dir(sw: &Sweep, out: &Option<PathBuf>) -> PathBuf {
    out.clone()
        .unwrap_or_else(|| PathBuf::from("out").join(sw.name()))
}

/// The table, `sweep.json` and the survival map of a complete sweep, into `dir`.
/// (`seconds` is `None` for a merge of shards, which keeps the shards' files beside it.)
fn finish(sw: &Sweep, table: &SweepTable, dir: &mut OutputDir, seconds: Option<f64>) -> Result<()> {
    let out = dir.dir().to_path_buf();
    table
        .write_csv(&dir.file("runs.csv"))
        .map_err(|e| anyhow::Error::msg(dir.located(e)))?;
    let fell = table.columns.iter().position(|c| c == "fell");
    let walked = table
        .rows
        .iter()
        .filter(|r| fell.is_some_and(|i| r[i] == "false"))
        .count();
    let errors = table
        .rows
        .iter()
        .filter(|r| !r.last().is_none_or(|e| e.is_empty()))
        .count();
    let units: serde_json::Map<String, serde_json::Value> = sw
        .column_units()
        .into_iter()
        .map(|(c, u)| (c, serde_json::Value::String(u.into())))
        .collect();
    write_json(&dir.file("runs.units.json"), &units)
        .with_context(|| format!("writing {}", out.join("runs.units.json").display()))?;
    let mut wrote = vec![
        "runs.csv".to_string(),
        "runs.units.json".into(),
        "sweep.json".into(),
    ];
    let panels = sw.survival_panels(table);
    if let Some(p) = &panels {
        write_survival_map(&dir.file("survival"), p)
            .map_err(|e| anyhow::anyhow!("writing the survival map: {}", dir.located(e)))?;
        wrote.push("survival.{png,svg}".into());
    }
    write_json(
        &dir.file("sweep.json"),
        &json!({
            "sweep": sw.name(),
            "file": sw.path,
            "scenario": sw.base.path,
            "runs": table.rows.len(),
            "walked": walked,
            "could_not_run": errors,
            "panels": panels.iter().flatten().map(|p| &p.title).collect::<Vec<_>>(),
            "compute_seconds": seconds,
            "settings": sw.file,
        }),
    )
    .with_context(|| format!("writing {}", out.join("sweep.json").display()))?;
    dir.commit()?;
    println!(
        "{}: {} runs, {walked} walked to the end{}",
        sw.name(),
        table.rows.len(),
        if errors > 0 {
            format!(", {errors} could not run (see the `error` column)")
        } else {
            String::new()
        }
    );
    for p in panels.iter().flatten() {
        println!("  {}", p.title);
    }
    println!("  wrote {}/{{{}}}", out.display(), wrote.join(", "));
    Ok(())
}

pub fn sweep(a: SweepArgs) -> Result<i32> {
    // Every check (the sweep, its scenario, every axis value) before anything is written.
    let sw = Sweep::read(&a.sweep)?;
    let shard = match &a.shard {
        Some(s) => Shard::parse(s).map_err(anyhow::Error::msg)?,
        None => Shard::ALL,
    };
    let out = out_dir(&sw, &a.out);
    // The folder is checked before the runs; the files appear in it together at the end. The
    // journal beside them holds each row as it finishes, for --resume.
    let mut dir = if shard == Shard::ALL {
        OutputDir::create(&out)?
    } else {
        OutputDir::create_adding(&out, Some(shard.index as u64))?
    };
    let jpath = Journal::path(&out, shard);
    let (journal, resumed) = Journal::open(&jpath, &sw, shard, a.resume)?;
    let n = shard.range(sw.len()).len();
    if a.resume {
        eprintln!(
            "resuming: {} of {n} runs from {}{}",
            resumed.rows.len(),
            jpath.display(),
            match resumed.dropped {
                0 => String::new(),
                k => format!(" ({k} unfinished or altered lines dropped: those runs run again)"),
            }
        );
    }
    // The bar draws only on a terminal.
    let bar = ProgressBar::with_draw_target(Some(n as u64), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {elapsed} (eta {eta})")
            .map_err(anyhow::Error::msg)?,
    );
    bar.set_position(resumed.rows.len() as u64);
    let t0 = std::time::Instant::now();
    let table = sw.run_with(shard, a.threads, &resumed.rows, &|row| {
        journal.record(row).map_err(|e| SweepError::File {
            path: jpath.display().to_string(),
            message: e.to_string(),
        })?;
        bar.inc(1);
        Ok(())
    })?;
    bar.finish_and_clear();
    let seconds = t0.elapsed().as_secs_f64();
    if shard == Shard::ALL {
        finish(&sw, &table, &mut dir, Some(seconds))?;
        println!("  {n} runs in {seconds:.1} s");
    } else {
        let stem = format!("runs.shard-{}-of-{}", shard.index, shard.count);
        let csv = out.join(format!("{stem}.csv"));
        table
            .write_csv(&dir.file(&format!("{stem}.csv")))
            .map_err(|e| anyhow::Error::msg(dir.located(e)))?;
        write_json(
            &dir.file(&format!("{stem}.json")),
            &sw.shard_info(shard, &table),
        )
        .context("writing the shard's record")?;
        dir.commit()?;
        println!(
            "{}: shard {}/{}: runs {}..{} of {} in {seconds:.1} s; wrote {} (merge with `hzd-ndob merge-shards {} <all shard csv files>`)",
            sw.name(),
            shard.index,
            shard.count,
            shard.range(sw.len()).start,
            shard.range(sw.len()).end,
            sw.len(),
            csv.display(),
            a.sweep
        );
    }
    journal
        .finish()
        .with_context(|| format!("removing {}", jpath.display()))?;
    Ok(0)
}

pub fn merge_shards(a: MergeArgs) -> Result<i32> {
    let sw = Sweep::read(&a.sweep)?;
    let mut parts = Vec::new();
    for p in &a.shards {
        let table = SweepTable::read_csv(p).map_err(anyhow::Error::msg)?;
        let info_path = p.with_extension("json");
        let info: ShardInfo =
            serde_json::from_str(&std::fs::read_to_string(&info_path).with_context(|| {
                format!(
                    "reading {} (written beside each shard's table)",
                    info_path.display()
                )
            })?)
            .with_context(|| format!("{}: not a shard record", info_path.display()))?;
        parts.push((info, table));
    }
    let table = merge(&sw, &parts)?;
    let out = out_dir(&sw, &a.out);
    finish(
        &sw,
        &table,
        &mut OutputDir::create_adding(&out, None)?,
        None,
    )?;
    Ok(0)
}
