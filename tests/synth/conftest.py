"""The synthesis tests' shared report: ``cornerpipe report`` on small designs, run once per
session on an empty cache, which ``test_report_sweep`` then reruns reports on."""

import contextlib
import io
from typing import NamedTuple

import pytest

from cornerpipe.cli import main
from cornerpipe.tools import cache_dir

WIDTH = 16  # the smallest line buffers keep every tool run to seconds
#: The report's targets: the placed one is the small iCE40 whose package has fewer pins than
#: the processor's ports (the pin-limited wrapper), which the synth tests then read.
TARGETS = ("ice40-up5k", "xc3s")
#: Its preset (what a second one makes of the tables is test_synth's, on made results).
PRESETS = ("kraft2008",)
#: The report's lane runs: one lane, bare and in the IP core (what more lanes make of the
#: rows is test_synth's, on made results).
LANE_RUNS = (f"ice40-hx8k:1:{WIDTH}", f"ice40-hx8k:1:{WIDTH}:ip")
#: What the report's cache takes from the session's: the Verilator builds that count its
#: cycles per frame (the synth tests' own runs count them on the same processors), Verilator's
#: runtime objects and precompiled headers, and the locks that keep two builders of one build
#: apart.
SHARED = ("verilator", "verilator-runtime", "verilator-pch", "locks")


class Report(NamedTuple):
    """A finished ``cornerpipe report``: its exit status, stdout, stderr's lines, its Markdown's
    path, the cache it ran on and its presets."""
    status: int
    out: str
    err: list
    output: object
    cache: object
    presets: tuple


@pytest.fixture(scope="session")
def small_report(tmp_path_factory):
    """The report of PRESETS on TARGETS, one seed, and of LANE_RUNS, every synthesis and
    placement run made here on an empty cache (the tests that use it carry the
    xdist group "small_report", which ``make test``'s ``--dist loadgroup`` keeps on one worker:
    it runs once); its Verilator builds are the session's (SHARED)."""
    cache = tmp_path_factory.mktemp("report-cache")
    for name in SHARED:
        (cache_dir() / name).mkdir(parents=True, exist_ok=True)
        (cache / name).symlink_to(cache_dir() / name, target_is_directory=True)
    output = tmp_path_factory.mktemp("report") / "docs" / "results.md"
    out, err = io.StringIO(), io.StringIO()
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("CORNERPIPE_CACHE_DIR", str(cache))
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            status = main(["report", "--targets", ",".join(TARGETS), "--presets",
                           ",".join(PRESETS), "--max-width", str(WIDTH), "--seeds", "1",
                           "--lane-runs", ",".join(LANE_RUNS), "--output", str(output)])
    return Report(status, out.getvalue(), err.getvalue().splitlines(), output, cache, PRESETS)
