"""The benchmark grid's tables (markdown) and figure, from the rows of ``summary``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipelines.bench_ld.grid import VIEW_VIEW, VIEWS, solver_order


def _pct(x: float) -> str:
    return "-" if not np.isfinite(x) else f"{100 * x:.0f}%"


def _num(x: float, fmt: str = ".2f") -> str:
    return "-" if not np.isfinite(x) else format(x, fmt)


def _no_pose(row: dict) -> str:
    if row.get("raised", 0.0) > 0:
        return f"{_pct(row['no_pose'])} ({_pct(row['raised'])} raised)"
    return _pct(row["no_pose"])


def grid_table(rows: list[dict], view: str) -> str:
    head = ("| N | outliers | solver | success | wrong (silent) | no pose | median centre err (m) "
            "| / oracle | median rot err (mrad) | median time (ms) | time / pycolmap |\n"
            "|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|\n")
    body = []
    for row in sorted((r for r in rows if r["view"] == view),
                      key=lambda r: (r["n"], r["outlier_ratio"], solver_order(r["solver"]))):
        name = f"**{row['solver']}**" if row["solver"] == "aerial_ldp" else row["solver"]
        body.append(
            f"| {row['n']} | {row['outlier_ratio']:.1f} | {name} | {_pct(row['success'])} "
            f"| {_pct(row['wrong'])} ({_pct(row['silent_wrong'])}) | {_no_pose(row)} "
            f"| {_num(row['median_center_m'])} | {_num(row['ratio_to_oracle'], '.3f')} "
            f"| {_num(row['median_rot_mrad'], '.3f')} | {_num(row['median_time_ms'], '.1f')} "
            f"| {_num(row['time_vs_pycolmap'])} |")
    return head + "\n".join(body) + "\n"


def targets_table(targets: list[dict]) -> str:
    head = ("| view | N | outliers | success >= best peer | silent wrong = 0 "
            "| median centre err <= 1.05 x oracle's (median of per-trial ratios) "
            "| time <= pycolmap |\n"
            "|---|---:|---:|---|---|---|---|\n")
    mark = {True: "yes", False: "**no**"}
    body = [
        f"| {VIEW_VIEW[t['view']]} | {t['n']} | {t['outlier_ratio']:.1f} "
        f"| {mark[t['success_ok']]} ({_pct(t['success'])} vs {_pct(t['best_peer_success'])}) "
        f"| {mark[t['silent_wrong_ok']]} ({_pct(t['silent_wrong'])}) "
        f"| {mark[t['accuracy_ok']]} ({_num(t['ratio_to_oracle'], '.3f')}; paired "
        f"{_num(t['paired_ratio_to_oracle'], '.3f')}) "
        f"| {mark[t['time_ok']]} ({_num(t['time_vs_pycolmap'])}) |"
        for t in sorted(targets, key=lambda t: (t["view"], t["n"], t["outlier_ratio"]))]
    return head + "\n".join(body) + "\n"


def edge_table(rows: list[dict]) -> str:
    head = ("| view | solver | trials | no pose (declined) | success | wrong (silent) "
            "| median centre err of successes (m) |\n|---|---|---:|---:|---:|---:|---:|\n")
    body = [
        f"| {VIEW_VIEW[r['view']]} | {r['solver']} | {r['trials']} | {_no_pose(r)} "
        f"| {_pct(r['success'])} | {_pct(r['wrong'])} ({_pct(r['silent_wrong'])}) "
        f"| {_num(r['median_center_m'])} |"
        for r in sorted(rows, key=lambda r: (r["view"], solver_order(r["solver"])))]
    return head + "\n".join(body) + "\n"


def plot(rows: list[dict], path_prefix: Path) -> list[Path]:
    """Success (+ silent wrong, hatched), centre error / oracle and time / pycolmap per cell."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    solvers = sorted({r["solver"] for r in rows if r["solver"] != "oracle"}, key=solver_order)
    cells = sorted({(r["n"], r["outlier_ratio"]) for r in rows})
    labels = [f"{n}\n{int(100 * q)}%" for n, q in cells]
    metrics = [("success", "success (solid) and silent wrong (hatched)", None),
               ("ratio_to_oracle", "median centre error / oracle", 1.05),
               ("time_vs_pycolmap", "median time / pycolmap", 1.0)]
    fig, axes = plt.subplots(len(metrics), 2, figsize=(12, 9.5), sharex=True)
    x = np.arange(len(cells))
    width = 0.8 / max(len(solvers), 1)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for col, view in enumerate(VIEWS):
        for row_i, (key, title, target) in enumerate(metrics):
            ax = axes[row_i, col]
            for k, s in enumerate(solvers):
                by = {(r["n"], r["outlier_ratio"]): r for r in rows
                      if r["view"] == view and r["solver"] == s}
                y = np.array([by[c][key] if c in by else np.nan for c in cells])
                xs = x + (k - (len(solvers) - 1) / 2) * width
                ax.bar(xs, y, width, color=colors[k % len(colors)], label=s if col == 0 and
                       row_i == 0 else None)
                if key == "success":
                    wrong = np.array([by[c]["silent_wrong"] if c in by else np.nan
                                      for c in cells])
                    ax.bar(xs, wrong, width, bottom=y, color="none",
                           edgecolor=colors[k % len(colors)], hatch="////", lw=0)
            if target is not None:
                ax.axhline(target, color="k", lw=0.8, ls="--")
            if key != "success":
                ax.set_yscale("log")
            ax.set_title(f"{VIEW_VIEW[view]}: {title}", fontsize=10)
            ax.set_xticks(x, labels, fontsize=8)
    fig.legend(loc="upper center", ncol=len(solvers), fontsize=9, frameon=False)
    axes[-1, 0].set_xlabel("N / outlier ratio")
    axes[-1, 1].set_xlabel("N / outlier ratio")
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    path = path_prefix.with_name(path_prefix.name + "_grid.png")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return [path]
