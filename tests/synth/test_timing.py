"""What ``cornerpipe synth`` says of timing, from a recorded nextpnr report (a 16-wide
processor placed on the iCE40 HX8K, seed 3, goal 150 MHz, which it missed at 146.1 MHz): the
critical path that sets Fmax, and the verdict against the goal. No tool runs here."""

import json
from dataclasses import asdict, replace
from pathlib import Path

import pytest

from cornerpipe import spec
from cornerpipe.synth import Resources, SynthResult, format_result
from cornerpipe.synth.results import CriticalPath
from cornerpipe.synth.runs import achieved_mhz, critical_path
from cornerpipe.synth.sweeps import _slowest_path
from cornerpipe.synth.targets import LABELS

REPORT = json.loads((Path(__file__).parent / "nextpnr-ice40-hx8k.report.json").read_text())


def test_the_critical_path_is_the_clock_to_clock_one_that_sets_fmax():
    path = critical_path(REPORT)
    # The report's four paths: clock to clock, and from or to the ports (<async>), one of
    # those almost as slow; only the first sets Fmax.
    assert len(REPORT["critical_paths"]) == 4
    assert path.delay_ns == pytest.approx(1000 / achieved_mhz(REPORT, "."), rel=1e-6)
    assert path.start == "framesync.waiting_SB_DFFESR_Q_D_SB_LUT4_O_LC.O"
    assert path.end == "framesync.out_y_SB_DFFESR_Q_1_D_SB_LUT4_O_LC.CEN"
    assert path.logic_levels == 3
    assert critical_path({"fmax": REPORT["fmax"]}) is None


def result(goal_mhz, seeds=(3,), fmax_mhz=(146.1,)):
    return SynthResult(
        target="ice40-hx8k", device="iCE40 HX8K", options=spec.resolve_options().to_dict(),
        max_width=16, max_height=16, lanes=1, registered_rams=False, keypoints=True,
        pin_limited=False, resources=Resources(*range(1, 10), sources=dict.fromkeys(
            LABELS, "recorded")), seeds=seeds,
        fmax_mhz=fmax_mhz, goal_mhz=goal_mhz, frame=(16, 16), cycles_per_frame=300, tools={},
        work_dir="work", router="router1", critical_path=critical_path(REPORT))


def rows(lines, label):
    return [line for line in lines if line.startswith(f"  {label} ")]


def test_the_table_says_missed_with_the_seeds_below_the_goal():
    missed = result(150, seeds=(1, 3), fmax_mhz=(152.0, 146.1))
    lines = format_result(missed)
    assert rows(lines, "timing") == [
        "  timing                    missed   below the 150 MHz goal: seed 3 146.1 MHz"]
    path = rows(lines, "critical path (ns)")
    assert path == ["  critical path (ns)          6.84   seed 3, 3 logic levels: from "
                    "framesync.waiting_SB_DFFESR_Q_D_SB_LUT4_O_LC.O"]
    assert lines[lines.index(path[0]) + 1].strip() == \
        "to framesync.out_y_SB_DFFESR_Q_1_D_SB_LUT4_O_LC.CEN"
    assert missed.timing_met is False and missed.to_dict()["timing_met"] is False
    assert missed.to_dict()["critical_path"]["logic_levels"] == 3


def test_the_table_says_met_when_every_seed_reaches_the_goal():
    met = result(120, seeds=(1, 3), fmax_mhz=(152.0, 146.1))
    assert rows(format_result(met), "timing") == [
        "  timing                       met   every seed reaches the 120 MHz goal"]
    assert met.timing_met is True
    unplaced = replace(met, fmax_mhz=(), goal_mhz=None, critical_path=None)
    assert unplaced.timing_met is None
    assert not rows(format_result(unplaced), "timing")


def test_a_design_keeps_the_critical_path_of_its_slowest_seed():
    slow, fast = CriticalPath(6.8, "a.O", "b.I", 3), CriticalPath(6.5, "c.O", "d.I", 2)
    placements = [{"fmax_mhz": 153.8, "critical_path": asdict(fast)},
                  {"fmax_mhz": 146.1, "critical_path": asdict(slow)}]
    assert _slowest_path(placements) == slow
    assert _slowest_path([{"fmax_mhz": None, "critical_path": None}]) is None
