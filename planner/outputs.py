"""What a run leaves on disk: summary.json, trace.csv, expressions.png (Fig. 4 style), run.gif.

An output directory holds one run: a run refuses a non-empty directory unless told to
``--overwrite`` it, and then only a directory that holds a previous run (a summary.json),
so that a mistyped ``--out`` never clears somebody's files.
"""
from __future__ import annotations

import csv
import json
import math
import os
import shutil
from pathlib import Path
from typing import Optional

import numpy as np

from controller.geometry import EXPRESSIONS
from controller.language import JointExpression, Program


RUN_FILES = ("summary.json", "program.json", "trace.csv", "expressions.png", "run.gif")


def output_problem(out: Path, *, overwrite: bool) -> Optional[str]:
    """Why a run cannot write to ``out`` (checked before the run; the directory is made
    after it, so that bad input leaves nothing behind), or None."""
    if out.exists():
        if not out.is_dir():
            return f"the output path {out} is not a directory"
        entries = list(out.iterdir())
        if entries and not overwrite:
            return (f"the output directory {out} is not empty (it would mix runs): choose another --out, "
                    "or add --overwrite to clear it")
        if entries and not (out / "summary.json").is_file():
            return f"the output directory {out} holds files that are not a robohow run: not clearing it"
        if not os.access(out, os.W_OK | os.X_OK):
            return f"cannot write to the output directory {out}"
        return None
    parent = out.resolve()
    while not parent.exists():
        parent = parent.parent
    if not (parent.is_dir() and os.access(parent, os.W_OK | os.X_OK)):
        return f"cannot create output directory {out}"
    return None


def prepare(out: Path, *, overwrite: bool) -> None:
    """Make ``out`` (empty it first with ``overwrite``: output_problem has checked it)."""
    if out.exists() and overwrite:
        for entry in out.iterdir():
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            else:
                entry.unlink()
    out.mkdir(parents=True, exist_ok=True)


def write_summary(path: Path, summary: dict) -> None:
    path.write_text(json.dumps(summary, indent=2) + "\n")


def write_trace(path: Path, header: list[str], rows: list[list]) -> None:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for row in rows:
            w.writerow(["" if isinstance(v, float) and math.isnan(v) else
                        (f"{v:.10g}" if isinstance(v, float) else v) for v in row])


def write_gif(path: Path, frames: list[np.ndarray], *, fps: float = 10.0) -> None:
    from PIL import Image

    if not frames:
        return
    images = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)


def plot_expressions(path: Path, program: Program, header: list[str], rows: list[list],
                     transitions: list[dict], title: str) -> None:
    """Expression values over time, one panel per unit, in the style of the paper's Fig. 4.

    Vertical lines mark the state transitions (labelled with the state entered); a thick
    green band under a curve marks the intervals in which that expression is monitored;
    dashed lines are the set-points of the active constraints.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not rows:
        return
    col = {name: i for i, name in enumerate(header)}
    t = np.array([r[0] for r in rows], float)
    states = [r[1] for r in rows]

    def series(name):
        return np.array([np.nan if r[col[name]] == "" else float(r[col[name]]) for r in rows])

    panels = {"m": [], "rad": []}
    for name, expr in program.expressions.items():
        if name not in col:
            continue
        if isinstance(expr, JointExpression):
            continue
        panels[EXPRESSIONS[expr.type].unit].append(name)
    scene_all = [h for h in header if h.startswith("scene.")]
    # what a legged robot stands on gets a panel of its own: its hundreds of newtons would
    # flatten the tracking of a 15 N press
    sole_cols = [h for h in scene_all if h.endswith("sole_force")]
    force_cols = [h for h in scene_all if ("force" in h or "contact" in h) and h not in sole_cols]  # [N]
    force_cols += [h for h in header if h.startswith("force.")]  # along force-using constraints
    scene_cols = [h for h in scene_all if h not in force_cols and h not in sole_cols]
    n_panels = (sum(1 for v in panels.values() if v) + (1 if scene_cols else 0) + (1 if force_cols else 0)
                + (1 if sole_cols else 0))
    fig, axes = plt.subplots(n_panels, 1, figsize=(10, 3.2 * n_panels), sharex=True, squeeze=False)
    axes = axes[:, 0]

    # which expressions each state monitors (through composite monitors too)
    monitored_in: dict[str, set[str]] = {}
    for sname, state in program.states.items():
        task = program.tasks[state.task]
        for m in program.monitor_leaves(task.monitors):
            mon = program.monitors[m]
            if mon.type == "expression":
                monitored_in.setdefault(mon.expression, set()).add(sname)

    setpoints_of: dict[str, list[str]] = {}  # position set-points, drawn with their expression
    for cname, c in program.constraints.items():
        if f"setpoint.{cname}" in col and c.expression in col and c.behaviour != "physical_interaction":
            setpoints_of.setdefault(c.expression, []).append(cname)

    cmap = plt.get_cmap("tab10")
    ax_i = 0
    for unit, names in panels.items():
        if not names:
            continue
        ax = axes[ax_i]
        ax_i += 1
        for k, name in enumerate(names):
            y = series(name)
            color = cmap(k % 10)
            mask = np.array([s in monitored_in.get(name, ()) for s in states])
            if mask.any():
                ax.plot(t, np.where(mask, y, np.nan), color="limegreen", lw=7, alpha=0.45, solid_capstyle="butt")
            ax.plot(t, y, color=color, lw=1.6, label=name)
            for cname in setpoints_of.get(name, []):
                sp = series(f"setpoint.{cname}")
                if np.isfinite(sp).any():
                    ax.plot(t, sp, color=color, lw=0.9, ls="--")
        ax.set_ylabel("[m]" if unit == "m" else "[rad]")
        ax.legend(loc="upper right", fontsize=7, ncol=2)
        ax.grid(alpha=0.3)
    for cols, label in ((scene_cols, "scene"), (force_cols, "[N]"), (sole_cols, "soles [N]")):
        if not cols:
            continue
        ax = axes[ax_i]
        ax_i += 1
        for k, name in enumerate(cols):
            ax.plot(t, series(name), color=cmap(k % 10), lw=1.6, label=name.removeprefix("scene."))
            cname = name.removeprefix("force.")
            spec = program.constraints.get(cname) if name.startswith("force.") else None
            if spec is not None and spec.behaviour == "physical_interaction" and f"setpoint.{cname}" in col:
                ax.plot(t, series(f"setpoint.{cname}"), color=cmap(k % 10), lw=0.9, ls="--")  # force set-point
        ax.set_ylabel("force [N] / torque [Nm]" if label == "[N]" else label)
        ax.legend(loc="upper right", fontsize=7)
        ax.grid(alpha=0.3)
    first_state = states[0]
    for ax in axes:
        ax.axvline(t[0], color="k", lw=0.8)
        ax.text(t[0], 1.0, f" {first_state}", transform=ax.get_xaxis_transform(), va="bottom", fontsize=8)
        for tr in transitions:
            ax.axvline(tr["t"], color="k", lw=0.8, ls=":")
            ax.text(tr["t"], 1.0, f" {tr['to']}", transform=ax.get_xaxis_transform(), va="bottom", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title, y=0.995, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
