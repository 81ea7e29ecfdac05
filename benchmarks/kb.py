"""Knowledge-base timings: loading, feasibility queries, spec emission, a cold CLI call.

    .venv/bin/python benchmarks/kb.py [--json] [--repeats N]

Measured here, in this run:

* ``load_cold_s``: the shipped ontology loaded and reasoned over by HermiT, empty cache;
* ``load_cached_s``: the same from the reasoner cache (what every command does after the
  first time);
* ``reasoner_open_s``: the rules consulted and the inferred graph loaded into SWI-Prolog;
* ``feasibility_us``: one ``Reasoner.feasibility`` call (rules + JSON + pyswip) on a
  loaded knowledge base, p50 / p95, for a feasible and two infeasible pairs
  (``first_query_us``: the first call, which also fills the rules' tables of what follows
  from the knowledge base alone); the peer is
  rdflib answering the simpler question "which required capabilities does the robot
  lack" in SPARQL (no chains, no roles) on the same graph;
* ``spec_ms``: emitting the drawer program;
* ``cli_cold_s``: wall time of a fresh ``robohow feasible open_drawer --robot panda``
  process (median of 5, reasoner cache warm), and once with an empty cache.

Targets (issue 3): ≤ 1 ms per feasibility query (p95) on a loaded knowledge base,
≤ 1.5 s for the cold CLI call.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

TARGET_QUERY_US = 1000.0
TARGET_CLI_S = 1.5
PAIRS = [("open_drawer", "panda"), ("roll_dough", "pr2"), ("operate_printer", "panda")]


def _percentiles(samples: list[float]) -> dict:
    s = sorted(samples)
    return {"p50": round(s[len(s) // 2], 1), "p95": round(s[min(len(s) - 1, int(0.95 * len(s)))], 1)}


def _cli_seconds(env: dict) -> float:
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "planner.cli", "feasible", "open_drawer", "--robot", "panda"],
                         cwd=ROOT, env=env, capture_output=True, text=True)
    elapsed = time.perf_counter() - t0
    if res.returncode != 0:
        raise RuntimeError(f"robohow feasible failed: {res.stderr}")
    return elapsed


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", action="store_true", help="print only the JSON")
    ap.add_argument("--repeats", type=int, default=500, help="queries per pair (default 500)")
    args = ap.parse_args()
    say = (lambda m: None) if args.json else (lambda m: print(m, file=sys.stderr, flush=True))

    from knowledge.reasoner import Reasoner
    from ontology.kb import RH, KnowledgeBase

    out: dict = {}
    with tempfile.TemporaryDirectory(prefix="robohow_bench_") as tmp:
        say("loading the knowledge base with an empty cache (HermiT) ...")
        kb = KnowledgeBase.load(cache_dir=Path(tmp) / "cache")
        out["load_cold_s"] = round(kb.load_seconds, 3)
        kb = KnowledgeBase.load(cache_dir=Path(tmp) / "cache")
        assert kb.from_cache
        out["load_cached_s"] = round(kb.load_seconds, 3)
        t0 = time.perf_counter()
        reasoner = Reasoner(kb)
        out["reasoner_open_s"] = round(time.perf_counter() - t0, 3)

        say(f"feasibility queries ({args.repeats} per pair) ...")
        out["feasibility_us"] = {}
        out["first_query_us"] = {}  # fills the rules' tables for this knowledge base
        out["peer_sparql_missing_capabilities_us"] = {}
        query = ("SELECT DISTINCT ?c WHERE { ?t (rh:hasAction|rh:performs)+ ?a . ?a rh:requiresCapability ?c . "
                 "FILTER NOT EXISTS { ?r rh:hasCapability ?c } }")
        for task, robot in PAIRS:
            t0 = time.perf_counter()
            reasoner.feasibility(task, robot=robot)
            out["first_query_us"][f"{task}/{robot}"] = round((time.perf_counter() - t0) * 1e6, 1)
            samples = []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                reasoner.feasibility(task, robot=robot)
                samples.append((time.perf_counter() - t0) * 1e6)
            out["feasibility_us"][f"{task}/{robot}"] = _percentiles(samples)
            peer = []
            for _ in range(max(20, args.repeats // 10)):
                t0 = time.perf_counter()
                list(kb.graph.query(query, initNs={"rh": RH}, initBindings={"t": RH[task], "r": RH[robot]}))
                peer.append((time.perf_counter() - t0) * 1e6)
            out["peer_sparql_missing_capabilities_us"][f"{task}/{robot}"] = _percentiles(peer)

        samples = []
        for _ in range(50):
            t0 = time.perf_counter()
            reasoner.spec("open_drawer", robot="panda", check=False)
            samples.append((time.perf_counter() - t0) * 1e3)
        out["spec_ms"] = _percentiles(samples)

        say("cold CLI calls ...")
        env = dict(os.environ, ROBOHOW_KB=str(Path(tmp) / "empty_layer"))
        _cli_seconds(env)  # makes sure the default cache holds this KB
        runs = [_cli_seconds(env) for _ in range(5)]
        out["cli_cold_s"] = {"median_warm_cache": round(statistics.median(runs), 3),
                             "empty_cache": round(_cli_seconds(dict(env, ROBOHOW_CACHE_DIR=str(Path(tmp) / "c2"))), 3)}

    worst_p95 = max(v["p95"] for v in out["feasibility_us"].values())
    out["targets"] = {
        "feasibility_query_p95_us": {"target": TARGET_QUERY_US, "measured": worst_p95, "met": worst_p95 <= TARGET_QUERY_US},
        "cli_cold_s": {"target": TARGET_CLI_S, "measured": out["cli_cold_s"]["median_warm_cache"],
                       "met": out["cli_cold_s"]["median_warm_cache"] <= TARGET_CLI_S,
                       "note": "a fresh process with the reasoner cache warm; the first call after a "
                               "change of the KB files runs HermiT (empty_cache)"},
    }
    print(json.dumps(out, indent=2))
    if not args.json:
        for name, t in out["targets"].items():
            print(f"{name}: {t['measured']} (target {t['target']}): {'met' if t['met'] else 'NOT met'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
