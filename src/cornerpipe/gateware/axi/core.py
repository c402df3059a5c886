"""The FAST processor as an IP core: AXI4-Stream video in, the dense and keypoint streams
out, AXI4-Lite registers and an interrupt, with the port names that vendor tools infer
interfaces from."""

from dataclasses import replace

from amaranth.hdl import (
    C,
    Cat,
    ClockDomain,
    ClockSignal,
    DomainRenamer,
    Elaboratable,
    Module,
    ResetSignal,
    Signal,
)
from amaranth.lib import wiring
from amaranth.lib.fifo import SyncFIFOBuffered
from amaranth.lib.wiring import In, Out

from ..geometry import GRID_MIN_CELL_WIDTH, height_fits, width_fits
from ..layouts import PIXEL_BITS
from ..processor import FastProcessor
from ..stages.orb_features import min_edge
from .cap import KeypointCap
from .frame_end import FrameEnd
from .lite import AXI_LITE_MEMBERS, AxiLiteRegisters
from .registers import most_keypoints, register_map

__all__ = ["FastIP", "AxiTop", "check_ip_config", "register_checks", "DENSE_WORD_BITS",
           "KEYPOINT_BITS", "HARRIS_FIELD_BITS", "keypoint_bits", "SCORE_LSB", "IP_NAME"]

#: The Verilog module name of the generated core.
IP_NAME = "cornerpipe_fast_ip"
#: Per pixel of the dense stream: bit 0 corner, bit 1 candidate, the score from SCORE_LSB.
DENSE_WORD_BITS = 16
SCORE_LSB = 4
#: A keypoint beat: x [15:0], y [31:16], score [47:32]; the end beat: the count in [31:0].
#: (48 bits, not 64: the core's ports then fit the pins of an ECP5-85k's CABGA381 package.)
KEYPOINT_BITS = 48
KEYPOINT_FIELD_BITS = 16
#: With the Harris sums (ProcessorConfig.harris), a keypoint beat goes on with a [79:48],
#: b [111:80] and c [143:112] (signed), each in 32 bits.
HARRIS_FIELD_BITS = 32
#: Frames whose keypoint cap is kept: one leaving, one entering. A third frame's SOF comes
#: only after the second has been taken in whole and FrameSync has sent it on to its last
#: output beat; by then the first has left the keypoint stream, unless the stream's reader
#: holds it back (and with it the input).
FRAMES_IN_FLIGHT = 2


#: With the ORB features (ProcessorConfig.orb), the orientation bin [151:144] and the
#: descriptor [407:152] (bit 152 + i pair i's) follow the sums.
ANGLE_FIELD_BITS = 8
DESCRIPTOR_BITS = 256


def keypoint_bits(config):
    """The width of a keypoint beat's ``tdata`` for ``config``."""
    return (KEYPOINT_BITS + (3 * HARRIS_FIELD_BITS if config.harris else 0)
            + (ANGLE_FIELD_BITS + DESCRIPTOR_BITS if config.orb else 0))


def check_ip_config(config):
    """Refuse a ProcessorConfig the core cannot be built for (ValueError)."""
    if not config.keypoints:
        raise ValueError("FastIP needs a ProcessorConfig with keypoints=True: the IP "
                         "always has its keypoint stream")


def register_checks(config):
    """The writes the IP's slave refuses beyond the register map's fields: a WIDTH or HEIGHT
    the processor would count as malformed, a MAX_KEYPOINTS above what a frame can hold."""
    checks = {
        "WIDTH": lambda value: width_fits(value, lanes=config.lanes, max_width=config.max_width),
        "HEIGHT": lambda value: height_fits(value, max_height=config.max_height),
        "MAX_KEYPOINTS": lambda value: value <= most_keypoints(config),
    }
    if config.grid_max_per_cell:
        checks.update({
            "GRID_CELL_WIDTH": lambda value: ((value >= GRID_MIN_CELL_WIDTH)
                                              & (value <= config.max_width)),
            "GRID_CELL_HEIGHT": lambda value: (value >= 1) & (value <= config.max_height),
            "GRID_PER_CELL": lambda value: (value >= 1) & (value <= config.grid_max_per_cell),
        })
    if config.orb:
        least, most = min_edge(config.lag), max(config.max_width, config.max_height)
        checks["EDGE"] = lambda value: (value >= least) & (value <= most)
    return checks


class FastIP(wiring.Component):
    """:class:`~..processor.FastProcessor` (with its keypoint list) behind AXI interfaces.

    Ports (flat, so that the Verilog ports carry the AXI names): ``s_axis_video_*``
    (``tdata``: ``lanes`` pixels, the leftmost in the low bits; ``tuser``: SOF; ``tlast``:
    EOL), ``m_axis_dense_*`` (``tdata``: per pixel a 16-bit word, bit 0 corner, bit 1
    candidate, the score from bit 4; ``tuser``, ``tlast`` as on the input),
    ``m_axis_keypoints_*`` (``tdata``: x [15:0], y [31:16], score [47:32], or on the frame's
    end beat the number of keypoints sent in [31:0]; ``tlast`` on the end beat; with the
    config's ``harris``, the Harris sums a [79:48], b [111:80] and c [143:112] follow, and
    with its ``orb`` the orientation bin [151:144] and the descriptor [407:152]),
    ``s_axi_ctrl_*`` (AXI4-Lite, the registers of :func:`.registers.register_map`) and
    ``irq`` (level: IRQ_STATUS & IRQ_ENABLE != 0). It runs in the ``sync`` domain; the
    generated Verilog makes that from ``aclk`` and ``aresetn`` (:class:`AxiTop`).

    A frame takes THRESHOLD, WIDTH and HEIGHT as they were in the cycle before its SOF is
    taken, and MAX_KEYPOINTS as it is then, so a register written during a frame takes
    effect at the next one.
    """

    def __init__(self, config):
        check_ip_config(config)
        self.config = config
        self.registers = register_map(config)
        lanes = config.lanes
        super().__init__({
            "s_axis_video_tdata": In(PIXEL_BITS * lanes), "s_axis_video_tuser": In(1),
            "s_axis_video_tlast": In(1), "s_axis_video_tvalid": In(1),
            "s_axis_video_tready": Out(1),
            "m_axis_dense_tdata": Out(DENSE_WORD_BITS * lanes), "m_axis_dense_tuser": Out(1),
            "m_axis_dense_tlast": Out(1), "m_axis_dense_tvalid": Out(1),
            "m_axis_dense_tready": In(1),
            "m_axis_keypoints_tdata": Out(keypoint_bits(config)),
            "m_axis_keypoints_tlast": Out(1),
            "m_axis_keypoints_tvalid": Out(1), "m_axis_keypoints_tready": In(1),
            **{f"s_axi_ctrl_{name}": flow(width) for name, flow, width in AXI_LITE_MEMBERS},
            "irq": Out(1),
        })

    def elaborate(self, platform):
        m = Module()
        config = self.config
        lanes = config.lanes
        m.submodules.registers = regs = AxiLiteRegisters(self.registers,
                                                         checks=register_checks(config))
        for name, flow, _ in AXI_LITE_MEMBERS:
            port, inner = getattr(self, f"s_axi_ctrl_{name}"), getattr(regs, name)
            m.d.comb += inner.eq(port) if flow == In else port.eq(inner)
        for register in self.registers:
            if register.access == "ro" and register.reset:
                m.d.comb += getattr(regs, register.name.lower()).as_value().eq(register.reset)

        # The stream side, reset by CONTROL.soft_reset as well: the processor, the keypoint
        # cap, the caps of the frames in flight, and the counters. Its reset is one register,
        # high during the core's reset and the cycle after a soft reset is written, so that
        # the reset of a thousand flip-flops is that register and not a gate of two. That
        # register resets the stream side a cycle after the core's reset begins, so the
        # stream side is held from the reset's first cycle to the edge that resets it: no
        # valid out and no ready in while aresetn is low, the first cycle included (AMBA:
        # a master's valid is low while ARESETn is low), and no beat of the interrupted frame
        # in the cycle after. Only the ports wait on the gate (their tvalid and the input's
        # tready), not the thousand resets, and not the handshakes inside: a beat that moves
        # inside the stream side while it is held is undone by its reset, at the end of that
        # cycle (or, in aresetn's first cycle, of the next), before any port shows it. In
        # the processor's input valid and the outputs' readies, the gate was the IP's
        # critical path on iCE40, into FrameSync's enables and the output queue's (98.8 to
        # 115.8 MHz; docs/ip.md). A soft reset holds the stream side from the cycle after its
        # pulse (the register's cycle): the pulse in the gate too was the critical path
        # before (108.3 and 110.1 MHz, two seeds).
        datapath = Module()
        soft_reset = regs.control.soft_reset
        datapath_reset = Signal(init=1)
        m.d.sync += datapath_reset.eq(soft_reset)
        held = Signal()
        m.d.comb += held.eq(ResetSignal() | datapath_reset)
        m.domains.datapath = datapath_domain = ClockDomain("datapath", local=True)
        m.d.comb += [datapath_domain.clk.eq(ClockSignal("sync")),
                     datapath_domain.rst.eq(datapath_reset)]
        m.submodules.datapath = DomainRenamer("datapath")(datapath)
        # WIDTH and HEIGHT always fit (register_checks refuses the others, and their resets
        # are MAX_WIDTH and MAX_HEIGHT), so the processor leaves out its own check of them.
        datapath.submodules.processor = processor = FastProcessor(
            replace(config, sizes_checked=True))
        datapath.submodules.cap = cap = KeypointCap(processor.keypoints.payload.shape())
        # MAX_KEYPOINTS, MAX_KEYPOINTS - 1 and whether it is nonzero (0 is no cap) are queued
        # at each SOF and leave with the frame's end beat: a frame's first keypoints may leave
        # after the next frame's SOF has been taken. The queue's head is a register (the
        # buffered FIFO's), not a LUT RAM's read, so that the cap's test is an equality of two
        # registers (the RAM's output through the cap's test was the IP's critical path on
        # ECP5). A frame's first keypoint, and its end beat, come lines after its SOF, so the
        # cycles that register and the write's (below) add are never waited for.
        datapath.submodules.limits = limits = SyncFIFOBuffered(width=2 * len(cap.limit) + 1,
                                                               depth=FRAMES_IN_FLIGHT)
        limit, last = Signal.like(cap.limit), Signal.like(cap.last)
        enable = regs.control.enable
        # A frame's limits go into the queue a cycle after its SOF is taken, from registers
        # that hold them as they were in the SOF's cycle, so that the SOF's handshake (the
        # processor's ready among it) runs into two registers and not into the queue's
        # pointers, level and enables.
        sof_taken = Signal()
        queued = Signal()
        queued_limits = Signal.like(limits.w_data, reset_less=True)
        datapath.d.sync += [queued.eq(sof_taken),
                            queued_limits.eq(Cat(limit, last, regs.max_keypoints.value != 0))]
        # The input is taken while enabled and the limits' queue has room for one more
        # frame, decided a cycle ahead, so that the processor's input valid, which enables
        # much of its front end, is one gate of a register and the port. The frames held are
        # a sum of registers; this cycle's SOF, a handshake that comes late in the cycle, meets
        # it in one gate and in no carry chain (the end beat's handshake through one was the
        # IP's critical path on the ECP5; the queue is read from a register now, below).
        taking = Signal()
        video = processor.i
        held_frames = Signal(range(FRAMES_IN_FLIGHT + 2))
        datapath.d.comb += held_frames.eq(limits.level + queued)
        room = Signal()
        ending = limits.r_en
        datapath.d.comb += room.eq((held_frames < FRAMES_IN_FLIGHT - 1)
                                   | (held_frames == FRAMES_IN_FLIGHT - 1) & (~sof_taken | ending)
                                   | (held_frames == FRAMES_IN_FLIGHT) & ~sof_taken & ending)
        datapath.d.sync += taking.eq(enable & room)
        datapath.d.comb += [
            video.valid.eq(self.s_axis_video_tvalid & taking),
            self.s_axis_video_tready.eq(video.ready & taking & ~held),
            video.payload.pixels.as_value().eq(self.s_axis_video_tdata),
            video.payload.sof.eq(self.s_axis_video_tuser),
            video.payload.eol.eq(self.s_axis_video_tlast),
            sof_taken.eq(video.valid & video.ready & video.payload.sof),
            limits.w_en.eq(queued),
            limits.w_data.eq(queued_limits),
            limit.eq(regs.max_keypoints.value),
            last.eq(regs.max_keypoints.value - 1),
            processor.threshold.eq(regs.threshold.value),
            processor.width.eq(regs.width.value),
            processor.height.eq(regs.height.value),
        ]
        if config.orb:
            datapath.d.comb += processor.edge.eq(regs.edge.value)
            m.d.comb += regs.features_dropped.value.eq(processor.features_dropped)
        if config.grid_max_per_cell:
            datapath.d.comb += [processor.cell_width.eq(regs.grid_cell_width.value),
                                processor.cell_height.eq(regs.grid_cell_height.value),
                                processor.per_cell.eq(regs.grid_per_cell.value)]

        dense = processor.o
        datapath.d.comb += [
            self.m_axis_dense_tvalid.eq(dense.valid & ~held),
            dense.ready.eq(self.m_axis_dense_tready),
            self.m_axis_dense_tdata.eq(Cat(
                _padded(Cat(pixel.corner, pixel.candidate, C(0, SCORE_LSB - 2), pixel.score),
                        DENSE_WORD_BITS)
                for pixel in dense.payload)),
            self.m_axis_dense_tuser.eq(dense.payload[0].sof),
            self.m_axis_dense_tlast.eq(dense.payload[lanes - 1].eol),
        ]

        # A frame's limits leave the queue the cycle after its end beat, from a register (the
        # end beat's handshake into the queue's read was the IP's critical path on the iCE40);
        # in that cycle the queue's head is still that frame's, so no keypoint moves.
        popped = Signal()
        keypoints = processor.keypoints
        datapath.d.comb += [cap.i.valid.eq(keypoints.valid & ~popped),
                            cap.i.payload.eq(keypoints.payload),
                            keypoints.ready.eq(cap.i.ready & ~popped)]
        keypoint = cap.o.payload
        # frame_done (the end beat, IRQ_STATUS, irq) means the whole frame is out: the end
        # beat waits until the frame's last dense beat has been taken.
        datapath.submodules.frame_end = frame_end = FrameEnd(FRAMES_IN_FLIGHT)
        passes = ~keypoint.end | frame_end.done
        end_sent = cap.o.valid & cap.o.ready & keypoint.end
        datapath.d.sync += popped.eq(end_sent)
        datapath.d.comb += [
            frame_end.dense_valid.eq(dense.valid),
            frame_end.dense_sof.eq(dense.payload[0].sof),
            frame_end.dense_taken.eq(dense.valid & dense.ready),
            frame_end.end_taken.eq(end_sent),
        ]
        datapath.d.comb += [
            Cat(cap.limit, cap.last, cap.capped).eq(limits.r_data),
            limits.r_en.eq(popped),
            self.m_axis_keypoints_tvalid.eq(cap.o.valid & passes & ~held),
            cap.o.ready.eq(self.m_axis_keypoints_tready & passes),
            self.m_axis_keypoints_tlast.eq(keypoint.end),
            self.m_axis_keypoints_tdata.eq(_keypoint_data(keypoint, config)),
        ]
        with datapath.If(keypoint.end):
            datapath.d.comb += self.m_axis_keypoints_tdata.eq(keypoint.count)

        # The counters and the events behind the interrupt.
        frames = Signal(16)
        dropped = Signal(16)
        last_count = Signal.like(processor.keypoints.payload.count)
        # ERRORS steps by one per malformed frame, so its lowest bit toggles with each.
        errors_parity = Signal()
        with datapath.If(end_sent):
            datapath.d.sync += [frames.eq(frames + 1),
                                last_count.eq(processor.keypoints.payload.count)]
        with datapath.If(cap.dropped):
            datapath.d.sync += dropped.eq(dropped + 1)
        datapath.d.sync += errors_parity.eq(processor.errors[0])
        m.d.comb += [
            regs.frames.value.eq(frames),
            regs.keypoints_dropped.value.eq(dropped),
            regs.last_count.value.eq(last_count),
            regs.errors.value.eq(processor.errors),
            regs.status.busy.eq(limits.r_rdy),
            regs.status.waiting_for_sof.eq(enable & ~limits.r_rdy),
            self.irq.eq((regs.irq_status.as_value() & regs.irq_enable.as_value()).any()),
        ]
        # The events reach the register slave, which the stream side's reset leaves as it is:
        # none while held (the stream side's state is then the interrupted frame's). They
        # set IRQ_STATUS a cycle after they happen, from a register, so that the keypoint
        # handshake's end beat (and FrameEnd's done in it) is not a path into IRQ_STATUS.
        events = Signal.like(regs.irq_status_set)
        m.d.sync += [
            events.frame_done.eq(end_sent & ~held),
            events.malformed.eq((processor.errors[0] != errors_parity) & ~held),
            events.dropped.eq(cap.dropped & ~held),
        ]
        m.d.comb += regs.irq_status_set.eq(events)
        return m


def _padded(value, width):
    """``value`` zero-extended to ``width`` bits."""
    return Cat(value, C(0, width - len(value)))


def _keypoint_data(keypoint, config):
    """A keypoint beat's ``tdata``: x, y and the score in 16 bits each, with ``harris`` the
    sums in HARRIS_FIELD_BITS each, c sign-extended, and with ``orb`` the bin and the
    descriptor."""
    field = KEYPOINT_FIELD_BITS
    position = (_padded(keypoint.x, field), _padded(keypoint.y, field))
    if not config.harris:
        return Cat(*position, keypoint.score)
    sums = keypoint.harris
    features = (_padded(keypoint.angle, ANGLE_FIELD_BITS), keypoint.descriptor) \
        if config.orb else ()
    return Cat(*position, _padded(keypoint.score, field), _padded(sums.a, HARRIS_FIELD_BITS),
               _padded(sums.b, HARRIS_FIELD_BITS),
               Cat(sums.c, sums.c[-1].replicate(HARRIS_FIELD_BITS - len(sums.c))), *features)


class AxiTop(Elaboratable):
    """:class:`FastIP` in the clock domain made of ``aclk`` and ``aresetn`` (active low,
    synchronous), as AXI has them: the top the Verilog is generated from. Amaranth designs
    instantiate FastIP in their own domain instead."""

    def __init__(self, config):
        self.ip = FastIP(config)
        self.aclk = Signal()
        self.aresetn = Signal()

    @property
    def ports(self):
        return [self.aclk, self.aresetn,
                *(value for _, _, value in self.ip.signature.flatten(self.ip))]

    def elaborate(self, platform):
        m = Module()
        m.domains.sync = ClockDomain()
        m.d.comb += [ClockSignal().eq(self.aclk), ResetSignal().eq(~self.aresetn)]
        m.submodules.ip = self.ip
        return m
