"""The IP core in Verilator, driven as software and a camera drive it: the generated core
(:class:`~cornerpipe.gateware.axi.core.AxiTop`, the Verilog of ``cornerpipe ip``) behind
ip_harness.cpp, which makes AXI4-Lite accesses and offers frames on the video stream from a
script, and takes the dense and keypoint streams. Each frame is set up as docs/ip.md's
driver sets it up (THRESHOLD, WIDTH, HEIGHT, MAX_KEYPOINTS, the frame_done interrupt, then
CONTROL.enable), streamed, waited for on ``irq``, and its events acknowledged; every
access's response is checked, and the keypoints are read off the stream."""

import json
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..tools import ToolError, cache_dir
from .verilator import (
    PORTS_HEADER,
    build_key,
    cached_build,
    config_description,
    optimisation,
    source_digest,
    toolchain_description,
    verilator_options,
)

__all__ = ["IP_HARNESS", "IpFrame", "build_ip", "run_ip", "video_beats"]

IP_HARNESS = "ip_harness.cpp"
TOP = "top"
#: The cycles aresetn is held low before the first access.
RESET_CYCLES = 4
#: The registers read after each frame, in this order.
READ_BACK = ("IRQ_STATUS", "LAST_COUNT", "KEYPOINTS_DROPPED", "ERRORS", "FRAMES")


def build_ip(config, *, progress=None):
    """The path of the IP harness executable for ``config`` (a
    :class:`~cornerpipe.gateware.ProcessorConfig` with the keypoint list), built if not
    cached, as :func:`cornerpipe.sim.verilator.build` builds the processor's."""
    from ..gateware.axi.core import AxiTop
    here = Path(__file__).parent
    description = {
        "top": "ip", **config_description(config),
        "sources": source_digest(here / IP_HARNESS, here / PORTS_HEADER),
        "optimisation": list(optimisation()), **toolchain_description(),
    }
    target = cache_dir() / "verilator" / build_key(description)

    def write_sources(folder):
        from amaranth.back import verilog
        top = AxiTop(config)
        (folder / f"{TOP}.v").write_text(verilog.convert(top, name=TOP, ports=top.ports,
                                                         emit_src=False))
        for name in (IP_HARNESS, PORTS_HEADER):
            (folder / name).write_bytes((here / name).read_bytes())
        return [f"{TOP}.v", IP_HARNESS]

    return cached_build(target, "ip_harness", description, write_sources, top=TOP,
                        make_flags=" ".join(optimisation()), extra=verilator_options(),
                        progress=progress,
                        announce=f"building the IP core's Verilator simulation (max_width "
                                 f"{config.max_width}, {config.lanes} pixel(s) per clock, "
                                 f"{config.options.describe()}); cached in {target}")


def video_beats(image, lanes):
    """``image`` as the video stream's beats: per beat, ``lanes`` pixels (the leftmost in the
    low bits) and the flags word, tuser (bit 0) on the frame's first beat and tlast (bit 1) on
    each line's last. An (N, words + 1) uint32 array, as ip_harness.cpp reads it."""
    height, width = image.shape
    pixels = np.ascontiguousarray(image, dtype=np.uint8).reshape(height * width // lanes, lanes)
    words = -(-lanes // 4)
    data = np.zeros((len(pixels), 4 * words), dtype=np.uint8)
    data[:, :lanes] = pixels
    beats = np.zeros((len(pixels), words + 1), dtype="<u4")
    beats[:, :words] = data.view("<u4")
    per_line = width // lanes
    beats[0, words] |= 1
    beats[per_line - 1::per_line, words] |= 2
    return beats


@dataclass(frozen=True)
class IpFrame:
    """One frame through the core: its keypoint beats' (x, y, score) rows and, with
    ``harris``, their sums (a, b, c); the count its end beat gave; the registers read after it
    (:data:`READ_BACK`, and FEATURES_DROPPED with ``orb``), by name; and with ``orb`` each
    keypoint's orientation bin and its descriptor ((N, 32) uint8, as OpenCV's)."""
    keypoints: np.ndarray
    harris_sums: np.ndarray | None
    end_count: int
    registers: dict
    bins: np.ndarray | None = None
    descriptors: np.ndarray | None = None


def _field(register, name):
    return next(field for field in register.fields if field.name == name)


def _read_back(registers):
    """:data:`READ_BACK`, and FEATURES_DROPPED where the build has it."""
    return READ_BACK + tuple(name for name in ("FEATURES_DROPPED",) if name in registers)


def _script(registers, frames, beats_per_frame):
    """The harness's script: the reset, the ID read, then per frame the driver's set-up, the
    frame, the interrupt, the read-back and the acknowledgement."""
    events = registers["IRQ_STATUS"].mask
    frame_done = _field(registers["IRQ_ENABLE"], "frame_done").mask
    enable = _field(registers["CONTROL"], "enable").mask
    lines = [f"reset {RESET_CYCLES}", f"read {registers['ID'].offset}"]
    start = 0
    for (image, threshold, max_keypoints, edge), count in zip(frames, beats_per_frame):
        height, width = image.shape
        orb = (("EDGE", edge),) if "EDGE" in registers else ()
        for name, value in (("THRESHOLD", threshold), ("WIDTH", width), ("HEIGHT", height),
                            ("MAX_KEYPOINTS", max_keypoints), *orb, ("IRQ_STATUS", events),
                            ("IRQ_ENABLE", frame_done), ("CONTROL", enable)):
            lines.append(f"write {registers[name].offset} {value}")
        lines += [f"frame {start} {count}", "irq"]
        lines += [f"read {registers[name].offset}" for name in _read_back(registers)]
        lines.append(f"write {registers['IRQ_STATUS'].offset} {events}")
        start += count
    return "\n".join(lines) + "\n"


def run_ip(config, frames, *, stalls=0.0, seed=0, progress=None):
    """Each of ``frames`` (``(image, threshold)``, ``(image, threshold, max_keypoints)`` or,
    for a core with ORB features, ``(image, threshold, max_keypoints, edge)``: 8-bit pictures
    the core takes) through the IP core built for ``config``, one after the other; a list of
    :class:`IpFrame`. ``stalls``: the chance per cycle of a gap on the video
    stream and of a stall on each output. Raises ToolError when the core answers an access
    with an error, its ID is not the core's, or a frame does not finish."""
    from ..gateware.axi.core import (
        ANGLE_FIELD_BITS,
        DESCRIPTOR_BITS,
        HARRIS_FIELD_BITS,
        KEYPOINT_BITS,
        KEYPOINT_FIELD_BITS,
        keypoint_bits,
    )
    from ..gateware.axi.lite import OKAY
    from ..gateware.axi.registers import MAGIC, register_map
    from ..orb import DEFAULT_EDGE, DESCRIPTOR_BYTES
    defaults = (0, DEFAULT_EDGE)         # MAX_KEYPOINTS, EDGE
    frames = [(image, threshold, *rest, *defaults[len(rest):])
              for image, threshold, *rest in frames]
    for image, *_ in frames:
        config.check_frame(image.shape[1], image.shape[0])
    executable = build_ip(config, progress=progress)
    registers = {register.name: register for register in register_map(config)}
    names = {register.offset: register.name for register in registers.values()}
    video = [video_beats(image, config.lanes) for image, *_ in frames]
    largest = max(len(beats) for beats in video)
    # Room for the gaps and stalls, the frame's drain and a full keypoint list.
    cycle_limit = int(3 * largest / (1 - stalls) ** 2) + 100 * config.max_width + 10_000
    keypoint_words = -(-keypoint_bits(config) // 32)
    with tempfile.TemporaryDirectory(prefix="cornerpipe-ip.") as work:
        work = Path(work)
        np.concatenate(video).tofile(work / "video.bin")
        (work / "script.txt").write_text(_script(registers, frames, [len(b) for b in video]))
        command = [str(executable), str(work / "video.bin"), str(work / "script.txt"),
                   str(work / "keypoints.bin"), repr(float(stalls)), str(int(seed)),
                   str(cycle_limit)]
        result = subprocess.run(command, capture_output=True, text=True)
        if result.returncode != 0:
            raise ToolError(f"the IP core's simulation failed (exit {result.returncode}): "
                            f"{result.stderr.strip()[-300:]}")
        beats = np.fromfile(work / "keypoints.bin", dtype="<u4").reshape(-1, keypoint_words + 1)
    accesses = [json.loads(line) for line in result.stdout.splitlines()[:-1]]
    for access in accesses:
        if access["resp"] != OKAY:
            kind = "write" if "write" in access else "read"
            raise ToolError(f"the IP core answered the {kind} of "
                            f"{names.get(access[kind], access[kind])} with SLVERR")
    if accesses[0]["data"] >> 16 != MAGIC:
        raise ToolError(f"the IP core's ID reads {accesses[0]['data']:#010x}, not the magic "
                        f"{MAGIC:#06x}")
    reads = [access for access in accesses[1:] if "read" in access]
    values = [sum(int(word) << (32 * k) for k, word in enumerate(row[:keypoint_words]))
              for row in beats]
    ends = [index for index, row in enumerate(beats) if row[keypoint_words]]
    results, start = [], 0
    for number, end in enumerate(ends):
        listed = values[start:end]
        keypoints = np.array([[_field_of(value, KEYPOINT_FIELD_BITS * k, KEYPOINT_FIELD_BITS)
                               for k in range(3)] for value in listed],
                             dtype=np.int32).reshape(-1, 3)
        sums = None
        if config.harris:
            sums = np.array([[_field_of(value, KEYPOINT_BITS + HARRIS_FIELD_BITS * k,
                                        HARRIS_FIELD_BITS, signed=True) for k in range(3)]
                             for value in listed], dtype=np.int64).reshape(-1, 3)
        features = {}
        if config.orb:
            at = KEYPOINT_BITS + 3 * HARRIS_FIELD_BITS
            features = dict(
                bins=np.array([_field_of(value, at, ANGLE_FIELD_BITS) for value in listed],
                              dtype=np.int64),
                descriptors=np.array(
                    [list(_field_of(value, at + ANGLE_FIELD_BITS, DESCRIPTOR_BITS).to_bytes(
                        DESCRIPTOR_BYTES, "little")) for value in listed],
                    dtype=np.uint8).reshape(-1, DESCRIPTOR_BYTES))
        per_frame = len(_read_back(registers))
        after = reads[per_frame * number:per_frame * (number + 1)]
        read_back = {names[read["read"]]: read["data"] for read in after}
        results.append(IpFrame(keypoints, sums, values[end] & 0xFFFFFFFF, read_back,
                               **features))
        start = end + 1
    if len(results) != len(frames):
        raise ToolError(f"the IP core sent {len(results)} end beats for {len(frames)} frames")
    return results


def _field_of(value, lsb, width, signed=False):
    """Bits lsb .. lsb + width - 1 of ``value``, two's complement with ``signed``."""
    field = (value >> lsb) & ((1 << width) - 1)
    return field - (1 << width) if signed and field >> (width - 1) else field
