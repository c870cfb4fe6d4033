"""Writing a benchmark: ``runs.csv`` (one row per run), ``cells.csv`` and ``table.md``
(one row per scene × avatars × |Q| × planner, the paper's Table 1 figures beside ours
where it has them) and one PNG per metric plus ``overview.png`` (matplotlib, Agg backend).
"""
from __future__ import annotations

import csv
from pathlib import Path

import ctroad

# cell column -> (title, paper_table1.csv column or None)
METRICS = {
    "pass_rate": ("pass rate (30 s)", "pass_within_30s_rate"),
    "straight_rate": ("straight rate", "straight_rate"),
    "stuck_times": ("stuck times (passing runs)", "stuck_times"),
    "passed_time_s": ("time to pass (s)", "passed_time_s"),
    "planner_calls_total": ("planner calls", "planner_calls_total"),
    "planner_success_rate": ("planner success rate", "planner_success_rate"),
    "collision_checks_total": ("collision checks", "collision_checks_total"),
    "plan_call_ms_p50": ("planning call p50 (ms)", None),
    "plan_call_ms_p99": ("planning call p99 (ms)", None),
    "collisions_shown": ("collisions shown (frames)", None),
    "self_collisions_shown": ("of which with its own body (frames)", None),
    "naturalness_rad": ("naturalness: departure from the goal (rad)", None),
}
# A crowd's, in the table and the plots when a cell has several avatars (ctroad.bench.rows).
CROWD_METRICS = {
    "avatars_passed_rate": ("avatars passed (share)", None),
    "avatars_straight_rate": ("avatars straight (share)", None),
    "avatar_contacts_shown": ("frames where avatars touch", None),
    "closest_avatars_m": ("closest two avatars came (m)", None),
    "wall_per_sim": ("wall time / simulated time", None),
}
# Naturalness as character animation measures it: in runs.csv and cells.csv, not in the
# table or the plots (benchmarks/naturalness.py tabulates them per planner).
NATURALNESS = ("upper_jerk_mean_rad_s3", "upper_jerk_p98_rad_s3", "rms_from_reference_waist_rad",
               "rms_from_reference_hl_rad", "rms_from_reference_hr_rad", "foot_skating_ratio")


def _crowded(cells: list[dict]) -> bool:
    return any(c.get("avatars", 1) > 1 for c in cells)


def _metrics(cells: list[dict]) -> dict:
    """The columns the table and the plots show of these cells."""
    return {**METRICS, **CROWD_METRICS} if _crowded(cells) else METRICS


def _key_label(scene: str, avatars: int, q: int) -> str:
    return f"{scene} n{avatars}|{q}" if avatars > 1 else f"{scene}|{q}"


def paper_rows() -> dict[tuple[str, int], dict]:
    """(scene, |Q|) -> the paper's Table 1 row (``ctroad/data/paper_table1.csv``)."""
    path = Path(ctroad.__file__).parent / "data" / "paper_table1.csv"
    with open(path, newline="") as fh:
        return {(r["scene"], int(r["queue_size"])): r for r in csv.DictReader(fh)}


def _paper_value(paper: dict, cell: dict, column: str | None) -> float | None:
    row = paper.get((cell["scene"], cell["queue_size"]))
    if row is None or column is None or row.get(column) in (None, ""):
        return None
    return float(row[column])


def write_csv(path: Path, rows: list[dict], columns: list[str]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=columns, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in columns})


def _fmt(v) -> str:
    if v is None or v == "":
        return "-"
    if isinstance(v, float):
        return f"{v:.0f}" if abs(v) >= 100 else f"{v:.3g}"
    return str(v)


def markdown(cells: list[dict], paper: dict) -> str:
    """The cells as one Markdown table; a paper column follows each metric it reports.
    With a crowd among them, an ``avatars`` column and the crowd's columns."""
    crowded, metrics = _crowded(cells), _metrics(cells)
    head = ["scene", *(["avatars"] if crowded else []), "\\|Q\\|", "planner", "runs"]
    for col, (title, pcol) in metrics.items():
        head.append(col)
        if pcol:
            head.append("paper")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for c in cells:
        vals = [c["scene"], *([str(c.get("avatars", 1))] if crowded else []), str(c["queue_size"]), c["planner"],
                str(c["runs"])]
        for col, (title, pcol) in metrics.items():
            vals.append(_fmt(c.get(col)))
            if pcol:
                vals.append(_fmt(_paper_value(paper, c, pcol)))
        lines.append("| " + " | ".join(vals) + " |")
    return "\n".join(lines) + "\n"


def plot(cells: list[dict], paper: dict, out: Path) -> list[Path]:
    """One bar chart per metric (cells on x, a bar per planner, the paper as black
    marks), and all of them in ``overview.png``. Returns the files written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    metrics = _metrics(cells)
    keys = sorted({(c["scene"], c.get("avatars", 1), c["queue_size"]) for c in cells})
    planners = list(dict.fromkeys(c["planner"] for c in cells))
    by = {(c["scene"], c.get("avatars", 1), c["queue_size"], c["planner"]): c for c in cells}
    x = np.arange(len(keys))
    width = 0.8 / max(len(planners), 1)

    def draw(ax, col, title, pcol):
        for k, pl in enumerate(planners):
            ys = [by.get((sc, n, q, pl), {}).get(col) for sc, n, q in keys]
            ax.bar(x + (k - (len(planners) - 1) / 2) * width, [np.nan if y is None else y for y in ys], width,
                   label=pl)
        if pcol:
            ys = [_paper_value(paper, {"scene": sc, "queue_size": q}, pcol) for sc, n, q in keys]
            if any(y is not None for y in ys):
                ax.plot(x, [np.nan if y is None else y for y in ys], "k_", markersize=18, mew=2, label="paper")
        ax.set_title(title, fontsize=9)
        ax.set_xticks(x, [_key_label(sc, n, q) for sc, n, q in keys], fontsize=7)
        ax.tick_params(axis="y", labelsize=7)

    written = []
    for col, (title, pcol) in metrics.items():
        fig, ax = plt.subplots(figsize=(max(4, 0.6 * len(keys) * max(1, len(planners)) / 2), 3))
        draw(ax, col, title, pcol)
        ax.legend(fontsize=7)
        fig.tight_layout()
        path = out / f"{col}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    cols = 4
    rows = -(-len(metrics) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 2.8 * rows))
    for ax, (col, (title, pcol)) in zip(axes.flat, metrics.items()):
        draw(ax, col, title, pcol)
    for ax in list(axes.flat)[len(metrics):]:
        ax.axis("off")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower right", fontsize=8)
    fig.tight_layout()
    path = out / "overview.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    written.append(path)
    return written


# scene: the cell (A..D, or a generated scene's family); scene_name: the scene file's own name
RUN_COLUMNS = ["scene", "scene_name", "avatars", "queue_size", "seed", "planner", "passed", "straight", "stuck_times",
               "passed_time_s", "planner_calls_total", "planner_success_rate", "planner_failed_rate", "collision_checks_total",
               "collisions_shown", "self_collisions_shown", "naturalness_rad", *NATURALNESS, "plan_call_ms_p50",
               "plan_call_ms_p99", "avatars_passed", "avatars_straight", "avatar_contacts_shown", "closest_avatars_m",
               "sim_time_s", "wall_time_s", "wall_per_sim", "keyframes_sha256"]


def write_all(out: Path, rows: list[dict], cells: list[dict], *, plots: bool = True) -> list[Path]:
    """Everything into `out` (created); the PNG plots unless `plots` is False (they
    take seconds). Returns the files written."""
    out.mkdir(parents=True, exist_ok=True)
    paper = paper_rows()
    write_csv(out / "runs.csv", rows, RUN_COLUMNS)
    cell_cols = ["scene", "avatars", "queue_size", "planner", "runs", *METRICS, *CROWD_METRICS, *NATURALNESS]
    with_paper = []
    for c in cells:
        c = dict(c)
        for col, (_, pcol) in METRICS.items():
            if pcol:
                c[f"paper_{col}"] = _paper_value(paper, c, pcol)
        with_paper.append(c)
    write_csv(out / "cells.csv", with_paper, cell_cols + [f"paper_{c}" for c, (_, p) in METRICS.items() if p])
    (out / "table.md").write_text(markdown(cells, paper))
    return [out / "runs.csv", out / "cells.csv", out / "table.md", *(plot(cells, paper, out) if plots else [])]
