"""The receive half of the protocol engine: the bytes of requests in, the pixels of accepted
frames out to the processor, and for each request what its reply must say."""

from amaranth.hdl import Cat, Module, Mux, Signal
from amaranth.lib import data, stream, wiring
from amaranth.lib.wiring import In, Out

from ..gateware.geometry import height_fits, width_fits
from ..gateware.layouts import input_layout
from ..spec import check_integer
from . import protocol
from .protocol import REQUEST, Status

__all__ = ["RequestReceiver", "ORDER", "MIN_TIMEOUT"]

#: What the receiver tells the transmitter about a request: its ``kind`` (the command) and
#: ``seq``, the trailer's ``status`` so far, and ``done``, set once the request is all in
#: (or given up on) and ``status`` is final.
ORDER = data.StructLayout({"kind": 8, "seq": 8, "status": 8, "done": 1})
#: The least ``timeout``, in clock cycles.
MIN_TIMEOUT = 16


def _field(word, name):
    """A field of the request header held in ``word`` (byte 0 in the low bits)."""
    offset, width = REQUEST.offset(name), REQUEST.width(name)
    return word[8 * offset:8 * (offset + width)]


def _product(m, a, b, start):
    """``a`` x ``b`` by shift and add, one bit of ``b`` a cycle (the length check has the
    time, and no multiplier block is spent on it): ``start`` loads them; returns
    ``(product, done)``."""
    product, multiplicand = Signal(len(a) + len(b)), Signal(len(a) + len(b))
    multiplier = Signal(len(b))
    with m.If(start):
        m.d.sync += [multiplicand.eq(a), multiplier.eq(b), product.eq(0)]
    with m.Elif(multiplier != 0):
        with m.If(multiplier[0]):
            m.d.sync += product.eq(product + multiplicand)
        m.d.sync += [multiplicand.eq(multiplicand << 1), multiplier.eq(multiplier >> 1)]
    return product, multiplier == 0


def _timer(m, cycles, restart):
    """True once ``restart`` has been low for ``cycles`` cycles."""
    idle = Signal(range(cycles + 1))
    with m.If(restart):
        m.d.sync += idle.eq(0)
    with m.Elif(idle != cycles):
        m.d.sync += idle.eq(idle + 1)
    return idle == cycles


class RequestReceiver(wiring.Component):
    """Requests of :mod:`.protocol` in on ``i``; the pixels of an accepted frame out on ``o``
    (one pixel a beat, with SOF and EOL made from the header's width and height), and on
    ``order`` what to reply.

    The receiver hunts for the request magic, takes the 16-byte header while its CRC runs and
    checks it (CRC, command, the build's size limits, payload length = width x height, the
    product made by a shift-and-add multiplier). A request refused, or an info request, gets
    one ``order`` beat with ``done`` set; an accepted frame gets one without ``done`` at once,
    loads ``width``, ``height`` and ``threshold`` (they hold from before the frame's SOF to
    the next request), and its pixels go to ``o`` as they arrive (``i`` waits on ``o``). A
    payload that stops short is padded out with zeros after ``timeout`` cycles without a
    byte, so the processor's frame always completes. The payload's CRC comes after the
    pixels: it is reported in the ``done`` beat's status. The receiver takes no byte while its
    ``done`` beat waits, so a transmitter that takes that beat once the reply is out answers
    one request at a time.

    ``overflow`` tells it that bytes were lost before ``i``: ``OVERFLOW`` in the next reply.
    ``error`` pulses for each request refused or failed, and ``errors`` counts them (16 bits,
    wrapping). ``busy`` is high from a request's magic to its ``done`` beat taken.
    """

    def __init__(self, *, max_width, max_height, timeout):
        timeout = check_integer("timeout", timeout, least=MIN_TIMEOUT)
        self.max_width, self.max_height, self.timeout = max_width, max_height, timeout
        super().__init__({
            "i": In(stream.Signature(8)),
            "o": Out(stream.Signature(input_layout(1))),
            "order": Out(stream.Signature(ORDER)),
            "width": Out(range(max_width + 1)),
            "height": Out(range(max_height + 1)),
            "threshold": Out(8),
            "overflow": In(1),
            "error": Out(1),
            "errors": Out(16),
            "busy": Out(1),
        })

    def elaborate(self, platform):
        m = Module()
        m.submodules.header_crc = header_crc = protocol.CRC.create()
        m.submodules.payload_crc = payload_crc = protocol.CRC.create()
        byte = self.i.payload
        take = Signal()
        m.d.comb += [take.eq(self.i.valid & self.i.ready), header_crc.data.eq(byte),
                     payload_crc.data.eq(byte)]

        expecting = Signal()        # the request's bytes are still coming
        timed_out = _timer(m, self.timeout, take | ~expecting)
        overflowed = Signal()
        with m.If(self.overflow):
            m.d.sync += overflowed.eq(1)
        with m.If(self.error):
            m.d.sync += self.errors.eq(self.errors + 1)

        # The header holds from its check to the next hunt, and so does what it says.
        header = Signal(8 * REQUEST.size)
        got = Signal(range(REQUEST.size + 1))
        load = Signal()
        product, multiplied = _product(m, _field(header, "width"), _field(header, "height"),
                                       load)
        refusal = self._refusal(header, header_crc.crc, product)
        command = _field(header, "command")
        info = (command == protocol.INFO_REQUEST) & ~refusal.any()
        status = Signal(8)
        # A refused request's reply is a frame's: the header and the trailer.
        m.d.comb += [self.order.payload.kind.eq(Mux(info, protocol.INFO_REQUEST, protocol.FRAME)),
                     self.order.payload.seq.eq(_field(header, "seq")),
                     self.order.payload.status.eq(status)]
        sent_crc = Signal(16)
        x, y = Signal.like(self.width), Signal.like(self.height)
        last_x = x == self.width - 1
        last_pixel = last_x & (y == self.height - 1)
        m.d.comb += [self.o.payload.sof.eq((x == 0) & (y == 0)), self.o.payload.eol.eq(last_x)]
        with m.If(self.o.valid & self.o.ready):
            m.d.sync += [x.eq(Mux(last_x, 0, x + 1)), y.eq(Mux(last_x, y + 1, y))]
        # A request cut short is an error (a header's gets no reply: the next check sets the
        # status afresh); a frame's is padded out.
        with m.If(expecting & timed_out & ~take):
            m.d.sync += status.eq(status | Status.TIMEOUT)
            m.d.comb += self.error.eq(1)

        magic = protocol.REQUEST_MAGIC
        with m.FSM(name="receive") as fsm:
            with m.State("hunt"):
                # Each first byte of the magic restarts the header's CRC, so that it holds the
                # magic's CRC once the magic is complete (the magic's two bytes differ).
                m.d.comb += [self.i.ready.eq(1), header_crc.valid.eq(take),
                             header_crc.start.eq(take & (byte == magic & 0xFF))]
                with m.If(take):
                    m.d.sync += header.eq(Cat(header[8:], byte))
                    with m.If(Cat(header[-8:], byte) == magic):
                        m.d.sync += got.eq(2)
                        m.next = "header"
            with m.State("header"):
                m.d.comb += [self.i.ready.eq(1), expecting.eq(1),
                             header_crc.valid.eq(take & (got < REQUEST.offset("crc")))]
                with m.If(take):
                    m.d.sync += [header.eq(Cat(header[8:], byte)), got.eq(got + 1)]
                    with m.If(got == REQUEST.size - 1):
                        m.next = "load"
                with m.Elif(timed_out):
                    m.next = "hunt"
            with m.State("load"):
                m.d.comb += load.eq(1)
                m.next = "multiply"
            with m.State("multiply"):
                with m.If(multiplied):          # width x height, for the length check
                    m.next = "check"
            with m.State("check"):
                m.d.sync += [got.eq(0), x.eq(0), y.eq(0), overflowed.eq(0),
                             status.eq(refusal | Mux(overflowed, Status.OVERFLOW, 0))]
                with m.If(refusal.any()):
                    m.d.comb += self.error.eq(1)
                    m.next = "wait"
                with m.Elif(command == protocol.FRAME):
                    m.d.sync += [self.width.eq(_field(header, "width")),
                                 self.height.eq(_field(header, "height")),
                                 self.threshold.eq(_field(header, "threshold"))]
                    m.next = "start"
                with m.Else():
                    m.next = "wait"
            with m.State("start"):
                # The processor has the settings by now, from the cycle before the SOF.
                m.d.comb += [self.order.valid.eq(1), payload_crc.start.eq(1)]
                with m.If(self.order.ready):
                    m.next = "payload"
            with m.State("payload"):
                m.d.comb += [self.o.valid.eq(self.i.valid), self.i.ready.eq(self.o.ready),
                             self.o.payload.pixels[0].eq(byte), expecting.eq(1),
                             payload_crc.valid.eq(take)]
                with m.If(take):
                    with m.If(last_pixel):
                        m.next = "payload_crc"
                with m.Elif(timed_out):
                    m.next = "pad"
            with m.State("pad"):
                # The rest of a frame cut short, as zeros: the processor's frame completes.
                m.d.comb += self.o.valid.eq(1)
                with m.If(self.o.ready & last_pixel):
                    m.next = "wait"
            with m.State("payload_crc"):
                m.d.comb += [self.i.ready.eq(1), expecting.eq(1)]
                with m.If(take):
                    m.d.sync += [sent_crc.eq(Cat(sent_crc[8:], byte)), got.eq(got + 1)]
                    with m.If(got == 1):
                        with m.If(Cat(sent_crc[8:], byte) != payload_crc.crc):
                            m.d.sync += status.eq(status | Status.PAYLOAD_CRC)
                            m.d.comb += self.error.eq(1)
                        m.next = "wait"
                with m.Elif(timed_out):
                    m.next = "wait"
            with m.State("wait"):
                m.d.comb += [self.order.valid.eq(1), self.order.payload.done.eq(1)]
                with m.If(self.order.ready):
                    m.next = "hunt"
        m.d.comb += self.busy.eq(~fsm.ongoing("hunt"))
        return m

    def _refusal(self, header, crc, product):
        """The trailer's status bits that refuse the request in ``header`` (0: accepted),
        given the CRC of its first 14 bytes and ``product``, its width x height."""
        command = _field(header, "command")
        frame = command == protocol.FRAME
        fits = (width_fits(_field(header, "width"), lanes=1, max_width=self.max_width)
                & height_fits(_field(header, "height"), max_height=self.max_height))
        return Mux(_field(header, "crc") != crc, Status.HEADER_CRC,
                   Mux(~frame & (command != protocol.INFO_REQUEST), Status.COMMAND,
                       Mux(frame, Mux(fits, 0, Status.SIZE)
                           | Mux(_field(header, "length") != product, Status.LENGTH, 0), 0)))
