"""``cornerpipe board run`` against ``cornerpipe board simulate``: the whole iCEBreaker design
(UART at its 4 clock cycles per bit, protocol engine, processor, keypoint FIFO) in Verilator
behind a TCP socket, driven by the same host code a real board gets."""

import json
import re

import numpy as np
import pytest
from PIL import Image

from cornerpipe import detect, spec
from cornerpipe.boards import protocol
from cornerpipe.boards.host import Board, ReplyReader, open_port
from cornerpipe.boards.protocol import FRAME, Status
from real_images import gray_image
from support import ERROR, process, run_process

pytestmark = pytest.mark.verilator

MAX_WIDTH, MAX_HEIGHT, FIFO_DEPTH = 48, 64, 8


@pytest.fixture(scope="module", params=["kraft2008", "opencv"])
def simulated_board(request):
    """(preset, "127.0.0.1:PORT") of a running `board simulate`, stopped after the module."""
    board = process("board", "simulate", "--board", "icebreaker", "--listen", "127.0.0.1:0",
                    "--max-width", MAX_WIDTH, "--max-height", MAX_HEIGHT, "--fifo-depth",
                    FIFO_DEPTH, "--preset", request.param)
    try:
        line = board.stdout.readline()
        listening = re.search(r"listening on ([\d.]+:\d+)", line)
        assert listening, board.stderr.read()
        yield request.param, listening[1]
    finally:
        board.terminate()
        board.wait(timeout=30)


def crops():
    """Small crops of real pictures, of the sizes a 48-wide build takes."""
    return {"camera": gray_image("camera")[300:340, 300:348],
            "gravel": gray_image("gravel")[100:140, 60:100],
            "astronaut": gray_image("astronaut")[200:233, 100:141]}


def test_board_run_matches_the_golden_model(simulated_board, tmp_path):
    preset, address = simulated_board
    paths = []
    for name, pixels in crops().items():
        paths.append(tmp_path / f"{name}.png")
        Image.fromarray(pixels).save(paths[-1])
    result = run_process("board", "run", "--port", f"socket://{address}", "--preset", preset,
                        "-t", 20, "--check", "--json", tmp_path / "board.json",
                        "--csv", tmp_path / "board.csv", *paths)
    assert result.returncode == 0, result.stderr
    assert "the same as the CPU detector" in result.stderr + result.stdout
    images = json.loads((tmp_path / "board.json").read_text())["images"]
    detected = run_process("detect", "--preset", preset, "-t", 20, "--json",
                          tmp_path / "cpu.json", "--csv", tmp_path / "cpu.csv", *paths)
    assert detected.returncode == 0, detected.stderr
    for board_record, cpu_record, (name, pixels) in zip(
            images, json.loads((tmp_path / "cpu.json").read_text())["images"],
            crops().items()):
        golden = detect(pixels, 20, preset=preset, backend="reference")
        assert board_record["corners"] == [{"x": int(c.x), "y": int(c.y), "score": int(c.score)}
                                           for c in golden], name
        assert len(golden) > 0, name
        assert board_record["corners"] == cpu_record["corners"]
        assert board_record["board"]["dropped"] == 0
    assert (tmp_path / "board.csv").read_text() == (tmp_path / "cpu.csv").read_text()


def _reply(board, request):
    board.port.write(request)
    return board.reader.read()


def test_corrupted_requests_get_error_replies_and_the_next_frame_works(simulated_board):
    preset, address = simulated_board
    params = spec.resolve_params(20, preset)
    pixels = crops()["camera"]
    with open_port(f"socket://{address}") as port:
        board = Board(port, timeout=20)
        before = board.info().errors
        good = protocol.frame_request(40, pixels, 20)

        bad_header = bytearray(good[:16])
        bad_header[8] ^= 0x01                     # the threshold, under the header's CRC
        reply = _reply(board, bytes(bad_header))
        assert (reply.status, reply.records, reply.count) == (Status.HEADER_CRC, [], 0)

        bad_payload = bytearray(good)
        bad_payload[-1] ^= 0xFF
        assert _reply(board, bytes(bad_payload)).status == Status.PAYLOAD_CRC

        short = good[:16 + pixels.size // 2]       # half the pixels, then nothing
        assert _reply(board, short).status == Status.TIMEOUT

        too_wide = protocol.request_bytes(FRAME, 41, MAX_WIDTH + 8, 8, 20,
                                          bytes((MAX_WIDTH + 8) * 8))
        reply = _reply(board, too_wide[:16])
        assert (reply.status, reply.count) == (Status.SIZE, 0)

        wrong_length = protocol.request_bytes(FRAME, 42, 48, 40, 20, pixels.tobytes(),
                                              length=100)
        assert _reply(board, wrong_length[:16]).status == Status.LENGTH

        corners, reply = board.detect(pixels, params)
        assert reply.status == 0
        assert corners == detect(pixels, 20, preset=preset, backend="reference")
        # The reply's errors field counts each malformed request.
        assert reply.errors == (before + 5) & 0xFFFF
        assert board.info().errors == reply.errors


def test_garbage_before_a_request_is_skipped(simulated_board):
    preset, address = simulated_board
    pixels = crops()["gravel"]
    with open_port(f"socket://{address}") as port:
        board = Board(port, timeout=20)
        port.write(b"\x00noise C\xff\x13P")
        corners, reply = board.detect(pixels, spec.resolve_params(20, preset))
        assert corners == detect(pixels, 20, preset=preset, backend="reference")
        # Noise that holds the magic starts a false header: it is refused by its CRC, and
        # the next request is taken.
        reply = _reply(board, b"noise CP" + bytes(range(14)))
        assert (reply.status, reply.count) == (Status.HEADER_CRC, 0)
        corners, reply = board.detect(pixels, spec.resolve_params(20, preset))
        assert corners == detect(pixels, 20, preset=preset, backend="reference")


def test_more_keypoints_than_the_fifo_and_link_carry_are_counted_as_dropped(simulated_board,
                                                                            tmp_path):
    """Bright dots every 4 pixels, each a corner, down to the last interior row. A record takes
    6 bytes of the link for a pixel's 1, but the NMS keeps corners too sparse to outrun it while
    the pixels come in; the last rows' corners, though, leave the processor at its clock rate
    once the last pixel is in (it drains itself), 11 of them at once for the 8-entry FIFO."""
    preset, address = simulated_board
    pixels = np.random.default_rng(0).integers(0, 3, (48, 48)).astype(np.uint8)
    pixels[4::4, 4::4] = 200
    expected = detect(pixels, 10, preset=preset, backend="reference")
    with open_port(f"socket://{address}") as port:
        reply = Board(port, timeout=20).send_frame(pixels, 10)
    assert reply.status == 0
    assert reply.count == len(expected) == 121
    assert reply.dropped > 0
    assert len(reply.records) == reply.count - reply.dropped
    # What arrived is a subsequence of the golden model's keypoints, in raster order.
    listed = [(int(c.x), int(c.y), int(c.score)) for c in expected]
    position = 0
    for record in reply.records:
        position = listed.index(record, position) + 1
    Image.fromarray(pixels).save(tmp_path / "dots.png")
    result = run_process("board", "run", "--port", f"socket://{address}", "--preset", preset,
                        "-t", 10, tmp_path / "dots.png")
    assert result.returncode == 1
    assert f"dropped {reply.dropped} of its {reply.count} keypoints" in result.stderr


def test_a_bitstream_for_another_preset_is_refused_in_one_line(simulated_board, tmp_path):
    preset, address = simulated_board
    other = "opencv" if preset == "kraft2008" else "kraft2008"
    Image.fromarray(crops()["camera"]).save(tmp_path / "camera.png")
    result = run_process("board", "run", "--port", f"socket://{address}", "--preset", other,
                        tmp_path / "camera.png")
    assert result.returncode == 2
    assert result.stderr.splitlines() == [
        f"{ERROR}the board's bitstream was built for {spec.resolve_options(preset).describe()}"
        f", not {spec.resolve_options(other).describe()}: give the options it was built with, "
        "or build and program one for these"]


def test_a_picture_larger_than_the_build_is_refused(simulated_board, tmp_path):
    preset, address = simulated_board
    Image.fromarray(gray_image("camera")[:40, :64]).save(tmp_path / "wide.png")
    result = run_process("board", "run", "--port", f"socket://{address}", "--preset", preset,
                        tmp_path / "wide.png")
    assert result.returncode == 2
    assert result.stderr.strip().endswith(
        f"64 x 40 is larger than the board's build takes ({MAX_WIDTH} x {MAX_HEIGHT})")


def test_the_reply_reader_is_past_each_reply(simulated_board):
    """Two requests back to back on one connection, each answered in turn."""
    preset, address = simulated_board
    with open_port(f"socket://{address}") as port:
        reader = ReplyReader(port, timeout=20)
        port.write(protocol.info_request(7))
        assert reader.read()["seq"] == 7
        port.write(protocol.info_request(8))
        assert reader.read()["seq"] == 8


def test_track_on_the_board_gives_the_cpu_paths_records(simulated_board):
    """`cornerpipe track --port`: the board's corners, described on the host, are the CPU
    path's features, so every record but the times is the same; a board built with another
    preset than ORB's is refused in one line."""
    from cornerpipe.boards.host import BoardError
    from cornerpipe.tracking import board_extractor, cpu_extractor, track
    from cornerpipe.tracking.synthetic import moving_camera
    preset, address = simulated_board
    if preset != "opencv":
        with pytest.raises(BoardError, match="build it with --preset opencv"):
            board_extractor(f"socket://{address}", 40, edge=8)
        return
    frames = [frame for frame, _ in moving_camera(gray_image("camera"), frames=5,
                                                  size=(48, 40), noise=0, seed=3)]
    extract = board_extractor(f"socket://{address}", 40, edge=8, max_features=100)
    try:
        on_board = list(track(frames, extractor=extract))
    finally:
        extract.close()
    on_cpu = list(track(frames, extractor=cpu_extractor(40, edge=8, max_features=100)))

    def without_times(records):
        return [{key: value for key, value in record.items() if key != "seconds"}
                for record in records]
    assert without_times(on_board) == without_times(on_cpu)
    assert all(record["features"] > 10 for record in on_cpu)
    assert all(record["inliers"] >= 8 for record in on_cpu[1:])
