"""``campaign.md``: a campaign's tables (``campaign.json`` is the data; ``report.html`` the
page a person browses, ``planner.campaign_html``).

The matrix has a row per task, object and placement and a column per robot; a simulated
cell reads ``successes/trials (95 % interval) p50 time``, a cell that was not simulated
says why in a word and its reason is listed below the matrix.
"""
from __future__ import annotations

__all__ = ["markdown", "cell_text", "short_reason"]


def short_reason(c: dict) -> str:
    """Why a cell was not simulated, in a line: what would make it possible (the ends of the
    knowledge base's chains), else its reason."""
    if c.get("remedies"):
        return "; ".join(c["remedies"])
    return "; ".join(c.get("reasons") or [])


def _pct(x) -> str:
    return f"{100 * x:.0f}"


def cell_text(c: dict) -> str:
    """One matrix cell in words."""
    if not c["simulated"]:
        return {"infeasible": "KB: infeasible", "not applicable": "n/a", "not simulated": "not simulated"}[c["verdict"]]
    if not c.get("trials"):
        return f"0/{c['planned']} run"
    lo, hi = c["wilson_95"]
    text = f"{c['successes']}/{c['trials']} ({_pct(lo)}–{_pct(hi)} %)"
    if c["time_s"]["p50"] is not None:
        text += f" {c['time_s']['p50']:.1f} s"
    if c["done"] < c["planned"]:
        text += f" [{c['done']}/{c['planned']} done]"
    return text


def markdown(campaign: dict, *, command: str = "") -> str:
    cells = campaign["cells"]
    robots = list(dict.fromkeys(c["robot"] for c in cells))
    rows = list(dict.fromkeys((c["task"], c["object"], c["placement"]) for c in cells))
    by = {(c["task"], c["object"], c["placement"], c["robot"]): c for c in cells}
    trials = campaign["trials"]
    out = ["# Campaign", ""]
    if command:
        out += [f"    {command}", ""]
    spec = campaign["spec"]
    seeds = spec["seeds"]
    out += [f"Seeds {_seed_text(seeds)} ({len(seeds)} per cell); {len(trials)} trials recorded. "
            "A cell: successes by the world's verdict / trials (95 % Wilson interval), the p50 simulated "
            "time of its successes.", ""]
    out += ["| task, object, placement | " + " | ".join(robots) + " |", "|---|" + "---|" * len(robots)]
    for row in rows:
        out.append(f"| {row[0]}, {row[1]}, {row[2]} | "
                   + " | ".join(cell_text(by[(*row, r)]) if (*row, r) in by else "" for r in robots) + " |")
    refused = [c for c in cells if not c["simulated"]]
    if refused:
        out += ["", "## Cells not simulated", ""]
        for c in refused:
            out.append(f"- **{c['task']}, {c['object']}, {c['robot']}, {c['placement']}** ({c['verdict']}): "
                       + short_reason(c))
    ran = [c for c in cells if c["simulated"] and c.get("trials")]
    if ran:
        out += ["", "## Simulated cells", "",
                "| cell | success | robot says | false success / failure | time p50 / p95 [s] | wall p50 [s] | "
                "real time × | step p50 / p95 [µs] | max QP residual (primary) | failures | metrics (p50) |",
                "|---|---|---|---|---|---|---|---|---|---|---|"]
        for c in ran:
            metrics = ", ".join(f"{k} {v['p50']}" for k, v in c["metrics"].items())
            failures = "; ".join(f"{n}× {what}" for what, n in c["failures"].items())
            t = c["time_s"]
            out.append(f"| {c['task']}, {c['object']}, {c['robot']}, {c['placement']} | {cell_text(c)} | "
                       f"{c['robot_successes']}/{c['done']} | {c['false_successes']} / {c['false_failures']} | "
                       f"{_num(t['p50'])} / {_num(t['p95'])} | {_num(c['wall_time_s_p50'])} | "
                       f"{_num(c['real_time_factor_p50'])} | {_num(c['control_step_us']['p50'], 0)} / "
                       f"{_num(c['control_step_us']['p95'], 0)} | {_num(c['qp_residual_max']['primary'], 4)} | "
                       f"{failures or '—'} | {metrics or '—'} |")
    if campaign["best"]:
        out += ["", "## Best robot per task", ""]
        for b in campaign["best"]:
            others = ", ".join(f"{r} {_pct(x)} %" for r, x in b["others"].items())
            out.append(f"- {b['task']} ({b['object']}, {b['placement']}): **{b['robot']}**, {_pct(b['success_rate'])} % "
                       f"in {_num(b['time_s_p50'])} s p50" + (f" (then {others})" if others else ""))
    return "\n".join(out) + "\n"


def _num(x, digits: int = 1) -> str:
    return "—" if x is None else f"{x:.{digits}f}"


def _seed_text(seeds: list[int]) -> str:
    if seeds and seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}–{seeds[-1]}" if len(seeds) > 1 else str(seeds[0])
    return ", ".join(map(str, seeds))
