"""Where a campaign's trials run: a local pool of worker processes, or Ray tasks.

Both take the same :class:`~planner.campaign.Job` objects and hand back the same
:class:`~planner.campaign.TrialOutput` (the record and the trial's files, so that a
cluster needs no shared file system) to ``on_done`` in the calling process, one at a time,
as the trials finish.  A trial that raises is recorded ``crashed`` (with the traceback's
last line), one whose worker dies ``crashed``, and one that runs longer than the timeout
(wall seconds) ``timeout``; the campaign goes on.

:class:`LocalPool` keeps ``workers`` processes (started by ``spawn``: nothing of the
parent's SWI-Prolog or PyBullet is inherited) that import the project and load the
knowledge base once and then run trial after trial (a trial does not pay the ~4 s of a
fresh ``robohow run``).  A timed-out or dead worker is replaced, and so is one whose
resident memory passes its limit (its trial is recorded ``crashed``, with why).  Ctrl-C or SIGTERM in the
parent stops the workers (their trials are not recorded: ``--resume`` runs them again).

:class:`RayExecutor` runs each trial as a Ray task on the cluster at ``address``
(``ray.init(address=...)``; ``local`` starts a local instance).  Ray's worker processes are
reused between tasks too, so they keep their knowledge base the same way.  Ray is optional
(``pip install robohow[cluster]``).
"""
from __future__ import annotations

import multiprocessing
import os
import signal
import time
import traceback
from dataclasses import dataclass
from multiprocessing.connection import wait
from typing import Callable, Optional, Sequence

from planner.campaign import CampaignError, Job, TrialOutput, failed_record, run_job, worker_reasoner

__all__ = ["LocalPool", "RayExecutor", "STOP_GRACE_S", "DEFAULT_MEMORY_LIMIT_MB"]

STOP_GRACE_S = 5.0  #: s a stopped worker has to clean up (its temporary files) before it is killed
DEFAULT_MEMORY_LIMIT_MB = 6144.0  #: a worker using more is stopped and its trial recorded as crashed
MEMORY_POLL_S = 1.0  #: s between looks at the workers' memory


def _rss_mb(pid: int) -> float:
    """A process's resident memory [MB] (0 when it cannot be read: it is gone)."""
    try:
        with open(f"/proc/{pid}/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2 ** 20
    except (OSError, ValueError, IndexError):
        return 0.0

OnDone = Callable[[Job, TrialOutput], None]


class _WorkerStop(BaseException):
    """SIGTERM in a worker: leave the trial (not an interrupt the run loop would keep)."""


def _stop(signum, frame):
    raise _WorkerStop()


def _worker_main(conn, kb_layer: Optional[str]) -> None:
    """A pool worker: load the knowledge base, say ``ready`` (or why it could not), then run
    the jobs it is sent until it is sent None."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides what Ctrl-C stops
    signal.signal(signal.SIGTERM, _stop)
    try:
        try:
            worker_reasoner(kb_layer)  # before the first trial: its time limit is the trial's own
        except Exception as exc:
            conn.send(("error", f"a worker could not load the knowledge base: {exc}"))
            return
        conn.send(("ready", os.getpid()))
        while True:
            job = conn.recv()
            if job is None:
                return
            try:
                output = run_job(job, kb_layer)
            except Exception as exc:  # a bug in a trial: the campaign goes on
                last = traceback.format_exception_only(type(exc), exc)[-1].strip()
                output = TrialOutput(failed_record(job, "crashed", f"{last}\n{traceback.format_exc()[-1500:]}"))
            conn.send(output)
    except (_WorkerStop, EOFError, BrokenPipeError):
        return


@dataclass
class _Worker:
    process: multiprocessing.Process
    conn: object
    ready: bool = False  # it has loaded the knowledge base
    job: Optional[Job] = None
    started: float = 0.0


class LocalPool:
    """``workers`` local processes (module docstring)."""

    def __init__(self, workers: int, *, kb_layer: Optional[str] = None, timeout_s: float = 1800.0,
                 memory_limit_mb: float = DEFAULT_MEMORY_LIMIT_MB):
        if workers < 1:
            raise CampaignError(f"--workers {workers}: at least 1")
        self.size, self.kb_layer, self.timeout_s = workers, kb_layer, timeout_s
        self.memory_limit_mb = float(memory_limit_mb)
        self._ctx = multiprocessing.get_context("spawn")
        self._workers: list[_Worker] = []

    def _spawn(self) -> _Worker:
        parent, child = self._ctx.Pipe()
        p = self._ctx.Process(target=_worker_main, args=(child, self.kb_layer), daemon=True,
                              name="robohow-trial-worker")
        p.start()
        child.close()
        w = _Worker(p, parent)
        self._workers.append(w)
        return w

    def _retire(self, w: _Worker, *, kill: bool) -> None:
        self._workers.remove(w)
        if kill and w.process.is_alive():
            w.process.terminate()
            w.process.join(STOP_GRACE_S)
            if w.process.is_alive():
                w.process.kill()
        w.process.join(1.0)
        w.conn.close()

    def run(self, jobs: Sequence[Job], on_done: OnDone) -> None:
        pending = list(jobs)
        try:
            while pending or any(w.job for w in self._workers):
                while pending and len(self._workers) < min(self.size, len(pending) + self._busy()):
                    self._spawn()
                for w in self._workers:
                    if w.ready and w.job is None and pending:
                        w.job, w.started = pending.pop(0), time.monotonic()
                        w.conn.send(w.job)
                busy = [w for w in self._workers if w.job is not None]
                timeout = max(0.0, min(w.started for w in busy) + self.timeout_s - time.monotonic()) if busy else None
                if busy:  # look at the workers' memory at least once a second
                    timeout = min(timeout, MEMORY_POLL_S)
                ready = wait([w.conn for w in self._workers] + [w.process.sentinel for w in self._workers],
                             timeout=timeout)
                for w in list(self._workers):
                    if w.conn in ready:
                        try:
                            message = w.conn.recv()
                        except (EOFError, OSError):
                            message = None
                        if isinstance(message, tuple) and message[0] == "ready":
                            w.ready = True
                            continue
                        if isinstance(message, tuple) and message[0] == "error":
                            raise CampaignError(message[1])
                        if message is not None:
                            job, w.job = w.job, None
                            on_done(job, message)
                            continue
                    if w.process.sentinel in ready or w.conn in ready:  # died without an answer
                        job, code = w.job, w.process.exitcode
                        self._retire(w, kill=True)
                        if job is None:
                            raise CampaignError(f"a worker process died while loading the knowledge base "
                                                f"(exit code {code})")
                        on_done(job, TrialOutput(failed_record(
                            job, "crashed", f"the worker process died (exit code {code}) during the trial")))
                    elif w.job is not None and (used := _rss_mb(w.process.pid)) > self.memory_limit_mb:
                        job = w.job
                        self._retire(w, kill=True)
                        on_done(job, TrialOutput(failed_record(
                            job, "crashed", f"stopped: the trial's worker used {used:.0f} MB of memory (the limit "
                            f"is {self.memory_limit_mb:.0f} MB, --worker-memory)", time.monotonic() - w.started)))
                    elif w.job is not None and time.monotonic() - w.started >= self.timeout_s:
                        job, elapsed = w.job, time.monotonic() - w.started
                        self._retire(w, kill=True)
                        on_done(job, TrialOutput(failed_record(
                            job, "timeout", f"stopped after {elapsed:.1f} s of wall time (the limit is "
                            f"{self.timeout_s:g} s)", elapsed)))
        finally:
            self.close()

    def _busy(self) -> int:
        return sum(w.job is not None for w in self._workers)

    def close(self) -> None:
        """Stop every worker: idle ones are told to, busy ones are terminated."""
        for w in list(self._workers):
            if w.job is None:
                try:
                    w.conn.send(None)
                except (BrokenPipeError, OSError):
                    pass
                w.process.join(STOP_GRACE_S)
            self._retire(w, kill=True)


CONNECT_TIMEOUT_S = 10.0  #: s to reach a Ray cluster's address before giving up on it


def _check_reachable(address: str) -> None:
    """CampaignError unless ``host:port`` (or ``ray://host:port``) accepts a TCP connection
    within :data:`CONNECT_TIMEOUT_S`."""
    import socket

    target = address[len("ray://"):] if address.startswith("ray://") else address
    host, sep, port = target.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise CampaignError(f"--ray {address}: not an address (host:port, ray://host:port, auto or local)")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        raise CampaignError(f"--ray {address}: cannot reach {host}:{port} ({exc.strerror or exc})") from None


def _ray_trial(job: Job, kb_layer: Optional[str]) -> TrialOutput:
    try:
        return run_job(job, kb_layer)
    except Exception as exc:
        last = traceback.format_exception_only(type(exc), exc)[-1].strip()
        return TrialOutput(failed_record(job, "crashed", f"{last}\n{traceback.format_exc()[-1500:]}"))


class RayExecutor:
    """Trials as Ray tasks (module docstring).  At most as many run at once as the cluster
    has CPUs (or ``workers``, when given), so that a trial's time limit counts from about
    when it starts."""

    def __init__(self, address: str, *, kb_layer: Optional[str] = None, timeout_s: float = 1800.0,
                 workers: Optional[int] = None):
        try:
            import ray
        except ImportError:
            raise CampaignError("--ray needs Ray, an optional dependency: pip install 'robohow[cluster]'") from None
        self.ray, self.kb_layer, self.timeout_s = ray, kb_layer, timeout_s
        kwargs = dict(ignore_reinit_error=True, log_to_driver=False, include_dashboard=False,
                      logging_level="ERROR")
        if address == "local":  # a local instance of our own, sized by --workers
            kwargs.update(num_cpus=workers or os.cpu_count(), object_store_memory=200 * 2 ** 20)
        else:
            if address != "auto":
                _check_reachable(address)  # Ray itself retries an address that answers nothing for minutes
            kwargs.update(address=address)
        try:
            ray.init(**kwargs)
        except (ConnectionError, ValueError, RuntimeError) as exc:
            raise CampaignError(f"--ray {address}: cannot connect: {exc}") from None
        self._started_here = address == "local"
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.slots = max(1, min(cpus, workers) if workers else cpus)

    def run(self, jobs: Sequence[Job], on_done: OnDone) -> None:
        ray = self.ray
        remote = ray.remote(num_cpus=1, max_retries=0)(_ray_trial)
        pending, running = list(jobs), {}
        try:
            while pending or running:
                while pending and len(running) < self.slots:
                    job = pending.pop(0)
                    running[remote.remote(job, self.kb_layer)] = (job, time.monotonic())
                ready, _ = ray.wait(list(running), num_returns=1, timeout=1.0)
                for ref in ready:
                    job, _t0 = running.pop(ref)
                    try:
                        output = ray.get(ref)
                    except Exception as exc:  # the task's worker died, or Ray lost it
                        output = TrialOutput(failed_record(job, "crashed", f"the Ray task failed: {exc}"[:2000]))
                    on_done(job, output)
                now = time.monotonic()
                for ref, (job, t0) in list(running.items()):
                    if now - t0 >= self.timeout_s:
                        ray.cancel(ref, force=True)
                        running.pop(ref)
                        on_done(job, TrialOutput(failed_record(
                            job, "timeout", f"stopped after {now - t0:.0f} s of wall time (the limit is "
                            f"{self.timeout_s:g} s)", now - t0)))
        finally:
            for ref in running:
                ray.cancel(ref, force=True)

    def close(self) -> None:
        if self._started_here:
            self.ray.shutdown()
