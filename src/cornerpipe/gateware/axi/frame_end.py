"""When a frame's end beat may leave the keypoint stream: once its dense beats have all left."""

from amaranth.hdl import Module, Signal
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

__all__ = ["FrameEnd"]


class FrameEnd(wiring.Component):
    """``done``: the frame whose end beat is next on the keypoint stream has had its last dense
    beat taken, so the end beat (and with it frame_done) may leave.

    The processor's keypoint list sends a frame's end beat once the frame's last beat has gone
    into the dense stream's queue, which may still hold the frame's tail: while it does, the
    dense stream is valid. ``started`` counts the frames whose first dense beat (SOF) has been
    taken and whose end beat has not: with none, the frame's dense beats have not begun to
    leave; with one, a dense beat waiting is of this frame unless it is the next frame's SOF;
    with more, the next frame's SOF was taken, so this one is out. (Waiting for an empty dense
    queue instead would hold the end beat, and a reader that takes the next frame's dense
    beats only after frame_done, for ever.)

    ``done`` is a register, worked out in the cycle before from that cycle's inputs and
    ``started`` as it will be, and cautious: with one frame started and not ended, it is 0
    after a cycle in which the dense stream offered a beat of that frame, taken or not (what
    it offers next is not known yet), so an end beat may wait a cycle more than it must.
    Combinational, the dense queue's output (a block RAM's on iCE40) ran through it into the
    keypoint handshake and the keypoint list's enables, the IP's critical path on the iCE40
    (docs/ip.md). The register needs the frame's tail to show on the
    dense stream a cycle before the end beat is offered: the keypoint list reads the frame's
    last beat from a queue like the dense stream's, written in the same cycle, and sends the
    end beat a cycle after it reads it. ``done`` reads neither the dense stream's ready nor
    the count with this cycle's SOF in it: with one frame started, an SOF offered, taken or
    not, already shows that the frame's dense beats are out. Worked out from the count with
    the SOF in it, the block RAM's SOF went through that sum and its comparisons, again the
    IP's critical path on the iCE40.

    Ports: ``dense_valid`` and ``dense_sof``, the dense stream's valid and the SOF of the beat
    it offers; ``dense_taken``, a dense beat is taken; ``end_taken``, an end beat is taken
    (only while ``done``). ``frames`` is how many frames can be between their first dense beat
    and their end beat. Latency: ``done`` follows the inputs a cycle late.
    """

    def __init__(self, frames):
        self.frames = frames
        super().__init__({"dense_valid": In(1), "dense_sof": In(1), "dense_taken": In(1),
                          "end_taken": In(1), "done": Out(1)})

    def elaborate(self, platform):
        m = Module()
        started = Signal(range(self.frames + 1))
        ending = Signal.like(started)       # started in the next cycle, but for an SOF taken
        m.d.comb += ending.eq(started - self.end_taken)
        m.d.sync += [
            started.eq(ending + (self.dense_taken & self.dense_sof)),
            # (A beat taken is a beat offered: with ending 1 and no SOF, done is 0 either way.)
            self.done.eq((ending > 1) | (ending == 1) & (self.dense_sof | ~self.dense_valid)),
        ]
        return m
