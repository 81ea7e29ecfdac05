"""Benchmark campaigns (issue #10): ``robohow bench``, its outputs, resuming, the episodes
layer and ``robohow feasible``'s experience.

One small campaign (pr2 opening the drawer, two seeds; roll_dough, which the knowledge base
refuses pr2; boxy, which has no simulation model) is run once for the module through the
console script and read by several tests.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ontology.episodes import Experience, experience, load_episodes
from planner.campaign import (Cell, CampaignError, CampaignSpec, CellPlan, Job, aggregate, parse_seeds,
                              wilson)
from planner.cli import main

ROBOHOW = Path(sys.executable).with_name("robohow")
EXE = [str(ROBOHOW)] if ROBOHOW.exists() else [sys.executable, "-m", "planner.cli"]


def robohow(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run(EXE + list(args), capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    root = tmp_path_factory.mktemp("campaign")
    layer, out = root / "kb", root / "out"
    layer.mkdir()
    p = robohow("bench", "--kb", str(layer), "--tasks", "open_drawer", "roll_dough", "--robots", "pr2", "boxy",
                "--seeds", "0-1", "--workers", "2", "--out", str(out))
    assert p.returncode == 0, p.stderr
    return {"out": out, "layer": layer, "proc": p, "data": json.loads((out / "campaign.json").read_text())}


# ------------------------------------------------------------------------------ units
def test_seed_ranges_are_checked_before_they_are_listed():
    assert parse_seeds("0-3") == [0, 1, 2, 3]
    assert parse_seeds("1,3,5") == [1, 3, 5]
    for bad in ("5-1", "-1", "a", "0-100000000", "1,1", ""):
        with pytest.raises(CampaignError):
            parse_seeds(bad)


def test_the_wilson_interval_of_a_success_rate():
    lo, hi = wilson(5, 10)
    assert (round(lo, 4), round(hi, 4)) == (0.2366, 0.7634)
    assert wilson(0, 10)[0] == 0.0 and round(wilson(0, 10)[1], 4) == 0.2775
    assert round(wilson(10, 10)[0], 4) == 0.7225
    assert wilson(0, 0) == (0.0, 1.0)


def _record(cell: Cell, seed: int, outcome: str, robot_success, **kw) -> dict:
    world = {"success": True, "failure": False}.get(outcome)
    verdict = None if world is None else ("agree" if world == robot_success else
                                          ("false success" if robot_success else "false failure"))
    return dict(key=f"{cell.key}/s{seed}", cell=cell.key, task=cell.task, object=cell.object, robot=cell.robot,
                placement=cell.placement, seed=seed, outcome=outcome, world_success=world,
                robot_success=robot_success, verdict=verdict, **kw)


def test_a_cells_statistics_count_the_verdicts_that_disagree():
    cell = Cell("open_drawer", "chest_of_drawers", "panda", "near")
    recs = [_record(cell, 0, "success", True, sim_time_s=8.0),
            _record(cell, 1, "success", True, sim_time_s=10.0),
            _record(cell, 2, "failure", True, sim_time_s=9.0, failure_state="S.3", failure_event="opened"),
            _record(cell, 3, "failure", False, sim_time_s=5.0, failure_state="S.2", failure_task="grasp",
                    failure_event="timeout"),
            _record(cell, 4, "timeout", None)]
    spec = CampaignSpec(tasks=("open_drawer",), robots=("panda",), seeds=tuple(range(5)))
    c = aggregate([CellPlan(cell, True, "feasible")], recs, spec)["cells"][0]
    assert (c["trials"], c["successes"], c["false_successes"], c["false_failures"]) == (5, 2, 1, 0)
    assert c["success_rate"] == 0.4 and c["wilson_95"] == [round(x, 4) for x in wilson(2, 5)]
    assert c["time_s"]["p50"] == 9.0  # of the successes only
    assert c["failures"] == {"S.3: the robot said success, the world did not": 1, "S.2 (grasp): timeout": 1,
                             "timeout": 1}


def test_experience_in_words():
    assert Experience(10, 10, 10).sentence(True) == "feasible; 10 of 10 simulated trials succeeded"
    seen = Experience(10, 7, 7, failures=[(3, "S.2", "grasp", "pin_lost")])
    assert seen.sentence(True) == "feasible, but 3 of 10 simulated trials failed: 3 in S.2 (grasp): pin_lost"
    assert Experience().sentence(False) == "NOT feasible; no simulated trials recorded"


# --------------------------------------------------------------------- the campaign
def test_the_knowledge_base_is_asked_first_and_refused_cells_are_not_simulated(campaign):
    cells = {c["key"]: c for c in campaign["data"]["cells"]}
    drawer = cells["open_drawer-chest_of_drawers-pr2-near"]
    assert drawer["simulated"] and drawer["trials"] == 2
    dough = cells["roll_dough-dough-pr2-near"]
    assert (dough["verdict"], dough["simulated"]) == ("infeasible", False)
    assert any("ToolWrenchSensor" in r for r in dough["remedies"])
    assert cells["open_drawer-chest_of_drawers-boxy-near"]["verdict"] == "not simulated"
    trials = campaign["data"]["trials"]
    assert {t["cell"] for t in trials} == {"open_drawer-chest_of_drawers-pr2-near"}  # only it ran
    assert not (campaign["out"] / "trials" / "roll_dough-dough-pr2-near").exists()


def test_a_trial_records_both_verdicts_times_and_the_largest_errors(campaign):
    for t in campaign["data"]["trials"]:
        assert t["outcome"] == "success" and t["world_success"] is True and t["robot_success"] is True
        assert t["verdict"] == "agree"
        assert t["path"][0] == "S.1" and t["path"][-1] == "success"
        assert abs(sum(t["state_times"].values()) - t["sim_time_s"]) < 0.02
        assert t["qp_residual_max"]["primary"] >= 0 and t["control_step_us"]["p50"] > 0
        assert t["largest_slacks"] and all(v["level"] in ("primary", "safety") for v in t["largest_slacks"].values())
        assert t["real_time_factor"] > 0
        d = campaign["out"] / "trials" / t["cell"] / f"s{t['seed']}"
        assert sorted(t["files"]) == sorted(p.name for p in d.iterdir() if p.name != "trial.json")
        summary = json.loads((d / "summary.json").read_text())
        assert summary["seed"] == t["seed"] and summary["success"] is True


def test_the_outputs_say_the_same_as_the_data(campaign):
    md = (campaign["out"] / "campaign.md").read_text()
    assert "| open_drawer, chest_of_drawers, near | 2/2 (34–100 %)" in md
    assert "KB: infeasible" in md and "not simulated" in md
    assert "roll_dough, dough, pr2, near** (infeasible): give pr2 a rh:workSurfaceRegion" in md
    assert "robohow bench --kb" in md  # the command that made it
    html = (campaign["out"] / "report.html").read_text()
    assert "<table id='heatmap'>" in html and "http" not in html.split("<body>")[1].replace("https://robohow.invalid", "")


def test_the_campaigns_trials_are_episodes_that_a_query_sees(campaign):
    p = robohow("kb", "query", "--kb", str(campaign["layer"]), "--json",
                "SELECT ?seed ?o WHERE { ?e a rh:Episode ; rh:episodeRobot rh:pr2 ; rh:episodeSeed ?seed ; "
                "rh:worldOutcome ?o } ORDER BY ?seed")
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout) == [{"seed": 0, "o": "success"}, {"seed": 1, "o": "success"}]
    g = load_episodes(campaign["layer"])
    seen = experience(g, task="open_drawer", obj="chest_of_drawers", robot="pr2")
    assert (seen.trials, seen.successes, seen.campaigns) == (2, 2, 1)


def test_feasible_reports_the_recorded_experience(campaign):
    p = robohow("feasible", "open_drawer", "--robot", "pr2", "--kb", str(campaign["layer"]))
    assert p.returncode == 0, p.stderr
    assert "experience: feasible; 2 of 2 simulated trials succeeded (1 campaign, robohow bench)" in p.stdout
    p = robohow("feasible", "open_drawer", "--robot", "panda", "--kb", str(campaign["layer"]), "--json")
    assert json.loads(p.stdout)["experience"]["trials"] == 0


@pytest.mark.java
def test_episodes_change_nothing_the_reasoner_infers(campaign, tmp_path):
    """The knowledge base over a layer with episodes is the one over the same layer without:
    the same files reasoned, the same cached inference."""
    from ontology.extension import load_layered

    with_episodes = load_layered(campaign["layer"])
    empty = tmp_path / "layer"
    empty.mkdir()
    without = load_layered(empty)
    assert with_episodes.cache_file == without.cache_file
    assert len(with_episodes.graph) == len(without.graph)


def test_a_campaign_refuses_bad_input_and_leaves_its_directory_alone(campaign, tmp_path, capsys):
    out = campaign["out"]
    before = sorted((p.relative_to(out), p.stat().st_mtime_ns) for p in out.rglob("*"))
    cases = [
        (["--tasks", "open_drawer", "--robots", "r2d2", "--out", str(tmp_path / "a")], "unknown robot 'r2d2'"),
        (["--tasks", "fly", "--out", str(tmp_path / "a")], "unknown task 'fly'"),
        (["--tasks", "open_door", "--robots", "panda", "--out", str(tmp_path / "a")],
         "none of the knowledge base's objects has what it needs"),
        (["--tasks", "open_drawer", "--seeds", "5-1", "--out", str(tmp_path / "a")], "not a range upwards"),
        (["--tasks", "open_drawer", "--out", str(out)], "holds a campaign: add --resume"),
        (["--out", str(tmp_path / "none"), "--resume"], "holds no campaign"),
        (["--out", str(out), "--resume", "--tasks", "open_drawer"], "drop --tasks"),
        (["--tasks", "open_drawer", "--workers", "0", "--out", str(tmp_path / "a")], "must be positive"),
        (["--tasks", "open_drawer", "--robots", "panda", "--ray", "127.0.0.1:1", "--out", str(tmp_path / "a")],
         "--ray 127.0.0.1:1: cannot reach 127.0.0.1:1"),
        (["--tasks", "open_drawer", "--robots", "panda", "--ray", "nonsense", "--out", str(tmp_path / "a")],
         "not an address"),
    ]
    for args, message in cases:
        capsys.readouterr()
        try:
            rc = main(["bench", *args])
        except SystemExit as exc:  # argparse's own
            rc = exc.code
        err = capsys.readouterr().err
        assert rc == 2, (args, err)
        assert message in err, (args, err)
    assert not (tmp_path / "a").exists() and not (tmp_path / "none").exists()
    assert sorted((p.relative_to(out), p.stat().st_mtime_ns) for p in out.rglob("*")) == before


def test_a_killed_campaign_resumes_without_running_its_finished_trials(tmp_path):
    layer, out = tmp_path / "kb", tmp_path / "out"
    layer.mkdir()
    args = ["bench", "--kb", str(layer), "--tasks", "open_drawer", "--robots", "panda", "--seeds", "0-11",
            "--workers", "1", "--no-plots", "--out", str(out)]
    p = subprocess.Popen(EXE + args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    trials = out / "trials" / "open_drawer-chest_of_drawers-panda-near"
    deadline = time.monotonic() + 300
    while len(list(trials.glob("s*/trial.json"))) < 2 and time.monotonic() < deadline and p.poll() is None:
        time.sleep(0.1)
    other = robohow("bench", "--out", str(out), "--resume", "--kb", str(layer))  # while the first runs
    assert other.returncode == 2 and f"another robohow bench is running in {out}" in other.stderr, other.stderr
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 143, err
    done = {f.parent.name: f.stat().st_mtime_ns for f in trials.glob("s*/trial.json")}
    assert 2 <= len(done) < 12, err
    assert "--resume" in err
    broken = sorted(done)[0]  # a record cut short by hand: that trial runs again
    (trials / broken / "trial.json").write_text('{"key": "open_dr')
    done.pop(broken)
    p2 = robohow("bench", "--out", str(out), "--resume", "--kb", str(layer))
    assert p2.returncode == 0, p2.stderr
    assert f"resuming: {len(done)} trials done, {12 - len(done)} to run" in p2.stderr
    after = {f.parent.name: f.stat().st_mtime_ns for f in trials.glob("s*/trial.json")}
    assert sorted(after) == sorted(f"s{i}" for i in range(12))
    assert all(after[k] == v for k, v in done.items())  # not run again
    data = json.loads((out / "campaign.json").read_text())
    assert data["cells"][0]["trials"] == 12 and len(data["trials"]) == 12


def _one_drawer_trial(tmp_path, *options: str) -> dict:
    """The record of a one-trial campaign (panda's drawer, seed 0) run with ``options``,
    which ran to its end."""
    layer, out = tmp_path / "kb", tmp_path / "out"
    layer.mkdir()
    p = robohow("bench", "--kb", str(layer), "--tasks", "open_drawer", "--robots", "panda", "--seeds", "0",
                *options, "--out", str(out))
    assert p.returncode == 0, p.stderr
    return json.loads((out / "campaign.json").read_text())["trials"][0]


def test_a_trial_over_its_time_is_recorded_and_the_campaign_goes_on(tmp_path):
    t = _one_drawer_trial(tmp_path, "--trial-timeout", "0.5")
    assert t["outcome"] == "timeout" and "0.5 s" in t["failure_cause"]


def test_a_trial_over_its_memory_is_stopped_and_recorded(tmp_path):
    t = _one_drawer_trial(tmp_path, "--worker-memory", "0.15")
    assert t["outcome"] == "crashed" and "MB of memory (the limit is 154 MB" in t["failure_cause"]


def test_a_trial_that_raises_is_recorded_as_crashed():
    from planner.executors import LocalPool

    got = []
    pool = LocalPool(1, kb_layer=os.environ.get("ROBOHOW_KB"), timeout_s=300)
    # boxy has no simulation model: planning its trial raises (the campaign would not send it)
    pool.run([Job(Cell("open_drawer", "chest_of_drawers", "boxy", "near"), 0)], lambda job, out: got.append(out))
    assert len(got) == 1 and got[0].record["outcome"] == "crashed"
    assert "boxy" in got[0].record["failure_cause"]


def test_the_same_trials_as_ray_tasks_give_the_same_results(campaign, tmp_path):
    pytest.importorskip("ray", reason="Ray is the optional dependency robohow[cluster] (make test installs it)")
    layer, out = tmp_path / "kb", tmp_path / "out"
    layer.mkdir()
    p = robohow("bench", "--kb", str(layer), "--tasks", "open_drawer", "roll_dough", "--robots", "pr2", "boxy",
                "--seeds", "0-1", "--ray", "local", "--workers", "2", "--out", str(out))
    assert p.returncode == 0, p.stderr
    ray_trials = {t["key"]: t for t in json.loads((out / "campaign.json").read_text())["trials"]}
    local_trials = {t["key"]: t for t in campaign["data"]["trials"]}
    assert sorted(ray_trials) == sorted(local_trials)
    for key, t in local_trials.items():
        r = ray_trials[key]
        assert (r["outcome"], r["sim_time_s"], r["path"]) == (t["outcome"], t["sim_time_s"], t["path"])
        assert sorted(r["files"]) == sorted(t["files"])  # the files came back from the Ray workers
        assert (out / "trials" / r["cell"] / f"s{r['seed']}" / "expressions.png").is_file()


def test_the_report_opens_in_a_headless_browser(campaign, tmp_path):
    """Debian's chromium through playwright: no errors, the heat map shows, every link to a
    trial's file resolves, and a cell's trial link opens the trial's section."""
    import shutil

    from playwright.sync_api import sync_playwright

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    assert chromium, "the report's browser check needs chromium (make system-deps installs it)"
    report = campaign["out"] / "report.html"
    errors = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1300, "height": 900})
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.goto(report.as_uri())
        heat = page.locator("#heatmap td.cell")
        assert heat.count() == 4  # open_drawer and roll_dough x pr2 and boxy
        colour = page.locator("#heatmap td.cell[data-rate]").first.evaluate("e => getComputedStyle(e).backgroundColor")
        assert colour not in ("rgba(0, 0, 0, 0)", "rgb(255, 255, 255)")  # coloured by its success rate
        page.screenshot(path=str(tmp_path / "report.png"))
        hrefs = page.eval_on_selector_all("a[href]", "els => els.map(e => e.getAttribute('href'))")
        files = [h for h in hrefs if not h.startswith("#")]
        assert files and all((campaign["out"] / h).is_file() for h in files), files
        anchors = [h[1:] for h in hrefs if h.startswith("#")]
        assert all(page.locator(f"[id='{a}']").count() == 1 for a in anchors)
        trial = page.locator("a[data-trial]").first
        target = trial.get_attribute("data-trial")
        assert not page.locator(f"[id='{target}']").is_visible()
        trial.click()
        assert page.locator(f"[id='{target}']").is_visible()
        assert page.locator(f"[id='{target}'] svg.machine").count() == 1  # the state machine with its path
        browser.close()
    assert errors == []
    assert (tmp_path / "report.png").stat().st_size > 10_000


def test_a_trial_comes_out_the_same_whatever_its_worker_ran_before():
    """A worker runs trial after trial in one process: nothing of one may reach the next
    (the printer's recogniser once drew its k-d trees from where the last trial had left
    OpenCV's RNG, and a trial's outcome depended on the trials before it)."""
    from planner.campaign import run_job

    layer = os.environ.get("ROBOHOW_KB")
    job = Job(Cell("open_drawer", "chest_of_drawers", "panda", "near"), 1, plot=False)
    first = run_job(job, layer).record
    run_job(Job(Cell("open_drawer", "chest_of_drawers", "pr2", "near"), 0, plot=False), layer)
    again = run_job(job, layer).record
    for key in ("outcome", "sim_time_s", "path", "state_times", "qp_residual_max", "largest_slacks"):
        assert again[key] == first[key], key


def test_the_time_left_counts_each_remaining_trial_by_its_cells_pace():
    import io

    from planner.bench_cli import Progress

    fast, slow = Cell("open_drawer", "chest_of_drawers", "panda", "near"), Cell("roll_dough", "dough", "talos", "near")
    jobs = [Job(fast, s) for s in range(4)] + [Job(slow, s) for s in range(3)]
    progress = Progress(jobs, workers=2, stream=io.StringIO())
    assert progress.time_left() != progress.time_left()  # nan: nothing finished yet
    progress.update(_record(fast, 0, "success", True, wall_time_s=1.0))
    assert progress.time_left() == pytest.approx((3 * 1.0 + 3 * 1.0) / 2)  # talos: only the overall mean yet
    progress.update(_record(slow, 0, "failure", False, wall_time_s=100.0))
    assert progress.time_left() == pytest.approx((3 * 1.0 + 2 * 100.0) / 2)
    assert "6/7" not in progress.stream.getvalue() and "2/7 trials" in progress.stream.getvalue()


def test_resume_refuses_a_spec_that_is_no_campaigns_and_leaves_it_alone(tmp_path, capsys):
    """A spec.json edited by hand, deeply nested, huge or of the wrong shape is bad input
    (exit 2, named), not a traceback; nothing is written."""
    out = tmp_path / "out"
    out.mkdir()
    spec = out / "spec.json"
    good = {"format": "robohow-campaign-1", "spec": {"tasks": ["open_drawer"], "robots": ["panda"], "seeds": [0]}}
    cases = [("[" * 100_000 + "]" * 100_000, "nested deeper than 64 levels"),
             (" " * (5 * 2 ** 20), "larger than 4 MiB"),
             ("[1, 2]", "not a robohow-campaign-1 file"),
             (json.dumps(dict(good, spec=dict(good["spec"], seeds=["x"]))), "its seeds is not what a campaign writes"),
             (json.dumps(dict(good, spec=dict(good["spec"], tasks="open_drawer"))), "its tasks is not"),
             (json.dumps(dict(good, spec=dict(good["spec"], trial_timeout_s=-1))), "its trial_timeout_s is not")]
    for text, message in cases:
        spec.write_text(text)
        capsys.readouterr()
        assert main(["bench", "--out", str(out), "--resume"]) == 2, message
        assert message in capsys.readouterr().err
        assert spec.read_text() == text and sorted(p.name for p in out.iterdir()) == ["spec.json"]
