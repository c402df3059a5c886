"""The link's protocol on the host side: framing, the CRC, and reading replies from a byte
stream that holds garbage, broken replies and late ones."""

import io

import numpy as np
import pytest

from cornerpipe import spec
from cornerpipe.boards import protocol
from cornerpipe.boards.host import Board, BoardError, ReplyReader
from cornerpipe.boards.protocol import (
    CRC,
    FRAME,
    INFO,
    INFO_REQUEST,
    RECORD,
    REPLY,
    REQUEST,
    TRAILER,
    ProtocolError,
    Status,
    crc16,
    reply_bytes,
)

INFO_FIELDS = dict(version=1, arc_length=9, score=0, nms=5, ties=0, lanes=1, max_width=48,
                   max_height=64, fifo_depth=16, clock_hz=12_000_000, baud=3_000_000, errors=3)


class FakePort:
    """A port whose replies are canned bytes: ``read`` gives what is left (less on a
    'timeout'), ``write`` keeps what the host sent."""

    def __init__(self, replies=b""):
        self.incoming = io.BytesIO(replies)
        self.written = bytearray()

    def read(self, count):
        return self.incoming.read(count)

    def write(self, data):
        self.written += data

    def flush(self):
        pass


def test_crc_is_crc16_ccitt_false():
    assert crc16(b"123456789") == 0x29B1     # the catalogue's check value
    assert crc16(b"") == 0xFFFF


def test_the_hosts_crc_is_the_catalogues():
    """crc16 (the C implementation) and CRC.compute (Amaranth's, the one the gateware is
    generated from) agree on random messages of every length up to 300 bytes."""
    rng = np.random.default_rng(7)
    for length in range(300):
        data = rng.integers(0, 256, length, dtype=np.uint8).tobytes()
        assert crc16(data) == CRC.compute(data), length


def test_layout_sizes():
    assert (REQUEST.size, REPLY.size, RECORD.size, TRAILER.size, INFO.size) == (16, 4, 6, 16, 24)
    # The trailer starts where a record would, with a mark no x reaches.
    assert TRAILER.fields[0] == ("mark", 2) and RECORD.fields[0] == ("x", 2)


def test_a_frame_request_is_header_pixels_and_payload_crc():
    pixels = np.arange(7 * 9, dtype=np.uint8).reshape(7, 9)
    request = protocol.frame_request(5, pixels, 35)
    header = protocol.parse_request_header(request[:16])
    assert (header.command, header.seq, header.width, header.height, header.threshold,
            header.length, header.crc_ok) == (FRAME, 5, 9, 7, 35, 63, True)
    assert request[:2] == b"CP"
    assert request[16:-2] == pixels.tobytes()
    assert int.from_bytes(request[-2:], "little") == crc16(pixels.tobytes())
    broken = bytearray(request[:16])
    broken[8] ^= 1
    assert not protocol.parse_request_header(bytes(broken)).crc_ok


def test_reading_a_frame_reply():
    records = [(3, 4, 100), (10, 4, 7), (5, 9, 4095)]
    reply = reply_bytes(FRAME, 7, records=records, count=3, errors=2)
    got = ReplyReader(FakePort(reply)).read()
    assert (got.seq, got.records, got.status, got.count, got.dropped, got.errors) == \
        (7, records, 0, 3, 0, 2)


def test_resynchronises_after_garbage_and_a_broken_reply():
    good = reply_bytes(FRAME, 2, records=[(8, 8, 9)], count=1)
    broken = bytearray(reply_bytes(FRAME, 1, records=[(1, 1, 1)], count=1))
    broken[6] ^= 0x40                                     # a flipped bit in a record
    garbage = b"\x00\xffC\x13CRxx"                        # with a false start of the magic
    reader = ReplyReader(FakePort(garbage + bytes(broken) + good), timeout=0.05)
    with pytest.raises(ProtocolError, match="CRC"):
        reader.read()
    assert reader.skipped == len(garbage)
    assert reader.read().records == [(8, 8, 9)]


def test_a_silent_port_is_a_protocol_error():
    with pytest.raises(ProtocolError, match="no reply from the board for 0.05 s"):
        ReplyReader(FakePort(b"CR\x46"), timeout=0.05).read()


def test_the_host_skips_late_replies_and_reads_the_build():
    late = reply_bytes(FRAME, 9, count=0)
    info = reply_bytes(INFO_REQUEST, 1, info=INFO_FIELDS)
    port = FakePort(late + info)
    board = Board(port, timeout=0.05)
    described = board.info()
    assert port.written == protocol.info_request(1)
    assert described.options == spec.resolve_options("kraft2008")
    assert (described.max_width, described.fifo_depth, described.errors) == (48, 16, 3)


def test_a_refused_frame_is_a_board_error():
    params = spec.resolve_params(35)
    port = FakePort(reply_bytes(FRAME, 1, status=Status.HEADER_CRC, errors=1))
    with pytest.raises(BoardError, match="bad header CRC"):
        Board(port, timeout=0.05).detect(np.zeros((7, 7), np.uint8), params)


def test_a_reply_missing_keypoints_is_a_protocol_error():
    params = spec.resolve_params(35)
    port = FakePort(reply_bytes(FRAME, 1, records=[(3, 3, 5)], count=4, dropped=1))
    with pytest.raises(ProtocolError, match="holds 1 keypoints, but says 4 found and 1"):
        Board(port, timeout=0.05).detect(np.zeros((7, 7), np.uint8), params)
