"""gateware/pipeline.py: what the stall rule leaves out on purpose, and the latency rule's
signature."""

import inspect

import pytest
from amaranth.lib import stream
from amaranth.lib.wiring import In, Out
from amaranth.sim import Simulator

from cornerpipe.gateware.pipeline import PerLane, Stage
from cornerpipe.gateware.processor import ProcessorConfig
from cornerpipe.gateware.stages import line_buffers
from cornerpipe.gateware.stages.candidate import Candidate
from cornerpipe.gateware.stages.frame_sync import FrameSync
from cornerpipe.gateware.stages.harris import HarrisSums
from cornerpipe.gateware.stages.line_buffers import LineBuffers
from cornerpipe.gateware.stages.line_memory import LineMemory
from cornerpipe.gateware.stages.nms import NonMaxSuppression
from cornerpipe.gateware.stages.score import MaxThresholdScore, SadScore
from cornerpipe.gateware.stages.segment_test import SegmentTest
from cornerpipe.gateware.stages.thresholder import Thresholder
from cornerpipe.gateware.stages.window import Window


def test_a_stall_does_not_gate_the_line_buffers_write(monkeypatch):
    """The stall rule enables a stage's registers with ``o.ready`` but leaves its memory ports
    alone (pipeline._RegisterEnable): the line buffers write a leaving column back while the
    pipeline stands. Gated, the write enable was the pipeline's enable through a gate to every
    block RAM of the buffers, the critical path at 8 lanes on the ECP5."""
    memories = []

    class Recorded(LineMemory):
        def elaborate(self, platform):
            m = super().elaborate(platform)
            memories.append(m.submodules.memory)
            return m

    monkeypatch.setattr(line_buffers, "LineMemory", Recorded)
    dut = LineBuffers(8, count=2, depth=4, rest_shape=1)
    sim = Simulator(dut)
    sim.add_clock(1e-6)
    written = []

    async def bench(ctx):
        ctx.set(dut.o.ready, 1)
        ctx.set(dut.i.valid, 1)
        ctx.set(dut.i.payload.value, 0x5A)
        await ctx.tick()
        # The beat leaves now, into a stall that holds it for a few cycles.
        ctx.set(dut.i.valid, 0)
        ctx.set(dut.o.ready, 0)
        assert ctx.get(dut.o.valid)
        [memory] = memories
        for _ in range(3):
            await ctx.tick()
            written.append(ctx.get(memory.data[0]))
            assert ctx.get(dut.o.valid)

    sim.add_testbench(bench)
    sim.run()
    # Address 0 holds the new value in front of the older lines (0) from the first stalled
    # cycle on.
    assert written == [0x5A] * 3


#: Every class whose latency the processor sums, or that one of them builds.
LATENCY_CLASSES = [FrameSync, Window, Thresholder, Candidate, SadScore, MaxThresholdScore,
                   SegmentTest, NonMaxSuppression, LineBuffers, PerLane, HarrisSums]


def _keywords(function):
    return [(parameter.name, parameter.kind, parameter.default)
            for parameter in inspect.signature(function).parameters.values()
            if parameter.kind in (parameter.KEYWORD_ONLY, parameter.VAR_KEYWORD)]


@pytest.mark.parametrize("stage", LATENCY_CLASSES, ids=lambda stage: stage.__name__)
def test_latency_for_takes_the_constructors_keywords(stage):
    assert _keywords(stage.latency_for) == _keywords(stage.__init__)


@pytest.mark.parametrize("options", [dict(), dict(preset="opencv", lanes=2), dict(nms=0),
                                     dict(sizes_checked=True)],
                         ids=lambda options: str(options) or "{}")
def test_a_misspelt_keyword_is_a_type_error(options):
    """No latency_for swallows a keyword it does not know: a misspelt one would otherwise
    leave the latency of the default in place of the one asked for."""
    config = ProcessorConfig.create(max_width=16, max_height=16, **options)
    for name, (stage, parameters) in config.stages().items():
        assert stage.latency_for(**parameters) >= 1, name
        for key in parameters:
            misspelt = {(other + "_" if other == key else other): value
                        for other, value in parameters.items()}
            with pytest.raises(TypeError):
                stage.latency_for(**misspelt)


class _Register(Stage):
    """A stage of one register: the beat a cycle later."""

    def __init__(self):
        super().__init__({"i": In(stream.Signature(8)), "o": Out(stream.Signature(8))})

    @staticmethod
    def latency_for():
        return 1

    def logic(self, m):
        m.d.sync += [self.o.valid.eq(self.i.valid), self.o.payload.eq(self.i.payload)]


def test_lanes_with_enables_of_their_own_stall_apart():
    """PerLane's ``enable_per_lane``: each lane's registers load on its own bit of
    ``enables`` (copies of one enable in the processor), not on ``o.ready`` or the others'."""
    dut = PerLane(stage=_Register, lanes=2, enable_per_lane=True)
    sim = Simulator(dut)
    sim.add_clock(1e-6)

    async def bench(ctx):
        ctx.set(dut.i.valid, 1)
        ctx.set(dut.i.payload, [0x11, 0x22])
        ctx.set(dut.enables, 0b11)
        await ctx.tick()
        assert ctx.get(dut.o.payload) == [0x11, 0x22]
        ctx.set(dut.i.payload, [0x33, 0x44])
        ctx.set(dut.o.ready, 1)
        ctx.set(dut.enables, 0b01)   # lane 1 stalled, whatever o.ready says
        await ctx.tick()
        assert ctx.get(dut.o.payload) == [0x33, 0x22]
        ctx.set(dut.o.ready, 0)
        ctx.set(dut.enables, 0b10)
        await ctx.tick()
        assert ctx.get(dut.o.payload) == [0x33, 0x44]

    sim.add_testbench(bench)
    sim.run()


def test_only_the_max_threshold_score_at_several_lanes_has_enables_per_lane():
    """The per-lane stages' enables (ProcessorConfig.lane_enables) where they were measured
    to gain; every other processor's stages are as they were, so its Verilog is."""
    def enables(**options):
        stages = ProcessorConfig.create(max_width=32, max_height=16, **options).stages()
        both = {stages[name][1].get("enable_per_lane", False)
                for name in ("thresholder", "candidate")}
        assert len(both) == 1
        return both.pop()

    assert enables(preset="opencv", lanes=2) and enables(score="max-threshold", lanes=8)
    assert not enables(preset="opencv") and not enables(preset="kraft2008", lanes=8)
