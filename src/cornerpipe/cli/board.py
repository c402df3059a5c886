"""``cornerpipe board``: FPGA boards; build a bitstream, program it, run pictures through a
board over its UART, or simulate the whole board."""

import argparse
import functools
import signal
import sys
import time
from pathlib import Path

from ..files import json_text, write_json
from . import ExitStatus, runner
from .options import (
    UsageError,
    add_command,
    add_detection_options,
    add_image_options,
    add_json_option,
    add_max_height_option,
    add_max_width_option,
    add_subcommands,
    options_from_args,
    params_from_args,
    positive_float,
    positive_int,
    processor_config,
)


def add_parser(subparsers):
    add_command(subparsers, "board", None, "FPGA boards: build a bitstream, program it, run "
                "pictures through a board over its UART, or simulate the whole board",
                _add_actions)


def _add_actions(parser):
    actions = add_subcommands(parser, "action", "ACTION")
    add_command(actions, "build", _build, "build the board's bitstream and report its "
                "resources and timing at the board clock", _build_arguments,
                ("hdl", "boards", "synth"))
    add_command(actions, "program", _program, "load the built bitstream onto the board (or "
                "print the command)", _program_arguments, ("hdl", "boards"))
    add_command(actions, "run", _run, "detect corners in images on a board (or a simulated "
                "one) over its UART", _run_arguments, ("hdl", "boards"))
    add_command(actions, "simulate", _simulate, "the whole board design in Verilator, its UART "
                "served on a TCP socket", _simulate_arguments, ("hdl", "boards", "sim"))


def _listen_address(text):
    host, colon, port = text.rpartition(":")
    try:
        number = int(port)
    except ValueError:
        number = -1
    if not colon or not host or not 0 <= number <= 65535:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT such as 127.0.0.1:5555, not "
                                         f"{text!r}")
    return host, number


def _board_option(parser):
    from ..boards.tops import BOARDS
    parser.add_argument("--board", required=True, choices=BOARDS, metavar="B",
                        help=f"one of {', '.join(BOARDS)}")


def _size_options(parser):
    """The build's sizes, which ``board build`` and ``board simulate`` share with their
    defaults: a simulated board is the board's build."""
    from ..boards.tops import BOARDS
    add_max_width_option(parser, "the widest frame the design takes", default=None,
                         default_text="the board's, " + ", ".join(
                             f"{b.name} {b.max_width}" for b in BOARDS.values()))
    add_max_height_option(parser)
    parser.add_argument("--fifo-depth", type=positive_int, metavar="N",
                        help="keypoint FIFO entries (default: the board's, "
                             + ", ".join(f"{b.name} {b.fifo_depth}" for b in BOARDS.values())
                             + ")")


def _build_arguments(parser):
    _board_option(parser)
    _size_options(parser)
    add_detection_options(parser, threshold=False)
    parser.add_argument("-o", "--output", metavar="DIR",
                        help="the build folder (default: under the cornerpipe cache, "
                             "<cache>/boards/BOARD)")
    add_json_option(parser)


def _program_arguments(parser):
    _board_option(parser)
    parser.add_argument("-o", "--output", metavar="DIR",
                        help="the build folder of `board build` (default: its default)")


def _run_arguments(parser):
    parser.add_argument("--port", required=True, metavar="PORT",
                        help="a serial device (/dev/ttyUSB1) or any pyserial URL, such as "
                             "socket://127.0.0.1:5555 for `board simulate`")
    parser.add_argument("--baud", type=positive_int, default=3_000_000, metavar="B",
                        help="the serial device's baud rate (default %(default)s, every "
                             "board's)")
    parser.add_argument("--timeout", type=positive_float, default=10.0, metavar="S",
                        help="seconds without a byte before a reply is lost (default %(default)g)")
    parser.add_argument("--check", action="store_true",
                        help="compare every image's corners with the CPU detector's; exit 1 "
                             "on any difference")
    add_image_options(parser)
    add_detection_options(parser)


def _simulate_arguments(parser):
    _board_option(parser)
    parser.add_argument("--listen", type=_listen_address, default=("127.0.0.1", 5555),
                        metavar="HOST:PORT",
                        help="where to serve the UART (default 127.0.0.1:5555; port 0 "
                             "picks a free one)")
    _size_options(parser)
    add_detection_options(parser, threshold=False)


def _board_config(args, board):
    """The processor of ``board``'s build (its max_width unless --max-width is given)."""
    from ..boards.core import check_config
    config = processor_config(options_from_args(args),
                              max_width=args.max_width or board.max_width,
                              max_height=args.max_height)
    check_config(config)
    return config


def _board_dir(args, board):
    from ..tools import cache_dir
    return Path(args.output) if args.output else cache_dir() / "boards" / board.name


def _build(args):
    from ..boards.build import build_bitstream
    from ..boards.tops import board_spec
    board = board_spec(args.board)
    config = _board_config(args, board)
    folder = _board_dir(args, board)
    if folder.exists() and not folder.is_dir():
        raise UsageError(f"--output {args.output} must be a folder")
    if args.json:
        runner.check_outputs([], {"--json": [args.json]})
    result = build_bitstream(board, config, folder, fifo_depth=args.fifo_depth,
                             progress=runner.progress)
    resources = result.resources
    used = ", ".join(f"{name} {cell['used']}/{cell['available']}"
                     for name, cell in sorted(result.utilisation.items()) if cell["used"])
    counted = "" if resources is None else (
        f"{resources.luts} LUTs, {resources.flip_flops} flip-flops, {resources.block_rams} "
        f"block RAMs; ")
    runner.say(f"{board.description}: {result.bitstream} ({result.bitstream_bytes} bytes) in "
               f"{result.seconds:.0f} s; {counted}nextpnr: {used}")
    verdict = "met" if result.timing_met else "NOT MET"
    runner.say(f"timing {verdict}: Fmax {result.fmax_mhz:.1f} MHz against the "
               f"{result.clock_mhz:g} MHz board clock; max_width {config.max_width}, "
               f"{config.options.describe()}, keypoint FIFO {result.fifo_depth}, UART "
               f"{board.baud} baud")
    if args.json:
        from dataclasses import asdict
        record = {**asdict(result), "timing_met": result.timing_met}
        if args.json == "-":
            sys.stdout.write(json_text(record))
        else:
            write_json(args.json, record)
    if not result.timing_met:
        runner.error(f"timing is not met at the {board.name}'s {result.clock_mhz:g} MHz "
                     f"clock (Fmax {result.fmax_mhz:.1f} MHz): do not use {result.bitstream}; "
                     "try a smaller --max-width")
        return ExitStatus.FAILURE
    return ExitStatus.SUCCESS


def _program(args):
    import shutil
    import subprocess

    from ..boards.tops import board_spec
    board = board_spec(args.board)
    bitstream = _board_dir(args, board) / f"top.{board.bitstream}"
    if not bitstream.exists():
        raise UsageError(f"no bitstream at {bitstream}: run cornerpipe board build --board "
                         f"{board.name}" + (f" -o {args.output}" if args.output else "")
                         + " first")
    command = [part.format(bitstream=bitstream) for part in board.programmer]
    if shutil.which(command[0]) is None:
        runner.say(f"{command[0]} is not installed; to program the {board.description}, run:")
        runner.say(" ".join(command))
        raise UsageError(f"{command[0]} is not installed: the {board.name} was not programmed")
    status = subprocess.call(command)
    if status != 0:
        runner.error(f"{command[0]} failed ({_status_text(status)}): the {board.name} was not "
                     f"programmed")
        return ExitStatus.FAILURE
    return ExitStatus.SUCCESS


def _status_text(status):
    """A child's exit status in words (negative: the signal that ended it)."""
    return f"exit {status}" if status > 0 else f"killed by signal {-status}"


def _board_task(work, *, board, info, params, check, formats, from_16_bit):
    from ..boards.host import BoardError
    from ..boards.protocol import ProtocolError
    item, paths = work
    image, unusable = runner.read(item, from_16_bit)
    if unusable:
        return unusable
    height, width = image.pixels.shape
    if width > info.max_width or height > info.max_height:
        return runner.Outcome(image.name, problem=f"{image.name}: {width} x {height} is larger "
                                                  f"than the board's build takes "
                                                  f"({info.max_width} x {info.max_height})")
    start = time.perf_counter()
    try:
        corners, reply = board.detect(image.pixels, params)
    except (BoardError, ProtocolError) as problem:
        return runner.Outcome(image.name, note=image.note, failure=f"{image.name}: {problem}")
    seconds = time.perf_counter() - start
    outcome = runner.Outcome(image.name, corners, {"seconds": seconds, "reply": reply},
                             image.note)
    outcome.extra["board"] = {"found": reply.count, "dropped": reply.dropped,
                              "errors": reply.errors, "seconds": seconds}
    if reply.dropped:
        outcome.failure = (f"{image.name}: the board dropped {reply.dropped} of its "
                           f"{reply.count} keypoints (its FIFO of {info.fifo_depth} and the "
                           f"link could not carry them all)")
    if check:
        from ..detect import detect
        expected = detect(image.pixels, params)
        matches = expected == corners
        outcome.extra["board"]["matches_cpu"] = bool(matches)
        outcome.info["matches"] = bool(matches)
        if not matches:
            outcome.info["failed"] = True
    return runner.with_texts(runner.with_overlay(outcome, image, paths.get("--overlay")),
                             formats)


def _run(args):
    from ..boards.host import Board, BoardError, open_port
    from ..boards.protocol import ProtocolError
    params = params_from_args(args)
    try:
        port = open_port(args.port, None if args.port.startswith(("socket:", "loop:"))
                         else args.baud)
    except BoardError as problem:
        raise UsageError(f"--port {args.port}: {problem}") from None
    with port:
        board = Board(port, timeout=args.timeout)
        try:
            info = board.info()
        except (ProtocolError, BoardError) as problem:
            raise UsageError(f"--port {args.port}: no cornerpipe board answers there "
                             f"({problem})") from None
        asked, built = params.options.to_dict(), info.options.to_dict()
        asked.pop("preset")
        built.pop("preset")
        if asked != built:
            raise UsageError(f"the board's bitstream was built for {info.options.describe()}, "
                             f"not {params.options.describe()}: give the options it was built "
                             f"with, or build and program one for these")
        feedback = runner.Feedback(args.quiet, True)
        feedback.note(f"board at {args.port}: {info.describe()}")
        task = functools.partial(_board_task, board=board, info=info, params=params,
                                 check=args.check, formats=runner.output_formats(args),
                                 from_16_bit=args.from_16_bit)

        def summary(outcome):
            corners, reply = outcome.corners, outcome.info["reply"]
            line = (f"{outcome.name}: {corners.width} x {corners.height}, {params.describe()}: "
                    f"{len(corners)} corners on the board in {outcome.info['seconds']:.2f} s")
            if reply.dropped:
                line += f" ({reply.dropped} of {reply.count} dropped)"
            if "matches" in outcome.info:
                line += ("; the same as the CPU detector" if outcome.info["matches"] else
                         "; DIFFERENT from the CPU detector")
            yield line

        return runner.run_on_images(args, task, summary)


def _simulate(args):
    from ..boards.simulate import start_simulation
    from ..boards.tops import board_spec
    board = board_spec(args.board)
    config = _board_config(args, board)
    host, port = args.listen
    process, address = start_simulation(board, config, host, port, fifo_depth=args.fifo_depth,
                                        progress=runner.progress)
    previous = signal.signal(signal.SIGTERM,
                             lambda signum, frame: sys.exit(ExitStatus.TERMINATED))
    try:
        runner.say(f"simulated {board.name} board (max_width {config.max_width}, "
                   f"{config.options.describe()}, {board.clock_hz // board.baud} clock cycles "
                   f"per bit) listening on {address}: cornerpipe board run --port "
                   f"socket://{address} --preset {config.options.preset} ...")
        return process.wait()
    finally:
        signal.signal(signal.SIGTERM, previous)
        if process.poll() is None:
            process.kill()
            process.wait()


