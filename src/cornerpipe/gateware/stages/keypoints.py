"""The keypoint list: the corners of the dense output stream as (x, y, score) beats."""

from amaranth.hdl import Cat, Module, Mux, Signal
from amaranth.lib import data, stream, wiring
from amaranth.lib.wiring import In, Out

from ..layouts import keypoint_layout, queued_layout

__all__ = ["KeypointList"]


class KeypointList(wiring.Component):
    """Turns dense output beats into one keypoint beat per surviving corner, in raster order,
    and one end beat per frame carrying the frame's keypoint count.

    A beat with corners (or the frame's last beat) is taken in once the previous one's
    keypoints are all out; its corners then leave one per cycle, lowest lane first. Beats
    without corners pass meanwhile. A beat with corners that comes while the list is still
    busy, and a stalled keypoint reader, hold the dense stream back: nothing is dropped, the
    processor's input waits instead.

    The position is counted here from the beats' ``sof`` and ``eol`` flags. With ``harris``
    each keypoint carries its lane's Harris sums from the beat as well.
    """

    def __init__(self, *, score, lanes, max_width, max_height, harris=False):
        self.lanes = lanes
        self.harris = harris
        super().__init__({
            "i": In(stream.Signature(queued_layout(score, lanes, harris))),
            "o": Out(stream.Signature(keypoint_layout(score, max_width=max_width,
                                                      max_height=max_height, harris=harris))),
        })

    def elaborate(self, platform):
        m = Module()
        lanes = self.lanes
        lane_bits = (lanes - 1).bit_length()

        # The beat being listed: its corners not yet sent, its scores and position.
        pending = Signal(lanes)
        scores = Signal(data.ArrayLayout(len(self.o.payload.score), lanes))
        beat_x = Signal(len(self.o.payload.x) - lane_bits or 1)
        beat_y = Signal.like(self.o.payload.y)
        end_pending = Signal()       # the frame's end beat is still to go
        count = Signal.like(self.o.payload.count)
        # The position of the beat taken last, listed or not, and whether it ended its line.
        position_x = Signal.like(beat_x)
        position_y = Signal.like(beat_y)
        line_ended = Signal()

        # pending != 0, kept in a register of its own: with many lanes the OR of the pending
        # bits, then the handshake with the keypoint queue, then the enables of the scores'
        # registers was the critical path (8 lanes on ECP5).
        has_corners = Signal()

        lowest = Signal(range(lanes) if lanes > 1 else 1)   # the lowest pending lane
        for lane in reversed(range(lanes)):
            with m.If(pending[lane]):
                m.d.comb += lowest.eq(lane)
        m.d.comb += [
            self.o.valid.eq(has_corners | end_pending),
            self.o.payload.x.eq(Cat(lowest[:lane_bits], beat_x) if lane_bits else beat_x),
            self.o.payload.y.eq(beat_y),
            self.o.payload.score.eq(Mux(has_corners, scores[lowest], 0)),
            self.o.payload.count.eq(count),
            self.o.payload.end.eq(~has_corners),
        ]
        if self.harris:
            sums = Signal.like(self.i.payload.harris)
            m.d.comb += self.o.payload.harris.eq(Mux(has_corners, sums[lowest], 0))

        sent = self.o.valid & self.o.ready
        # The pending corners after the lowest is sent, kept in a register beside them, and
        # has_corners, which follows pending != 0: each is worked out from registers (or from
        # the queue's head, any_corner too) for each way pending can go, and only the choice
        # between them waits for the handshakes. Clearing the lowest bit, then testing the
        # rest, then choosing was the critical path at 8 lanes on the ECP5 (5.5 ns). All hold
        # while pending does, so that a keypoint that waits stays the same even where the
        # queue's flag or the rest disagrees with its corners (states the proofs start from,
        # never reached).
        rest = Signal.like(pending)

        def without_lowest(bits):
            return bits & (bits - 1)

        # Nothing to send: ~has_corners & ~end_pending, kept in a register of its own, since
        # the input's ready, and with it the keypoint queue's read enable, wait for it
        # (with one gate more, this was the critical path at 8 lanes on the ECP5: 5.0 ns).
        # Worked out again from those registers whenever they hold, not held itself, so that
        # it never stays out of step with them (the proofs start from such states).
        idle = Signal(init=1)
        m.d.sync += idle.eq(~has_corners & ~end_pending)

        with m.If(sent):
            m.d.sync += [pending.eq(rest), rest.eq(without_lowest(rest)),
                         has_corners.eq(rest != 0), count.eq(count + 1),
                         idle.eq((rest == 0) & ~(has_corners & end_pending))]
            with m.If(~has_corners):     # the end beat
                m.d.sync += [end_pending.eq(0), count.eq(0)]

        # A beat without corners that does not end the frame only moves the position on, so
        # it is taken at any time; a beat to list is taken once the last one is listed
        # completely, a cycle after its last keypoint left. The ready thus depends on
        # registers only (this list's state and the queue's head), never on the keypoint
        # reader's ready: no logic path runs from it into the keypoint queue.
        beat = self.i.payload
        corners = Cat(pixel.corner for pixel in beat.pixels)
        to_list = beat.any_corner | beat.eof
        m.d.comb += self.i.ready.eq(idle | ~to_list)

        x = Signal.like(position_x)
        y = Signal.like(position_y)
        with m.If(beat.pixels[0].sof):
            m.d.comb += [x.eq(0), y.eq(0)]
        with m.Elif(line_ended):
            m.d.comb += [x.eq(0), y.eq(position_y + 1)]
        with m.Else():
            m.d.comb += [x.eq(position_x + 1), y.eq(position_y)]
        with m.If(self.i.valid & self.i.ready):
            m.d.sync += [position_x.eq(x), position_y.eq(y),
                         line_ended.eq(beat.pixels[lanes - 1].eol)]
            with m.If(to_list):
                m.d.sync += [pending.eq(corners), rest.eq(without_lowest(corners)),
                             has_corners.eq(beat.any_corner), idle.eq(0),
                             scores.eq(Cat(pixel.score for pixel in beat.pixels)),
                             end_pending.eq(beat.eof), beat_x.eq(x), beat_y.eq(y)]
                if self.harris:
                    m.d.sync += sums.eq(beat.harris)
        return m
