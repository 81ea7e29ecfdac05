"""``robohow kb query SPARQL``: a read-only query on the reasoned knowledge base, its rows
printed as they come, at most ``--limit`` of them, for at most ``--timeout`` seconds.
"""
from __future__ import annotations

from contextlib import contextmanager

import json

from planner.console import EXIT_FAILED, EXIT_OK, CommandError, interruptible
from planner.console import err as _err
from planner.console import err as _note
from planner.kb_cli import load_kb

__all__ = ["cmd_kb_query"]


class QueryTimeout(BaseException):
    """``kb query --timeout`` ran out (a BaseException: rdflib's expression evaluation
    catches Exception)."""


def _add_episodes(kb, args) -> None:
    """The episodes layer's triples into the queried graph (``ontology.episodes``: never
    reasoned over, so they change no inference; a query sees them beside the ontology)."""
    from ontology.episodes import EpisodeError, load_episodes
    from planner.kb_cli import layer_dir

    try:
        load_episodes(layer_dir(args), into=kb.graph)
    except EpisodeError as exc:
        raise CommandError(str(exc)) from None


@interruptible
def cmd_kb_query(args) -> int:
    """Print the rows as they come, at most ``--limit`` (default 1000; the cut is said on
    standard error), within ``--timeout`` seconds (default 10; then exit 1 with what was
    printed so far).  The store is read-only: updates, SERVICE and FROM are refused."""
    import math
    from decimal import Decimal

    from rdflib import Literal, URIRef

    from ontology.kb import RH, KnowledgeBaseError

    kb = load_kb(args)
    _add_episodes(kb, args)

    def value(v):
        """rh: IRIs by name, literals as JSON values, unbound as null."""
        if v is None or isinstance(v, bool):
            return v
        if isinstance(v, URIRef) and str(v).startswith(str(RH)):
            return kb.name(v)
        if isinstance(v, Literal):
            py = v.toPython()
            if isinstance(py, Decimal):  # the ontology's numbers are xsd:decimal
                py = float(py)
            if isinstance(py, float) and not math.isfinite(py):
                return str(v)  # JSON has no NaN or infinity
            return py if isinstance(py, (bool, int, float, str)) else str(v)
        return str(v)

    def text(v) -> str:
        v = value(v)
        return "" if v is None else ("true" if v is True else "false" if v is False else str(v))

    printed, cut = 0, False
    try:
        with _time_limit(args.timeout) as limit:
            kind, header, rows = kb.sparql_stream(args.sparql)
            if args.json:
                print("[", end="")
            elif header:
                print("\t".join(header), flush=True)
            for row in rows:
                if printed == args.limit:
                    cut = True
                    break
                if args.json:
                    item = dict(zip(header, map(value, row))) if header else [value(v) for v in row]
                    line, end = ("\n  " if printed == 0 else ",\n  ") + json.dumps(item, ensure_ascii=False), ""
                else:
                    line, end = "\t".join(text(v) for v in row), "\n"
                with limit.holding():  # a row printed is a row counted: the alarm waits for both
                    print(line, end=end, flush=True)
                    printed += 1
                limit.check()
    except KnowledgeBaseError as exc:
        _close_json(args, printed)
        raise CommandError(str(exc)) from None
    except QueryTimeout:
        _close_json(args, printed)
        _err(f"kb query: stopped after {args.timeout:g} s (--timeout), {printed} "
             f"row{'s' if printed != 1 else ''} printed")
        return EXIT_FAILED
    _close_json(args, printed)
    if cut:
        _note(f"kb query: the first {args.limit} rows only; more were cut (--limit N for more)")
    return EXIT_OK


def _close_json(args, printed: int) -> None:
    if args.json:
        print("\n]" if printed else "]", flush=True)


class _time_limit:
    """Raise :class:`QueryTimeout` after ``seconds``: in the main thread by SIGALRM (repeated
    until the query stops), also while rdflib evaluates a query that yields no row for a long
    time (ORDER BY over a cross product); elsewhere :meth:`check`, called between rows, does it."""

    def __init__(self, seconds: float):
        import time

        self.seconds = seconds
        self.deadline = time.monotonic() + seconds
        self.previous = None
        self._held, self._expired = False, False

    @contextmanager
    def holding(self):
        """The alarm, if it rings meanwhile, takes effect at the end of the block."""
        self._held = True
        try:
            yield
        finally:
            self._held = False
        if self._expired:
            raise QueryTimeout()

    def check(self) -> None:
        import time

        if self.previous is None and time.monotonic() > self.deadline:
            raise QueryTimeout()

    def __enter__(self) -> "_time_limit":
        import signal
        import threading

        if threading.current_thread() is threading.main_thread():
            def expire(signum, frame):
                if self._held:
                    self._expired = True
                    return
                raise QueryTimeout()

            self.previous = signal.signal(signal.SIGALRM, expire)
            # and again every 0.2 s: an exception raised while a finalizer runs is swallowed
            # ("Exception ignored in ..."), so one alarm alone may not stop the query
            signal.setitimer(signal.ITIMER_REAL, self.seconds, 0.2)
        return self

    def __exit__(self, *exc) -> None:
        import signal

        while self.previous is not None:  # a repeated alarm may land here too: clear it anyway
            try:
                signal.setitimer(signal.ITIMER_REAL, 0)
                signal.signal(signal.SIGALRM, self.previous)
                self.previous = None
            except QueryTimeout:
                continue
