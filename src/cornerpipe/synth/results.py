"""What a synthesis gives: :class:`SynthResult` for a design whose runs finished,
:class:`TimedOut` for one none of whose placement runs did, and :func:`format_result`, the
table ``cornerpipe synth`` prints."""

import statistics
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

from .. import spec
from .targets import LABELS, Resources

if TYPE_CHECKING:   # the sweep makes these results, so it imports this module, not the reverse
    from .sweeps import Design

__all__ = ["CriticalPath", "SynthResult", "TimedOut", "format_result"]


#: The simulators that count a result's cycles per frame, by the names a report gives them.
SIMULATOR_NAMES = {"amaranth": "Amaranth's simulator", "verilator": "Verilator"}


@dataclass(frozen=True)
class CriticalPath:
    """The register-to-register path that sets a placement's Fmax, as nextpnr's report gives
    it: its delay, the cell ports it starts and ends at (``cell.port``), and the logic cells on
    it."""
    delay_ns: float
    start: str
    end: str
    logic_levels: int


@dataclass(frozen=True)
class SynthResult:
    target: str
    device: str
    options: dict             # the detector options (spec.DetectorOptions.to_dict())
    max_width: int
    max_height: int
    lanes: int                # pixels per clock
    registered_rams: bool     # a register behind every block RAM read
    keypoints: bool           # with the keypoint-list output
    pin_limited: bool         # synthesised inside PinLimitedTop (the package has too few pins)
    resources: Resources
    seeds: tuple              # the seeds that finished (all of them without a time limit)
    fmax_mhz: tuple           # per seed, in the order of ``seeds``; empty without PnR
    goal_mhz: float | None
    frame: tuple              # (width, height) of the simulated frame
    cycles_per_frame: int
    tools: dict               # package -> version
    work_dir: str
    top: str = "processor"    # what was synthesised: one of TOPS
    timed_out_seeds: tuple = ()   # the seeds whose placement ran past ``timeout``
    timeout: float | None = None  # the time limit, when some seeds ran past it
    router: str | None = None     # nextpnr's router (None: no place and route)
    critical_path: CriticalPath | None = None   # the slowest seed's (None: no place and route)
    cycles_simulator: str = "verilator"   # what counted cycles_per_frame (sweeps.cycle_simulator)
    grid_max_per_cell: int = 0    # the grid on the keypoint list: most keypoints per cell
    reused_seeds: tuple = ()      # the seeds whose runs were taken from an earlier report
    recorded_on: str | None = None    # the date the earliest of those runs was made

    @property
    def median_fmax_mhz(self):
        """The median over the seeds that finished."""
        return statistics.median(self.fmax_mhz) if self.fmax_mhz else None

    @property
    def missed_seeds(self):
        """The seeds whose Fmax is below the goal (``--freq``)."""
        return tuple(seed for seed, mhz in zip(self.seeds, self.fmax_mhz)
                     if mhz < self.goal_mhz)

    @property
    def timing_met(self):
        """Whether every seed reaches the goal; None without place and route."""
        return None if not self.fmax_mhz else not self.missed_seeds

    @property
    def mpixels_per_second(self):
        """The median Fmax times the pixels per clock."""
        median = self.median_fmax_mhz
        return None if median is None else median * self.lanes

    @property
    def frames_per_second(self):
        median = self.median_fmax_mhz
        return None if median is None else median * 1e6 / self.cycles_per_frame

    def to_dict(self):
        return {**asdict(self), "median_fmax_mhz": self.median_fmax_mhz,
                "timing_met": self.timing_met,
                "mpixels_per_second": self.mpixels_per_second,
                "frames_per_second": self.frames_per_second}


@dataclass(frozen=True)
class TimedOut:
    """A design none of whose placement runs finished within the time limit."""
    design: "Design"
    seeds: tuple
    timeout: float

    def describe(self):
        """The row's text: the limit, and the settings of the runs that passed it."""
        return (f"timed out after {self.timeout:g} s ({self.design.label()}; "
                f"seed{'s' * (len(self.seeds) > 1)} {', '.join(map(str, self.seeds))})")

    def to_dict(self):
        """The settings of the runs that timed out, and the limit."""
        return {"status": "timed out", "target": self.design.target,
                "preset": self.design.preset, "lanes": self.design.lanes,
                "max_width": self.design.max_width, "top": self.design.top,
                "seeds": list(self.seeds), "timeout_s": self.timeout}


def format_result(result):
    """The lines of the table ``cornerpipe synth`` prints."""
    options = result.options
    lines = [f"{result.target}: {result.device}; "
             + ("the IP core, " if result.top == "ip" else "")
             + f"{spec.DetectorOptions(**options).describe()}, "
             f"max_width {result.max_width}, max_height "
             f"{result.max_height}"
             + (f", a grid of at most {result.grid_max_per_cell} keypoints per cell"
                if result.grid_max_per_cell else "")
             + (", in a pin-limited wrapper" if result.pin_limited else "")]
    resources = result.resources
    for name, label in LABELS.items():
        value = getattr(resources, name)
        if value is not None:
            lines.append(f"  {label:<22}{value:>10}   {resources.sources[name]}")
    if result.fmax_mhz:
        per_seed = ", ".join(f"{mhz:.1f}" for mhz in result.fmax_mhz)
        lines += [
            f"  {'Fmax (MHz)':<22}{result.median_fmax_mhz:>10.1f}   median of {per_seed} "
            f"(seeds {', '.join(map(str, result.seeds))}; goal {result.goal_mhz:g} MHz; "
            f"nextpnr {result.router})",
            _timing_row(result),
            *_critical_path_rows(result),
            f"  {'Mpixel/s':<22}{result.mpixels_per_second:>10.1f}   {result.lanes} pixel(s) "
            f"per clock",
            f"  {'frames/s':<22}{result.frames_per_second:>10.0f}   "
            f"{result.frame[0]} x {result.frame[1]}, {result.cycles_per_frame} cycles per "
            f"frame ({SIMULATOR_NAMES[result.cycles_simulator]})",
        ]
    else:
        lines.append(f"  {'Fmax':<22}{'-':>10}   no place and route for this target; "
                     f"{result.cycles_per_frame} cycles per {result.frame[0]} x "
                     f"{result.frame[1]} frame")
    lines.append(f"  work directory: {result.work_dir}")
    return lines


def _timing_row(result):
    """The verdict against the goal: met when every seed reaches it."""
    if result.timing_met:
        return (f"  {'timing':<22}{'met':>10}   every seed reaches the {result.goal_mhz:g} MHz "
                "goal")
    fmax = dict(zip(result.seeds, result.fmax_mhz))
    missed = ", ".join(f"seed {seed} {fmax[seed]:.1f} MHz" for seed in result.missed_seeds)
    return f"  {'timing':<22}{'missed':>10}   below the {result.goal_mhz:g} MHz goal: {missed}"


def _critical_path_rows(result):
    path = result.critical_path
    if path is None:
        return []
    slowest = result.seeds[result.fmax_mhz.index(min(result.fmax_mhz))]
    return [f"  {'critical path (ns)':<22}{path.delay_ns:>10.2f}   seed {slowest}, "
            f"{path.logic_levels} logic level{'s' * (path.logic_levels != 1)}: from "
            f"{path.start}",
            f"  {'':<22}{'':>10}   to {path.end}"]
