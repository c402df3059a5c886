"""Property set 3: recovery.

After any input sequence (garbage: any valid, pixels, SOF and EOL flags, width and height,
and resets at any cycle) for the first ``garbage`` cycles (the size for all but the last of
them, as a frame takes the size of the cycle before its SOF), FrameSync is offered well-formed
frames of ``width`` x ``height`` from an SOF on, without resets. Once the first SOF of them
is taken, every beat of the frame taken goes on with its own pixels a cycle later, the beats
emitted form exactly that frame and those after it (``sof`` on the first, ``eol`` on each
line's last beat), and no error is counted for them. FrameSync is where the processor
resynchronises: the stages behind it hold no frame state (set 1 and the simulations cover
them).
"""

from amaranth.hdl import Assert, Assume, Elaboratable, Module, ResetSignal, Signal

from ..stages.frame_sync import FrameSync
from .common import counting_up_to, free, past
from .conservation import FrameSource, assert_frames

__all__ = ["RecoveryBench"]


class RecoveryBench(Elaboratable):
    """FrameSync for ``max_width`` x ``max_height``, ``lanes`` and ``lag``, with ``garbage``
    cycles of anything before frames of ``width`` x ``height``. ``dut`` replaces the stage (a
    test passes a broken one here)."""

    def __init__(self, *, max_width, max_height, lanes, lag, width, height, garbage,
                 dut=None):
        self.lanes, self.width, self.height, self.garbage = lanes, width, height, garbage
        self.dut = dut if dut is not None else FrameSync(
            max_width=max_width, max_height=max_height, lag=lag, lanes=lanes)

    def elaborate(self, platform):
        m = Module()
        m.submodules.dut = dut = self.dut
        lanes = self.lanes
        cycle = counting_up_to(m, self.garbage, "cycle")
        clean = cycle == self.garbage
        # A frame takes its size as it was the cycle before its SOF is taken: the size is the
        # frames' own from the last cycle of garbage on.
        sized = cycle >= self.garbage - 1
        source = FrameSource(m, dut.i, lanes=lanes, width=self.width, height=self.height,
                             defects=False, active=clean)
        m.d.comb += [
            dut.threshold.eq(free(m, 8, "threshold")),
            dut.width.eq(self.width),
            dut.height.eq(self.height),
            dut.o.ready.eq(free(m, 1, "advance")),
        ]
        with m.If(~clean):
            # Garbage: anything at all, resets included (later assignments win).
            m.d.comb += [
                dut.i.valid.eq(free(m, 1, "garbage_valid")),
                dut.i.payload.as_value().eq(free(m, len(dut.i.payload.as_value()),
                                                 "garbage_beat")),
            ]
            with m.If(~sized):
                m.d.comb += [
                    dut.width.eq(free(m, len(dut.width), "garbage_width")),
                    dut.height.eq(free(m, len(dut.height), "garbage_height")),
                ]
        with m.Else():
            m.d.comb += Assume(~ResetSignal())

        # From the first SOF taken after the garbage on, the frame is the source's.
        good = Signal()
        first_taken = source.taken & dut.i.payload.sof
        with m.If(first_taken):
            m.d.sync += good.eq(1)
        following = good | first_taken
        # The errors as they stand two cycles after that SOF (a count lags two cycles behind
        # what it counts, so the garbage's last may still arrive until then), and from then on.
        settled = past(m, first_taken & ~good, "settled", cycles=2)
        counted = Signal()
        errors_then = Signal.like(dut.errors)
        with m.If(settled):
            m.d.sync += [counted.eq(1), errors_then.eq(dut.errors)]
        with m.If(counted):
            m.d.comb += Assert(dut.errors == errors_then)
        # Every beat of it taken goes on, with its pixels, a cycle later.
        was_taken = past(m, source.taken & following, "taken")
        was_pixels = past(m, source.pixels, "pixels")
        with m.If(was_taken):
            m.d.comb += [Assert(dut.o.valid),
                         Assert(dut.o.payload.pixels.as_value() == was_pixels)]
        tags = dut.o.payload.tags
        emitted = dut.o.valid & dut.o.ready & tags[0].emit & good
        assert_frames(m, emitted, tags[0].sof, tags[lanes - 1].eol,
                      line_beats=self.width // lanes, height=self.height, name="emitted")
        return m
