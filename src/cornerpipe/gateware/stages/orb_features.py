"""ORB features on the keypoint list: each keypoint's orientation bin and steered BRIEF
descriptor (:mod:`cornerpipe.orb`), from rings of the picture's rows kept beside the
pipeline."""

import numpy as np
from amaranth.hdl import Array, Cat, Const, Module, Mux, Signal, signed
from amaranth.lib import data, stream, wiring
from amaranth.lib.fifo import SyncFIFOBuffered
from amaranth.lib.memory import Memory
from amaranth.lib.wiring import In, Out

from ... import orb
from ..geometry import beats_behind
from ..layouts import PIXEL_BITS, beat_layout, orb_fields
from ..pipeline import DATA, delayed, pipelined_tree, times
from .orb_blur import OrbBlur

__all__ = ["OrbFeatures", "min_edge"]

_RADIUS = orb.PATCH_RADIUS
_REACH = orb.REACH
_SMOOTH_LINES = orb.BLUR_RADIUS
#: The bins of a quarter turn: bin k + BINS / 4 is bin k's pattern turned by 90 degrees,
#: exactly ((x, y) to (-y, x); checked where the pattern memory is made).
_QUARTER = orb.BINS // 4
_COORD = signed(6)
_PAIR = data.StructLayout({"xa": _COORD, "ya": _COORD, "xb": _COORD, "yb": _COORD})


def min_edge(lag):
    """The least edge the unit describes keypoints within (a smaller one is taken as this):
    the samples' reach and the blur's inside the picture, and the rows the rings keep from
    the output's SOF on (``lag`` lines behind the newest)."""
    return max(_REACH + orb.BLUR_RADIUS, _RADIUS + lag, _REACH - _SMOOTH_LINES + lag)


def _quarter_pattern():
    """The pattern memory's words: the pairs of the first quarter turn's bins, bin by bin,
    two to a word."""
    pattern = orb.ROTATED_PATTERN
    turned = np.stack([-pattern[:-_QUARTER, ..., 1], pattern[:-_QUARTER, ..., 0]], axis=-1)
    assert (pattern[_QUARTER:] == turned).all()
    pairs = [_PAIR.const({"xa": int(a[0]), "ya": int(a[1]), "xb": int(b[0]),
                          "yb": int(b[1])}).as_value().value
             for k in range(_QUARTER) for a, b in pattern[k]]
    return [first | second << _PAIR.size for first, second in zip(pairs[::2], pairs[1::2])]


def _word_and_lane(x, lanes):
    """The memory word of column ``x`` (words of ``lanes`` pixels) and its lane there."""
    shift = lanes.bit_length() - 1
    return x >> shift, (x[:shift] if shift else Const(0))


def _turn(x, y, quarter):
    """(x, y) turned by ``quarter`` quarter turns: (x, y) -> (-y, x) each."""
    return (Array([x, -y, -x, y])[quarter], Array([y, x, -y, -x])[quarter])


class _Ring(wiring.Component):
    """``rows`` memories of one picture row each (``depth`` words of ``lanes`` pixels), the
    rows in order round the ring, each with the tag (frame, row) of the row it holds. One
    write port (a word of the row ``bank`` at ``address``) and, per memory, a read port of
    its own address."""

    def __init__(self, *, rows, depth, lanes, tag_shape):
        self.rows, self.depth, self.lanes = rows, depth, lanes
        word = data.ArrayLayout(PIXEL_BITS, lanes)
        super().__init__({
            "write": In(1), "bank": In(range(rows)), "address": In(range(depth)),
            "word": In(word), "tag": In(tag_shape),
            "read_addresses": In(data.ArrayLayout(range(depth), rows)),
            "read_words": Out(data.ArrayLayout(word, rows)),
            "tags": Out(data.ArrayLayout(tag_shape, rows)),
        })

    def elaborate(self, platform):
        m = Module()
        for row in range(self.rows):
            m.submodules[f"row{row}"] = memory = Memory(
                shape=len(self.word.as_value()), depth=self.depth, init=[])
            writer = memory.write_port()
            reader = memory.read_port(transparent_for=())
            chosen = self.write & (self.bank == row)
            m.d.comb += [writer.addr.eq(self.address), writer.data.eq(self.word),
                         writer.en.eq(chosen), reader.addr.eq(self.read_addresses[row]),
                         self.read_words[row].eq(reader.data)]
            with m.If(chosen):
                m.d.sync += self.tags[row].eq(self.tag)
        return m


class _Writer:
    """The raster position of a stream's newest beat, counted from its output SOF tag (the
    beat whose output position is the frame's first: the newest then ``lag`` lines and
    ``lag_beats`` beats into the frame), and the ring bank of its row, one more at each line
    end, across frames too, so that the banks are overwritten in the order their rows came."""

    def __init__(self, m, name, *, valid, tags, lag, lag_beats, rows, max_width, max_height,
                 lanes):
        self.next_row = Signal(range(max_height + lag + 2), name=f"{name}_next_row")
        self.next_column = Signal(range(max_width // lanes + 1), name=f"{name}_next_column")
        self.next_bank = Signal(range(rows), name=f"{name}_next_bank")
        self.line_beats = Signal(range(max_width // lanes + 1), name=f"{name}_line_beats")
        self.frame = Signal(2, name=f"{name}_frame", init=3)
        self.sof = tags[0].sof & valid
        self.row = Mux(tags[0].sof, lag, self.next_row)
        self.column = Mux(tags[0].sof, lag_beats, self.next_column)
        self.bank = self.next_bank
        with m.If(valid):
            with m.If(tags[0].sof):
                m.d.sync += self.frame.eq(self.frame + 1)
            with m.If(tags[0].line_end):
                m.d.sync += [self.next_row.eq(self.row + 1), self.next_column.eq(0),
                             self.line_beats.eq(self.column + 1),
                             self.next_bank.eq(Mux(self.bank == rows - 1, 0, self.bank + 1))]
            with m.Else():
                m.d.sync += [self.next_row.eq(self.row), self.next_column.eq(self.column + 1)]


def _minus(bank, count, rows):
    """``bank`` - ``count`` round a ring of ``rows`` (``count`` at most ``rows``)."""
    return Mux(bank >= count, bank - count, bank + rows - count)


def _round(bank, rows):
    """``bank``, at least -``rows`` and below 2 ``rows``, round a ring of ``rows``."""
    return Mux(bank < 0, bank + rows, Mux(bank >= rows, bank - rows, bank))


class OrbFeatures(wiring.Component):
    """The ORB features of the keypoint list's keypoints (docs/spec.md, "ORB features"): the
    keypoints inside the frame's ``edge``, each with its orientation bin (``angle``) and its
    256-bit descriptor, in order, the frame's end beat after them with their count.

    Beside the pipeline it keeps two rings of the picture's rows, each memory a row: the
    front end's beats as they come, for the moments, and those beats smoothed by
    :class:`.orb_blur.OrbBlur`, for the samples. ``beats``, ``beats_valid`` and ``advance``
    are the front end's output and the pipeline's enable. A keypoint waits in a queue of
    ``queue_depth`` until the smoothed rows ``REACH`` below it have arrived; then the front
    takes its moments, a column of 31 rows a cycle, and its bin, from the 15 bin edges of an
    octant one a cycle, and hands it to the back, which takes its pairs two at a time
    (:class:`_Sampler`) while the front goes on with the next keypoint. The stream never
    waits for the unit: a keypoint that finds the queue full, or whose first rows the rings
    (``ring_rows`` rows each) have overwritten before its turn, is dropped and counted on
    ``dropped``.

    A frame's ``width``, ``height`` and ``edge`` are those of the cycle before ``start`` (an
    SOF taken by the front end), queued for at most ``frames`` frames until the frame's end
    beat leaves; ``room`` is low while the queue is full, and the next SOF must wait.
    """

    def __init__(self, keypoint_shape, *, lag, lag_beats, max_width, max_height, lanes=1,
                 ring_rows=48, queue_depth=256, frames=2):
        self.lag, self.lag_beats, self.lanes = lag, lag_beats, lanes
        self.max_width, self.max_height = max_width, max_height
        self.ring_rows, self.queue_depth, self.frames = ring_rows, queue_depth, frames
        self.keypoint_shape = keypoint_shape
        self.edge_least = min_edge(lag)
        if ring_rows < 2 * _REACH + 6 or ring_rows > 63:
            raise ValueError(f"ring_rows must be from {2 * _REACH + 6} to 63, not {ring_rows}")
        size = range(max(max_width, max_height) + 1)
        super().__init__({
            "beats": In(beat_layout(lanes)), "beats_valid": In(1), "advance": In(1),
            "i": In(stream.Signature(keypoint_shape)),
            "o": Out(stream.Signature(data.StructLayout(
                {**dict(keypoint_shape.members), **orb_fields()}))),
            "width": In(range(max_width + 1)), "height": In(range(max_height + 1)),
            "edge": In(size), "start": In(1), "room": Out(1),
            "dropped": Out(16),
        })

    def elaborate(self, platform):
        m = Module()
        lanes, rows = self.lanes, self.ring_rows
        depth = self.max_width // lanes
        tag_shape = data.StructLayout({"frame": 2, "row": range(-4, self.max_height + 64)})

        # The rings and their writers.
        m.submodules.blur = blur = OrbBlur(max_width=self.max_width, lanes=lanes)
        m.d.comb += [blur.i.valid.eq(self.beats_valid), blur.i.payload.eq(self.beats),
                     blur.o.ready.eq(self.advance)]
        m.submodules.unfiltered = unfiltered = _Ring(rows=rows, depth=depth, lanes=lanes,
                                                     tag_shape=tag_shape)
        m.submodules.smoothed = smoothed = _Ring(rows=rows, depth=depth, lanes=lanes,
                                                 tag_shape=tag_shape)
        geometry = dict(lag=self.lag, lag_beats=self.lag_beats, rows=rows,
                        max_width=self.max_width, max_height=self.max_height, lanes=lanes)
        fresh = _Writer(m, "unfiltered", valid=self.beats_valid & self.advance,
                        tags=self.beats.tags, **geometry)
        m.d.comb += [unfiltered.write.eq(self.beats_valid & self.advance),
                     unfiltered.bank.eq(fresh.bank), unfiltered.address.eq(fresh.column),
                     unfiltered.word.eq(self.beats.pixels),
                     unfiltered.tag.frame.eq(fresh.frame + fresh.sof),
                     unfiltered.tag.row.eq(fresh.row)]
        # A smoothed beat's pixels are 3 lines and blur_beats beats behind its own: the first
        # blur_beats beats of a line are the end of the line 4 above.
        blur_beats = beats_behind(_SMOOTH_LINES, lanes)
        late = _Writer(m, "smoothed", valid=blur.o.valid & self.advance,
                       tags=blur.o.payload.tags, **geometry)
        tail = late.column < blur_beats
        behind = Mux(tail, _SMOOTH_LINES + 1, _SMOOTH_LINES)
        m.d.comb += [smoothed.write.eq(blur.o.valid & self.advance),
                     smoothed.bank.eq(_minus(late.bank, behind, rows)),
                     smoothed.address.eq(Mux(tail, late.line_beats, 0) + late.column
                                         - blur_beats),
                     smoothed.word.eq(blur.o.payload.pixels),
                     smoothed.tag.frame.eq(late.frame + late.sof),
                     smoothed.tag.row.eq(late.row - behind)]
        # The last smoothed row complete, and the frame the smoothed writer is in.
        done_row = Signal(range(-8, self.max_height + 64))
        with m.If(blur.o.valid & self.advance):
            with m.If(late.sof):
                m.d.sync += done_row.eq(self.lag - _SMOOTH_LINES - 2)
            with m.Elif(late.column == blur_beats):
                m.d.sync += done_row.eq(late.row - _SMOOTH_LINES - 1)
        # Each frame's banks of its first rows (the output SOF's), by frame.
        unfiltered_base = Array(Signal(range(rows), name=f"unfiltered_base{k}") for k in range(4))
        smoothed_base = Array(Signal(range(rows), name=f"smoothed_base{k}") for k in range(4))
        with m.If(fresh.sof):
            m.d.sync += unfiltered_base[(fresh.frame + 1)[:2]].eq(fresh.bank)
        with m.If(late.sof):
            m.d.sync += smoothed_base[(late.frame + 1)[:2]].eq(
                _minus(late.bank, _SMOOTH_LINES, rows))

        # Each frame's settings, queued from its SOF until its end beat has left.
        settings = data.StructLayout({"width": range(self.max_width + 1),
                                      "height": range(self.max_height + 1),
                                      "edge": len(self.edge)})
        before = Signal(settings)
        m.d.sync += before.eq(Cat(self.width, self.height,
                                  Mux(self.edge < self.edge_least, self.edge_least, self.edge)))
        m.submodules.settings = queue = SyncFIFOBuffered(width=settings.size, depth=self.frames)
        frame_settings = Signal(settings)
        m.d.comb += [queue.w_en.eq(self.start), queue.w_data.eq(before),
                     self.room.eq(queue.w_rdy), frame_settings.eq(queue.r_data)]

        m.submodules.keypoints = keypoints = SyncFIFOBuffered(
            width=len(self.i.payload.as_value()), depth=self.queue_depth)
        # The keypoints are never held back: the rows they wait for come only while the
        # pipeline moves on. One that finds the queue full is dropped; the queue keeps room
        # for the end beats of the frames in flight.
        fits = self.i.payload.end | (keypoints.w_level < self.queue_depth - self.frames)
        m.d.comb += [keypoints.w_en.eq(self.i.valid & fits), keypoints.w_data.eq(self.i.payload),
                     self.i.ready.eq(1)]
        lost = Signal()
        m.d.comb += lost.eq(self.i.valid & ~fits)

        # The front takes a keypoint from the queue, finds its rows, waits for them and
        # takes its moments and bin; then hands it to the back, which takes its pairs,
        # checks its rows and sends it out, while the front goes on with the next.
        head = Signal(self.keypoint_shape)
        frame = Signal(2)                         # of the keypoints the front takes
        # The bank of the keypoint's row less the patch's radius, in each ring; its reach.
        offset = Signal(range(self.max_height + 1), **DATA)
        step = Signal(range(16))
        fresh_top = Signal(range(rows), **DATA)
        smooth_top = Signal(range(rows), **DATA)
        edge = frame_settings.edge
        inside = ((head.x >= edge) & (head.y >= edge)
                  & (head.x + edge < frame_settings.width)
                  & (head.y + edge < frame_settings.height))
        moments = _Moments(m, self, unfiltered, head, fresh_top)
        turned_bin = Signal(range(orb.BINS))
        bins = _AngleBin(m, moments.m01, moments.m10, turned_bin)
        ahead = Signal(2)
        m.d.comb += ahead.eq(late.frame - frame)

        back = Signal(self.keypoint_shape)
        back_frame = Signal(2)
        back_fresh_top = Signal(range(rows), **DATA)
        back_smooth_top = Signal(range(rows), **DATA)
        back_bin = Signal(range(orb.BINS))
        listed = Signal.like(head.count)         # keypoints out in the back's frame
        descriptor = Signal(256)
        sampler = _Sampler(m, self, smoothed, back, back_smooth_top, back_bin, descriptor)
        hand, back_idle = Signal(), Signal()
        with m.If(hand):
            m.d.sync += [back.eq(head), back_frame.eq(frame), back_fresh_top.eq(fresh_top),
                         back_smooth_top.eq(smooth_top), back_bin.eq(turned_bin)]

        def intact(keypoint, frame, fresh_top, smooth_top):
            """Whether the keypoint's first rows (the first overwritten) still hold it: the
            rings overwrite rows in the order they came."""
            fresh_tag, smooth_tag = unfiltered.tags[fresh_top], smoothed.tags[smooth_top]
            return ((fresh_tag.frame == frame) & (fresh_tag.row == keypoint.y - _RADIUS)
                    & (smooth_tag.frame == frame) & (smooth_tag.row == keypoint.y - _REACH))

        overwritten, gone = Signal(), Signal()
        with m.FSM(name="front"):
            with m.State("take"):
                with m.If(keypoints.r_rdy):
                    m.d.comb += keypoints.r_en.eq(1)
                    m.d.sync += head.eq(keypoints.r_data)
                    m.next = "place"
            with m.State("place"):
                m.d.sync += [offset.eq(head.y - _RADIUS - self.lag), step.eq(
                    (self.max_height // rows).bit_length())]
                with m.If(head.end):
                    m.next = "hand"
                with m.Elif(inside):
                    m.next = "reduce"
                with m.Else():
                    m.next = "take"
            with m.State("reduce"):
                # offset mod rows, by subtracting rows * 2 ** step for step down to 0.
                with m.If(offset >= (Const(rows) << step)):
                    m.d.sync += offset.eq(offset - (Const(rows) << step))
                m.d.sync += step.eq(step - 1)
                with m.If(step == 0):
                    m.next = "banks"
            with m.State("banks"):
                for base, top in ((unfiltered_base, fresh_top), (smoothed_base, smooth_top)):
                    m.d.sync += top.eq(_round(base[frame] + offset[:6], rows))
                m.next = "wait"
            with m.State("wait"):
                # A keypoint whose first rows are gone already is dropped at once.
                with m.If(~intact(head, frame, fresh_top, smooth_top)):
                    m.d.comb += gone.eq(1)
                    m.next = "take"
                with m.Elif(((ahead == 0) & (done_row >= head.y + _REACH))
                            | (ahead == 1) | (ahead == 2)):
                    m.d.comb += moments.start.eq(1)
                    m.next = "moments"
            with m.State("moments"):
                with m.If(moments.done):
                    m.d.comb += bins.start.eq(1)
                    m.next = "bin"
            with m.State("bin"):
                with m.If(bins.done):
                    m.next = "hand"
            with m.State("hand"):
                with m.If(back_idle):
                    m.d.comb += hand.eq(1)
                    with m.If(head.end):
                        # The frame's settings are the front's: the next frame's are due.
                        m.d.comb += queue.r_en.eq(1)
                        m.d.sync += frame.eq(frame + 1)
                    m.next = "take"
        with m.FSM(name="back"):
            with m.State("idle"):
                m.d.comb += back_idle.eq(1)
                with m.If(hand):
                    m.next = "begin"
            with m.State("begin"):
                with m.If(back.end):
                    m.next = "emit"
                with m.Else():
                    m.d.comb += sampler.start.eq(1)
                    m.next = "sample"
            with m.State("sample"):
                with m.If(sampler.done):
                    m.next = "verify"
            with m.State("verify"):
                with m.If(intact(back, back_frame, back_fresh_top, back_smooth_top)):
                    m.next = "emit"
                with m.Else():
                    m.d.comb += overwritten.eq(1)
                    m.next = "idle"
            with m.State("emit"):
                m.d.comb += self.o.valid.eq(1)
                with m.If(self.o.ready):
                    m.d.sync += listed.eq(Mux(back.end, 0, listed + 1))
                    m.next = "idle"
        m.d.sync += self.dropped.eq(self.dropped + lost + gone + overwritten)
        m.d.comb += [
            *(self.o.payload[name].eq(back[name]) for name in self.keypoint_shape.members),
            self.o.payload.count.eq(listed),
            self.o.payload.angle.eq(Mux(back.end, 0, back_bin)),
            self.o.payload.descriptor.eq(Mux(back.end, 0, descriptor)),
        ]
        return m


class _Moments:
    """m01 and m10 of the keypoint ``head`` from the unfiltered ring: a column of the patch's
    31 rows each cycle (``top``, the bank of its first row), its pixels in the patch summed
    plain and weighted by their row, then the column's sum weighted by its column."""

    def __init__(self, m, unit, ring, head, top):
        lanes, rows = unit.lanes, unit.ring_rows
        span = 2 * _RADIUS + 1
        self.start, self.done = Signal(), Signal()
        bits = orb.MAX_MOMENT.bit_length() + 1
        self.m01 = Signal(signed(bits), name="m01")
        self.m10 = Signal(signed(bits), name="m10")
        column = Signal(range(span + 1))
        issuing = Signal()
        with m.If(self.start):
            m.d.sync += [column.eq(0), issuing.eq(1), self.m01.eq(0), self.m10.eq(0)]
        with m.Elif(issuing):
            m.d.sync += [column.eq(column + 1), issuing.eq(column != span - 1)]
        word, lane = _word_and_lane(head.x - _RADIUS + column, lanes)
        for bank in range(rows):
            m.d.comb += ring.read_addresses[bank].eq(word)
        # The words arrive a cycle later: each bank's pixel of the column, then the patch's
        # rows in order from the top (the ring turned by ``top``).
        lane = delayed(m, lane, 1, "moments_lane")
        valid = delayed(m, issuing, 1, "moments_read")
        u = delayed(m, column, 1, "moments_column")
        # The ring's words into registers first (ECP5's block RAMs deliver late), then
        # turned.
        pixels = Signal(rows * PIXEL_BITS, **DATA)
        m.d.sync += pixels.eq(Cat(ring.read_words[bank].as_value().word_select(lane, PIXEL_BITS)
                                  for bank in range(rows)))
        turned = Signal(span * PIXEL_BITS, **DATA)
        m.d.sync += turned.eq(Cat(pixels, pixels).as_unsigned() >> (top * PIXEL_BITS))
        valid, u = delayed(m, valid, 2, "moments_turned"), delayed(m, u, 2, "moments_u")
        # The column's pixels in the patch, in registers; then its sum, and the sum of
        # v (I(v) - I(-v)) over its rows, each constant v a sum of shifts.
        masked = []
        for index in range(span):
            half = orb.PATCH_ROWS[abs(index - _RADIUS)]
            pixel = Signal(PIXEL_BITS, name=f"moments_pixel{index}", **DATA)
            m.d.sync += pixel.eq(Mux((u >= _RADIUS - half) & (u <= _RADIUS + half),
                                     turned[index * PIXEL_BITS:(index + 1) * PIXEL_BITS], 0))
            masked.append(pixel)
        valid, u = delayed(m, valid, 1, "moments_masked"), delayed(m, u, 1, "moments_mu")
        weighted = [times(masked[_RADIUS + v] - masked[_RADIUS - v], v)
                    for v in range(1, _RADIUS + 1)]
        plain_sum, levels = pipelined_tree(m, masked, lambda a, b: a + b, "moments_plain")
        row_sum, row_levels = pipelined_tree(m, weighted, lambda a, b: a + b, "moments_rows")
        valid, u = delayed(m, valid, levels, "moments_sums"), delayed(m, u, levels, "moments_su")
        # m10's term, u times the column's sum, a cycle of its own.
        term = Signal(signed(len(self.m10)), **DATA)
        m.d.sync += term.eq((Cat(u, 0).as_signed() - _RADIUS) * plain_sum)
        row_sum = delayed(m, row_sum, levels - row_levels + 1, "moments_row_sum", **DATA)
        valid, u = delayed(m, valid, 1, "moments_term"), delayed(m, u, 1, "moments_tu")
        with m.If(valid):
            m.d.sync += [self.m01.eq(self.m01 + row_sum), self.m10.eq(self.m10 + term)]
        m.d.comb += self.done.eq(delayed(m, valid & (u == span - 1), 1, "moments_done"))


class _AngleBin:
    """The bin of (m10, m01) as :func:`cornerpipe.orb.angle_bin` finds it: turned into the
    first quadrant, then the bin edges of its octant counted one a cycle (each a
    cross-multiplication with the edge's fraction, a cycle to multiply and one to compare)."""

    def __init__(self, m, m01, m10, result):
        self.start, self.done = Signal(), Signal()
        bits = len(m10)
        quadrant = Signal(2)
        m.d.comb += quadrant.eq(Mux(m01 >= 0, Mux(m10 > 0, 0, Mux(m01 > 0, 1, 2)),
                                    Mux(m10 < 0, 2, 3)))
        turned_x = Array([m10, m01, -m10, -m01])[quadrant]
        turned_y = Array([m01, -m10, -m01, m10])[quadrant]
        lower = Signal()
        p, q = Signal(bits, **DATA), Signal(bits, **DATA)
        zero = Signal()
        fractions = orb.EDGE_FRACTIONS
        edge = Signal(range(len(fractions) + 1))
        running = Signal()
        steps = Signal(range(len(fractions) + 1))
        kept_quadrant = Signal(2)
        with m.If(self.start):
            is_lower = (turned_y < turned_x) | ((turned_y == turned_x) & ~quadrant[0])
            m.d.sync += [
                lower.eq(is_lower), zero.eq((m10 == 0) & (m01 == 0)),
                p.eq(Mux(is_lower, turned_y, turned_x)), q.eq(Mux(is_lower, turned_x, turned_y)),
                edge.eq(0), running.eq(1), steps.eq(0), kept_quadrant.eq(quadrant),
            ]
        numerators = Array(Const(f.numerator) for f in fractions)
        denominators = Array(Const(f.denominator) for f in fractions)
        scaled_p = Signal(2 * bits + 24, **DATA)
        scaled_q = Signal(2 * bits + 24, **DATA)
        measured = Signal()
        with m.If(running):
            m.d.sync += [scaled_p.eq(p * denominators[edge]), scaled_q.eq(q * numerators[edge]),
                         edge.eq(edge + 1), running.eq(edge != len(fractions) - 1)]
        m.d.sync += measured.eq(running)
        with m.If(measured):
            m.d.sync += steps.eq(steps + Mux(lower, scaled_p >= scaled_q, scaled_p <= scaled_q))
        finished = Signal()
        m.d.sync += finished.eq(measured & ~running)
        with m.If(finished):
            octant_bin = Mux(lower, steps, orb.OCTANT_BINS + steps)
            m.d.sync += result.eq(Mux(zero, 0, 2 * orb.OCTANT_BINS * kept_quadrant + octant_bin))
        m.d.comb += self.done.eq(delayed(m, finished, 1, "bin_done"))


class _Sampler:
    """The 256 comparisons of the keypoint's pattern, turned to its bin, on the smoothed
    ring (``top``, the bank of the patch's first row, REACH above the keypoint's): the pairs
    two at a time from the pattern memory, both in one cycle where their four points need no
    bank at two words, else one after the other, and a pair whose two points need one bank
    at two words over two cycles (the first point kept); each result shifted into
    ``descriptor`` from the top, in order.

    A pipeline that moves on as each group of two pairs is done: the pattern memory's read,
    a register of its word, the group's four points (memory word, lane and bank, each bank
    also decoded) in registers, then the reads, their addresses in registers; the ring's
    words come back into registers, the samples too, and are compared a cycle later."""

    def __init__(self, m, unit, ring, head, top, angle, descriptor):
        lanes, rows = unit.lanes, unit.ring_rows
        groups = len(orb.PATTERN) // 2
        self.start, self.done = Signal(), Signal()
        m.submodules.pattern = pattern = Memory(
            shape=2 * _PAIR.size, depth=_QUARTER * groups, init=_quarter_pattern())
        reader = pattern.read_port(transparent_for=())
        fetch = Signal(range(groups + 1), init=groups)   # the next group to read
        centre = Signal(range(rows), **DATA)             # the keypoint row's bank
        with m.If(self.start):
            m.d.sync += [fetch.eq(0), centre.eq(
                _round(top + _REACH, rows))]
        # The pipeline in front of the reads moves on when the group in ``current`` is done
        # or there is none.
        advance, finishing, loaded = Signal(), Signal(), Signal()
        fetching = fetch < groups
        in_port, in_word = Signal(), Signal()
        word = Signal(2 * _PAIR.size, **DATA)
        point = data.StructLayout({"word": range(unit.max_width // lanes),
                                   "lane": max(1, (lanes - 1).bit_length()), "bank": 6})
        current = Signal(data.ArrayLayout(point, 4), **DATA)
        decoded = Signal(data.ArrayLayout(rows, 4), **DATA)   # each point's bank, one-hot
        quarter = angle[-2:]
        m.d.comb += [advance.eq(finishing | ~loaded),
                     reader.addr.eq(angle[:-2] * groups + fetch), reader.en.eq(advance)]
        with m.If(self.start):
            m.d.sync += [in_port.eq(0), in_word.eq(0), loaded.eq(0)]
        with m.Elif(advance):
            m.d.sync += [in_port.eq(fetching), fetch.eq(fetch + fetching),
                         in_word.eq(in_port), word.eq(reader.data), loaded.eq(in_word)]
            for index in range(4):
                pair = data.View(_PAIR, word[index // 2 * _PAIR.size:][:_PAIR.size])
                name = "ab"[index % 2]
                dx, dy = _turn(getattr(pair, f"x{name}"), getattr(pair, f"y{name}"), quarter)
                bank = _round(centre + dy, rows)
                column, lane = _word_and_lane(head.x + dx, lanes)
                m.d.sync += [current[index].word.eq(column), current[index].lane.eq(lane),
                             current[index].bank.eq(bank[:6]),
                             decoded[index].eq(Const(1, rows) << bank[:6])]
        a0, b0, a1, b1 = current

        def clash(p, q):   # one bank, two words
            return (p.bank == q.bank) & (p.word != q.word)
        split0, split1 = clash(a0, b0), clash(a1, b1)
        across = clash(a0, a1) | clash(a0, b1) | clash(b0, a1) | clash(b0, b1)
        # Where in its group the sampler is: both pairs ahead (0), the first pair's second
        # point (1), the second pair ahead (2), its second point (3).
        phase = Signal(2)
        with m.If(self.start):
            m.d.sync += phase.eq(0)
        # This cycle's reads (a subset of the four points, first ones first), what the data
        # then do: keep a first point (1: a0, 2: a1), and the results (0, 1 or 2) and whether
        # the first compares the kept point.
        reads = Signal(4)
        keep = Signal(2)
        results = Signal(2)
        kept_first = Signal()
        second_pair = Signal()     # the first result is the second pair's
        with m.If(loaded):
            with m.Switch(phase):
                with m.Case(0):
                    with m.If(~split0 & ~split1 & ~across):
                        m.d.comb += [reads.eq(0b1111), results.eq(2), finishing.eq(1)]
                    with m.Elif(split0):
                        m.d.comb += [reads.eq(0b0001), keep.eq(1)]
                        m.d.sync += phase.eq(1)
                    with m.Else():
                        m.d.comb += [reads.eq(0b0011), results.eq(1)]
                        m.d.sync += phase.eq(2)
                with m.Case(1):
                    m.d.comb += [reads.eq(0b0010), results.eq(1), kept_first.eq(1)]
                    m.d.sync += phase.eq(2)
                with m.Case(2):
                    with m.If(split1):
                        m.d.comb += [reads.eq(0b0100), keep.eq(2)]
                        m.d.sync += phase.eq(3)
                    with m.Else():
                        m.d.comb += [reads.eq(0b1100), results.eq(1), second_pair.eq(1),
                                     finishing.eq(1)]
                with m.Case(3):
                    m.d.comb += [reads.eq(0b1000), results.eq(1), second_pair.eq(1),
                                 kept_first.eq(1), finishing.eq(1)]
        with m.If(finishing):
            m.d.sync += phase.eq(0)
        # The ring's addresses from registers (the decision of a cycle's reads runs long); its
        # words a cycle later, into registers; the four samples from them into registers;
        # then the comparisons, or the first point kept for the next.
        for bank in range(rows):
            address = a0.word
            for index in reversed(range(4)):
                address = Mux(reads[index] & decoded[index][bank], current[index].word, address)
            m.d.sync += ring.read_addresses[bank].eq(address)
        words = Signal.like(ring.read_words, **DATA)
        m.d.sync += words.eq(ring.read_words)
        chosen = [delayed(m, Cat(point.bank, point.lane), 3, f"sample_{name}", **DATA)
                  for point, name in zip(current, ("a0", "b0", "a1", "b1"))]
        samples = []
        for index, choice in enumerate(chosen):
            sample = Signal(PIXEL_BITS, name=f"sample{index}", **DATA)
            pixels = Array(words[bank].as_value() for bank in range(rows))[choice[:6]]
            m.d.sync += sample.eq(pixels.word_select(choice[6:], PIXEL_BITS) if lanes > 1
                                  else pixels[:PIXEL_BITS])
            samples.append(sample)
        s_a0, s_b0, s_a1, s_b1 = samples
        keep_d, results_d, kept_first_d, second_pair_d = (
            delayed(m, value, 4, f"sample_{name}") for value, name in
            ((keep, "keep"), (results, "results"), (kept_first, "kept_first"),
             (second_pair, "second_pair")))
        kept = Signal(PIXEL_BITS, **DATA)
        with m.If(keep_d == 1):
            m.d.sync += kept.eq(s_a0)
        with m.If(keep_d == 2):
            m.d.sync += kept.eq(s_a1)
        first = Mux(kept_first_d, kept, Mux(second_pair_d, s_a1, s_a0)) \
            < Mux(second_pair_d, s_b1, s_b0)
        bits = Signal(range(len(orb.PATTERN) + 1))
        with m.If(self.start):
            m.d.sync += bits.eq(0)
        with m.If(results_d == 1):
            m.d.sync += [descriptor.eq(Cat(descriptor[1:], first)), bits.eq(bits + 1)]
        with m.If(results_d == 2):
            m.d.sync += [descriptor.eq(Cat(descriptor[2:], first, s_a1 < s_b1)),
                         bits.eq(bits + 2)]
        m.d.comb += self.done.eq(bits == len(orb.PATTERN))
