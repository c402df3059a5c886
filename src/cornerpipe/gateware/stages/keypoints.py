"""The keypoint list: the corners of the dense output stream as (x, y, score) beats."""

from amaranth.hdl import Cat, Module, Mux, Signal
from amaranth.lib import data, stream, wiring
from amaranth.lib.wiring import In, Out

from ..layouts import dense_layout, keypoint_layout

__all__ = ["KeypointList", "queued_layout"]


def queued_layout(score, lanes):
    """A dense output beat as it waits in the output queue: the lanes, whether the beat ends
    its frame, and whether any of its lanes is a corner (worked out before the queue, so that
    the keypoint list's decisions on the queue's head wait for no OR of the lanes)."""
    return data.StructLayout({"pixels": dense_layout(score, lanes), "eof": 1, "any_corner": 1})


class KeypointList(wiring.Component):
    """Turns dense output beats into one keypoint beat per surviving corner, in raster order,
    and one end beat per frame carrying the frame's keypoint count.

    A beat with corners (or the frame's last beat) is taken in once the previous one's
    keypoints are all out; its corners then leave one per cycle, lowest lane first. Beats
    without corners pass meanwhile. A beat with corners that comes while the list is still
    busy, and a stalled keypoint reader, hold the dense stream back: nothing is dropped, the
    processor's input waits instead.

    The position is counted here from the beats' ``sof`` and ``eol`` flags.
    """

    def __init__(self, *, score, lanes, max_width, max_height):
        self.lanes = lanes
        super().__init__({
            "i": In(stream.Signature(queued_layout(score, lanes))),
            "o": Out(stream.Signature(keypoint_layout(score, max_width=max_width,
                                                      max_height=max_height))),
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
        # bits, then the handshake through the fork, then the enables of the scores'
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

        sent = self.o.valid & self.o.ready
        next_pending = Signal.like(pending)
        # has_corners follows next_pending != 0, worked out for each way next_pending can go,
        # from registers and the queue's any_corner: only the choice between them waits for
        # the handshakes. It holds while pending does, so that a keypoint that waits stays
        # the same even where the queue's flag disagreed with its corners (a state the proofs
        # start from, never reached).
        next_has_corners = Signal()
        after_lowest = pending & (pending - 1)                     # the lowest bit cleared
        m.d.comb += [next_pending.eq(pending), next_has_corners.eq(has_corners)]
        with m.If(sent):
            m.d.comb += [next_pending.eq(after_lowest), next_has_corners.eq(after_lowest != 0)]
            m.d.sync += count.eq(count + 1)
            with m.If(~has_corners):     # the end beat
                m.d.sync += [end_pending.eq(0), count.eq(0)]
        m.d.sync += [pending.eq(next_pending), has_corners.eq(next_has_corners)]

        # A beat without corners that does not end the frame only moves the position on, so
        # it is taken at any time; a beat to list is taken once the last one is listed
        # completely, a cycle after its last keypoint left. The ready thus depends on
        # registers only (this list's state and the queue's head), never on the keypoint
        # reader's ready: no logic path runs from it through the fork into the output queue.
        beat = self.i.payload
        corners = Cat(pixel.corner for pixel in beat.pixels)
        to_list = beat.any_corner | beat.eof
        idle = ~has_corners & ~end_pending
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
                m.d.comb += [next_pending.eq(corners), next_has_corners.eq(beat.any_corner)]
                m.d.sync += [scores.eq(Cat(pixel.score for pixel in beat.pixels)),
                             end_pending.eq(beat.eof), beat_x.eq(x), beat_y.eq(y)]
        return m
