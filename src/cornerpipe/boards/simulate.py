"""The whole board design in Verilator, serving its UART on a TCP socket: what
``cornerpipe board simulate`` runs, and what ``board run --port socket://HOST:PORT`` talks to.

The simulated design is :class:`~.core.BoardCore` (UART, protocol engine, processor, keypoint
FIFO) at the board's own clock-to-baud ratio (4 clock cycles per bit on the iCEBreaker), its
``rx``/``tx`` bridged to the socket by board_harness.cpp. Builds are cached like
:mod:`cornerpipe.sim.verilator`'s, keyed by the parameters and by every source that shapes
the design or the build.
"""

import json
import subprocess
from pathlib import Path

from ..sim.verilator import (
    build_key,
    cached_build,
    config_description,
    optimisation,
    source_digest,
    toolchain_description,
    verilator_options,
)
from ..tools import ToolError, cache_dir
from .core import BoardCore

__all__ = ["build_simulation", "start_simulation", "SIMULATED_TIMEOUT"]

HARNESS = "board_harness.cpp"
#: The engine's payload timeout in the simulation, in clock cycles: the board's tenth of a
#: second would be millions of simulated cycles, seconds of waiting for a test of a frame cut
#: short. 20000 cycles are 500 byte times at 4 cycles per bit.
SIMULATED_TIMEOUT = 20_000
TOP = "board"


def _core(board, config, fifo_depth):
    return BoardCore(config, clock_hz=board.clock_hz, baud=board.baud,
                     fifo_depth=fifo_depth or board.fifo_depth, timeout=SIMULATED_TIMEOUT)


def _description(board, config, fifo_depth):
    here = Path(__file__).parent
    return {"board": board.name, "clock_hz": board.clock_hz, "baud": board.baud,
            **config_description(config), "fifo_depth": fifo_depth or board.fifo_depth,
            "timeout": SIMULATED_TIMEOUT,
            "sources": source_digest(here / HARNESS, *here.glob("*.py")),
            **toolchain_description()}


def build_simulation(board, config, *, fifo_depth=None, progress=None):
    """The harness executable for ``board`` with the processor ``config``, built if not
    cached."""
    description = _description(board, config, fifo_depth)
    target = cache_dir() / "board-sim" / build_key(description)

    def write_sources(folder):
        from amaranth.back import verilog
        from amaranth.hdl import ClockDomain, Module
        core = _core(board, config, fifo_depth)
        m = Module()
        m.domains.sync = domain = ClockDomain(reset_less=True)
        m.submodules.core = core
        (folder / f"{TOP}.v").write_text(verilog.convert(
            m, name=TOP, ports=[domain.clk, core.rx, core.tx, core.heartbeat, core.activity,
                                core.error], emit_src=False))
        (folder / HARNESS).write_bytes((Path(__file__).parent / HARNESS).read_bytes())
        return [f"{TOP}.v", HARNESS]

    return cached_build(target, "board_harness", description, write_sources, top=TOP,
                        make_flags=" ".join(optimisation()), extra=verilator_options(),
                        progress=progress,
                        announce=f"building the Verilator simulation of the {board.name} design "
                                 f"(max_width {config.max_width}, {config.options.describe()}); "
                                 f"cached in {target}")


def _die_with_parent():
    """In the harness's process, on Linux: end with the process that started it, so that a
    killed ``board simulate`` leaves no simulation running."""
    try:
        import ctypes
        import signal
        ctypes.CDLL(None).prctl(1, signal.SIGTERM)    # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def start_simulation(board, config, host, port, *, fifo_depth=None, progress=None):
    """Start the simulated board listening on ``host``:``port`` (0: a free port); returns
    the process and the address it listens on ("HOST:PORT")."""
    executable = build_simulation(board, config, fifo_depth=fifo_depth, progress=progress)
    divisor = board.clock_hz // board.baud
    process = subprocess.Popen([str(executable), host, str(port), str(divisor)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               preexec_fn=_die_with_parent)
    line = process.stdout.readline()
    if not line:
        process.wait()
        raise ToolError(f"the simulated board did not start: {process.stderr.read().strip()}")
    return process, json.loads(line)["listening"]
