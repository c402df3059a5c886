"""The transmit half of the protocol engine: each reply of :mod:`.protocol` out as bytes, from
what the receiver says about the request and the keypoints the buffer holds."""

from amaranth.hdl import Array, Cat, Const, Module, Mux, Signal
from amaranth.lib import stream, wiring
from amaranth.lib.wiring import In, Out

from . import protocol
from .keypoint_buffer import buffered_layout
from .protocol import INFO, RECORD, REPLY, TRAILER, Status
from .request_receiver import ORDER

__all__ = ["ReplyTransmitter"]


def _bytes(value, count):
    """``value`` (an int or a Value no wider) as ``count`` little-endian bytes."""
    value = Const(value, 8 * count) if isinstance(value, int) else value.as_unsigned()
    wide = Cat(value, Const(0, max(0, 8 * count - len(value))))
    return [wide[8 * k:8 * (k + 1)] for k in range(count)]


def _record(layout, values, *, without_crc=True):
    """The bytes of ``layout`` for ``values`` (name -> int or Value), the CRC left off."""
    fields = layout.fields[:-1] if without_crc else layout.fields
    return [byte for name, size in fields for byte in _bytes(values.get(name, 0), size)]


class ReplyTransmitter(wiring.Component):
    """Replies out on ``o``: for each request, what ``order`` says (a
    :data:`~.request_receiver.ORDER` beat) and, for a frame, the keypoints of ``records`` (a
    :class:`~.keypoint_buffer.KeypointBuffer`'s beats for the processor ``config``).

    A reply starts when an ``order`` beat comes: its header at once, then for an info request
    the ``info`` block (the :data:`~.protocol.INFO` fields but ``errors``); for a frame each
    keypoint as it comes, then, once both the ``done`` order and the frame's end beat are
    there (at once, for a request refused: it has no keypoints), the trailer; last the CRC of
    every reply byte. An order without ``done`` is taken at once; the ``done`` order and the
    end beat are taken with the reply's last byte, so that the receiver takes no new request
    while a reply is still going out. ``errors`` (in the trailer and the info block) and
    ``processor_errors`` (in the trailer) are read as they are sent.
    """

    def __init__(self, config, *, info):
        self.info = info
        super().__init__({
            "order": In(stream.Signature(ORDER)),
            "records": In(stream.Signature(buffered_layout(config))),
            "o": Out(stream.Signature(8)),
            "errors": In(16),
            "processor_errors": In(8),
        })

    def elaborate(self, platform):
        m = Module()
        m.submodules.crc = crc = protocol.CRC.create()
        order, records = self.order.payload, self.records.payload
        index = Signal(range(max(INFO.size, TRAILER.size) + 1))
        kind, seq = Signal(8), Signal(8)
        refused = (order.status & Status.REFUSED).any()
        ended = self.records.valid & records.end
        segments = {
            "head": _record(REPLY, dict(magic=protocol.REPLY_MAGIC, kind=kind, seq=seq),
                            without_crc=False),
            "record": _record(RECORD, dict(x=records.x, y=records.y, score=records.score),
                              without_crc=False),
            # A refused request has no end beat: nothing found, nothing dropped.
            "trailer": _record(TRAILER, dict(
                mark=protocol.END_MARK, status=order.status,
                processor_errors=self.processor_errors, count=Mux(ended, records.count, 0),
                dropped=Mux(ended, records.dropped, 0), errors=self.errors)),
            "info": _record(INFO, dict(self.info, errors=self.errors)),
            "crc": _bytes(crc.crc, 2),
        }

        def send(name):
            """Offer segment ``name``'s byte ``index``; true when its last byte is taken."""
            segment = segments[name]
            last = Signal(name=f"{name}_sent")
            m.d.comb += [self.o.valid.eq(1), self.o.payload.eq(Array(segment)[index]),
                         last.eq(self.o.ready & (index == len(segment) - 1))]
            with m.If(self.o.ready):
                m.d.sync += index.eq(Mux(last, 0, index + 1))
            return last

        with m.FSM(name="transmit") as fsm:
            with m.State("idle"):
                m.d.comb += [crc.start.eq(1), self.order.ready.eq(~order.done)]
                m.d.sync += index.eq(0)
                with m.If(self.order.valid):
                    m.d.sync += [kind.eq(order.kind), seq.eq(order.seq)]
                    m.next = "head"
            with m.State("head"):
                with m.If(send("head")):
                    with m.If(kind == protocol.INFO_REQUEST):
                        m.next = "info"
                    with m.Else():
                        m.next = "records"
            with m.State("records"):
                with m.If(self.records.valid & ~records.end):
                    m.next = "record"
                with m.Elif(self.order.valid & (refused | ended)):
                    m.next = "trailer"
            with m.State("record"):
                with m.If(send("record")):
                    m.d.comb += self.records.ready.eq(1)
                    m.next = "records"
            with m.State("trailer"):
                with m.If(send("trailer")):
                    m.next = "crc"
            with m.State("info"):
                with m.If(send("info")):
                    m.next = "crc"
            with m.State("crc"):
                with m.If(send("crc")):
                    m.d.comb += [self.order.ready.eq(1), self.records.ready.eq(ended)]
                    m.next = "idle"
        m.d.comb += [crc.data.eq(self.o.payload),
                     crc.valid.eq(self.o.valid & self.o.ready & ~fsm.ongoing("crc"))]
        return m
