"""Every property set passes, as cornerpipe.formal.CHECKS has it, and fails on a mutant, a
deliberately broken design, with a counterexample trace."""

import json
import os
import shutil
from dataclasses import replace

import mutants
import pytest

from cornerpipe.formal import CHECKS, run_check
from cornerpipe.formal.checks import (
    FRAME_PROCESSOR,
    FRAME_SYNC,
    PROCESSOR_GARBAGE,
    small_config,
)
from cornerpipe.formal.driver import work_root
from cornerpipe.formal.properties.axi_lite import AxiLiteBench
from cornerpipe.formal.properties.conservation import (
    FrameSyncBench,
    KeypointListBench,
    ProcessorFrameBench,
)
from cornerpipe.formal.properties.grid import GridSelectorBench, bench_layout
from cornerpipe.formal.properties.recovery import ProcessorRecoveryBench, RecoveryBench
from cornerpipe.formal.properties.streams import (
    FrameEndBench,
    IpStreamBench,
    ProcessorStreamBench,
)
from cornerpipe.formal.properties.window import (
    ArcMinimaBench,
    BestArcBench,
    CandidateBench,
    ThresholderBench,
)
from cornerpipe.gateware import FastProcessor
from cornerpipe.gateware.axi.core import FastIP, register_checks
from cornerpipe.gateware.axi.frame_end import FrameEnd
from cornerpipe.gateware.axi.lite import AxiLiteRegisters
from cornerpipe.gateware.axi.registers import register_map
from cornerpipe.gateware.stages.frame_sync import FrameSync
from cornerpipe.gateware.stages.grid import GridSelector
from cornerpipe.gateware.stages.keypoints import KeypointList
from cornerpipe.gateware.stages.thresholder import Thresholder

pytestmark = pytest.mark.formal


@pytest.fixture
def root():
    """sby's work folders for this test process (not /tmp, which YoWASP tools cannot see; not
    the folders make formal uses, so that both may run at once). A test that passes removes
    its folder; a failing one leaves it, with its logs and traces."""
    folder = work_root() / f"tests-{os.getpid()}"
    yield folder
    if folder.exists() and not os.listdir(folder):
        folder.rmdir()


@pytest.mark.parametrize("check", CHECKS, ids=[check.name for check in CHECKS])
def test_property_set_passes(check, root):
    result = run_check(check, root=root)
    assert (result.status, result.mode, result.depth) == ("PASS", check.mode, check.depth)
    shutil.rmtree(result.workdir.parent)


def _frame_sync():
    geometry = {key: FRAME_SYNC[key] for key in ("max_width", "max_height", "lanes", "lag")}
    return FrameSync(**geometry)


def _keypoint_list():
    return KeypointList(score="sad", lanes=1, max_width=8, max_height=8)


def _grid_selector(selector=GridSelector):
    return selector(bench_layout(columns=2, rows=2), rank="score", max_per_cell=2,
                    max_columns=2)


def _slave(config):
    return AxiLiteRegisters(register_map(config), checks=register_checks(config))


#: Each mutant on the bench of a check, run as that check is (mode, depth, cone).
MUTANTS = {
    # set 1: the processor's dense stream valid right after a reset (unbounded check)
    "valid_after_reset": (lambda: ProcessorStreamBench(
        small_config(1), dut=mutants.valid_after_reset(FastProcessor(small_config(1)))),
        "streams_processor_lanes1"),
    # set 1: the IP's B channel drops valid before ready
    "b_valid_dropped": (lambda: IpStreamBench(
        small_config(1), dut=mutants.b_valid_dropped(FastIP(small_config(1)))),
        "streams_ip_lanes1"),
    # set 1 and set 5: the IP's video input ready, and the slave's B valid, still high in the
    # first cycle of a reset, as a registered reset leaves them (a bound of 12 cycles reaches
    # these, not a dense beat)
    "video_ready_into_reset": (lambda: IpStreamBench(
        small_config(1), dut=mutants.held_into_reset(FastIP(small_config(1)),
                                                     "s_axis_video_tready")),
        "streams_ip_lanes1"),
    "bvalid_into_reset": (lambda: AxiLiteBench(
        small_config(1), dut=mutants.held_into_reset(_slave(small_config(1)), "bvalid")),
        "axi_lite"),
    # set 1: the IP's keypoint end beat not waiting for the frame's last dense beat
    "end_not_waiting": (lambda: FrameEndBench(dut=mutants.end_not_waiting(FrameEnd(2))),
                        "streams_frame_end"),
    # set 2: a beat swallowed (by FrameSync, by the processor), a keypoint count off by one
    "beat_swallowed": (lambda: FrameSyncBench(
        **FRAME_SYNC, dut=mutants.beat_swallowed(_frame_sync())), "conservation_framesync"),
    "output_beat_swallowed": (lambda: ProcessorFrameBench(
        FRAME_PROCESSOR, width=12, height=7,
        dut=mutants.output_beat_swallowed(FastProcessor(FRAME_PROCESSOR))),
        "conservation_processor_frame"),
    "count_off_by_one": (lambda: KeypointListBench(
        score="sad", lanes=1, max_width=8, max_height=8,
        dut=mutants.count_off_by_one(_keypoint_list())), "conservation_keypoints"),
    # set 3: a core that never recovers from garbage (FrameSync, the whole processor)
    "hangs_after_garbage": (lambda: RecoveryBench(
        **FRAME_SYNC, garbage=6, dut=mutants.hangs_after_garbage(_frame_sync())),
        "recovery_framesync"),
    "processor_hangs_after_garbage": (lambda: ProcessorRecoveryBench(
        FRAME_PROCESSOR, width=12, height=7, garbage=PROCESSOR_GARBAGE,
        dut=mutants.hangs_after_garbage(FastProcessor(FRAME_PROCESSOR))),
        "recovery_processor"),
    # set 4: the one-cycle thresholder on bounds that are not complemented
    "bounds_not_complemented": (lambda: ThresholderBench(
        route_registers=False,
        thresholder=mutants.bounds_not_complemented(Thresholder(route_registers=False))),
        "window_thresholder_one_cycle"),
    # set 4: an arc off by one
    "arc_off_by_one": (lambda: CandidateBench(
        score="sad", arc_length=9,
        candidate=mutants.arc_off_by_one(score="sad", arc_length=9)), "window_sad_n9"),
    # set 4: max-threshold's arc minima one pixel short, and its score one too high
    "arc_minimum_one_short": (lambda: ArcMinimaBench(
        arc_length=9, minima=mutants.arc_minimum_one_short), "window_max_threshold_arcs_n9"),
    "max_threshold_off_by_one": (lambda: BestArcBench(
        arc_length=9, score=mutants.ScoreOffByOne(arc_length=9)), "window_max_threshold_best"),
    # set 5: a response doubled, and an SLVERR that still writes
    "response_doubled": (lambda: AxiLiteBench(
        small_config(1), dut=mutants.response_doubled(_slave(small_config(1)))), "axi_lite"),
    "always_slverr": (lambda: AxiLiteBench(
        small_config(1), dut=mutants.always_slverr(_slave(small_config(1)))), "axi_lite"),
    # set 6: a cell that sends one keypoint too many, and one that drops one within its K
    "per_cell_one_more": (lambda: GridSelectorBench(
        dut=mutants.per_cell_off(_grid_selector(), 1)), "grid_selector"),
    "per_cell_one_fewer": (lambda: GridSelectorBench(
        dut=mutants.per_cell_off(_grid_selector(), -1)), "grid_selector"),
    # set 6: the selector's memory not cleared after a reset mid-frame
    "grid_not_cleared_after_reset": (lambda: GridSelectorBench(
        dut=_grid_selector(mutants.NotClearedAfterReset)), "grid_selector"),
}


#: The mutant whose counterexample is written as a VCD waveform too, as a failing check's is;
#: the others' as the Yosys witness alone, since the waveform of a large design can take
#: smtbmc longer than finding the counterexample (docs/verification.md).
WAVEFORM = "count_off_by_one"


#: Mutants of a prove check that are run as a bounded check of its depth: on this one the
#: induction fails at once, and when it finishes before the base case, yosys-smtbmc cannot
#: write its trace of the synthesised model (a solver error: ERROR, not FAIL; one clean clone's
#: run of two); the base case alone finds the counterexample every time.
BOUNDED_MUTANTS = {"bounds_not_complemented"}


@pytest.mark.parametrize("name", MUTANTS)
def test_mutant_fails_with_a_trace(name, root):
    bench, check_name = MUTANTS[name]
    check = next(check for check in CHECKS if check.name == check_name)
    mode = "bmc" if name in BOUNDED_MUTANTS else check.mode
    result = run_check(replace(check, name=f"mutant_{name}", bench=bench, mode=mode),
                       root=root, vcd=name == WAVEFORM)
    assert result.status == "FAIL"
    assert result.failed
    assert result.trace is not None and result.trace.exists()
    if name == WAVEFORM:
        assert result.trace.suffix == ".vcd" and "$enddefinitions" in result.trace.read_text()
    else:
        assert result.trace.suffix == ".yw"
        assert json.loads(result.trace.read_text())["format"] == "Yosys Witness Trace"
    shutil.rmtree(result.workdir.parent)
