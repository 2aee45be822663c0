"""Summary, table and figures of the cylinder experiment (:mod:`input_design_ros.experiments.cylinder`)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from . import experiments as report

CYLINDER_METHODS = ("sdp", "lp", "multisine", "random")  # the paper's four
QUICK = {  # a coarse grid that finishes in about a minute (CI)
    "plant.grid": "160x80",
    # at 160x80 (radius 10 cells) Re = 100 on the radius diverged under designed
    # inputs; Re = 50 on the radius (= 100 on the diameter) holds
    "plant.reynolds": 50.0,
    "plant.spinup": 100.0,
    "initial_flight.seconds": 30.0,
    "horizon_steps": 100,
}
SCORES = ("objective", "objective_common_sigma", "prediction_error", "prediction_error_end",
          "prediction_error_initial_model", "prediction_error_persistence", "solve_time_s")


def cylinder_overrides(grid: str | None, quick: bool) -> dict:
    out = dict(QUICK) if quick else {}
    if grid:
        out["plant.grid"] = grid
    return out


def summarise(rows: list[dict], methods) -> dict:
    """Median and IQR of every score per method, over the runs that did not fail."""
    out = {}
    for m in methods:
        ok = [r for r in rows if r["method"] == m and "objective" in r]
        s = {"runs_ok": len(ok), "runs_failed": sum(1 for r in rows if r["method"] == m and "objective" not in r)}
        for key in SCORES:
            v = np.array([r[key] for r in ok], float)
            if v.size:
                s[key] = {"median": float(np.median(v)), "q25": float(np.quantile(v, 0.25)),
                          "q75": float(np.quantile(v, 0.75))}
        out[m] = s
    return {"methods": out}


def table(summary: dict) -> str:
    head = ("| method | tr Cov (reduced) | tr Cov, initial σ² | 10-unit prediction error | at 10 units | "
            "initial model | hold last field | solve time (s) | runs ok |\n|---|---|---|---|---|---|---|---|---|")
    lines = [head]
    for m, s in summary["methods"].items():
        cells = [_median(s, k) for k in SCORES[:-1]] + [_median(s, "solve_time_s", "{:.2f}")]
        lines.append(f"| {m} | {' | '.join(cells)} | {s['runs_ok']} |")
    return "\n".join(lines)


def _median(s: dict, key: str, fmt: str = "{:.3g}") -> str:
    return fmt.format(s[key]["median"]) if key in s else "-"


def write_cylinder_report(rows: list[dict], meta: dict, out: Path, as_json: bool, figures: bool) -> int:
    fields = {r["method"]: r.pop("_fields") for r in rows if "_fields" in r}
    report.write_json(rows, out / "runs.json")
    flat = [{k: v for k, v in r.items() if k not in ("u", "u0")} for r in rows]
    report.write_rows(flat, out / "runs.csv")
    summary = {**meta, **summarise(rows, meta["methods_run"])}
    first = [r for r in rows if r["run"] == 0 and "u" in r]
    if first:
        summary.update({k: first[0][k] for k in ("n", "r", "p", "initial_samples")})
    text = table(summary)
    (out / "summary.md").write_text(f"# cylinder: {meta['runs']} run(s), seed {meta['seed']}, "
                                    f"{meta['wall_time_s']:.0f} s wall\n\n{text}\n")
    report.write_json(summary, out / "summary.json")
    if figures and first:
        draw_inputs(first, out / "cylinder_inputs.png")
        if fields:
            draw_fields(fields, out / "cylinder_prediction.png")
    if as_json:
        print(json.dumps(summary, default=float))
    else:
        print(text)
        print(f"\n{meta['runs']} run(s) in {meta['wall_time_s']:.1f} s; rows, summary and figures in {out}/",
              file=sys.stderr)
    return 0


def draw_inputs(rows: list[dict], path: Path) -> None:
    """Fig. 3's input panels: the initial forcing (blue) and each method's plan (orange)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(rows), 1, figsize=(8, 1.8 * len(rows)), sharex=True, squeeze=False)
    for ax, r in zip(axes[:, 0], rows):
        u0 = np.asarray(r["u0"])
        u = np.asarray(r["u"])[:, 0]
        ax.plot(np.arange(1, u0.size + 1) * 0.1, u0, color="tab:blue", label="initial")
        ax.plot((u0.size + np.arange(1, u.size + 1)) * 0.1, u, color="tab:orange", label="designed")
        ax.set_ylabel(f"{r['method']}\nθ [rad]")
    axes[-1, 0].set_xlabel("t [convective units]")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def draw_fields(fields: dict, path: Path) -> None:
    """Fig. 3's fields: actual vs predicted vorticity 10 units ahead, per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(fields), 2, figsize=(9, 2.3 * len(fields)), squeeze=False)
    for row, (m, f) in zip(axes, fields.items()):
        shape = tuple(f["shape"])
        for ax, key in zip(row, ("actual", "predicted")):
            ax.imshow(np.asarray(f[key]).reshape(shape), cmap="RdBu_r", vmin=-8, vmax=8)
            ax.set_title(f"{m}: {key}", fontsize=9)
            ax.set_axis_off()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
