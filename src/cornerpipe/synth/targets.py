"""The FPGA targets cornerpipe synthesises for, what each family's cells count as, and the
resources read from the tools' JSON reports."""

import fnmatch
from dataclasses import dataclass, field

__all__ = ["ECP5_SPEEDS", "TARGETS", "FAMILIES", "LABELS", "Target", "Family", "Resources",
           "read_resources"]

ECP5_SPEEDS = (6, 7, 8)


@dataclass(frozen=True)
class Target:
    name: str
    description: str
    family: str               # a key of FAMILIES
    synth: str                # the yosys synthesis command
    nextpnr: str = None       # "ice40" or "ecp5"; None: resources only
    device: tuple = ()        # nextpnr's device and package options
    io_pins: int = None       # user I/O pins of the package
    goal_mhz: float = None    # default --freq for nextpnr

    @property
    def placed(self):
        return self.nextpnr is not None


TARGETS = {target.name: target for target in (
    Target("ice40-hx8k", "iCE40 HX8K, CT256", "ice40", "synth_ice40", "ice40",
           ("--hx8k", "--package", "ct256"), io_pins=206, goal_mhz=150),
    Target("ice40-up5k", "iCE40 UP5K, SG48", "ice40", "synth_ice40", "ice40",
           ("--up5k", "--package", "sg48"), io_pins=39, goal_mhz=60),
    Target("ecp5-25k", "ECP5 LFE5U-25F, CABGA381", "ecp5", "synth_ecp5", "ecp5",
           ("--25k", "--package", "CABGA381"), io_pins=197, goal_mhz=200),
    Target("ecp5-85k", "ECP5 LFE5U-85F, CABGA381", "ecp5", "synth_ecp5", "ecp5",
           ("--85k", "--package", "CABGA381"), io_pins=205, goal_mhz=200),
    Target("xc7", "Xilinx 7 series (yosys estimate, no PnR)", "xilinx",
           "synth_xilinx -flatten -family xc7"),
    Target("xc3s", "Xilinx Spartan-3 (yosys estimate, no PnR)", "xilinx",
           "synth_xilinx -flatten -family xc3s"),
)}


@dataclass(frozen=True)
class Family:
    cells: dict               # field -> ((cell type pattern, weight), ...) in yosys stat
    block_ram_bits: tuple     # ((pattern, bits per block), ...)
    placed: dict              # field -> nextpnr utilisation key, preferred when placed


FAMILIES = {
    "ice40": Family(
        cells={"luts": (("SB_LUT4", 1),), "flip_flops": (("SB_DFF*", 1),),
               "carry_cells": (("SB_CARRY", 1),), "block_rams": (("SB_RAM40_4K", 1),),
               "lut_rams": (), "dsps": (("SB_MAC16", 1),)},
        block_ram_bits=(("SB_RAM40_4K", 4096),),
        placed={"block_rams": "ICESTORM_RAM", "dsps": "ICESTORM_DSP",
                "logic_cells": "ICESTORM_LC"}),
    "ecp5": Family(
        cells={"luts": (("LUT4", 1), ("CCU2C", 2)), "flip_flops": (("TRELLIS_FF", 1),),
               "carry_cells": (("CCU2C", 1),), "block_rams": (("DP16KD", 1),),
               "lut_rams": (("TRELLIS_DPR16X4", 1),),
               "dsps": (("MULT18X18D", 1),)},
        block_ram_bits=(("DP16KD", 18432),),
        placed={"flip_flops": "TRELLIS_FF", "block_rams": "DP16KD", "dsps": "MULT18X18D",
                "logic_cells": "TRELLIS_COMB"}),
    "xilinx": Family(
        cells={"luts": (("LUT[1-6]", 1), ("INV", 1)), "flip_flops": (("FD*", 1),),
               "carry_cells": (("CARRY4", 1), ("CARRY8", 1), ("MUXCY", 1)),
               "block_rams": (("RAMB*", 1),),
               "lut_rams": (("RAM[0-9]*", 1), ("SRL*", 1)),
               "dsps": (("DSP48*", 1), ("MULT18X18*", 1))},
        block_ram_bits=(("RAMB36*", 36864), ("RAMB18*", 18432), ("RAMB16*", 18432),
                        ("RAMB8*", 9216)),
        placed={}),
}


@dataclass(frozen=True)
class Resources:
    luts: int
    flip_flops: int
    carry_cells: int
    block_rams: int
    block_ram_bits: int       # capacity of the used blocks
    memory_bits: int          # the design's memories before mapping
    lut_rams: int
    dsps: int
    logic_cells: int | None   # None without place and route
    sources: dict = field(default_factory=dict)  # field -> where its number comes from


def _count(cells, patterns):
    return sum(weight * count for pattern, weight in patterns
               for cell, count in cells.items() if fnmatch.fnmatchcase(cell, pattern))


def read_resources(target, stat, rtl_stat, utilisation):
    """Resources from yosys ``stat -json`` of the netlist and of the RTL, and from nextpnr's
    ``utilization`` (None without place and route)."""
    family = FAMILIES[target.family]
    cells = stat["design"]["num_cells_by_type"]
    counts, sources = {}, {}
    for name, patterns in family.cells.items():
        counts[name] = _count(cells, patterns)
        sources[name] = "yosys stat: " + (" + ".join(
            pattern if weight == 1 else f"{weight} x {pattern}" for pattern, weight in patterns)
            or "none in this family")
    counts["logic_cells"] = None
    sources["logic_cells"] = "no place and route"
    if utilisation is not None:
        for name, key in family.placed.items():
            counts[name] = utilisation.get(key, {}).get("used", 0)
            sources[name] = f"nextpnr report: {key}"
    # The block RAM bits follow the yosys cell types, which say the block size.
    counts["block_ram_bits"] = sum(bits * count for pattern, bits in family.block_ram_bits
                                   for cell, count in cells.items()
                                   if fnmatch.fnmatchcase(cell, pattern))
    sources["block_ram_bits"] = "yosys stat: block RAM cells x their capacity"
    counts["memory_bits"] = rtl_stat["design"]["num_memory_bits"]
    sources["memory_bits"] = "yosys stat of the RTL: num_memory_bits"
    return Resources(**counts, sources=sources)


#: How the table and the report name each field of :class:`Resources`.
LABELS = {
    "luts": "LUTs", "flip_flops": "flip-flops", "carry_cells": "carry cells",
    "block_rams": "block RAMs", "block_ram_bits": "block RAM bits",
    "memory_bits": "memory bits", "lut_rams": "LUT RAMs", "dsps": "DSPs",
    "logic_cells": "logic cells",
}
