"""The board's protocol engine: requests of :mod:`.protocol` in from the UART's bytes, the
FAST processor fed as the pixels arrive, replies out.

Receive side: hunt for the request magic, take the 16-byte header while its CRC runs, check
it (CRC, command, the build's size limits, payload length = width x height, the product made
by a shift-and-add multiplier), and only then let pixels into the processor, with SOF and EOL
made from the header's width and height. A payload that stops short is padded out after
``timeout`` cycles without a byte, so the processor's frame always completes. The payload's CRC
comes after the pixels, when they are already in: it is reported in the trailer's status.

Transmit side: the reply header as soon as a request is accepted (or refused), then each
keypoint from the keypoint FIFO as the processor finds it, then, once the processor's end beat
has come and the FIFO is empty, the trailer and the CRC of every reply byte. The processor is
never stalled by the reply: a keypoint that finds the FIFO full is dropped and counted in the
trailer's ``dropped``.

The engine answers one request at a time; the host waits for each reply. Bytes that arrive
meanwhile wait in a small receive FIFO (``OVERFLOW`` in the next reply if it overflows).
"""

import functools
import operator

from amaranth.hdl import Array, Cat, Const, Module, Mux, Signal
from amaranth.lib import data, stream, wiring
from amaranth.lib.fifo import SyncFIFOBuffered
from amaranth.lib.wiring import In, Out

from ..gateware import FastProcessor
from ..gateware.geometry import MIN_SIZE, min_width
from ..gateware.layouts import keypoint_layout
from ..spec import check_integer
from . import protocol
from .protocol import INFO, RECORD, REPLY, REQUEST, TRAILER, Status

__all__ = ["ProtocolEngine", "crc_step", "RX_FIFO_DEPTH"]

#: Bytes the receiver may get ahead of the engine (it waits a few cycles per header check).
RX_FIFO_DEPTH = 16
_CRC_MATRIX = protocol.crc16_matrix()


def crc_step(crc, byte):
    """The CRC-16 after one more byte, as gateware: :func:`protocol.crc16_matrix`'s XORs."""
    bits = Cat(crc, byte)
    return Cat(*(functools.reduce(operator.xor, (bits[index] for index in row))
                 for row in _CRC_MATRIX))


def _field(word, layout, name):
    """A field of a little-endian record held in ``word`` (byte 0 in the low bits)."""
    offset, width = layout.offset(name), layout.width(name)
    return word[8 * offset:8 * (offset + width)]


def _bytes(value, count):
    """``value`` (an int or a Value no wider) as ``count`` little-endian bytes."""
    value = Const(value, 8 * count) if isinstance(value, int) else value.as_unsigned()
    wide = Cat(value, Const(0, max(0, 8 * count - len(value))))
    return [wide[8 * k:8 * (k + 1)] for k in range(count)]


def _record(layout, values, *, without_crc=True):
    """The bytes of ``layout`` for ``values`` (name -> int or Value), the CRC left off."""
    fields = layout.fields[:-1] if without_crc else layout.fields
    return [byte for name, size in fields for byte in _bytes(values.get(name, 0), size)]


class ProtocolEngine(wiring.Component):
    """Requests in on ``rx`` (bytes from the UART receiver), replies out on ``tx``.

    ``active`` is high while a request is being taken or answered; ``error`` pulses for each
    request refused or failed (the trailer's ``errors`` counts them); ``rx_overflow`` tells it
    that the receiver lost a byte.
    """
    rx: In(stream.Signature(8))
    tx: Out(stream.Signature(8))
    rx_overflow: In(1)
    active: Out(1)
    error: Out(1)

    def __init__(self, config, *, fifo_depth, timeout, clock_hz, baud):
        if not config.keypoints or config.lanes != 1:
            raise ValueError("the board's processor needs the keypoint list and 1 lane")
        fifo_depth = check_integer("fifo_depth", fifo_depth, least=2)
        timeout = check_integer("timeout", timeout, least=16)
        if fifo_depth >= 1 << 16:
            raise ValueError(f"fifo_depth must be below 65536, not {fifo_depth}")
        self.config, self.fifo_depth, self.timeout = config, fifo_depth, timeout
        self.clock_hz, self.baud = int(clock_hz), int(baud)
        super().__init__()

    def info_fields(self):
        """The info block's constant fields (all but ``errors``)."""
        config = self.config
        return dict(version=protocol.VERSION, **protocol.options_code(config.options),
                    lanes=config.lanes, max_width=config.max_width,
                    max_height=config.max_height, fifo_depth=self.fifo_depth,
                    clock_hz=self.clock_hz, baud=self.baud)

    def elaborate(self, platform):
        m = Module()
        config = self.config
        m.submodules.processor = processor = FastProcessor(config)
        m.submodules.rx_fifo = rx_fifo = SyncFIFOBuffered(width=8, depth=RX_FIFO_DEPTH)
        m.d.comb += [rx_fifo.w_data.eq(self.rx.payload), rx_fifo.w_en.eq(self.rx.valid),
                     self.rx.ready.eq(rx_fifo.w_rdy)]
        byte, have = rx_fifo.r_data, rx_fifo.r_rdy
        take = Signal()
        m.d.comb += rx_fifo.r_en.eq(take)

        # What the receive side tells the transmit side.
        status = Signal(8)
        errors = Signal(16)
        seq = Signal(8)
        start_reply = Signal()
        reply_kind = Signal(8)
        expecting = Signal()    # the request's bytes are still coming (header, pixels, CRC)
        finished = Signal()     # the request is all in (or given up on): waiting for the reply
        hunting = Signal()
        tx_idle = Signal()
        overflowed = Signal()
        with m.If(self.rx_overflow):
            m.d.sync += overflowed.eq(1)

        count_error = Signal()
        m.d.comb += self.error.eq(count_error)
        with m.If(count_error):
            m.d.sync += errors.eq(errors + 1)

        # The processor's runtime inputs, loaded from an accepted header: they hold for
        # thousands of cycles before the first pixel's SOF.
        width = Signal(16)
        height = Signal(16)
        threshold = Signal(8)
        m.d.comb += [processor.width.eq(width), processor.height.eq(height),
                     processor.threshold.eq(threshold)]

        # ---- receive side ----
        header = Signal(8 * REQUEST.size)
        got = Signal(range(REQUEST.size + 1))
        crc = Signal(16)
        idle = Signal(range(self.timeout + 1))
        timed_out = idle == self.timeout
        x = Signal(16)
        y = Signal(16)
        product = Signal(32)
        multiplicand = Signal(32)
        multiplier = Signal(16)
        payload_crc = Signal(16)
        sent_crc = Signal(16)
        magic = protocol.REQUEST_MAGIC
        magic_crc = protocol.crc16(magic.to_bytes(2, "little"))
        last_x = x == width - 1
        last_pixel = last_x & (y == height - 1)
        m.d.comb += [processor.i.payload.sof.eq((x == 0) & (y == 0)),
                     processor.i.payload.eol.eq(last_x)]

        with m.If(take | ~expecting):
            m.d.sync += idle.eq(0)
        with m.Elif(~timed_out):
            m.d.sync += idle.eq(idle + 1)

        def step_pixel():
            m.d.sync += x.eq(Mux(last_x, 0, x + 1))
            with m.If(last_x):
                m.d.sync += y.eq(y + 1)

        def give_up():
            m.d.sync += status.eq(status | Status.TIMEOUT)
            m.d.comb += count_error.eq(1)

        with m.FSM(name="receive"):
            with m.State("hunt"):
                m.d.comb += [take.eq(have), hunting.eq(1)]
                with m.If(have):
                    m.d.sync += header.eq(Cat(header[8:], byte))
                    with m.If(Cat(header[-8:], byte) == magic):
                        m.d.sync += [got.eq(2), crc.eq(magic_crc)]
                        m.next = "header"
            with m.State("header"):
                m.d.comb += [take.eq(have), expecting.eq(1)]
                with m.If(have):
                    m.d.sync += [header.eq(Cat(header[8:], byte)), got.eq(got + 1)]
                    with m.If(got < REQUEST.offset("crc")):
                        m.d.sync += crc.eq(crc_step(crc, byte))
                    with m.If(got == REQUEST.size - 1):
                        m.next = "load"
                with m.Elif(timed_out):
                    m.d.comb += count_error.eq(1)        # a header cut short: no reply
                    m.next = "hunt"
            with m.State("load"):
                m.d.sync += [multiplicand.eq(_field(header, REQUEST, "width")),
                             multiplier.eq(_field(header, REQUEST, "height")), product.eq(0)]
                m.next = "multiply"
            with m.State("multiply"):
                # width x height for the length check, one bit of the height per cycle.
                with m.If(multiplier[0]):
                    m.d.sync += product.eq(product + multiplicand)
                m.d.sync += [multiplicand.eq(multiplicand << 1), multiplier.eq(multiplier >> 1)]
                with m.If(multiplier == 0):
                    m.next = "check"
            with m.State("check"):
                command = _field(header, REQUEST, "command")
                w, h = _field(header, REQUEST, "width"), _field(header, REQUEST, "height")
                frame = command == protocol.FRAME
                size_bad = ((w < min_width(config.lanes)) | (w > config.max_width)
                            | (h < MIN_SIZE) | (h > config.max_height))
                refusal = Signal(8)
                with m.If(_field(header, REQUEST, "crc") != crc):
                    m.d.comb += refusal.eq(Status.HEADER_CRC)
                with m.Elif(~frame & (command != protocol.INFO_REQUEST)):
                    m.d.comb += refusal.eq(Status.COMMAND)
                with m.Elif(frame):
                    m.d.comb += refusal.eq(
                        Mux(size_bad, Status.SIZE, 0)
                        | Mux(_field(header, REQUEST, "length") != product, Status.LENGTH, 0))
                m.d.sync += [seq.eq(_field(header, REQUEST, "seq")),
                             status.eq(refusal | Mux(overflowed, Status.OVERFLOW, 0)),
                             overflowed.eq(0), x.eq(0), y.eq(0),
                             payload_crc.eq(protocol.CRC_INIT), got.eq(0)]
                m.d.comb += start_reply.eq(1)
                with m.If(refusal.any()):
                    m.d.comb += [reply_kind.eq(protocol.FRAME), count_error.eq(1)]
                    m.next = "wait"
                with m.Elif(frame):
                    m.d.comb += reply_kind.eq(protocol.FRAME)
                    m.d.sync += [width.eq(w), height.eq(h),
                                 threshold.eq(_field(header, REQUEST, "threshold"))]
                    m.next = "settle"
                with m.Else():
                    m.d.comb += reply_kind.eq(protocol.INFO_REQUEST)
                    m.next = "wait"
            with m.State("settle"):
                # The processor takes a frame's settings from the cycle before its SOF.
                m.next = "payload"
            with m.State("payload"):
                m.d.comb += [processor.i.valid.eq(have), take.eq(have & processor.i.ready),
                             processor.i.payload.pixels[0].eq(byte), expecting.eq(1)]
                with m.If(take):
                    step_pixel()
                    m.d.sync += payload_crc.eq(crc_step(payload_crc, byte))
                    with m.If(last_pixel):
                        m.next = "payload_crc"
                with m.Elif(timed_out):
                    give_up()
                    m.next = "pad"
            with m.State("pad"):
                # The rest of a frame cut short, as zeros: the processor's frame completes.
                m.d.comb += processor.i.valid.eq(1)
                with m.If(processor.i.ready):
                    step_pixel()
                    with m.If(last_pixel):
                        m.next = "wait"
            with m.State("payload_crc"):
                m.d.comb += [take.eq(have), expecting.eq(1)]
                with m.If(have):
                    m.d.sync += [sent_crc.eq(Cat(sent_crc[8:], byte)), got.eq(got + 1)]
                    with m.If(got == 1):
                        with m.If(Cat(sent_crc[8:], byte) != payload_crc):
                            m.d.sync += status.eq(status | Status.PAYLOAD_CRC)
                            m.d.comb += count_error.eq(1)
                        m.next = "wait"
                with m.Elif(timed_out):
                    give_up()
                    m.next = "wait"
            with m.State("wait"):
                m.d.comb += finished.eq(1)
                with m.If(tx_idle):
                    m.next = "hunt"

        # ---- keypoints: the processor is never stalled by the reply ----
        listing = keypoint_layout(config.options.score, max_width=config.max_width,
                                  max_height=config.max_height)
        stored = data.StructLayout({name: listing[name].shape for name in ("x", "y", "score")})
        m.submodules.keypoints = fifo = SyncFIFOBuffered(width=stored.size,
                                                         depth=self.fifo_depth)
        keypoint = processor.keypoints.payload
        found = Signal(32)
        dropped = Signal(32)
        frame_ended = Signal()
        m.d.comb += [processor.keypoints.ready.eq(1), processor.o.ready.eq(1),
                     fifo.w_data.eq(Cat(keypoint.x, keypoint.y, keypoint.score)),
                     fifo.w_en.eq(processor.keypoints.valid & ~keypoint.end)]
        with m.If(processor.keypoints.valid):
            with m.If(keypoint.end):
                m.d.sync += [frame_ended.eq(1), found.eq(keypoint.count)]
            with m.Elif(~fifo.w_rdy):
                m.d.sync += dropped.eq(dropped + 1)
        with m.If(start_reply):
            m.d.sync += [frame_ended.eq(0), found.eq(0), dropped.eq(0)]

        # ---- transmit side ----
        index = Signal(range(max(INFO.size, TRAILER.size) + 1))
        tx_crc = Signal(16)
        kind = Signal(8)
        head = data.View(stored, fifo.r_data)
        segments = {
            "head": _record(REPLY, dict(magic=protocol.REPLY_MAGIC, kind=kind, seq=seq),
                            without_crc=False),
            "record": _record(RECORD, dict(x=head.x, y=head.y, score=head.score),
                              without_crc=False),
            "trailer": _record(TRAILER, dict(mark=protocol.END_MARK, status=status,
                                             processor_errors=processor.errors[:8],
                                             count=found, dropped=dropped, errors=errors)),
            "info": _record(INFO, dict(self.info_fields(), errors=errors)),
            "crc": _bytes(tx_crc, 2),
        }

        def send(name):
            """Offer segment ``name``'s byte ``index``; true when its last byte is taken."""
            segment = segments[name]
            last = Signal(name=f"{name}_sent")
            m.d.comb += [self.tx.valid.eq(1), self.tx.payload.eq(Array(segment)[index]),
                         last.eq(self.tx.ready & (index == len(segment) - 1))]
            with m.If(self.tx.ready):
                m.d.sync += index.eq(Mux(last, 0, index + 1))
            return last

        sending_crc = Signal()
        with m.If(self.tx.valid & self.tx.ready & ~sending_crc):
            m.d.sync += tx_crc.eq(crc_step(tx_crc, self.tx.payload))

        with m.FSM(name="transmit"):
            with m.State("idle"):
                m.d.comb += tx_idle.eq(~start_reply)
                m.d.sync += [tx_crc.eq(protocol.CRC_INIT), index.eq(0)]
                with m.If(start_reply):
                    m.d.sync += kind.eq(reply_kind)
                    m.next = "head"
            with m.State("head"):
                with m.If(send("head")):
                    with m.If(kind == protocol.INFO_REQUEST):
                        m.next = "info"
                    with m.Else():
                        m.next = "records"
            with m.State("records"):
                # The trailer once the processor's end beat has come and its keypoints have
                # all gone (the end beat follows the last keypoint, so the FIFO holds them all
                # by then), and the payload's CRC is in; at once for a refused request.
                with m.If(fifo.r_rdy):
                    m.next = "record"
                with m.Elif((status & Status.REFUSED).any()
                            | (frame_ended & finished & (fifo.level == 0))):
                    m.next = "trailer"
            with m.State("record"):
                with m.If(send("record")):
                    m.d.comb += fifo.r_en.eq(1)
                    m.next = "records"
            with m.State("trailer"):
                with m.If(send("trailer")):
                    m.next = "crc"
            with m.State("info"):
                with m.If(send("info")):
                    m.next = "crc"
            with m.State("crc"):
                m.d.comb += sending_crc.eq(1)
                with m.If(send("crc")):
                    m.next = "idle"
        m.d.comb += self.active.eq(~hunting | ~tx_idle)
        return m
