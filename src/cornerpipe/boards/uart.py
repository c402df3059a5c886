"""A UART receiver and transmitter: 8 data bits, no parity, 1 stop bit, ``divisor`` clock
cycles per bit (at least 4). amaranth-stdio's serial core has no release on PyPI that works
with Amaranth 0.5, so these are cornerpipe's own."""

from amaranth.hdl import Cat, Module, Signal
from amaranth.lib import stream, wiring
from amaranth.lib.cdc import FFSynchronizer
from amaranth.lib.wiring import In, Out

from ..spec import check_integer

__all__ = ["UARTReceiver", "UARTTransmitter", "MIN_DIVISOR"]

#: Fewer clocks per bit leave no middle of a bit to sample.
MIN_DIVISOR = 4


def _check_divisor(divisor):
    return check_integer("divisor", divisor, least=MIN_DIVISOR)


class UARTReceiver(wiring.Component):
    """Bytes from the ``rx`` line on ``o``.

    ``o`` has no room for a second byte: a byte not taken by the time the next one's stop bit
    is sampled is replaced by it, and ``overflow`` pulses. ``framing_error`` pulses for a byte
    whose stop bit is low (the byte is dropped). Latency: a byte is valid from the middle of
    its stop bit.
    """
    rx: In(1, init=1)
    o: Out(stream.Signature(8))
    overflow: Out(1)
    framing_error: Out(1)

    def __init__(self, divisor):
        self.divisor = _check_divisor(divisor)
        super().__init__()

    def elaborate(self, platform):
        m = Module()
        divisor = self.divisor
        line = Signal(init=1)
        m.submodules.sync = FFSynchronizer(self.rx, line, init=1)
        timer = Signal(range(divisor))
        bits = Signal(range(9))
        shift = Signal(8)
        tick = timer == 0
        with m.If(~tick):
            m.d.sync += timer.eq(timer - 1)
        with m.If(self.o.ready):
            m.d.sync += self.o.valid.eq(0)

        with m.FSM():
            with m.State("idle"):
                # The start bit's edge lies within the cycle before it is seen: waiting half a
                # bit from here samples each bit between its middle and a quarter after it.
                with m.If(~line):
                    m.d.sync += timer.eq(divisor // 2 - 1)
                    m.next = "start"
            with m.State("start"):
                with m.If(tick):
                    with m.If(line):
                        m.next = "idle"                 # a glitch, not a start bit
                    with m.Else():
                        m.d.sync += [timer.eq(divisor - 1), bits.eq(0)]
                        m.next = "data"
            with m.State("data"):
                with m.If(tick):
                    m.d.sync += [shift.eq(Cat(shift[1:], line)), bits.eq(bits + 1),
                                 timer.eq(divisor - 1)]
                    with m.If(bits == 7):
                        m.next = "stop"
            with m.State("stop"):
                # Back to idle from the middle of the stop bit, to see the next start edge.
                with m.If(tick):
                    with m.If(line):
                        m.d.sync += [self.o.payload.eq(shift), self.o.valid.eq(1)]
                        m.d.comb += self.overflow.eq(self.o.valid & ~self.o.ready)
                    with m.Else():
                        m.d.comb += self.framing_error.eq(1)
                    m.next = "idle"
        return m


class UARTTransmitter(wiring.Component):
    """The bytes of ``i`` on the ``tx`` line, back to back: a byte is taken as its start bit
    begins, so a stream that keeps ``i.valid`` high keeps the line busy."""
    i: In(stream.Signature(8))
    tx: Out(1, init=1)

    def __init__(self, divisor):
        self.divisor = _check_divisor(divisor)
        super().__init__()

    def elaborate(self, platform):
        m = Module()
        divisor = self.divisor
        timer = Signal(range(divisor))
        shift = Signal(9, init=0x1FF)       # the data bits and the stop bit, LSB first
        left = Signal(range(11))            # bits still to send, the start bit included
        with m.If(timer != 0):
            m.d.sync += timer.eq(timer - 1)
        with m.Elif(left != 0):
            m.d.sync += [self.tx.eq(shift[0]), shift.eq(Cat(shift[1:], 1)),
                         left.eq(left - 1), timer.eq(divisor - 1)]
        with m.Else():
            m.d.comb += self.i.ready.eq(1)
            with m.If(self.i.valid):
                m.d.sync += [self.tx.eq(0), shift.eq(Cat(self.i.payload, 1)), left.eq(9),
                             timer.eq(divisor - 1)]
        return m
