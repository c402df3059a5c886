"""Property set 2: conservation of beats, flags, keypoint counts and error counts.

A bounded check of the whole processor over one 7 x 7 frame needs more than 100 steps, and
40 steps of it took 206 s, so conservation is checked where it is decided, on the two parts
that count (the stages between them keep every beat by the stall rule, which set 1 and the
simulations cover):

- :class:`FrameSyncBench`: FrameSync, the front end that counts the frame and tags every beat,
  on back-to-back frames of one size whose first may carry one defect (a short line, a long
  line or an early SOF, anywhere the solver puts it): it emits exactly ``width x height /
  lanes`` beats per frame (``emit`` set), ``sof`` on the first, ``eol`` on the last beat of
  each line and nowhere else; and ``errors`` counts the defect exactly once (never more, and
  counted by the time the next frame's SOF is taken) and never a well-formed frame.
- :class:`KeypointListBench`: the keypoint list on any stream of dense beats (free corners,
  frames of any length, stalls on both sides): each frame's end beat counts exactly the corner
  bits of that frame's beats, and as many keypoint beats came before it.
"""

from amaranth.hdl import Assert, Assume, C, Cat, Elaboratable, Module, Mux, ResetSignal, Signal

from ...gateware.processor import FastProcessor
from ...gateware.stages.frame_sync import FrameSync
from ...gateware.stages.keypoints import KeypointList
from .common import counting_up_to, free

__all__ = ["DEFECTS", "FrameSource", "FrameSyncUnderTest", "FrameSyncBench", "KeypointListBench",
           "ProcessorFrameBench"]

#: What the first frame may do wrong (0: nothing).
DEFECTS = {"none": 0, "short line": 1, "long line": 2, "early sof": 3}


class FrameSource:
    """Back-to-back frames of ``width`` x ``height`` on ``port`` (an input stream), with free
    pixels and gaps; the first one may carry one defect (``defects``). ``frame`` counts the
    frames begun (saturating at 3); ``malformed`` says whether frame 0 is. The counters step
    only while ``active``."""

    def __init__(self, m, port, *, lanes, width, height, defects, active=1):
        line_beats = width // lanes
        self.x = x = Signal(range(line_beats), name="source_x")
        self.y = y = Signal(range(height), name="source_y")
        self.frame = frame = Signal(2, name="source_frame")
        kind = free(m, 2, "defect_kind", constant=True) if defects else C(0, 2)
        at_x = free(m, range(line_beats), "defect_x", constant=True)
        at_y = free(m, range(height), "defect_y", constant=True)
        m.d.comb += [Assume(at_x < line_beats), Assume(at_y < height)]
        here = (frame == 0) & (x == at_x) & (y == at_y)
        last_x = x == line_beats - 1
        at_line_end = at_x == line_beats - 1
        at_start = (at_x == 0) & (at_y == 0)
        # A short line ends at any beat before the line's last, the frame's first one too.
        short_ok = ~at_line_end
        short = here & (kind == DEFECTS["short line"]) & short_ok
        long = here & (kind == DEFECTS["long line"]) & at_line_end
        early_sof = here & (kind == DEFECTS["early sof"]) & ~at_start
        self.malformed = ((kind == DEFECTS["short line"]) & short_ok
                          | (kind == DEFECTS["long line"]) & at_line_end
                          | (kind == DEFECTS["early sof"]) & ~at_start)
        self.pixels = free(m, 8 * lanes, "pixels")
        m.d.comb += [
            port.valid.eq(free(m, 1, "i_valid")),
            port.payload.pixels.as_value().eq(self.pixels),
            port.payload.sof.eq(((x == 0) & (y == 0)) | early_sof),
            port.payload.eol.eq((last_x | short) & ~long),
        ]
        self.taken = port.valid & port.ready & active
        # The counters step with each beat taken. An SOF inside a frame is taken only once the
        # broken frame is padded out; it then starts frame 1, whose second beat comes next.
        with m.If(self.taken):
            with m.If(early_sof):
                m.d.sync += [x.eq(1), y.eq(0), frame.eq(1)]
            with m.Elif(last_x & (y == height - 1)):
                m.d.sync += [x.eq(0), y.eq(0), frame.eq(Mux(frame == 3, 3, frame + 1))]
            with m.Elif(last_x):
                m.d.sync += [x.eq(0), y.eq(y + 1)]
            with m.Else():
                m.d.sync += x.eq(x + 1)


def assert_frames(m, valid, first, last, *, line_beats, height, name):
    """Assert that the beats on which ``valid`` is high form frames of ``line_beats`` x
    ``height`` beats, with ``first`` on each frame's first beat and ``last`` on each line's
    last beat, and nowhere else. Returns the beat's position in its frame, in beats."""
    x = Signal(range(line_beats), name=f"{name}_x")
    y = Signal(range(height), name=f"{name}_y")
    line_end = x == line_beats - 1
    frame_end = line_end & (y == height - 1)
    with m.If(valid):
        m.d.comb += [Assert(first == ((x == 0) & (y == 0))), Assert(last == line_end)]
        with m.If(frame_end):
            m.d.sync += [x.eq(0), y.eq(0)]
        with m.Elif(line_end):
            m.d.sync += [x.eq(0), y.eq(y + 1)]
        with m.Else():
            m.d.sync += x.eq(x + 1)
    return x, y


def assert_dense_frames(m, beat, valid, *, lanes, width, height):
    """Assert that the processor's dense beats ``beat`` on which ``valid`` is high form frames
    of ``width`` x ``height``: ``sof`` on lane 0 of each frame's first beat, ``eol`` on the
    last lane of each line's last beat, nowhere else. Returns how many there were, counted up
    to one more than a frame's ``width x height / lanes``, and the beat's position in its frame
    (in beats)."""
    with m.If(valid):
        m.d.comb += [Assert(~beat[lane].sof) for lane in range(1, lanes)]
        m.d.comb += [Assert(~beat[lane].eol) for lane in range(lanes - 1)]
    position = assert_frames(m, valid, beat[0].sof, beat[lanes - 1].eol,
                             line_beats=width // lanes, height=height, name="dense")
    beats = width * height // lanes
    count = Signal(range(beats + 2), name="dense_count")
    with m.If(valid & (count != beats + 1)):
        m.d.sync += count.eq(count + 1)
    return count, position


class FrameSyncUnderTest(Elaboratable):
    """A bench of FrameSync for ``max_width`` x ``max_height``, ``lanes`` and ``lag`` (a
    processor's), on frames of ``width`` x ``height``. ``dut`` replaces the stage (a test
    passes a broken one here). Subclasses say what the frames are and what is checked."""

    def __init__(self, *, max_width, max_height, lanes, lag, width, height, dut=None):
        self.lanes, self.width, self.height = lanes, width, height
        self.dut = dut if dut is not None else FrameSync(
            max_width=max_width, max_height=max_height, lag=lag, lanes=lanes)


class FrameSyncBench(FrameSyncUnderTest):
    """Conservation on FrameSync (see :class:`FrameSyncUnderTest`), with free stalls of the
    pipeline behind it."""

    def elaborate(self, platform):
        m = Module()
        m.submodules.dut = dut = self.dut
        lanes = self.lanes
        m.d.comb += Assume(~ResetSignal())     # resets are set 3's
        source = FrameSource(m, dut.i, lanes=lanes, width=self.width, height=self.height,
                             defects=True)
        m.d.comb += [
            dut.threshold.eq(free(m, 8, "threshold")),
            dut.width.eq(self.width),
            dut.height.eq(self.height),
            dut.o.ready.eq(free(m, 1, "advance")),
        ]
        tags = dut.o.payload.tags
        emitted = dut.o.valid & dut.o.ready & tags[0].emit
        with m.If(dut.o.valid):
            # The lanes of a beat are emitted together; only lane 0 has sof, the last eol.
            m.d.comb += [Assert(tags[lane].emit == tags[0].emit) for lane in range(lanes)]
            m.d.comb += [Assert(~tags[lane].sof) for lane in range(1, lanes)]
            m.d.comb += [Assert(~tags[lane].eol) for lane in range(lanes - 1)]
        assert_frames(m, emitted, tags[0].sof, tags[lanes - 1].eol,
                      line_beats=self.width // lanes, height=self.height, name="emitted")

        # The defect counted once: never more, and by the time frame 1 is under way.
        m.d.comb += Assert(dut.errors <= source.malformed)
        next_frame = Signal()
        with m.If((source.frame != 0) & source.taken):
            m.d.sync += next_frame.eq(1)
        with m.If(next_frame):
            m.d.comb += Assert(dut.errors == source.malformed)
        return m


class KeypointListBench(Elaboratable):
    """The keypoint list of ``score`` and ``lanes`` (for ``max_width`` x ``max_height``) on a
    free stream of dense beats: each frame starts with ``sof``, any beat may end it (``eof``),
    corners anywhere. ``dut`` replaces the list (a test passes a broken one here)."""

    def __init__(self, *, score, lanes, max_width, max_height, dut=None):
        self.dut = dut if dut is not None else KeypointList(
            score=score, lanes=lanes, max_width=max_width, max_height=max_height)

    def elaborate(self, platform):
        m = Module()
        m.submodules.dut = dut = self.dut
        beat = dut.i.payload
        m.d.comb += Assume(~ResetSignal())
        m.d.comb += [
            dut.i.valid.eq(free(m, 1, "i_valid")),
            beat.as_value().eq(free(m, len(beat.as_value()), "beat")),
            dut.o.ready.eq(free(m, 1, "o_ready")),
        ]
        # The processor works out any_corner as it queues a beat.
        m.d.comb += Assume(beat.any_corner == (Cat(pixel.corner for pixel in beat.pixels) != 0))
        # Frames: an SOF on the beat after an end beat (and on the first), nowhere else.
        starts = Signal(init=1)
        taken = dut.i.valid & dut.i.ready
        m.d.comb += Assume(beat.pixels[0].sof == starts)
        with m.If(taken):
            m.d.sync += starts.eq(beat.eof)
        # A beat offered stays offered, unchanged, until taken (the output queue's head).
        waiting = Signal()
        held = Signal.like(beat)
        m.d.sync += [waiting.eq(dut.i.valid & ~dut.i.ready), held.eq(beat)]
        with m.If(waiting):
            m.d.comb += [Assume(dut.i.valid), Assume(beat.as_value() == held.as_value())]

        # The corners taken in the frame so far, and the keypoints sent: queued per frame
        # until its end beat (the list holds at most one frame's end beat, and a frame's
        # corners may all be taken before the last frame's end beat has gone).
        count_shape = dut.o.payload.count.shape()
        corners = Signal(count_shape)
        sent = Signal(count_shape)
        beat_corners = sum(pixel.corner for pixel in beat.pixels)
        so_far = Mux(beat.pixels[0].sof, 0, corners) + beat_corners
        first, second = (Signal(count_shape, name=f"frame_corners{k}") for k in range(2))
        level = Signal(range(3))
        keypoint = dut.o.payload
        out = dut.o.valid & dut.o.ready
        end_sent = out & keypoint.end
        pushed = taken & beat.eof
        with m.If(taken):
            m.d.sync += corners.eq(so_far)
        with m.If(out):
            m.d.sync += sent.eq(Mux(keypoint.end, 0, sent + 1))
            m.d.comb += Assert(keypoint.count == sent)
        with m.If(end_sent):
            m.d.comb += [Assert(level != 0), Assert(keypoint.count == first)]
        with m.If(pushed):
            m.d.comb += Assert(level != 2)
        with m.If(pushed & ~end_sent):
            m.d.sync += level.eq(level + 1)
            with m.If(level == 0):
                m.d.sync += first.eq(so_far)
            with m.Else():
                m.d.sync += second.eq(so_far)
        with m.Elif(end_sent & ~pushed):
            m.d.sync += [first.eq(second), level.eq(level - 1)]
        with m.Elif(end_sent & pushed):
            m.d.sync += [first.eq(Mux(level == 1, so_far, second)), second.eq(so_far)]
        return m


class ProcessorFrameBench(Elaboratable):
    """The whole processor of ``config`` (without the keypoint list, whose counts are
    :class:`KeypointListBench`'s, and whose hold-ups would make the frame's time inexact) on
    one well-formed frame of ``width`` x ``height`` (any pixels, any threshold) sent without
    gaps and taken without stalls, from reset: its dense beats form that frame (``sof`` on
    lane 0 of the first beat, ``eol`` on the last lane of each line's last beat, nowhere
    else), and all ``width x height / lanes`` of them are out by ``config.cycles_per_frame``,
    none more. A bounded check of ``cycles_per_frame + 2`` steps reaches that cycle.

    With gaps and stalls free the check did not reach the end of the frame in 120 s (33 of
    its 44 steps; 39 with free gaps only), so they are left to FrameSync's bench and the
    stall rule. ``dut`` replaces the processor (a test passes a broken one here)."""

    def __init__(self, config, *, width, height, dut=None):
        if config.keypoints:
            raise ValueError("ProcessorFrameBench takes a processor without the keypoint "
                             "list (keypoints=False)")
        config.check_frame(width, height)
        self.config, self.width, self.height = config, width, height
        self.dut = dut if dut is not None else FastProcessor(config)

    def elaborate(self, platform):
        m = Module()
        m.submodules.dut = dut = self.dut
        lanes, width, height = self.config.lanes, self.width, self.height
        m.d.comb += Assume(~ResetSignal())
        source = FrameSource(m, dut.i, lanes=lanes, width=width, height=height, defects=False)
        m.d.comb += [
            # One frame without gaps, and nothing after it.
            Assume(dut.i.valid == (source.frame == 0)),
            dut.threshold.eq(free(m, 8, "threshold", constant=True)),
            dut.width.eq(width),
            dut.height.eq(height),
            dut.o.ready.eq(1),
        ]
        count, _ = assert_dense_frames(m, dut.o.payload, dut.o.valid & dut.o.ready,
                                       lanes=lanes, width=width, height=height)
        # The age counts from 0 in the reset's cycle; the frame's first beat goes in a cycle
        # after it.
        done = self.config.cycles_per_frame(width, height) + 1
        age = counting_up_to(m, done, "age")
        with m.If(age == done):
            m.d.comb += Assert(count == width * height // lanes)
        return m
