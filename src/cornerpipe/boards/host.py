"""The host side of the link: a :class:`Board` on any pyserial port (a device such as
/dev/ttyUSB1, or a URL such as ``socket://127.0.0.1:5555`` for ``cornerpipe board simulate``)
sends requests and reads the replies of :mod:`.protocol`.

The host waits for each reply before it sends the next request (the board has no room for a
second request while it answers the first). A reply is found by its magic: bytes before it
are skipped and counted, so the host resynchronises after line noise or a reply it gave up on.
"""

import time
from dataclasses import dataclass

import numpy as np

from .. import spec
from ..results import Corners
from .protocol import (
    END_MARK,
    FRAME,
    INFO,
    INFO_REQUEST,
    RECORD,
    REPLY,
    REPLY_MAGIC,
    TRAILER,
    ProtocolError,
    Status,
    crc16,
    frame_request,
    info_request,
    options_of,
)

__all__ = ["Board", "BoardInfo", "FrameReply", "ReplyReader", "BoardError", "open_port"]

#: Seconds without a byte after which a reply counts as lost.
DEFAULT_TIMEOUT = 10.0


class BoardError(Exception):
    """The board refused or could not carry out a request; the message says why."""


@dataclass(frozen=True)
class BoardInfo:
    """What a build is: from the info reply."""
    version: int
    options: spec.DetectorOptions
    lanes: int
    max_width: int
    max_height: int
    fifo_depth: int
    clock_hz: int
    baud: int
    errors: int

    def describe(self):
        return (f"{self.options.describe()}, max_width {self.max_width}, max_height "
                f"{self.max_height}, keypoint FIFO {self.fifo_depth}, clock "
                f"{self.clock_hz / 1e6:g} MHz, {self.baud / 1e6:g} Mbaud")


@dataclass(frozen=True)
class FrameReply:
    seq: int
    records: list          # (x, y, score) as the board sent them
    status: int
    count: int
    dropped: int
    errors: int
    processor_errors: int


class ReplyReader:
    """Reads replies from a port (anything with ``read(n)`` that returns fewer bytes on a
    timeout). ``skipped`` counts the bytes passed over while looking for a reply's magic."""

    def __init__(self, port, timeout=DEFAULT_TIMEOUT):
        self.port, self.timeout = port, timeout
        self.skipped = 0
        self._pending = bytearray()    # bytes read past a false start, to be read again

    def _read(self, count):
        data = self._pending[:count]
        del self._pending[:count]
        deadline = time.monotonic() + self.timeout
        while len(data) < count:
            chunk = self.port.read(count - len(data))
            if chunk:
                data += chunk
                deadline = time.monotonic() + self.timeout
            elif time.monotonic() > deadline:
                raise ProtocolError(f"no reply from the board for {self.timeout:g} s "
                                    f"(got {len(data)} of {count} bytes)")
        return bytes(data)

    def _header(self):
        """The next reply header: bytes before the magic are skipped, and so is a magic
        followed by no known kind of reply (a false start in line noise)."""
        magic = REPLY_MAGIC.to_bytes(2, "little")
        while True:
            window = self._read(2)
            while window != magic:
                self.skipped += 1
                window = window[1:] + self._read(1)
            rest = self._read(REPLY.size - 2)
            header = REPLY.unpack(window + rest)
            if header["kind"] in (FRAME, INFO_REQUEST):
                return window + rest, header
            self.skipped += 1
            self._pending[:0] = window[1:] + rest

    def read(self):
        """The next reply: a :class:`FrameReply` or an info dict. A reply whose CRC is wrong
        raises ProtocolError (the reader is then past it, ready for the next)."""
        head, header = self._header()
        body = bytearray(head)
        if header["kind"] == INFO_REQUEST:
            block = self._read(INFO.size)
            body += block
            fields = INFO.unpack(block)
            self._check_crc(body, fields["crc"], "info reply")
            return {**fields, "seq": header["seq"]}
        records = []
        while True:
            record = self._read(RECORD.size)
            if int.from_bytes(record[:2], "little") == END_MARK:
                break
            body += record
            fields = RECORD.unpack(record)
            records.append((fields["x"], fields["y"], fields["score"]))
        trailer = record + self._read(TRAILER.size - RECORD.size)
        body += trailer
        fields = TRAILER.unpack(trailer)
        self._check_crc(body, fields["crc"], "reply")
        return FrameReply(header["seq"], records, fields["status"], fields["count"],
                          fields["dropped"], fields["errors"], fields["processor_errors"])

    @staticmethod
    def _check_crc(body, crc, what):
        if crc16(bytes(body[:-2])) != crc:
            raise ProtocolError(f"the {what}'s CRC is wrong ({len(body)} bytes): line noise?")


def open_port(port, baud=None, timeout=0.2):
    """A pyserial port for a device name or any pyserial URL."""
    import serial
    try:
        if baud is None:
            return serial.serial_for_url(port, timeout=timeout)
        return serial.serial_for_url(port, baudrate=baud, timeout=timeout)
    except (serial.SerialException, ValueError) as problem:
        raise BoardError(f"cannot open {port}: {problem}") from None


class Board:
    """A board running a cornerpipe build, on an open port."""

    def __init__(self, port, timeout=DEFAULT_TIMEOUT):
        self.port = port
        self.reader = ReplyReader(port, timeout)
        self.seq = 0

    def _next_seq(self):
        self.seq = (self.seq + 1) & 0xFF
        return self.seq

    def _exchange(self, request, seq):
        self.port.write(request)
        self.port.flush()
        while True:
            reply = self.reader.read()
            seq_of = reply["seq"] if isinstance(reply, dict) else reply.seq
            if seq_of == seq:
                return reply
            # A late reply to an earlier request the host gave up on: skip it.

    def info(self):
        seq = self._next_seq()
        head = self._exchange(info_request(seq), seq)
        if not isinstance(head, dict):
            raise ProtocolError(f"the board answered an info request with a frame reply "
                                f"(status {Status.describe(head.status)})")
        return BoardInfo(
            version=head["version"],
            options=options_of(head),
            lanes=head["lanes"], max_width=head["max_width"], max_height=head["max_height"],
            fifo_depth=head["fifo_depth"], clock_hz=head["clock_hz"], baud=head["baud"],
            errors=head["errors"])

    def send_frame(self, pixels, threshold):
        """The board's raw reply to one frame (a :class:`FrameReply`), whatever its status."""
        seq = self._next_seq()
        return self._exchange(frame_request(seq, np.ascontiguousarray(pixels, np.uint8),
                                            threshold), seq)

    def detect(self, pixels, params):
        """The corners of ``pixels`` found on the board, and its reply. Raises BoardError
        when the board refused the frame or could not carry it out."""
        reply = self.send_frame(pixels, params.threshold)
        if reply.status:
            raise BoardError(f"the board refused the frame: {Status.describe(reply.status)} "
                             f"(status {reply.status:#04x})")
        if len(reply.records) != reply.count - reply.dropped:
            raise ProtocolError(f"the reply holds {len(reply.records)} keypoints, but says "
                                f"{reply.count} found and {reply.dropped} dropped")
        height, width = pixels.shape
        records = np.array(reply.records, dtype=np.int32).reshape(-1, 3)
        corners = Corners(x=records[:, 0], y=records[:, 1], score=records[:, 2],
                          width=width, height=height, params=params)
        return corners, reply
