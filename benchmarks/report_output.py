"""The end every benchmark report shares: the load average at the end, the wall time, and
the report printed as one JSON document (``--json``) or as ``key: value`` lines."""
from __future__ import annotations

import json
import os
import time


def finish(report: dict, t_start: float, *, as_json: bool) -> int:
    """Complete ``report`` (``t_start``: the benchmark's ``time.perf_counter()`` at its
    start), print it, and return the exit status 0."""
    report["load_average_1min_at_end"] = round(os.getloadavg()[0], 2)
    report["wall_s"] = round(time.perf_counter() - t_start, 1)
    if as_json:
        print(json.dumps(report, indent=2))
    else:
        for k, v in report.items():
            print(f"{k}: {v}")
    return 0
