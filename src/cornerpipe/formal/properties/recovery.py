"""Property set 3: recovery.

After any input sequence (garbage: any valid, pixels, SOF and EOL flags, width and height,
and resets at any cycle) for the first ``garbage`` cycles (the size for all but the last of
them, as a frame takes the size of the cycle before its SOF), the design is offered
well-formed frames of ``width`` x ``height`` from an SOF on, without resets. Once the first
SOF of them is taken:

- :class:`RecoveryBench`: FrameSync passes every beat of the frame taken on with its own
  pixels a cycle later, the beats emitted form exactly that frame and those after it
  (``sof`` on the first, ``eol`` on each line's last beat), and no error is counted for them.
- :class:`ProcessorRecoveryBench`: the whole processor, on frames sent without gaps and taken
  without stalls, takes that SOF within the padding FrameSync gives a frame the garbage began,
  and its dense beats, once the garbage's last have left, form exactly that frame (its flags,
  and no candidate on its border), all of it out within ``cycles_per_frame``.
"""

from amaranth.hdl import Assert, Assume, Elaboratable, Module, ResetSignal, Signal

from ...gateware.processor import FastProcessor
from ...spec import BORDER
from .common import counting_up_to, free, past
from .conservation import FrameSource, FrameSyncUnderTest, assert_dense_frames, assert_frames

__all__ = ["Garbage", "RecoveryBench", "ProcessorRecoveryBench"]


class Garbage:
    """The first ``cycles`` cycles of anything on the inputs of ``dut`` (FrameSync or the
    processor: valid, the beat, and the size for all but the last of them), resets at any of
    those cycles and none after. ``over`` is high from the first cycle after them on."""

    def __init__(self, m, cycles):
        self.cycles = cycles
        self.cycle = counting_up_to(m, cycles, "cycle")
        self.over = self.cycle == cycles

    def drive(self, m, dut):
        """Put the garbage on ``dut``'s inputs: after their own assignments, as later
        assignments win."""
        # A frame takes its size as it was the cycle before its SOF is taken: the size is the
        # frames' own from the last cycle of garbage on.
        sized = self.cycle >= self.cycles - 1
        with m.If(~self.over):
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

    @staticmethod
    def first_sof(m, source, port):
        """Whether the first SOF that ``source`` (active once the garbage is over) puts on
        ``port`` is taken in this cycle, and whether it was taken before."""
        first = Signal(name="first_sof")
        taken = Signal(name="first_sof_taken")
        m.d.comb += first.eq(source.taken & port.payload.sof & ~taken)
        with m.If(first):
            m.d.sync += taken.eq(1)
        return first, taken


class RecoveryBench(FrameSyncUnderTest):
    """Recovery of FrameSync (see :class:`~.conservation.FrameSyncUnderTest`), with
    ``garbage`` cycles of anything before the frames."""

    def __init__(self, *, garbage, **parameters):
        super().__init__(**parameters)
        self.garbage = garbage

    def elaborate(self, platform):
        m = Module()
        m.submodules.dut = dut = self.dut
        lanes = self.lanes
        garbage = Garbage(m, self.garbage)
        source = FrameSource(m, dut.i, lanes=lanes, width=self.width, height=self.height,
                             defects=False, active=garbage.over)
        m.d.comb += [
            dut.threshold.eq(free(m, 8, "threshold")),
            dut.width.eq(self.width),
            dut.height.eq(self.height),
            dut.o.ready.eq(free(m, 1, "advance")),
        ]
        garbage.drive(m, dut)

        # From the first SOF taken after the garbage on, the frame is the source's.
        first_taken, good = garbage.first_sof(m, source, dut.i)
        following = good | first_taken
        # The errors as they stand two cycles after that SOF (a count lags two cycles behind
        # what it counts, so the garbage's last may still arrive until then), and from then on.
        settled = past(m, first_taken, "settled", cycles=2)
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


class ProcessorRecoveryBench(Elaboratable):
    """The whole processor of ``config`` (without the keypoint list, as
    :class:`~.conservation.ProcessorFrameBench`), ``garbage`` cycles of anything (any
    threshold too), then well-formed frames of ``width`` x ``height`` sent without gaps, the
    output always ready.

    FrameSync runs a frame for ``cycles_per_frame - latency`` cycles from its SOF (its beats,
    then the padding out to its last output position) before it takes the next SOF, and pads
    a frame the garbage began to its full size: so the first SOF after the garbage is taken by
    that many cycles after the garbage's last. Every beat FrameSync passed on before it has
    left the output ``latency`` cycles after; the dense beats from then on form exactly the
    frame that SOF began (:func:`~.conservation.assert_dense_frames`), with no candidate and
    no corner on its border (the interior tags FrameSync set up with that SOF), and all ``width
    x height / lanes`` of them are out ``cycles_per_frame`` cycles after the SOF, none more.
    Each of the three bounds is the tightest: one cycle less fails. A bounded check of
    ``garbage + 2 * cycles_per_frame - latency`` steps reaches that cycle for the latest SOF.

    Only the flags of the processor's wide datapath are read: the check is run cut to what
    they depend on (the driver's ``cone``). ``dut`` replaces the processor (a test passes a
    broken one here)."""

    def __init__(self, config, *, width, height, garbage, dut=None):
        if config.keypoints:
            raise ValueError("ProcessorRecoveryBench takes a processor without the keypoint "
                             "list (keypoints=False)")
        config.check_frame(width, height)
        self.config, self.width, self.height, self.garbage = config, width, height, garbage
        self.dut = dut if dut is not None else FastProcessor(config)

    @staticmethod
    def depth_for(config, *, width, height, garbage):
        """The steps of a bounded check that reach the latest SOF's last beat."""
        return garbage + 2 * config.cycles_per_frame(width, height) - config.latency

    def elaborate(self, platform):
        m = Module()
        m.submodules.dut = dut = self.dut
        config, lanes, width, height = self.config, self.config.lanes, self.width, self.height
        frame_cycles = config.cycles_per_frame(width, height)
        garbage = Garbage(m, self.garbage)
        source = FrameSource(m, dut.i, lanes=lanes, width=width, height=height,
                             defects=False, active=garbage.over)
        with m.If(garbage.over):
            m.d.comb += Assume(dut.i.valid)
        m.d.comb += [
            dut.threshold.eq(free(m, 8, "threshold")),
            dut.width.eq(width),
            dut.height.eq(height),
            dut.o.ready.eq(1),
        ]
        garbage.drive(m, dut)

        first, taken = garbage.first_sof(m, source, dut.i)
        # A garbage SOF in the garbage's last cycle holds FrameSync for its frame's
        # cycles_per_frame - latency cycles: the SOF is taken by then, ``taken`` a cycle later.
        latest = self.garbage + frame_cycles - config.latency
        age = counting_up_to(m, latest, "age")
        with m.If(age == latest):
            m.d.comb += Assert(taken)
        # Cycles since that SOF (stopping after the frame's time, when the next frame's beats
        # may follow): the beats from ``latency`` on are the frame's.
        since = Signal(range(frame_cycles + 2), name="since_sof")
        with m.If((first | taken) & (since != frame_cycles + 1)):
            m.d.sync += since.eq(since + 1)
        ours = taken & (since >= config.latency)
        emitted = dut.o.valid & dut.o.ready & ours
        count, (x, y) = assert_dense_frames(m, dut.o.payload, emitted, lanes=lanes,
                                            width=width, height=height)
        # The frame's border, as the tags set up with its SOF mark it: never a candidate.
        with m.If(emitted):
            for lane, pixel in enumerate(dut.o.payload):
                column = x * lanes + lane
                border = ((column < BORDER) | (column >= width - BORDER)
                          | (y < BORDER) | (y >= height - BORDER))
                with m.If(border):
                    m.d.comb += [Assert(~pixel.candidate), Assert(~pixel.corner)]
        with m.If(since == frame_cycles):
            m.d.comb += Assert(count == width * height // lanes)
        return m
