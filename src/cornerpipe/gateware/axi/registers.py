"""The IP core's register map, as data: the one source of the AXI4-Lite slave's decoding, the
C header, the Python constants and the Markdown table, so that none of them can drift from
the gateware.

Byte offsets, 32-bit registers. ``access`` is ``"ro"`` (a write answers SLVERR), ``"rw"`` or
``"w1c"`` (a 1 written clears that bit). The reset values of the registers that describe the
build (ID, CONFIG, MAX_WIDTH, MAX_HEIGHT) and of WIDTH and HEIGHT come from the processor's
configuration, so the map is made per build by :func:`register_map`.
"""

from dataclasses import dataclass

from ... import spec
from ...orb import DEFAULT_EDGE
from ..geometry import GRID_MIN_CELL_WIDTH
from ..stages.orb_features import min_edge

__all__ = ["MAGIC", "VERSION", "DEFAULT_THRESHOLD", "ACCESS", "Field", "Register",
           "most_keypoints", "register_map", "grid_registers", "config_word", "c_header",
           "orb_registers", "python_module", "markdown_table"]

#: The ID register's upper half: "FA57", for FAST.
MAGIC = 0xFA57
#: The register map's version, the ID register's lower half: a driver checks it.
VERSION = 2
#: THRESHOLD after reset: the command line's default.
DEFAULT_THRESHOLD = spec.DEFAULT_THRESHOLD
ACCESS = ("ro", "rw", "w1c")
DATA_BITS = 32


@dataclass(frozen=True)
class Field:
    name: str
    lsb: int
    width: int
    doc: str
    #: A 1 written gives a one-cycle pulse; the field reads 0.
    pulse: bool = False

    def __post_init__(self):
        if self.lsb < 0 or self.width < 1 or self.lsb + self.width > DATA_BITS:
            raise ValueError(f"field {self.name} must lie within bits 0..{DATA_BITS - 1}, not "
                             f"at bit {self.lsb} with width {self.width}")

    @property
    def mask(self):
        return ((1 << self.width) - 1) << self.lsb


@dataclass(frozen=True)
class Register:
    name: str
    offset: int
    access: str
    fields: tuple
    reset: int
    doc: str

    def __post_init__(self):
        if self.access not in ACCESS:
            raise ValueError(f"register {self.name}: access must be one of "
                             f"{', '.join(ACCESS)}, not {self.access!r}")
        if self.offset % 4:
            raise ValueError(f"register {self.name}: offset must be a multiple of 4, not "
                             f"{self.offset:#x}")
        masks = [field.mask for field in self.fields]
        if sum(masks) != _or(masks):
            raise ValueError(f"register {self.name}: its fields overlap")
        if self.reset & ~self.mask:
            raise ValueError(f"register {self.name}: reset {self.reset:#x} sets bits outside "
                             "its fields")

    @property
    def mask(self):
        """The bits the register's fields hold; the others read as 0, and a write that sets
        them answers SLVERR."""
        return _or(field.mask for field in self.fields)

    @property
    def pulse_mask(self):
        """The bits of its ``pulse`` fields: cleared after the cycle they are written, and read
        as 0."""
        return _or(field.mask for field in self.fields if field.pulse)

    def field(self, name):
        return next(field for field in self.fields if field.name == name)


def _or(masks):
    total = 0
    for mask in masks:
        total |= mask
    return total


def _value(doc, width=32):
    return (Field("value", 0, width, doc),)


IRQ_FIELDS = (
    Field("frame_done", 0, 1, "a frame's end beat left the keypoint stream, after its last "
                              "dense beat"),
    Field("malformed", 1, 1, "a malformed frame was counted in ERRORS"),
    Field("dropped", 2, 1, "a keypoint was dropped at the MAX_KEYPOINTS cap"),
)


#: Version 2 widened ``lanes`` to 5 bits for 16 pixels per beat, moving the fields above it.
CONFIG_FIELDS = (
    Field("lanes", 0, 5, "pixels per beat: 1, 2, 4, 8 or 16"),
    Field("arc_length", 5, 5, "contiguous circle pixels, 9..16"),
    Field("score", 10, 1, "0 sad, 1 max-threshold"),
    Field("nms", 11, 3, "NMS window size: 0 (off), 3 or 5"),
    Field("nms_ties", 14, 1, "0 keep, 1 suppress"),
    Field("keypoints", 15, 1, "the keypoint stream is present"),
    # Fixed when the core is generated, like the fields above: 0 in every build before there
    # were prefilters, so version 2's drivers read those builds as before.
    Field("prefilter", 16, 2, "0 none, 1 gauss3, 2 gauss5"),
    Field("grid_max_per_cell", 18, 5, "the grid's most keypoints per cell (0: no grid, "
                                      "no GRID_* registers)"),
    Field("orb", 23, 1, "the keypoint stream carries ORB features (EDGE and "
                        "FEATURES_DROPPED present)"),
)


def config_word(config):
    """The CONFIG register of the build ``config`` (a ProcessorConfig)."""
    options = config.options
    values = {"lanes": config.lanes, "arc_length": options.arc_length,
              "score": spec.SCORES.index(options.score), "nms": options.nms,
              "nms_ties": spec.NMS_TIES.index(options.nms_ties),
              "keypoints": int(config.keypoints),
              "prefilter": (None, *spec.PREFILTERS).index(options.prefilter),
              "grid_max_per_cell": config.grid_max_per_cell, "orb": int(config.orb)}
    for field in CONFIG_FIELDS:
        # A value wider than its field would spill into the next one: 16 lanes did in
        # version 1.
        assert values[field.name] < 1 << field.width, (field.name, values[field.name])
    return sum(values[field.name] << field.lsb for field in CONFIG_FIELDS)


def most_keypoints(config):
    """The largest MAX_KEYPOINTS the build ``config`` takes: a keypoint per pixel of its
    largest frame (more would cap nothing)."""
    return config.max_width * config.max_height


def register_map(config):
    """The registers of the build ``config`` (a ProcessorConfig), in address order: with a
    grid (``grid_max_per_cell``), :func:`grid_registers` after the others.

    The fields of WIDTH, HEIGHT and MAX_KEYPOINTS are as wide as the build's largest value
    (a write that sets bits outside a register's fields answers SLVERR)."""
    return _common_registers(config) + grid_registers(config) + orb_registers(config)


def grid_registers(config):
    """The grid's settings (none without a grid), sampled at each SOF as THRESHOLD is; a
    frame's keypoints are its cells' best, GRID_PER_CELL of each, and its end beat's count and
    LAST_COUNT those sent."""
    if not config.grid_max_per_cell:
        return ()
    most = config.grid_max_per_cell
    return (
        Register("GRID_CELL_WIDTH", 0x40, "rw",
                 _value("pixels per cell column", config.max_width.bit_length()),
                 config.max_width, f"sampled at each SOF; {GRID_MIN_CELL_WIDTH}..MAX_WIDTH "
                                   "(else SLVERR), the "
                                   "frame's last column of cells narrower where it does not "
                                   "divide WIDTH"),
        Register("GRID_CELL_HEIGHT", 0x44, "rw",
                 _value("lines per cell row", config.max_height.bit_length()),
                 config.max_height, "sampled at each SOF; 1..MAX_HEIGHT (else SLVERR), the "
                                    "last row of cells lower where it does not divide HEIGHT"),
        Register("GRID_PER_CELL", 0x48, "rw", _value("keypoints kept per cell",
                                                     most.bit_length()),
                 most, f"sampled at each SOF; 1..{most} (CONFIG.grid_max_per_cell, else "
                       f"SLVERR): the best of each cell by score, ties in raster order"),
    )


def orb_registers(config):
    """The ORB unit's (none without it): the edge a frame's keypoints keep from the picture's
    sides, sampled at each SOF as THRESHOLD is, and the keypoints the unit could not keep up
    with."""
    if not config.orb:
        return ()
    least, most = min_edge(config.lag), max(config.max_width, config.max_height)
    return (
        Register("EDGE", 0x4C, "rw", _value("ORB's edgeThreshold", most.bit_length()),
                 DEFAULT_EDGE, f"sampled at each SOF; {least}..{most} (else SLVERR): the "
                               "keypoints at least EDGE pixels inside every side of the frame "
                               "are described"),
        Register("FEATURES_DROPPED", 0x50, "ro", _value("wraps around", 16), 0,
                 "keypoints the ORB unit dropped since reset (it found its queue full, or "
                 "the rows it reads overwritten before its turn)"),
    )


def _common_registers(config):
    return (
        Register("ID", 0x00, "ro", (Field("version", 0, 16, "the register map's version"),
                                    Field("magic", 16, 16, f"0x{MAGIC:04X}")),
                 MAGIC << 16 | VERSION, "identifies the core and its register map"),
        Register("CONFIG", 0x04, "ro", CONFIG_FIELDS, config_word(config),
                 "the generation parameters, for a driver to discover the build"),
        Register("MAX_WIDTH", 0x08, "ro", _value("the widest frame, in pixels"),
                 config.max_width, "the line buffers' depth"),
        Register("MAX_HEIGHT", 0x0C, "ro", _value("the tallest frame, in lines"),
                 config.max_height, "the tallest frame the counters take"),
        Register("CONTROL", 0x10, "rw",
                 (Field("enable", 0, 1, "0 holds s_axis_video_tready low"),
                  Field("soft_reset", 1, 1, "1 resets the processor and the streams, and "
                                            "leaves enable as it is; self-clearing, reads 0",
                        pulse=True)),
                 0, "enable, and a soft reset that keeps the configuration"),
        Register("STATUS", 0x14, "ro",
                 (Field("busy", 0, 1, "a frame is in the core: its SOF taken, its end beat "
                                      "not yet sent"),
                  Field("waiting_for_sof", 1, 1, "enabled and no frame in the core")),
                 0, "what the core is doing"),
        Register("THRESHOLD", 0x18, "rw", _value("the FAST threshold t", 8),
                 DEFAULT_THRESHOLD, "sampled at each SOF"),
        Register("WIDTH", 0x1C, "rw", _value("pixels per line", config.max_width.bit_length()),
                 config.max_width,
                 "sampled at each SOF; a multiple of CONFIG.lanes, at least "
                 "max(7, 3 x lanes), at most MAX_WIDTH (else SLVERR)"),
        Register("HEIGHT", 0x20, "rw",
                 _value("lines per frame", config.max_height.bit_length()), config.max_height,
                 "sampled at each SOF; 7..MAX_HEIGHT (else SLVERR)"),
        Register("MAX_KEYPOINTS", 0x24, "rw",
                 _value("0 = no cap", most_keypoints(config).bit_length()), 0,
                 "latched at each SOF: the first MAX_KEYPOINTS keypoints of a frame (raster "
                 "order) are sent, the rest dropped; the dense stream is never capped; at "
                 "most MAX_WIDTH x MAX_HEIGHT (else SLVERR)"),
        Register("KEYPOINTS_DROPPED", 0x28, "ro", _value("wraps around", 16), 0,
                 "keypoints dropped at the cap since reset"),
        Register("FRAMES", 0x2C, "ro", _value("wraps around", 16), 0,
                 "frames completed (end beats sent) since reset"),
        Register("LAST_COUNT", 0x30, "ro", _value("corners, dropped ones included"), 0,
                 "corners in the last completed frame"),
        Register("ERRORS", 0x34, "ro", _value("wraps around", 16), 0,
                 "malformed frames since reset (a short or long line, an SOF inside a frame, "
                 "a run of beats before any SOF)"),
        Register("IRQ_ENABLE", 0x38, "rw", IRQ_FIELDS, 0,
                 "which IRQ_STATUS bits raise irq"),
        Register("IRQ_STATUS", 0x3C, "w1c", IRQ_FIELDS, 0,
                 "events since last cleared; irq = (IRQ_STATUS & IRQ_ENABLE) != 0"),
    )


def _symbol(register, field=None, suffix=""):
    name = register.name if field is None else f"{register.name}_{field.name.upper()}"
    return f"{name}{suffix}"


def c_header(registers, prefix="CORNERPIPE"):
    """A C header: the offsets, each field's shift and mask, the magic and version."""
    guard = f"{prefix}_REGS_H"
    lines = [f"/* {prefix} FAST IP core registers: generated by cornerpipe ip, do not edit. */",
             f"#ifndef {guard}", f"#define {guard}", "",
             f"#define {prefix}_MAGIC 0x{MAGIC:04X}u",
             f"#define {prefix}_VERSION {VERSION}u", ""]
    for register in registers:
        lines.append(f"/* {register.name} ({register.access}): {register.doc} */")
        lines.append(f"#define {prefix}_{register.name} 0x{register.offset:02X}u")
        lines.append(f"#define {prefix}_{register.name}_RESET 0x{register.reset:08X}u")
        for field in register.fields:
            symbol = f"{prefix}_{_symbol(register, field)}"
            lines.append(f"#define {symbol}_SHIFT {field.lsb}u")
            lines.append(f"#define {symbol}_MASK 0x{field.mask:08X}u")
        lines.append("")
    lines.append(f"#endif /* {guard} */")
    return "\n".join(lines) + "\n"


def python_module(registers):
    """A Python module of the same constants as :func:`c_header`, without the prefix."""
    lines = ['"""The cornerpipe FAST IP core\'s registers: generated by cornerpipe ip, do not '
             'edit."""', "", f"MAGIC = 0x{MAGIC:04X}", f"VERSION = {VERSION}", ""]
    for register in registers:
        lines.append(f"# {register.name} ({register.access}): {register.doc}")
        lines.append(f"{register.name} = 0x{register.offset:02X}")
        lines.append(f"{register.name}_RESET = 0x{register.reset:08X}")
        for field in register.fields:
            lines.append(f"{_symbol(register, field)}_SHIFT = {field.lsb}")
            lines.append(f"{_symbol(register, field)}_MASK = 0x{field.mask:08X}")
    return "\n".join(lines) + "\n"


def _bits(field):
    msb = field.lsb + field.width - 1
    return f"[{field.lsb}]" if msb == field.lsb else f"[{msb}:{field.lsb}]"


def markdown_table(registers):
    """The register map as a Markdown table, one row per register and one per field."""
    lines = ["| offset | register | access | reset | bits | field | meaning |",
             "|---|---|---|---|---|---|---|"]
    for register in registers:
        lines.append(f"| 0x{register.offset:02X} | {register.name} | {register.access} | "
                     f"0x{register.reset:08X} | | | {register.doc} |")
        lines += [f"| | | | | {_bits(field)} | {field.name} | {field.doc} |"
                  for field in register.fields]
    return "\n".join(lines) + "\n"
