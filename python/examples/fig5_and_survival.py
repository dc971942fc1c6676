"""Fig. 5 of the paper from Python, and a survival map from a sweep on Dask.

    python python/examples/fig5_and_survival.py [OUT_DIR]

Runs the paper's experiment with `hz.reproduce` and plots the paper's Fig. 5 (the norms of the
torques, the output error and the disturbance estimate's error) from its CSV; then runs a push-magnitude ×
hold-time sweep for the nominal controller and the NDOB on a local 2-worker Dask cluster and
draws which runs walked to the end. Writes fig5.png and survival.png to OUT_DIR (default
out/python-example). Needs matplotlib and dask[distributed].
"""

import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

import hzd_ndob as hz  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def fig5(out: Path) -> dict:
    """The paper's Fig. 5 — ‖u‖, ‖y‖ and ‖e_d‖ of the NDOB run under the push — drawn with
    matplotlib from the time series `hz.reproduce` writes (ndob_push.csv)."""
    summary = hz.reproduce(out=out / "reproduce")
    ts = pd.read_csv(out / "reproduce" / "ndob_push.csv")
    norm = lambda prefix: np.sqrt((ts[[c for c in ts.columns if c.startswith(prefix)]] ** 2).sum(axis=1))
    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    panels = [("u_", "‖u‖ (N·m)", "(a) motor torques"),
              ("y_", "‖y‖ (rad)", "(b) output tracking error"),
              ("ed_", "‖e_d‖ (N·m)", "(c) disturbance tracking error")]
    for a, (prefix, label, title) in zip(ax, panels):
        a.plot(ts["t"], norm(prefix), color="black", lw=0.8, label="NDOB, push")
        a.axvspan(2.0, 7.0, color="orange", alpha=0.15, label="push")
        a.set_ylabel(label)
        a.set_title(title, fontsize=9)
        a.legend(fontsize=7, loc="upper right")
    ax[2].set_xlabel("t (s)")
    ndob = summary["runs"][2]
    fig.suptitle(f"RABBIT, hybrid NDOB (ε = 0.1), the paper's push: {ndob['steps']} steps, "
                 f"{'fell' if ndob['fell'] else 'walked on'}", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "fig5.png", dpi=120)
    plt.close(fig)
    return summary


def survival(out: Path):
    from dask.distributed import Client, LocalCluster

    base = (ROOT / "examples" / "scenarios" / "paper-nominal-push.toml").read_text()
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        (d / "base.toml").write_text(base.replace("duration = 15.0", "duration = 10.0"))
        (d / "s.toml").write_text(
            'name = "example"\nscenario = "base.toml"\n'
            '[[axis]]\nkey = "observer.kind"\nvalues = ["none", "hybrid"]\n'
            '[[axis]]\nname = "push_N"\nkey = "disturbance[0].profile.magnitude"\nfrom = -2.0\nto = -16.0\nn = 8\n'
            '[[axis]]\nname = "hold_s"\nset = [{ key = "disturbance[0].profile.hold_end", offset = 3.0 },'
            ' { key = "disturbance[0].profile.end", offset = 4.0 }]\nfrom = 0.0\nto = 3.0\nn = 4\n')
        with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as c, Client(c) as client:
            table = hz.Sweep(d / "s.toml").run(client=client)
    fig, ax = plt.subplots(1, 2, figsize=(9, 4), sharey=True)
    for a, kind in zip(ax, ["none", "hybrid"]):
        t = table[table["observer_kind"] == kind]
        walked = t[~t["fell"]]
        fell = t[t["fell"]]
        a.scatter(walked["hold_s"], walked["push_N"], marker="s", s=120, color="tab:green", label="walked")
        a.scatter(fell["hold_s"], fell["push_N"], marker="x", s=80, color="tab:red", label="fell")
        a.set_title("nominal controller" if kind == "none" else "hybrid NDOB (ε = 0.1)")
        a.set_xlabel("push held (s)")
        a.legend(fontsize=8, loc="lower left", framealpha=0.9)
    ax[0].set_ylabel("push magnitude (N, backward)")
    fig.tight_layout()
    fig.savefig(out / "survival.png", dpi=120)
    plt.close(fig)
    return table


def main():
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "out" / "python-example"
    out.mkdir(parents=True, exist_ok=True)
    summary = fig5(out)
    table = survival(out)
    fell = {r["name"]: r["fell"] for r in summary["runs"]}
    print(f"reproduce: {fell}; sweep: {len(table)} runs, {int((~table['fell']).sum())} walked; wrote {out}/fig5.png, survival.png")


if __name__ == "__main__":
    main()
