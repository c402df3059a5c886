"""The board's protocol engine: requests of :mod:`.protocol` in from the UART's bytes, the
FAST processor fed as the pixels arrive, replies out. It is the wiring of three parts joined
by streams, and the processor:

- :class:`~.request_receiver.RequestReceiver` takes the bytes (through a small FIFO), checks
  each request's header, feeds an accepted frame's pixels to the processor and tells the
  transmitter what to reply (its ``order`` stream);
- :class:`~.keypoint_buffer.KeypointBuffer` holds the processor's keypoints until the link
  takes them, so the processor is never stalled by the reply (a keypoint that finds it full
  is dropped and counted);
- :class:`~.reply_transmitter.ReplyTransmitter` sends each reply: its header as soon as the
  request is accepted (or refused), each keypoint as it leaves the buffer, then the trailer
  once the request is all in and the processor's frame has ended, and the reply's CRC.

The engine answers one request at a time; the host waits for each reply. Bytes that arrive
meanwhile wait in the receive FIFO (``OVERFLOW`` in the next reply if it overflows).
"""

from amaranth.hdl import Module
from amaranth.lib import stream, wiring
from amaranth.lib.fifo import SyncFIFOBuffered
from amaranth.lib.wiring import In, Out

from ..gateware import FastProcessor
from . import protocol
from .keypoint_buffer import KeypointBuffer
from .reply_transmitter import ReplyTransmitter
from .request_receiver import RequestReceiver

__all__ = ["ProtocolEngine", "RX_FIFO_DEPTH"]

#: Bytes the UART may get ahead of the receiver (it waits a few cycles per header check).
RX_FIFO_DEPTH = 16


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
        self.config, self.fifo_depth, self.timeout = config, fifo_depth, timeout
        self.clock_hz, self.baud = int(clock_hz), int(baud)
        # The parts are built here, so that a bad fifo_depth or timeout fails at once.
        self.receiver = RequestReceiver(max_width=config.max_width,
                                        max_height=config.max_height, timeout=timeout)
        self.keypoints = KeypointBuffer(config, fifo_depth=fifo_depth)
        self.transmitter = ReplyTransmitter(config, info=self.info_fields())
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
        m.submodules.processor = processor = FastProcessor(self.config)
        m.submodules.rx_fifo = rx_fifo = SyncFIFOBuffered(width=8, depth=RX_FIFO_DEPTH)
        m.submodules.receiver = receiver = self.receiver
        m.submodules.keypoints = keypoints = self.keypoints
        m.submodules.transmitter = transmitter = self.transmitter

        wiring.connect(m, wiring.flipped(self.rx), rx_fifo.w_stream)
        wiring.connect(m, rx_fifo.r_stream, receiver.i)
        wiring.connect(m, receiver.o, processor.i)
        wiring.connect(m, processor.keypoints, keypoints.i)
        wiring.connect(m, receiver.order, transmitter.order)
        wiring.connect(m, keypoints.o, transmitter.records)
        wiring.connect(m, transmitter.o, wiring.flipped(self.tx))
        m.d.comb += [
            # The frame's settings hold from before its SOF until the next request.
            processor.width.eq(receiver.width), processor.height.eq(receiver.height),
            processor.threshold.eq(receiver.threshold),
            processor.o.ready.eq(1),                    # the dense output is not needed
            receiver.overflow.eq(self.rx_overflow),
            transmitter.errors.eq(receiver.errors),
            transmitter.processor_errors.eq(processor.errors[:8]),
            self.error.eq(receiver.error),
            # The receiver is busy until the reply's last byte has gone.
            self.active.eq(receiver.busy),
        ]
        return m
