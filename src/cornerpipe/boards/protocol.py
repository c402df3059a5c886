"""The UART link's framed protocol, defined once: the host program, the tests and the board's
gateware (:mod:`.engine` and its parts) all take their magic numbers, layouts and CRC from
here, and docs/boards.md shows the same tables.

Every multi-byte field is little-endian. A request is a 16-byte header (:data:`REQUEST`), then
for a frame ``width x height`` pixels in raster order and the payload's CRC (2 bytes). Each
request gets one reply: a 4-byte reply header (:data:`REPLY`), then

- for a frame: one 6-byte record per keypoint (:data:`RECORD`, x, y, score) as the processor
  finds them, then the 16-byte trailer (:data:`TRAILER`), which starts with
  :data:`END_MARK` where a record's x would be (no x reaches it);
- for an info request: the build's description (:data:`INFO`);
- for a request refused before any pixel reached the processor: the trailer alone, its
  ``status`` saying why.

The CRC is CRC-16/CCITT-FALSE (polynomial 0x1021, initial value 0xFFFF, no reflection) from
Amaranth's catalogue (:data:`CRC`, the gateware's; the host computes the same CRC with the
standard library's ``binascii.crc_hqx``): the header's covers its bytes 0..13, the payload's
the pixels, the reply's every reply byte before it.
"""

import binascii
from dataclasses import dataclass

from amaranth.lib.crc import catalog

from .. import spec

__all__ = ["REQUEST_MAGIC", "REPLY_MAGIC", "FRAME", "INFO_REQUEST", "END_MARK", "Layout",
           "REQUEST", "REPLY", "RECORD", "TRAILER", "INFO", "Status", "SCORES", "TIES",
           "VERSION", "CRC", "crc16", "options_code", "options_of", "Request",
           "request_bytes", "frame_request", "info_request", "parse_request_header",
           "reply_bytes", "ProtocolError"]

VERSION = 1
#: The first two bytes of every request ("CP" on the wire) and of every reply ("CR").
REQUEST_MAGIC = 0x5043
REPLY_MAGIC = 0x5243
#: Request commands, which the reply header repeats as its kind.
FRAME = 0x46          # "F": detect corners in the pixels that follow
INFO_REQUEST = 0x49   # "I": describe the build (no payload)
#: Where a record's x would be, the trailer's first field: no frame is this wide.
END_MARK = 0xFFFF

#: The CRC on bytes: ``CRC.compute(data)`` on the host, ``CRC.create()`` in the gateware.
CRC = catalog.CRC16_CCITT_FALSE(8)


class ProtocolError(Exception):
    """A reply that does not follow the protocol (bad CRC, unexpected bytes, no reply)."""


@dataclass(frozen=True)
class Layout:
    """A fixed-size little-endian record: ``fields`` is ((name, bytes), ...)."""
    name: str
    fields: tuple

    @property
    def size(self):
        return sum(size for _, size in self.fields)

    def offset(self, name):
        position = 0
        for field, size in self.fields:
            if field == name:
                return position
            position += size
        raise KeyError(name)

    def width(self, name):
        return dict(self.fields)[name]

    def pack(self, **values):
        return b"".join(int(values.get(field, 0)).to_bytes(size, "little")
                        for field, size in self.fields)

    def unpack(self, data):
        if len(data) != self.size:
            raise ProtocolError(f"a {self.name} is {self.size} bytes, not {len(data)}")
        values, position = {}, 0
        for field, size in self.fields:
            values[field] = int.from_bytes(data[position:position + size], "little")
            position += size
        return values


REQUEST = Layout("request header", (
    ("magic", 2), ("command", 1), ("seq", 1), ("width", 2), ("height", 2),
    ("threshold", 1), ("flags", 1), ("length", 4), ("crc", 2)))
REPLY = Layout("reply header", (("magic", 2), ("kind", 1), ("seq", 1)))
RECORD = Layout("keypoint record", (("x", 2), ("y", 2), ("score", 2)))
#: ``count``: keypoints the processor found in the frame; ``dropped``: how many of them the
#: keypoint FIFO had no room for (the reply carries ``count - dropped`` records);
#: ``errors``: malformed or refused requests since the board's reset (16 bits, wrapping);
#: ``processor_errors``: the processor's own malformed-frame count (low 8 bits; the engine
#: frames every request correctly, so it stays 0).
TRAILER = Layout("reply trailer", (
    ("mark", 2), ("status", 1), ("processor_errors", 1), ("count", 4), ("dropped", 4),
    ("errors", 2), ("crc", 2)))
#: The build: protocol version, the detection options fixed in the bitstream (``score`` and
#: ``ties`` index :data:`SCORES` and :data:`TIES`), the largest frame, the keypoint FIFO's
#: depth, the clock and the baud rate.
INFO = Layout("info block", (
    ("version", 1), ("arc_length", 1), ("score", 1), ("nms", 1), ("ties", 1), ("lanes", 1),
    ("max_width", 2), ("max_height", 2), ("fifo_depth", 2), ("clock_hz", 4), ("baud", 4),
    ("errors", 2), ("crc", 2)))

#: The info block's ``score`` and ``ties`` codes: indices into these.
SCORES = spec.SCORES
TIES = spec.NMS_TIES


class Status:
    """The trailer's ``status`` bits; 0 is a frame carried out in full."""
    HEADER_CRC = 0x01     # the header's CRC is wrong: nothing reached the processor
    COMMAND = 0x02        # an unknown command
    SIZE = 0x04           # width or height outside what the build takes
    LENGTH = 0x08         # the payload length is not width x height
    PAYLOAD_CRC = 0x10    # the pixels went in, but their CRC is wrong: retry the frame
    TIMEOUT = 0x20        # the payload stopped short; the frame was padded out
    OVERFLOW = 0x40       # bytes were lost at the receiver (sent before the last reply)

    NAMES = {HEADER_CRC: "bad header CRC", COMMAND: "unknown command",
             SIZE: "frame size outside the build", LENGTH: "payload length is not width x height",
             PAYLOAD_CRC: "bad payload CRC", TIMEOUT: "payload cut short (timeout)",
             OVERFLOW: "receiver overflow"}
    #: Refusals made from the header alone, before any pixel reaches the processor.
    REFUSED = HEADER_CRC | COMMAND | SIZE | LENGTH

    @classmethod
    def describe(cls, status):
        return ", ".join(name for bit, name in cls.NAMES.items() if status & bit) or "ok"


def crc16(data):
    """CRC-16/CCITT-FALSE of ``data``: the catalogue's CRC, computed by the standard library's
    C implementation of it (``binascii.crc_hqx`` from 0xFFFF), which keeps the host's CRC of a
    frame well inside the time its bytes take on the link (``CRC.compute`` is a Python loop)."""
    return binascii.crc_hqx(bytes(data), 0xFFFF)


@dataclass(frozen=True)
class Request:
    command: int
    seq: int
    width: int = 0
    height: int = 0
    threshold: int = 0
    length: int = 0
    crc_ok: bool = True


def request_bytes(command, seq, width=0, height=0, threshold=0, payload=b"", *, length=None):
    """A whole request: header (with its CRC), payload and the payload's CRC. ``length``
    overrides the header's payload length (for tests of refusals)."""
    header = REQUEST.pack(magic=REQUEST_MAGIC, command=command, seq=seq & 0xFF, width=width,
                          height=height, threshold=threshold,
                          length=len(payload) if length is None else length)
    header = header[:-2] + crc16(header[:-2]).to_bytes(2, "little")
    if command != FRAME:
        return header
    payload = bytes(payload)
    return header + payload + crc16(payload).to_bytes(2, "little")


def frame_request(seq, pixels, threshold):
    """The request for one frame: ``pixels`` a 2-D uint8 array."""
    height, width = pixels.shape
    return request_bytes(FRAME, seq, width, height, threshold, pixels.tobytes())


def info_request(seq):
    return request_bytes(INFO_REQUEST, seq)


def parse_request_header(data):
    fields = REQUEST.unpack(data)
    if fields["magic"] != REQUEST_MAGIC:
        raise ProtocolError(f"not a request: magic {fields['magic']:#06x}")
    return Request(fields["command"], fields["seq"], fields["width"], fields["height"],
                   fields["threshold"], fields["length"],
                   crc16(data[:-2]) == fields["crc"])


def options_code(options):
    """The info block's fields for a build's :class:`~cornerpipe.spec.DetectorOptions`."""
    return dict(arc_length=options.arc_length, score=SCORES.index(options.score),
                nms=options.nms, ties=TIES.index(options.nms_ties))


def options_of(fields):
    """The :class:`~cornerpipe.spec.DetectorOptions` an info block describes, named after the
    preset they equal (else "custom")."""
    values = dict(arc_length=fields["arc_length"], score=SCORES[fields["score"]],
                  nms=fields["nms"], nms_ties=TIES[fields["ties"]])
    preset = next((name for name, base in spec.PRESETS.items() if base == values), "custom")
    return spec.DetectorOptions(**values, preset=preset)


def reply_bytes(kind, seq, *, records=(), info=None, **trailer):
    """A whole reply as the board sends it (for the host's tests): the header, then the
    records and the trailer, or the info block. The CRC covers every byte before it."""
    body = REPLY.pack(magic=REPLY_MAGIC, kind=kind, seq=seq)
    if info is not None:
        body += INFO.pack(**info)[:-2]
    else:
        body += b"".join(RECORD.pack(x=x, y=y, score=score) for x, y, score in records)
        body += TRAILER.pack(mark=END_MARK, **trailer)[:-2]
    return body + crc16(body).to_bytes(2, "little")
