"""Property set 1: the valid/ready rules on every output stream.

On each output stream, for any input sequence, any readiness of the readers and resets at any
cycle: nothing is valid in the cycle after a reset (nor in the first cycle); a valid beat stays
valid until it is taken; and its payload stays the same while it waits. On the IP core's AXI
outputs (its streams, B and R) also in every cycle of reset, the first included, as AMBA asks,
and ``s_axis_video_tready`` is low then too. And the IP's frame_done order: a frame's keypoint
end beat is taken only once the frame's last dense beat has been taken (:class:`FrameEndBench`).
"""

from amaranth.hdl import Assert, Assume, Cat, Elaboratable, Module, ResetSignal, Signal
from amaranth.lib.wiring import In

from ...gateware.axi.core import FRAMES_IN_FLIGHT, FastIP
from ...gateware.axi.frame_end import FrameEnd
from ...gateware.axi.registers import register_map
from ...gateware.processor import FastProcessor
from .common import counting_up_to, free, past

__all__ = ["assert_stream_rules", "ProcessorStreamBench", "IpStreamBench", "FrameEndBench"]


def assert_stream_rules(m, valid, ready, payload, name, reset=None, axi=False):
    """Assert the rules on a stream a design drives (``valid``, ``payload``) and a reader
    takes (``ready``). ``reset`` (default: the domain's reset) is what may drop ``valid``;
    with ``axi``, ``valid`` is also low in every cycle ``reset`` is high."""
    reset = ResetSignal() if reset is None else reset
    started = counting_up_to(m, 1, f"{name}_started")
    was_reset = past(m, reset, f"{name}_reset")
    waiting = past(m, valid & ~ready, f"{name}_waiting")
    was_payload = past(m, payload, f"{name}_payload")
    with m.If((started == 0) | was_reset | (reset if axi else 0)):
        m.d.comb += Assert(~valid)
    with m.Elif(waiting):
        m.d.comb += [Assert(valid), Assert(payload == was_payload)]


def _free_inputs(m, component, names):
    for name in names:
        port = getattr(component, name)
        m.d.comb += port.eq(free(m, len(port), name))


class ProcessorStreamBench(Elaboratable):
    """The rules on the processor's dense and keypoint streams, for any input stream (valid,
    pixels, flags, in any order), any threshold, width and height (also out of range), any
    readiness of both readers, and resets at any cycle. ``dut`` replaces the processor of
    ``config`` (a test passes a broken one here)."""

    def __init__(self, config, dut=None):
        self.config = config
        self.dut = dut if dut is not None else FastProcessor(config)

    def elaborate(self, platform):
        m = Module()
        m.submodules.dut = dut = self.dut
        m.d.comb += [
            dut.i.valid.eq(free(m, 1, "i_valid")),
            dut.i.payload.eq(free(m, len(dut.i.payload.as_value()), "i_payload")),
            dut.o.ready.eq(free(m, 1, "o_ready")),
        ]
        _free_inputs(m, dut, ("threshold", "width", "height"))
        assert_stream_rules(m, dut.o.valid, dut.o.ready, dut.o.payload.as_value(), "dense")
        if self.config.keypoints:
            m.d.comb += dut.keypoints.ready.eq(free(m, 1, "keypoints_ready"))
            assert_stream_rules(m, dut.keypoints.valid, dut.keypoints.ready,
                                dut.keypoints.payload.as_value(), "keypoints")
        return m


class IpStreamBench(Elaboratable):
    """The rules on the IP core's AXI4-Stream outputs (dense, keypoints) and on its AXI4-Lite
    response channels (B, R), for any input on every port and resets at any cycle, with one
    exception the IP documents: CONTROL.soft_reset resets the stream side like ``aresetn``, so
    the bench writes no 1 to it (no write data with that bit set)."""

    def __init__(self, config, dut=None):
        self.config = config
        self.dut = dut if dut is not None else FastIP(config)

    def elaborate(self, platform):
        m = Module()
        m.submodules.dut = dut = self.dut
        inputs = [name for name, member in dut.signature.members.items()
                  if member.flow == In]
        _free_inputs(m, dut, inputs)
        control = next(r for r in register_map(self.config) if r.name == "CONTROL")
        soft_reset = next(f for f in control.fields if f.name == "soft_reset")
        m.d.comb += Assume(~dut.s_axi_ctrl_wdata[soft_reset.lsb])
        for stream in ("dense", "keypoints"):
            prefix = f"m_axis_{stream}_"
            payload = Cat(getattr(dut, prefix + name) for name in ("tdata", "tuser", "tlast")
                          if hasattr(dut, prefix + name))
            assert_stream_rules(m, getattr(dut, prefix + "tvalid"),
                                getattr(dut, prefix + "tready"), payload, stream, axi=True)
        assert_stream_rules(m, dut.s_axi_ctrl_bvalid, dut.s_axi_ctrl_bready,
                            dut.s_axi_ctrl_bresp, "b", axi=True)
        assert_stream_rules(m, dut.s_axi_ctrl_rvalid, dut.s_axi_ctrl_rready,
                            Cat(dut.s_axi_ctrl_rdata, dut.s_axi_ctrl_rresp), "r", axi=True)
        with m.If(ResetSignal()):
            m.d.comb += Assert(~dut.s_axis_video_tready)
        return m


class FrameEndBench(Elaboratable):
    """The IP's frame_done order: :class:`~..axi.frame_end.FrameEnd` between a dense stream
    of frames (any lengths, gaps and stalls; SOF on each frame's first beat, ``last`` on its
    last, a bench-only flag) and end beats offered and taken at any time, under what the
    processor guarantees: while a frame's end beat is offered and its last dense beat has not
    been taken, the dense stream is valid, and was in the cycle before (the frame's tail is
    in the dense queue, which shows it a cycle before the keypoint list sends the end beat at
    the earliest), and at most
    FRAMES_IN_FLIGHT frames are between their first dense beat and their end beat (the IP's
    queue of the frames' caps). Asserts: an end beat is taken only once its frame's last dense
    beat was taken, in an earlier cycle. ``dut`` replaces FrameEnd (a test passes a broken
    one here)."""

    def __init__(self, dut=None):
        self.dut = dut if dut is not None else FrameEnd(FRAMES_IN_FLIGHT)

    def elaborate(self, platform):
        m = Module()
        m.submodules.dut = dut = self.dut
        valid, ready = free(m, 1, "dense_valid"), free(m, 1, "dense_ready")
        sof, last = free(m, 1, "dense_sof"), free(m, 1, "dense_last")
        offered, end_ready = free(m, 1, "end_offered"), free(m, 1, "end_ready")
        taken = valid & ready
        end_taken = offered & end_ready & dut.done
        m.d.comb += [dut.dense_valid.eq(valid), dut.dense_sof.eq(sof),
                     dut.dense_taken.eq(taken), dut.end_taken.eq(end_taken)]

        # The bench's own count: frames whose first dense beat was taken and whose end beat
        # was not (``started``), and of those whose last dense beat was taken (``out``).
        started = Signal(range(-4, 5))
        out = Signal(range(-4, 5))
        inside = Signal()                  # a frame's first beat taken, its last not
        m.d.sync += [started.eq(started + (taken & sof) - end_taken),
                     out.eq(out + (taken & last) - end_taken)]
        with m.If(taken):
            m.d.sync += inside.eq(~last)
        was_valid = past(m, valid, "dense_was_valid")
        waiting = past(m, valid & ~ready, "dense_waiting")
        flags = past(m, Cat(sof, last), "dense_flags")
        with m.If(waiting):
            m.d.comb += Assume(valid & (Cat(sof, last) == flags))
        with m.If(valid):
            m.d.comb += Assume(sof == ~inside)
        m.d.comb += [
            Assume(~(taken & sof & (started == FRAMES_IN_FLIGHT))),
            Assume(~(offered & (out < 1)) | valid & was_valid),
            Assume(~ResetSignal()),
        ]
        with m.If(end_taken):
            m.d.comb += Assert(out >= 1)
        return m
