"""The stream bench's pieces on a one-register buffer: what the source and sink do with their
pause generators, resets and completion rules, and what run_bench reports and refuses."""

import itertools

import pytest
from amaranth.hdl import Module, ResetInserter, Signal
from amaranth.lib import stream, wiring
from amaranth.lib.wiring import In, Out

from cornerpipe.gateware import FastProcessor
from cornerpipe.sim.amaranth import (
    RESET,
    StreamSink,
    StreamSource,
    pauses,
    run_bench,
    stall_rule,
)
from unused_elaboratables import never_elaborated

pytestmark = pytest.mark.amaranth_sim


class Buffer(wiring.Component):
    """A one-beat buffer: takes a beat whenever its register is empty or being emptied, so
    ``i.ready`` is not ``o.ready`` (a skid, not a pipeline stage)."""
    i: In(stream.Signature(8))
    o: Out(stream.Signature(8))

    def elaborate(self, platform):
        m = Module()
        m.d.comb += self.i.ready.eq(self.o.ready | ~self.o.valid)
        with m.If(self.i.ready):
            m.d.sync += [self.o.valid.eq(self.i.valid), self.o.payload.eq(self.i.payload)]
        return m


def test_pauses_are_drawn_from_their_seed():
    draws = list(itertools.islice(pauses(0.35, seed=4), 10_000))
    assert draws == list(itertools.islice(pauses(0.35, seed=4), 10_000))
    assert 3_300 < sum(draws) < 3_700
    assert not any(itertools.islice(pauses(0.0, seed=4), 1_000))


def test_source_gaps_and_sink_stalls_follow_their_pause_generators():
    """A gap before every beat, a stall on every other cycle: the beats arrive in order, each
    a cycle after it was taken or on the next cycle that is not stalled."""
    dut = Buffer()
    beats = list(range(10, 20))
    source = StreamSource(dut.i, beats, pause=itertools.cycle([True, False]))
    sink = StreamSink(dut.o, pause=itertools.cycle([False, True]), after=source, idle=20)
    run = run_bench(dut, source, sink)
    assert run.outputs == beats and run.simulator == "amaranth" and run.errors is None
    assert run.delivered and all(cycle % 2 == 0 for cycle in run.delivered)
    assert all(0 < out - into <= 2 for into, out in zip(run.accepted, run.delivered))
    assert all(later - earlier >= 2 for earlier, later in itertools.pairwise(run.accepted))
    assert run.cycles == run.delivered[-1] - run.accepted[0] + 1


def test_steady_traffic_takes_a_beat_per_cycle():
    dut = Buffer()
    source = StreamSource(dut.i, list(range(8)))
    run = run_bench(dut, source, StreamSink(dut.o, after=source, count=8))
    assert run.accepted == list(range(8)) and run.delivered == list(range(1, 9))
    assert run.cycles == 9


def test_sink_counts_frame_ends_with_last():
    dut = Buffer()
    beats = [1, 2 | 0x80, 3, 4, 5 | 0x80]
    run = run_bench(dut, StreamSource(dut.i, beats), StreamSink(dut.o, count=2, last=7))
    assert run.outputs == beats


def test_before_hook_and_reset_items():
    """A hook that returns true holds its beat back a cycle; a RESET item drives the reset
    for one cycle in place of a beat."""
    dut, reset = Buffer(), Signal()
    hooked = []

    def before(ctx, index):
        hooked.append(index)
        return index == 1

    source = StreamSource(dut.i, [7, 8, RESET, 9], before=before, reset=reset)
    run = run_bench(dut, source, StreamSink(dut.o, after=source, idle=10),
                    top=ResetInserter(reset)(dut))
    assert hooked == [0, 1, 2]
    assert run.accepted == [0, 2, 4] and run.resets == [3]
    assert run.outputs[-1] == 9


def test_stall_rule_catches_a_component_that_breaks_it():
    dut = Buffer()
    source = StreamSource(dut.i, list(range(20)), pause=pauses(0.3, seed=1))
    sink = StreamSink(dut.o, pause=pauses(0.3, seed=2), after=source)
    with pytest.raises(AssertionError, match=r"i.ready != o.ready on cycle \d+"):
        run_bench(dut, source, sink, checks=[stall_rule(dut)])


def test_a_hang_is_one_clear_failure():
    dut = Buffer()
    source = StreamSource(dut.i, [1, 2, 3])
    sink = StreamSink(dut.o, pause=itertools.repeat(True), after=source)
    with pytest.raises(AssertionError, match=r"^no end after 50 cycles: 1 of 3 beats in, 0 out$"):
        run_bench(dut, source, sink, max_cycles=50)


def test_a_processor_keypoint_list_must_be_read():
    with never_elaborated():
        processor = FastProcessor(max_width=16, max_height=16)
        source = StreamSource(processor.i, [])
        with pytest.raises(ValueError, match="^keypoints must be a StreamSink for the dut's "
                                             "keypoint list, not None$"):
            run_bench(processor, source, StreamSink(processor.o, after=source))
        del processor
