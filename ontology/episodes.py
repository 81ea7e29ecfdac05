"""The episodes layer: what simulated trials came to, as triples beside the knowledge base.

Every trial of a campaign (``robohow bench``) becomes an ``rh:Episode``: its task, object,
robot, placement and seed, the world's and the robot's outcome, the simulated and wall
time, the time spent in each state, and where and why it failed.  A campaign's episodes
are one Turtle file, ``<layer>/episodes/<campaign>.ttl``, written whole or not at all
(and rewritten as the campaign goes on or is resumed).

The episodes are never handed to HermiT, nor to the rules: the knowledge base is reasoned
over the shipped files and the user layer's top-level files only (``ontology.extension``),
so recorded experience cannot change what is inferred about the shipped individuals.
``robohow kb query`` sees them (they are added to the queried graph), and
``robohow feasible`` reads them as experience (:func:`experience`).
"""
from __future__ import annotations

import hashlib
from collections import Counter
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Iterable, Optional, Sequence

from rdflib import RDF, XSD, BNode, Graph, Literal, URIRef

from ontology.extension import write_atomically
from ontology.kb import RH

__all__ = ["EPISODES_DIRNAME", "episodes_dir", "write_episodes", "load_episodes", "Experience", "experience",
           "EpisodeError"]

EPISODES_DIRNAME = "episodes"
MAX_EPISODE_FILES = 10_000  #: campaign files read at most (a listing is bounded)
MAX_EPISODE_BYTES = 64 * 2 ** 20  #: one file read at most


class EpisodeError(ValueError):
    """An episodes file that cannot be read (named, with why)."""


def episodes_dir(layer_dir: Path) -> Path:
    return Path(layer_dir) / EPISODES_DIRNAME


def _iri(campaign: str, key: str) -> URIRef:
    return RH["episode_" + hashlib.sha1(f"{campaign}\0{key}".encode()).hexdigest()[:20]]


def _safe_name(campaign: str) -> str:
    keep = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in campaign)[:80]
    return f"{keep}-{hashlib.sha1(campaign.encode()).hexdigest()[:8]}"


def write_episodes(layer_dir: Path, campaign: str, records: Iterable[dict], *, programs: Optional[dict] = None) -> Path:
    """Write the campaign's trial ``records`` (``planner.campaign.trial_record``) as its
    episodes file (replacing the previous one of the same campaign); its path.
    ``programs``: cell key -> {state: task} to name each state's task."""
    g = Graph()
    g.bind("rh", RH)
    now = Literal(datetime.now(timezone.utc).replace(microsecond=0).isoformat(), datatype=XSD.dateTime)
    programs = programs or {}
    for r in records:
        e = _iri(campaign, r["key"])
        add = g.add
        add((e, RDF.type, RH.Episode))
        add((e, RH.inCampaign, Literal(campaign)))
        add((e, RH.recordedAt, now))
        add((e, RH.episodeTask, RH[r["task"]]))
        add((e, RH.episodeObject, RH[r["object"]]))
        add((e, RH.episodeRobot, RH[r["robot"]]))
        add((e, RH.episodePlacement, Literal(r["placement"])))
        add((e, RH.episodeSeed, Literal(int(r["seed"]), datatype=XSD.integer)))
        add((e, RH.worldOutcome, Literal(r["outcome"])))
        if r.get("robot_success") is not None:
            add((e, RH.robotOutcome, Literal("success" if r["robot_success"] else "failure")))
        for key, prop in (("sim_time_s", RH.simulatedSeconds), ("wall_time_s", RH.wallSeconds)):
            if r.get(key) is not None:
                add((e, prop, Literal(float(r[key]), datatype=XSD.double)))
        for key, prop in (("failure_state", RH.failureState), ("failure_task", RH.failureTask),
                          ("failure_event", RH.failureEvent), ("failure_cause", RH.failureCause)):
            if r.get(key):
                add((e, prop, Literal(str(r[key])[:500])))
        tasks = programs.get(r["cell"], {})
        for state, seconds in (r.get("state_times") or {}).items():
            d = BNode()
            add((e, RH.stateDuration, d))
            add((d, RDF.type, RH.StateDuration))
            add((d, RH.stateName, Literal(state)))
            if state in tasks:
                add((d, RH.stateTask, Literal(tasks[state])))
            add((d, RH.seconds, Literal(float(seconds), datatype=XSD.double)))
    path = episodes_dir(layer_dir) / f"{_safe_name(campaign)}.ttl"
    text = f"# robohow episodes of the campaign {campaign!r}: one rh:Episode per trial\n" + g.serialize(format="turtle")
    write_atomically(path, text)
    return path


def episode_files(layer_dir: Path) -> list[Path]:
    folder = episodes_dir(layer_dir)
    if not folder.is_dir():
        return []
    files = sorted(p for p in folder.glob("*.ttl") if p.is_file() and not p.name.startswith("."))
    return files[:MAX_EPISODE_FILES]


def load_episodes(layer_dir: Path, into: Optional[Graph] = None) -> Graph:
    """The episodes of every campaign recorded in the layer (added to ``into`` when given);
    EpisodeError naming a file that is too large or not Turtle."""
    g = into if into is not None else Graph()
    for path in episode_files(layer_dir):
        if path.stat().st_size > MAX_EPISODE_BYTES:
            raise EpisodeError(f"{path}: larger than {MAX_EPISODE_BYTES // 2 ** 20} MiB; remove it or split the campaign")
        try:
            g.parse(path, format="turtle")
        except Exception as exc:  # rdflib raises several kinds for bad Turtle
            raise EpisodeError(f"{path}: not a readable episodes file ({type(exc).__name__}: {exc}); remove it") from None
    return g


@dataclass
class Experience:
    """What the recorded episodes say of a task, object and robot (and placement)."""

    trials: int = 0
    successes: int = 0  # by the world's verdict
    robot_successes: int = 0
    failures: list = field(default_factory=list)  # (count, state, task, event), most frequent first
    other: Counter = field(default_factory=Counter)  # outcomes that are no verdict: timeout, crashed, refused...
    campaigns: int = 0

    def to_json(self) -> dict:
        return {"trials": self.trials, "successes": self.successes, "robot_successes": self.robot_successes,
                "failures": [{"count": n, "state": s, "task": t, "event": e} for n, s, t, e in self.failures],
                "other_outcomes": dict(self.other), "campaigns": self.campaigns}

    def sentence(self, feasible: bool) -> str:
        """``feasible; 10 of 10 simulated trials succeeded``, ``feasible, but 3 of 10 trials
        failed in S.2 (grasp): timeout``, or for an infeasible verdict what was seen."""
        if not self.trials:
            return ("feasible" if feasible else "NOT feasible") + "; no simulated trials recorded"
        failed = self.trials - self.successes
        where = "; ".join(f"{n} in {s}" + (f" ({t})" if t else "") + (f": {e}" if e else "")
                          for n, s, t, e in self.failures[:3])
        other = ", ".join(f"{n} {what}" for what, n in self.other.most_common())
        detail = "; ".join(x for x in (where, other) if x)
        if feasible and not failed:
            return f"feasible; {self.successes} of {self.trials} simulated trials succeeded"
        if feasible:
            return f"feasible, but {failed} of {self.trials} simulated trials failed" + (f": {detail}" if detail else "")
        if self.successes:
            return (f"NOT feasible by the knowledge base, but {self.successes} of {self.trials} simulated trials "
                    "succeeded (the simulation may measure what the real robot does not)")
        return f"NOT feasible; {failed} of {self.trials} simulated trials failed too" + (f": {detail}" if detail else "")


def experience(graph: Graph, *, task: str, obj: str, robot: str, placement: Optional[str] = None) -> Experience:
    """The episodes of ``task`` on ``obj`` by ``robot`` (in ``placement``, when given)."""
    out = Experience()
    failures: Counter = Counter()
    campaigns = set()
    for e in graph.subjects(RH.episodeTask, RH[task]):
        if (e, RH.episodeObject, RH[obj]) not in graph or (e, RH.episodeRobot, RH[robot]) not in graph:
            continue
        if placement is not None and str(graph.value(e, RH.episodePlacement)) != placement:
            continue
        outcome = str(graph.value(e, RH.worldOutcome))
        campaigns.add(str(graph.value(e, RH.inCampaign)))
        if str(graph.value(e, RH.robotOutcome)) == "success":
            out.robot_successes += 1
        if outcome == "interrupted":
            continue
        out.trials += 1
        if outcome == "success":
            out.successes += 1
        elif outcome == "failure":
            failures[tuple(str(graph.value(e, p) or "") for p in (RH.failureState, RH.failureTask, RH.failureEvent))] += 1
        else:
            out.other[outcome] += 1
    out.failures = [(n, *k) for k, n in failures.most_common()]
    out.campaigns = len(campaigns)
    return out


def programs_of(store_root: Path, cells: Sequence[str]) -> dict:
    """cell key -> {state: task} from the first trial of each cell that kept its program.json."""
    from controller.documents import read_document

    out = {}
    for cell in cells:
        for d in sorted((store_root / "trials" / cell).glob("s*/program.json"))[:1]:
            try:  # within the bounds of a program file
                out[cell] = {s: v.get("task", "") for s, v in read_document(d)["states"].items()}
            except (ValueError, KeyError, AttributeError, TypeError):
                pass
    return out
