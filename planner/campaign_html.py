"""``report.html``: a campaign as one page a person reads in a browser.

One file, no network: the style, the script and the figures (inline SVG) are in it; the
trials' own files (``expressions.png``, the Fig. 4 plot; ``run.gif``; ``summary.json``)
are linked where they lie in the campaign's directory, relative to the page.  It holds:

* the heat map: a row per task, object and placement, a column per robot, each simulated
  cell coloured by its success rate (the world's verdict) with its 95 % interval; a cell
  that was not simulated is grey and says why (the knowledge base's reasons, listed below);
* per cell, the distribution of its trials' times (a dot per trial, coloured by outcome)
  and its statistics;
* per trial a section (the drill-down, ``#t-<cell>-s<seed>``): its record, its program's
  state machine drawn as a graph with the path the trial took, and its files.
"""
from __future__ import annotations

import html
from pathlib import Path
from typing import Optional

from controller.documents import read_document
from planner.campaign_report import cell_text, short_reason

__all__ = ["html_report", "state_machine_svg", "trial_anchor"]

OUTCOME_COLOURS = {"success": "#2e7d32", "failure": "#c62828", "refused": "#6a1b9a", "error": "#ef6c00",
                   "timeout": "#f9a825", "crashed": "#000000", "interrupted": "#757575"}

_STYLE = """
body{font-family:system-ui,sans-serif;margin:1.5em;color:#222;max-width:1400px}
h1{font-size:1.5em} h2{font-size:1.2em;margin-top:1.6em} code,pre{font-size:.85em}
table{border-collapse:collapse;margin:.5em 0} th,td{border:1px solid #ccc;padding:.3em .5em;vertical-align:top}
th{background:#f3f3f3;text-align:left}
#heatmap td.cell{min-width:9em;text-align:center;font-size:.9em}
#heatmap td.cell a{color:inherit;text-decoration:none;display:block}
td.off{background:#e6e6e6;color:#555}
.trial{display:none;border:1px solid #bbb;padding:.6em 1em;margin:1em 0}
.trial:target{display:block}
.outcome{font-weight:bold}
.legend span{display:inline-block;margin-right:1em}
.dot{display:inline-block;width:.8em;height:.8em;border-radius:50%;vertical-align:middle;margin-right:.3em}
svg text{font-family:system-ui,sans-serif}
"""

_SCRIPT = """
document.querySelectorAll('a[data-trial]').forEach(function(a){
  a.addEventListener('click', function(){ var el=document.getElementById(a.dataset.trial);
    if(el){ el.style.display='block'; } });
});
"""


def trial_anchor(record: dict) -> str:
    return f"t-{record['cell']}-s{record['seed']}"


def _colour(rate: Optional[float]) -> str:
    if rate is None:
        return "#ffffff"
    return f"hsl({120 * rate:.0f}, 62%, {78 - 18 * rate:.0f}%)"  # red (0) to green (1)


def _e(x) -> str:
    return html.escape(str(x), quote=True)


def html_report(campaign: dict, root: Path) -> str:
    cells = campaign["cells"]
    robots = list(dict.fromkeys(c["robot"] for c in cells))
    rows = list(dict.fromkeys((c["task"], c["object"], c["placement"]) for c in cells))
    by = {(c["task"], c["object"], c["placement"], c["robot"]): c for c in cells}
    trials = campaign["trials"]
    by_cell: dict[str, list[dict]] = {}
    for t in trials:
        by_cell.setdefault(t["cell"], []).append(t)
    out = ["<!DOCTYPE html>", "<html lang='en'><head><meta charset='utf-8'>", "<title>robohow campaign</title>",
           f"<style>{_STYLE}</style></head><body>", "<h1>robohow campaign</h1>"]
    if campaign.get("command"):
        out.append(f"<p><code>{_e(campaign['command'])}</code></p>")
    spec = campaign["spec"]
    out.append(f"<p>{len(cells)} cells, seeds {_e(_seeds(spec['seeds']))}, {len(trials)} trials recorded. "
               "A cell: successes by the world's verdict / trials (95 % Wilson interval), the p50 simulated time "
               "of its successes. Click a cell for its trials.</p>")
    # the heat map
    out.append("<h2>Success rate</h2><table id='heatmap'><tr><th>task, object, placement</th>"
               + "".join(f"<th>{_e(r)}</th>" for r in robots) + "</tr>")
    for row in rows:
        out.append(f"<tr><th>{_e(', '.join(row))}</th>")
        for r in robots:
            c = by.get((*row, r))
            if c is None:
                out.append("<td></td>")
            elif not c["simulated"]:
                out.append(f"<td class='cell off' title='{_e(short_reason(c))}'>"
                           f"<a href='#why-{_e(c['key'])}'>{_e(cell_text(c))}</a></td>")
            else:
                out.append(f"<td class='cell' data-rate='{c['success_rate']}' style='background:{_colour(c['success_rate'])}'>"
                           f"<a href='#cell-{_e(c['key'])}'>{_e(cell_text(c))}</a></td>")
        out.append("</tr>")
    out.append("</table>")
    out.append("<p class='legend'>" + "".join(f"<span><span class='dot' style='background:{col}'></span>{_e(o)}</span>"
                                               for o, col in OUTCOME_COLOURS.items()) + "</p>")
    if campaign.get("best"):
        out.append("<h2>Best robot per task</h2><ul>")
        for b in campaign["best"]:
            out.append(f"<li>{_e(b['task'])} ({_e(b['object'])}, {_e(b['placement'])}): <b>{_e(b['robot'])}</b>, "
                       f"{100 * b['success_rate']:.0f} %</li>")
        out.append("</ul>")
    off = [c for c in cells if not c["simulated"]]
    if off:
        out.append("<h2>Cells not simulated, and why</h2><ul id='reasons'>")
        for c in off:
            chains = "".join(f"<li>{_e(line)}</li>" for line in c["reasons"])
            out.append(f"<li id='why-{_e(c['key'])}'><b>{_e(c['task'])}, {_e(c['object'])}, {_e(c['robot'])}, "
                       f"{_e(c['placement'])}</b> ({_e(c['verdict'])}): {_e(short_reason(c))}"
                       + (f"<details><summary>what is missing ({len(c['reasons'])})</summary><ul>{chains}</ul></details>"
                          if c.get("remedies") else "") + "</li>")
        out.append("</ul>")
    out.append("<h2>Cells</h2>")
    for c in cells:
        if c["simulated"]:
            out.append(_cell_section(c, by_cell.get(c["key"], [])))
    out.append("<h2>Trials</h2><p>A trial's section opens from its cell's table.</p>")
    for t in trials:
        out.append(_trial_section(t, root))
    out.append(f"<script>{_SCRIPT}</script></body></html>")
    return "\n".join(out) + "\n"


def _seeds(seeds: list[int]) -> str:
    if seeds and seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}–{seeds[-1]}" if len(seeds) > 1 else str(seeds[0])
    return ", ".join(map(str, seeds))


def _cell_section(c: dict, recs: list[dict]) -> str:
    out = [f"<section class='cellsec' id='cell-{_e(c['key'])}'><h3>{_e(c['task'])}, {_e(c['object'])}, "
           f"{_e(c['robot'])}, {_e(c['placement'])}: {_e(cell_text(c))}</h3>"]
    out.append(_distribution_svg(recs))
    stats = [("robot's own verdict: success", f"{c['robot_successes']}/{c['done']}"),
             ("false successes / false failures", f"{c['false_successes']} / {c['false_failures']}"),
             ("time of successes p50 / p95 [s]", f"{c['time_s']['p50']} / {c['time_s']['p95']}"),
             ("wall time p50 [s], real-time factor p50", f"{c['wall_time_s_p50']}, {c['real_time_factor_p50']}"),
             ("control step p50 / p95 [µs]", f"{c['control_step_us']['p50']} / {c['control_step_us']['p95']}"),
             ("largest QP residual (primary / auxiliary)",
              f"{c['qp_residual_max']['primary']} / {c['qp_residual_max']['auxiliary']}"),
             ("largest constraint slacks", ", ".join(f"{k} {v:.3g}" for k, v in c["largest_slacks"].items()) or "—"),
             ("faults", c["faults"]),
             ("failures", "; ".join(f"{n}× {w}" for w, n in c["failures"].items()) or "—")]
    stats += [(k, f"p50 {v['p50']}, min {v['min']}, max {v['max']} (n {v['n']})") for k, v in c["metrics"].items()]
    out.append("<table>" + "".join(f"<tr><th>{_e(k)}</th><td>{_e(v)}</td></tr>" for k, v in stats) + "</table>")
    out.append("<table><tr><th>seed</th><th>outcome</th><th>robot said</th><th>time [s]</th><th>ended in</th>"
               "<th>cause</th></tr>")
    for r in recs:
        said = "—" if r.get("robot_success") is None else ("success" if r["robot_success"] else "failure")
        out.append(f"<tr><td><a href='#{_e(trial_anchor(r))}' data-trial='{_e(trial_anchor(r))}'>s{r['seed']}</a></td>"
                   f"<td class='outcome' style='color:{OUTCOME_COLOURS[r['outcome']]}'>{_e(r['outcome'])}</td>"
                   f"<td>{_e(said)}</td><td>{_e(r.get('sim_time_s', '—'))}</td><td>{_e(r.get('failure_state') or r.get('final_state') or '—')}</td>"
                   f"<td>{_e((r.get('failure_cause') or '')[:240])}</td></tr>")
    out.append("</table></section>")
    return "\n".join(out)


def _distribution_svg(recs: list[dict]) -> str:
    """A dot per trial on a time axis (simulated seconds), coloured by outcome; trials
    without a time (refused, timeout, crashed) sit at the left, hollow."""
    w, h, pad = 520, 46, 30
    times = [r["sim_time_s"] for r in recs if r.get("sim_time_s") is not None]
    top = max(times) if times else 1.0
    top = top if top > 0 else 1.0
    parts = [f"<svg class='dist' width='{w}' height='{h}' viewBox='0 0 {w} {h}' role='img' "
             f"aria-label='trial times'><line x1='{pad}' y1='{h - 16}' x2='{w - 10}' y2='{h - 16}' stroke='#888'/>",
             f"<text x='{pad}' y='{h - 2}' font-size='10'>0</text>",
             f"<text x='{w - 60}' y='{h - 2}' font-size='10'>{top:.1f} s</text>"]
    for i, r in enumerate(recs):
        colour = OUTCOME_COLOURS[r["outcome"]]
        t = r.get("sim_time_s")
        x = pad + (w - pad - 10) * (t / top if t is not None else 0.0)
        y = h - 22 - 6 * (i % 3)
        fill = colour if t is not None else "none"
        parts.append(f"<a href='#{_e(trial_anchor(r))}'><circle cx='{x:.1f}' cy='{y}' r='4' fill='{fill}' "
                     f"stroke='{colour}'><title>s{r['seed']}: {_e(r['outcome'])}"
                     f"{'' if t is None else f', {t:.1f} s'}</title></circle></a>")
    parts.append("</svg>")
    return "".join(parts)


def _trial_section(r: dict, root: Path) -> str:
    rel = f"trials/{r['cell']}/s{r['seed']}"
    d = root / "trials" / r["cell"] / f"s{r['seed']}"
    out = [f"<section class='trial' id='{_e(trial_anchor(r))}'><h3>{_e(r['task'])}, {_e(r['object'])}, "
           f"{_e(r['robot'])}, {_e(r['placement'])}, seed {r['seed']}: "
           f"<span class='outcome' style='color:{OUTCOME_COLOURS[r['outcome']]}'>{_e(r['outcome'])}</span></h3>"]
    program = None
    if (d / "program.json").is_file():
        try:
            program = read_document(d / "program.json")  # within the bounds of a program file
        except ValueError:
            program = None
    if program is not None and r.get("path"):
        out.append(state_machine_svg(program, r["path"]))
    keys = ("world_success", "robot_success", "verdict", "sim_time_s", "wall_time_s", "real_time_factor",
            "failure_state", "failure_task", "failure_event", "failure_cause", "faults", "first_fault")
    rows = [(k, r[k]) for k in keys if r.get(k) is not None]
    rows += [("time per state [s]", ", ".join(f"{s} {t:.1f}" for s, t in r.get("state_times", {}).items()))] \
        if r.get("state_times") else []
    rows += [(k, v) for k, v in (r.get("metrics") or {}).items()]
    out.append("<table>" + "".join(f"<tr><th>{_e(k)}</th><td>{_e(v)}</td></tr>" for k, v in rows) + "</table>")
    files = r.get("files") or []
    links = [f"<a href='{_e(rel)}/{_e(name)}'>{_e(name)}</a>" for name in files]
    if links:
        out.append("<p>files: " + ", ".join(links) + "</p>")
    if "expressions.png" in files:
        out.append(f"<p><img src='{_e(rel)}/expressions.png' alt='expressions (Fig. 4)' loading='lazy' "
                   "style='max-width:100%'></p>")
    if "run.gif" in files:
        out.append(f"<p><img src='{_e(rel)}/run.gif' alt='video' loading='lazy' style='max-width:60%'></p>")
    out.append("</section>")
    return "\n".join(out)


def state_machine_svg(program: dict, path: list[str]) -> str:
    """The program's states in a row (in the program's order, then success and failure),
    every transition an arc (forward above the row, backward below; a failure exit not
    taken a short stub below its state), the ones the trial took drawn thick."""
    states = list(program["states"])
    ends = [s for s in ("success", "failure") if s not in states]
    nodes = states + ends
    x = {n: 60 + 96 * i for i, n in enumerate(nodes)}
    y0, w = 120, 60 + 96 * len(nodes)
    taken: dict[tuple, int] = {}
    for a, b in zip(path, path[1:]):
        taken[(a, b)] = taken.get((a, b), 0) + 1
    edges = []
    for s, spec in program["states"].items():
        for event, to in spec.get("transitions", {}).items():
            edges.append((s, to, event))
    parts = [f"<svg class='machine' width='{w}' height='250' viewBox='0 0 {w} 250' role='img' "
             f"aria-label='state machine with the path taken'>",
             "<defs><marker id='arrow' viewBox='0 0 10 10' refX='9' refY='5' markerWidth='6' markerHeight='6' "
             "orient='auto-start-reverse'><path d='M0,0 L10,5 L0,10 z' fill='#555'/></marker></defs>"]
    seen = set()
    for a, b, event in edges:
        if (a, b) in seen or a not in x or b not in x:
            continue
        seen.add((a, b))
        xa, xb = x[a], x[b]
        n = taken.get((a, b), 0)
        if b == "failure" and not n:  # the failure exits every state has: a short stub each, not a long arc
            parts.append(f"<line x1='{xa}' y1='{y0 + 18}' x2='{xa}' y2='{y0 + 34}' stroke='#e57373' "
                         f"stroke-width='1' marker-end='url(#arrow)'><title>{_e(a)} → failure on {_e(event)}"
                         f"</title></line>")
            continue
        span = abs(xb - xa)
        lift = min(95, 18 + span / 8)
        sign = -1 if xb > xa else 1  # forward arcs above, backward below
        if a == b:
            d = f"M{xa - 8},{y0 - 18} C{xa - 30},{y0 - 60} {xa + 30},{y0 - 60} {xa + 8},{y0 - 18}"
        else:
            d = (f"M{xa},{y0 + sign * 18} C{xa},{y0 + sign * (18 + lift)} {xb},{y0 + sign * (18 + lift)} "
                 f"{xb},{y0 + sign * 18}")
        style = f"stroke='#1565c0' stroke-width='{2 + min(n, 6)}'" if n else "stroke='#bbb' stroke-width='1'"
        parts.append(f"<path d='{d}' fill='none' {style} marker-end='url(#arrow)'>"
                     f"<title>{_e(a)} → {_e(b)} on {_e(event)}{f' (taken {n}×)' if n else ''}</title></path>")
    visited = set(path)
    for n in nodes:
        task = program["states"].get(n, {}).get("task", "")
        fill = "#e3f2fd" if n in visited else "#fafafa"
        if n in ("success", "failure"):
            fill = ("#c8e6c9" if n == "success" else "#ffcdd2") if n in visited else "#fafafa"
        last = path and path[-1] == n
        parts.append(f"<g><rect x='{x[n] - 42}' y='{y0 - 18}' width='84' height='36' rx='8' fill='{fill}' "
                     f"stroke='{'#000' if last else '#777'}' stroke-width='{3 if last else 1}'/>"
                     f"<text x='{x[n]}' y='{y0 - 3}' font-size='11' text-anchor='middle'>{_e(n)}</text>"
                     f"<text x='{x[n]}' y='{y0 + 11}' font-size='8' text-anchor='middle'>{_e(task[:16])}</text>"
                     f"<title>{_e(n)}: {_e(task)}</title></g>")
    parts.append("</svg>")
    return "<div style='overflow-x:auto'>" + "".join(parts) + "</div>"
