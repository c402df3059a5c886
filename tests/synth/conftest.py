"""The synthesis tests' shared report: ``cornerpipe report`` on small designs, run once per
session on an empty cache, which ``test_report_sweep`` then reruns reports on."""

import contextlib
import io
from typing import NamedTuple

import pytest

from cornerpipe.cli import main

WIDTH = 16  # the smallest line buffers keep every tool run to seconds
#: The report's lane runs: two lanes, bare and in the IP core.
LANE_RUNS = (f"ice40-hx8k:2:{WIDTH}", f"ice40-hx8k:2:{WIDTH}:ip")


class Report(NamedTuple):
    """A finished ``cornerpipe report``: its exit status, stdout, stderr's lines, its Markdown's
    path and the cache it ran on."""
    status: int
    out: str
    err: list
    output: object
    cache: object


@pytest.fixture(scope="session")
def small_report(tmp_path_factory):
    """The report of both presets on ice40-hx8k and xc3s, one seed, and of LANE_RUNS, every run
    made here on an empty cache (the tests that use it carry the xdist group "small_report",
    which ``make test``'s ``--dist loadgroup`` keeps on one worker: it runs once)."""
    cache = tmp_path_factory.mktemp("report-cache")
    output = tmp_path_factory.mktemp("report") / "docs" / "results.md"
    out, err = io.StringIO(), io.StringIO()
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("CORNERPIPE_CACHE_DIR", str(cache))
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            status = main(["report", "--targets", "ice40-hx8k,xc3s", "--max-width", str(WIDTH),
                           "--seeds", "1", "--lane-runs", ",".join(LANE_RUNS),
                           "--output", str(output)])
    return Report(status, out.getvalue(), err.getvalue().splitlines(), output, cache)
