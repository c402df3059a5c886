"""The board-independent design: UART receiver and transmitter, the protocol engine (with the
processor and the keypoint FIFO in it) and the LEDs. A board top (:mod:`.tops`) gives it a
clock, the UART pins and LEDs; ``cornerpipe board simulate`` runs this same component in
Verilator with its ``rx`` and ``tx`` bridged to a TCP socket."""

from amaranth.hdl import Module, Signal
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from .. import spec
from .engine import ProtocolEngine
from .uart import UARTReceiver, UARTTransmitter

__all__ = ["BoardCore", "check_config"]


def check_config(config):
    """Refuse a processor the boards cannot run: one with a prefilter, which the protocol's
    info reply has no field for yet (a host would take its corners for unfiltered ones)."""
    if config.options.prefilter is not None:
        raise spec.ParameterError("prefilter", f"must be None on a board (its info reply does "
                                               f"not say it yet), not "
                                               f"{config.options.prefilter!r}")


class BoardCore(wiring.Component):
    """The whole board design but its clock and pins.

    ``rx``/``tx``: the UART lines (idle high). ``heartbeat`` blinks at about 1 Hz; ``activity``
    is lit while a request is taken or answered; ``error`` is lit for about a quarter of a
    second after each refused or failed request.
    """
    rx: In(1, init=1)
    tx: Out(1, init=1)
    heartbeat: Out(1)
    activity: Out(1)
    error: Out(1)

    def __init__(self, config, *, clock_hz, baud, fifo_depth, timeout=None):
        check_config(config)
        if clock_hz % baud:
            raise ValueError(f"the clock ({clock_hz} Hz) must be a whole number of baud "
                             f"periods ({baud} baud)")
        self.config, self.clock_hz, self.baud = config, int(clock_hz), int(baud)
        self.divisor = self.clock_hz // self.baud
        self.fifo_depth = fifo_depth
        # Long enough for the gaps of a USB-serial bridge; a tenth of a second by default.
        self.timeout = timeout if timeout is not None else self.clock_hz // 10
        super().__init__()

    def elaborate(self, platform):
        m = Module()
        m.submodules.receiver = receiver = UARTReceiver(self.divisor)
        m.submodules.transmitter = transmitter = UARTTransmitter(self.divisor)
        m.submodules.engine = engine = ProtocolEngine(
            self.config, fifo_depth=self.fifo_depth, timeout=self.timeout,
            clock_hz=self.clock_hz, baud=self.baud)
        wiring.connect(m, receiver.o, engine.rx)
        wiring.connect(m, engine.tx, transmitter.i)
        m.d.comb += [receiver.rx.eq(self.rx), self.tx.eq(transmitter.tx),
                     engine.rx_overflow.eq(receiver.overflow)]

        # LEDs: the heartbeat from a free-running counter, the error held for 1/4 s.
        half_second = max(self.clock_hz // 2, 2)
        beat = Signal(range(half_second))
        m.d.sync += beat.eq(beat + 1)
        with m.If(beat == half_second - 1):
            m.d.sync += [beat.eq(0), self.heartbeat.eq(~self.heartbeat)]
        quarter_second = max(self.clock_hz // 4, 2)
        held = Signal(range(quarter_second))
        with m.If(engine.error):
            m.d.sync += held.eq(quarter_second - 1)
        with m.Elif(held != 0):
            m.d.sync += held.eq(held - 1)
        m.d.comb += [self.error.eq(held != 0), self.activity.eq(engine.active)]
        return m
