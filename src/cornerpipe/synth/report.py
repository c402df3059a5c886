"""``cornerpipe report``: synthesis results for both presets over the targets, beside the
paper's Table 1, written to docs/results.md, a machine-readable docs/results.json and a plot
of throughput and LUTs against the pixels per clock, docs/results.png.

Every placement run of the report (each design, each seed) is one job of one sweep
(:func:`cornerpipe.synth.sweep`), so they run at once on every core or on a Dask cluster; a
run past the time limit is killed and its row says so, so the report always finishes, and the
runs that finished are kept, so a rerun does only the rest.

The files are generated; :mod:`cornerpipe.demo` reads ``fmax_mhz.kraft2008["ice40-hx8k"]``
from the JSON.
"""

import datetime
import os
from pathlib import Path
from typing import NamedTuple

from .. import spec
from ..files import write_json, write_text
from ..tools import cache_dir
from . import Design, SynthResult, TimedOut, sweep
from .results import SIMULATOR_NAMES
from .runs import tool_versions
from .targets import ECP5_SPEEDS, FAMILIES, LABELS, TARGETS

__all__ = ["PAPER", "PRESETS", "XFOPENCV", "XFOPENCV_U200", "DEFAULT_TIMEOUT_SECONDS",
           "LaneRun", "LANE_RUNS", "run_report", "unfinished_text", "timed_out_note",
           "report_files", "render_markdown", "render_json", "write_plot", "write_report",
           "CACHE_NAME", "portable"]

PRESETS = ("kraft2008", "opencv")

#: Kraft, Schmidt and Kasinski 2008, Table 1 (Xilinx ISE on a Spartan-3 XC3S200).
PAPER = {"device": "Spartan-3 XC3S200", "luts": 2368, "flip_flops": 1547, "block_rams": 12,
         "fmax_mhz": 130.0, "frames_per_second": "about 500", "frame": (512, 512)}

#: Xilinx Vitis Vision's xf::cv::fast at 8 pixels per clock, as its documentation gives it.
XFOPENCV = {"name": "xf::cv::fast", "device": "Zynq UltraScale+ ZU9EG", "lanes": 8,
            "luts": 20956}
#: The same xf::cv::fast on an Alveo U200, with the figures the project's issue quotes for it.
XFOPENCV_U200 = {"name": "xf::cv::fast", "device": "Alveo U200", "lanes": 8,
                 "clock_mhz": 300.0, "mpixels_per_second": 2400.0, "luts": 21171}

#: How long one placement run may take, in seconds, unless ``--timeout`` says otherwise.
DEFAULT_TIMEOUT_SECONDS = 1800

#: How the report names the cornerpipe cache, where every run of the report keeps its work
#: directory and logs: the report is read on other machines, so it names no path of this one.
CACHE_NAME = "<cornerpipe cache>"


class LaneRun(NamedTuple):
    """A run with the keypoint list: the processor (``top`` "processor") or the IP core around
    it (``top`` "ip", see :func:`~cornerpipe.synth.synthesize`), routed by nextpnr's
    ``router`` (None: :meth:`~cornerpipe.synth.Design.nextpnr_router`'s choice), with a
    ``prefilter`` before the segment test or none, and with the grid on the keypoint list
    (at most ``grid_max_per_cell`` keypoints per cell) or without (0)."""
    preset: str
    target: str
    lanes: int
    max_width: int
    top: str = "processor"
    router: str | None = None
    prefilter: str | None = None
    grid_max_per_cell: int = 0

    @property
    def argument(self):
        """The run as ``--lane-runs`` spells it:
        target:lanes:max_width[:top[:preset[:router[:prefilter[:gridK]]]]]."""
        fields = [self.target, str(self.lanes), str(self.max_width), self.top, self.preset,
                  self.router or "", self.prefilter or "",
                  f"grid{self.grid_max_per_cell}" if self.grid_max_per_cell else ""]
        defaults = ["", "", "", "processor", spec.DEFAULT_PRESET, "", "", ""]
        while len(fields) > 3 and fields[-1] == defaults[len(fields) - 1]:
            fields.pop()
        return ":".join(fields)

    def design(self):
        return Design(self.target, max_width=self.max_width, preset=self.preset,
                      lanes=self.lanes, top=self.top, router=self.router,
                      prefilter=self.prefilter, grid_max_per_cell=self.grid_max_per_cell)


#: The grid's most keypoints per cell in the default runs: ORB-SLAM keeps a few per cell, and
#: cornerpipe track's default per-cell count is within it.
GRID_MAX_PER_CELL = 4

#: The default runs: 1, 2 and 4 lanes on the iCE40 HX8K (the largest that fits is its
#: answer), 1 to 16 lanes on the big ECP5 and the opencv preset beside kraft2008 at 8, the
#: IP core at 1 lane on both, as wide as the processor run beside it, the prefilters at
#: 1 lane, and the grid at 1 lane on both and at 4 on the ECP5. Not checked here:
#: ``cornerpipe report`` checks each run's lanes against the processor's when it starts.
LANE_RUNS = (
    *(LaneRun("kraft2008", "ice40-hx8k", lanes, 512) for lanes in (1, 2, 4)),
    *(LaneRun("kraft2008", "ecp5-85k", lanes, 1024) for lanes in (1, 2, 4, 8, 16)),
    LaneRun("opencv", "ecp5-85k", 8, 1024),
    LaneRun("kraft2008", "ice40-hx8k", 1, 512, "ip"),
    LaneRun("kraft2008", "ecp5-85k", 1, 1024, "ip"),
    # The prefilter's cost, beside the 1-lane processors above.
    LaneRun("kraft2008", "ice40-hx8k", 1, 512, prefilter="gauss3"),
    LaneRun("kraft2008", "ice40-hx8k", 1, 512, prefilter="gauss5"),
    LaneRun("kraft2008", "ecp5-85k", 1, 1024, prefilter="gauss5"),
    # The grid's cost, beside the processors above without it.
    *(LaneRun("kraft2008", target, lanes, width, grid_max_per_cell=GRID_MAX_PER_CELL)
      for target, lanes, width in (("ice40-hx8k", 1, 512), ("ecp5-85k", 1, 1024),
                                   ("ecp5-85k", 4, 1024))),
)


def run_report(targets=tuple(TARGETS), seeds=(1, 2, 3), max_width=512, lane_runs=LANE_RUNS,
               *, presets=PRESETS, timeout=DEFAULT_TIMEOUT_SECONDS, jobs=None, scheduler=None,
               reuse=None, progress=None):
    """(outcomes, lane_outcomes): {(preset, target): outcome} for every one of ``presets`` (of
    PRESETS) and every target, the processor with the paper's interface (the dense output
    stream only, no keypoint list), and {LaneRun: outcome} for each of ``lane_runs``
    (LaneRuns or tuples of their fields).

    An outcome is a :class:`~cornerpipe.synth.SynthResult`, a
    :class:`~cornerpipe.synth.TimedOut` when none of its placement runs finished within
    ``timeout`` seconds, or the failing tool's message (a design that does not fit a device,
    say). All the runs are one :func:`~cornerpipe.synth.sweep`: ``jobs`` threads here (default:
    every core), or the Dask cluster of ``scheduler``; the runs ``reuse`` holds (an earlier
    report's, :func:`~cornerpipe.synth.recorded.recorded_runs`) with unchanged inputs are
    taken from it.
    """
    base = {(preset, target): Design(target, max_width=max_width, preset=preset,
                                     keypoints=False)
            for preset in presets for target in targets}
    lanes = {run: run.design() for run in map(LaneRun._make, lane_runs)}
    designs = [*base.values(), *lanes.values()]
    outcomes = dict(zip(designs, sweep(designs, seeds, timeout=timeout, jobs=jobs,
                                       scheduler=scheduler, reuse=reuse, progress=progress)))
    return ({key: outcomes[design] for key, design in base.items()},
            {run: outcomes[design] for run, design in lanes.items()})


def unfinished_text(outcome):
    """What a design without results says instead: the tool's failure, or the time limit its
    runs passed, with their settings."""
    return outcome.describe() if isinstance(outcome, TimedOut) else f"failed: {outcome}"


def timed_out_note(result):
    """Which seeds of ``result`` (a SynthResult) did not finish in time, if any ("" if none)."""
    if not result.timed_out_seeds:
        return ""
    return (f"seed{'s' * (len(result.timed_out_seeds) > 1)} "
            f"{', '.join(map(str, result.timed_out_seeds))} timed out after "
            f"{result.timeout:g} s; the median is of the others")


def portable(text):
    """``text`` (a tool's message, a work directory) with the cache directory's path, where the
    report's runs keep their files, named :data:`CACHE_NAME`."""
    return text.replace(str(cache_dir()) + os.sep, CACHE_NAME + "/")


def _unfinished(outcome):
    """A table cell of :func:`unfinished_text`: :func:`portable`, and a tool's "|" escaped,
    not a cell border."""
    return portable(unfinished_text(outcome)).replace("|", "\\|")


def _per_seed(result):
    """The Fmax of each finished seed, and which seeds did not finish in time."""
    note = timed_out_note(result)
    return (", ".join(f"{mhz:.1f}" for mhz in result.fmax_mhz) or "-") \
        + (f" ({note})" if note else "")


def _lane_section(lane_outcomes, plot):
    if not lane_outcomes:
        return []
    lines = [
        "## With the keypoint list, and several pixels per clock",
        "",
        "The processor with its keypoint-list output stream (x, y, score of every corner "
        "after NMS), at one and several pixels per clock, with the preset of each row.",
        "",
        f"{XFOPENCV['name']} takes {XFOPENCV['lanes']} pixels per clock in "
        f"{XFOPENCV['luts']} LUTs on a {XFOPENCV['device']} "
        f"({XFOPENCV['luts'] / XFOPENCV['lanes']:.0f} LUTs per lane). A failed run is a design "
        "that does not fit its device (or another tool failure, as quoted); a timed-out one "
        "did not finish placing and routing within the time limit.",
        "",
        f"![Mpixel/s and LUTs against the pixels per clock]({plot})",
        "",
        f"The plot: the finished runs above (median Fmax times the pixels per clock, and the "
        f"LUTs), beside {XFOPENCV_U200['name']} on an {XFOPENCV_U200['device']} "
        f"({XFOPENCV_U200['lanes']} pixels per clock at {XFOPENCV_U200['clock_mhz']:g} MHz, "
        f"{XFOPENCV_U200['mpixels_per_second']:g} Mpixel/s, {XFOPENCV_U200['luts']} LUTs) and "
        f"the paper's processor (1 pixel per clock at {PAPER['fmax_mhz']:g} MHz, "
        f"{PAPER['luts']} LUTs).",
        "",
        "| design | preset | target | pixels per clock | max_width | LUTs | LUTs per lane | "
        "flip-flops | block RAMs | Fmax per seed (MHz) | median Fmax (MHz) | Mpixel/s | "
        "frames/s at max_width squared |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|",
    ]
    for run, result in lane_outcomes.items():
        design = _DESIGNS[run.top] + (f", {run.prefilter} prefilter" if run.prefilter else "") \
            + (f", grid of {run.grid_max_per_cell} per cell" if run.grid_max_per_cell else "")
        if not isinstance(result, SynthResult):
            lines.append(f"| {design} | {run.preset} | {run.design().device_name()} | "
                         f"{run.lanes} | {run.max_width} | {_unfinished(result)} | | | | | | | |")
            continue
        r = result.resources
        wrapped = " (pin-limited wrapper)" if result.pin_limited else ""
        lines.append(
            f"| {design} | {run.preset} | {result.device}{wrapped} | {run.lanes} | "
            f"{run.max_width} | {r.luts} | {r.luts / run.lanes:.0f} | {r.flip_flops} | "
            f"{r.block_rams} | {_per_seed(result)} | {_fmt(result.median_fmax_mhz, 1)} | "
            f"{_fmt(result.mpixels_per_second, 1)} | {_fmt(result.frames_per_second)} |")
    return lines + [""] + _ip_section(lane_outcomes) + _prefilter_section(lane_outcomes) \
        + _grid_section(lane_outcomes)


#: How the lane section names each top.
_DESIGNS = {"processor": "processor", "ip": "IP core"}


def _beside(lane_outcomes, different, plain):
    """(run, plain result, result) for each run that ``different`` picks whose ``plain``
    counterpart is in the report too, both placed."""
    pairs = []
    for run, result in lane_outcomes.items():
        bare = lane_outcomes.get(plain(run))
        if different(run) and isinstance(result, SynthResult) and isinstance(bare, SynthResult):
            pairs.append((run, bare, result))
    return pairs


def _cost_rows(pairs, names, column=None):
    """The table of what each pair's second design adds to its first (named ``names``), with a
    ``column`` (its heading, and a function of the run giving its value) after the target."""
    lines = [f"| target | {f'{column[0]} | ' if column else ''}pixels per clock | max_width | "
             f"LUTs ({names[0]}, {names[1]}) | LUTs added | flip-flops ({names[0]}, "
             f"{names[1]}) | block RAMs ({names[0]}, {names[1]}) | median Fmax, MHz "
             f"({names[0]}, {names[1]}) | Fmax change |",
             "|---|" + "---|" * bool(column) + "---:|---:|---|---:|---|---|---|---:|"]
    for run, bare, other in pairs:
        luts = (bare.resources.luts, other.resources.luts)
        fmax = (bare.median_fmax_mhz, other.median_fmax_mhz)
        change = "-" if None in fmax else f"{100 * (fmax[1] / fmax[0] - 1):+.1f} %"
        limited = " (the IP in the pin-limited wrapper)" if other.pin_limited and \
            not bare.pin_limited else ""
        value = f"{column[1](run)} | " if column else ""
        lines.append(
            f"| {other.device}{limited} | {value}{run.lanes} | {run.max_width} | "
            f"{luts[0]}, {luts[1]} | {100 * (luts[1] / luts[0] - 1):+.1f} % | "
            f"{bare.resources.flip_flops}, {other.resources.flip_flops} | "
            f"{bare.resources.block_rams}, {other.resources.block_rams} | "
            f"{_fmt(fmax[0], 1)}, {_fmt(fmax[1], 1)} | {change} |")
    return lines + [""]


def _ip_section(lane_outcomes):
    """What the IP core's wrapper costs: each IP run beside the processor run of the same
    preset, target, lanes and max_width, when both are in the report and placed."""
    pairs = _beside(lane_outcomes, lambda run: run.top == "ip",
                    lambda run: run._replace(top="processor"))
    if not pairs:
        return []
    return [
        "### The IP core beside the bare processor",
        "",
        "`cornerpipe synth --top ip`: the processor behind AXI4-Stream and AXI4-Lite "
        "interfaces, with its registers, keypoint cap and interrupt (docs/ip.md), beside the "
        "processor alone with the same settings. The wrapper's goal: at most 15 % more LUTs "
        "and at most 5 % less Fmax (medians over the seeds).",
        "",
        *_cost_rows(pairs, ("processor", "IP")),
    ]


def _prefilter_section(lane_outcomes):
    """What the prefilter costs: each run with one beside the same run without."""
    pairs = _beside(lane_outcomes, lambda run: run.prefilter is not None,
                    lambda run: run._replace(prefilter=None))
    if not pairs:
        return []
    return [
        "### The prefilter beside the processor without it",
        "",
        "`cornerpipe synth --prefilter gauss3` (or `gauss5`): the Gaussian prefilter before "
        "the segment test (docs/spec.md), with its own line buffers (2 lines for gauss3, 4 for "
        "gauss5), beside the same processor without it.",
        "",
        *_cost_rows(pairs, ("without", "with"), ("prefilter", lambda run: run.prefilter)),
    ]


def _grid_section(lane_outcomes):
    """What the grid costs: each run with one beside the same run without."""
    pairs = _beside(lane_outcomes, lambda run: run.grid_max_per_cell > 0,
                    lambda run: run._replace(grid_max_per_cell=0))
    if not pairs:
        return []
    return [
        "### The grid beside the processor without it",
        "",
        "`cornerpipe synth --grid-max-per-cell K`: the grid on the keypoint list (docs/spec.md), "
        "the best keypoints of each cell of the current row of cells kept in block RAM and "
        "sent when the row ends, at most K per cell (the cell size and the count per cell "
        "set at runtime), beside the same processor without it. The grid's goal: at most "
        "20 % more LUTs and at most 5 % less Fmax (medians over the seeds); it adds no stall "
        "(the frames' cycles are those of the processor without it).",
        "",
        *_cost_rows(pairs, ("without", "with"),
                    ("most per cell", lambda run: run.grid_max_per_cell)),
    ]


def _fmt(value, digits=0):
    if value is None:
        return "-"
    return f"{value:.{digits}f}" if isinstance(value, float) else str(value)


def _finished(outcomes):
    """The SynthResults of ``outcomes``: the designs that failed or timed out left out."""
    return [result for result in outcomes.values() if isinstance(result, SynthResult)]


def _frame(outcomes):
    results = _finished(outcomes)
    return results[0].frame if results else None


def render_markdown(outcomes, *, command, seeds, versions, date, timeout, plot,
                    lane_outcomes=None):
    """The text of docs/results.md; ``plot`` is the figure's path relative to it."""
    frame = _frame(outcomes)
    size = f"{frame[0]} x {frame[1]}" if frame else "-"
    targets = list(dict.fromkeys(target for _, target in outcomes))
    routed = [run for run in (lane_outcomes or {}) if run.router is not None]
    lines = [
        "# Synthesis results",
        "",
        f"Generated by `{command}` on {date}; do not edit this file by hand, rerun the "
        "command (it also writes the JSON and the plot beside it).",
        "",
        "## Beside the paper's Table 1",
        "",
        "Kraft, Schmidt and Kasinski (2008), Table 1, is the processor on a Spartan-3 XC3S200 "
        "synthesised with Xilinx ISE. The `xc3s` rows are yosys's estimate for the same family "
        "(`synth_xilinx -family xc3s`, experimental in yosys, no place and route, so no Fmax); "
        "the iCE40 and ECP5 rows are placed and routed with nextpnr. Like the paper's, these "
        "processors output the dense corner stream only (`keypoints=False`); the keypoint "
        "list's cost is in the next section.",
        "",
        f"| design | device | LUTs | flip-flops | block RAMs | Fmax (MHz) | frames/s at {size} |",
        "|---|---|---:|---:|---:|---:|---:|",
        f"| paper | {PAPER['device']} | {PAPER['luts']} | {PAPER['flip_flops']} | "
        f"{PAPER['block_rams']} | {PAPER['fmax_mhz']:.0f} | {PAPER['frames_per_second']} "
        f"(at {PAPER['frame'][0]} x {PAPER['frame'][1]}) |",
    ]
    for (preset, target), result in outcomes.items():
        if not isinstance(result, SynthResult):
            lines.append(f"| {preset} | {target} | "
                         f"{result.describe() if isinstance(result, TimedOut) else 'failed'} "
                         "| | | | |")
            continue
        r = result.resources
        lines.append(f"| {preset} | {result.device} | {r.luts} | {r.flip_flops} | "
                     f"{r.block_rams} | {_fmt(result.median_fmax_mhz, 1)} | "
                     f"{_fmt(result.frames_per_second)} |")
    lines += ["", "## Every target", ""]
    for preset in PRESETS:
        rows = [(target, outcomes[preset, target]) for target in targets
                if (preset, target) in outcomes]
        if not rows:
            continue
        lines += [
            f"### {preset} ({spec.resolve_options(preset).describe(preset=False)})",
            "",
            "| target | LUTs | logic cells | flip-flops | carry cells | block RAMs | "
            "block RAM kbit | LUT RAMs | DSPs | Fmax per seed (MHz) | median Fmax (MHz) | "
            "Mpixel/s | frames/s |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|",
        ]
        for target, result in rows:
            if not isinstance(result, SynthResult):
                lines.append(f"| {target} | {_unfinished(result)} | | | | | | | | | | | |")
                continue
            r = result.resources
            wrapped = " (pin-limited wrapper)" if result.pin_limited else ""
            lines.append(
                f"| {target}{wrapped} | {r.luts} | {_fmt(r.logic_cells)} | {r.flip_flops} | "
                f"{r.carry_cells} | {r.block_rams} | {r.block_ram_bits / 1024:g} | "
                f"{r.lut_rams} | {r.dsps} | {_per_seed(result)} | "
                f"{_fmt(result.median_fmax_mhz, 1)} | "
                f"{_fmt(result.mpixels_per_second, 1)} | {_fmt(result.frames_per_second)} |")
        lines.append("")
    lines += _lane_section(lane_outcomes, plot)
    results = _finished(outcomes)
    cycles = sorted({(result.options["preset"], result.registered_rams, result.cycles_per_frame)
                     for result in results})
    goals = {result.target: result.goal_mhz for result in results if result.goal_mhz}
    lines += [
        "## Where the numbers come from",
        "",
        *_reused_lines([*results, *_finished(lane_outcomes or {})], [
            *(f"{preset} on {target}" for (preset, target), outcome in outcomes.items()
              if _made_here(outcome)),
            *(f"`{run.argument}`" for run, outcome in (lane_outcomes or {}).items()
              if _made_here(outcome))]),
        "- LUTs, flip-flops, carry cells, LUT RAMs: the cells of yosys's `stat -json` after "
        "synthesis, except where nextpnr's `--report` utilisation (after place and route) "
        "has them:",
    ]
    for family in FAMILIES:
        example = next((result for result in results
                        if TARGETS[result.target].family == family), None)
        if example is not None:
            sources = "; ".join(f"{LABELS[name]}: {source}"
                                for name, source in example.resources.sources.items())
            lines.append(f"  - {family}: {sources}.")
    lines += [
        "- logic cells: nextpnr's count of occupied LUT sites (ICESTORM_LC on iCE40, which also "
        "holds flip-flops without a LUT; TRELLIS_COMB on ECP5).",
        "- Fmax: nextpnr's achieved frequency for each placement seed, with its `--freq` goal "
        f"({', '.join(f'{name} {mhz:g} MHz' for name, mhz in goals.items()) or '-'}); the "
        "median is over the seeds that finished within the time limit of "
        f"{timeout:g} s per placement run (a run past it is killed, and its row says so). "
        "Mpixel/s is the median Fmax times the pixels per clock.",
        "- nextpnr's router: router1, its default, for every run"
        + (f" but {', '.join(f'`{run.argument}`' for run in routed)}, where `--lane-runs` "
           "names another" if routed else "")
        + " (each result's `router` in the JSON). Why router1, and what router2 gave: "
        "[nextpnr's router](architecture.md#nextpnrs-router) in docs/architecture.md. "
        "`cornerpipe.synth.synthesize(router=\"router2\")` takes router2 on request, and so "
        "does a lane run that ends in `:router2`.",
        "- ECP5 rows are generated with `registered_rams`: a register behind every block RAM "
        "read, there the output register of the DP16KD blocks, instantiated by the processor "
        "(without it an ECP5 block RAM delivers its data over 4 ns after the clock). The other "
        "rows are without.",
        f"- frames/s: median Fmax over the cycles one {size} frame (scikit-image's `camera`, "
        f"t = {spec.DEFAULT_THRESHOLD}) takes in the simulation of the row's own "
        "processor (its options, `registered_rams` and keypoint list or none), in "
        + " and ".join(sorted({SIMULATOR_NAMES[result.cycles_simulator]
                               for result in results}) or ["Verilator"]) + ": "
        + ", ".join(f"{preset}{' with `registered_rams`' if registered else ''} {count} cycles"
                    for preset, registered, count in cycles) + ".",
        "- pin-limited wrapper: the package has fewer pins than the processor's ports, so "
        "the runtime settings (threshold, width, height) enter through a shift register and "
        "the status outputs leave as one parity bit (`cornerpipe.synth.PinLimitedTop`); its "
        "few flip-flops are counted.",
        "",
        "## Tools and seeds",
        "",
        *(f"- {package} {version or 'not installed'}" for package, version in versions.items()),
        f"- placement seeds: {', '.join(map(str, seeds))}; ECP5 speed grade {max(ECP5_SPEEDS)} "
        "(the fastest)",
        "",
    ]
    return "\n".join(lines)


def _made_here(outcome):
    """Whether some run of ``outcome`` was made for this report (a failure or a design that
    timed out on every seed is never taken from an earlier one)."""
    return not isinstance(outcome, SynthResult) or \
        len(outcome.reused_seeds) < len(outcome.seeds) + len(outcome.timed_out_seeds)


def _reused_lines(results, made_here):
    """The note on the runs taken from an earlier report (none without them): how many, from
    when, and the rows made for this one (``made_here``)."""
    reused = [result for result in results if result.reused_seeds]
    if not reused:
        return []
    dates = sorted({result.recorded_on for result in reused})
    return [
        f"- taken from an earlier report (`--reuse`): the runs of {len(reused)} of the "
        f"report's {len(results)} designs with results, made on {', '.join(dates)} on the same "
        "netlists (the digest of the Verilog without source locations, of the synthesis "
        "script and of yosys's version), targets, speed grades, nextpnr goals, routers, seeds "
        "and tool versions, so the tools would run on the same inputs; each result's "
        "`reused_seeds` and `recorded_on` in the JSON. Made for this report: "
        + (", ".join(made_here) or "none") + ".",
    ]


def render_json(outcomes, *, command, seeds, versions, date, timeout, plot,
                lane_outcomes=None):
    """The document of docs/results.json; ``plot`` is the figure's path relative to it."""
    fmax, fps = {}, {}
    for (preset, target), result in outcomes.items():
        if not TARGETS[target].placed:
            continue
        finished = isinstance(result, SynthResult)
        fmax.setdefault(preset, {})[target] = result.median_fmax_mhz if finished else None
        fps.setdefault(preset, {})[target] = result.frames_per_second if finished else None
    return {
        "generated_by": command,
        "note": "generated by cornerpipe report; do not edit by hand",
        "date": date,
        "seeds": list(seeds),
        "timeout_s": timeout,
        "tools": versions,
        "frame": list(_frame(outcomes) or ()),
        "paper": PAPER,
        "fmax_mhz": fmax,
        "frames_per_second": fps,
        "results": [_result_entry(result) for result in _finished(outcomes)],
        "failures": [{"preset": preset, "target": target, "error": portable(result)}
                     for (preset, target), result in outcomes.items()
                     if isinstance(result, str)],
        "timed_out": [result.to_dict() for result in outcomes.values()
                      if isinstance(result, TimedOut)],
        "lanes": [{**run._asdict(), **_lane_entry(result)}
                  for run, result in (lane_outcomes or {}).items()],
        "plot": plot,
        "xf_cv_fast": XFOPENCV,
        "xf_cv_fast_u200": XFOPENCV_U200,
    }


def _result_entry(result):
    """``result.to_dict()``, its work directory :func:`portable`."""
    return {**result.to_dict(), "work_dir": portable(result.work_dir)}


def _lane_entry(outcome):
    if isinstance(outcome, SynthResult):
        return {"result": _result_entry(outcome)}
    if isinstance(outcome, TimedOut):
        return {"timed_out": outcome.to_dict()}
    return {"error": portable(outcome)}


#: The reference points of the plot: (label, pixels per clock, Mpixel/s, LUTs).
_REFERENCES = (
    (f"{XFOPENCV_U200['name']}, {XFOPENCV_U200['device']}", XFOPENCV_U200["lanes"],
     XFOPENCV_U200["mpixels_per_second"], XFOPENCV_U200["luts"]),
    (f"Kraft et al. 2008, {PAPER['device']}", 1, PAPER["fmax_mhz"], PAPER["luts"]),
)
#: The plot's pixels per clock: its log2 axis runs over these.
_PLOTTED_LANES = (1, 2, 4, 8, 16)


def write_plot(path, lane_outcomes):
    """A PNG of Mpixel/s and LUTs against the pixels per clock: a line per target, preset,
    top and max_width of the finished ``lane_outcomes`` (the failed and timed-out runs are in
    the tables only), and the reference points of :data:`_REFERENCES`, labelled. Drawn on
    matplotlib's Agg canvas, without pyplot, so that it needs no display and leaves no global
    state behind."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.ticker import FuncFormatter, NullLocator

    series = {}
    for run, result in lane_outcomes.items():
        if isinstance(result, SynthResult) and result.mpixels_per_second is not None:
            series.setdefault((run.target, run.preset, run.top, run.max_width, run.prefilter,
                               run.grid_max_per_cell),
                              []).append((run.lanes, result.mpixels_per_second,
                                          result.resources.luts))
    figure = Figure(figsize=(11, 5), layout="constrained")
    FigureCanvasAgg(figure)
    throughput, area = figure.subplots(1, 2)
    for (target, preset, top, max_width, prefilter, grid), points in series.items():
        lanes, mpixels, luts = zip(*sorted(points))
        label = (f"{target}, {preset}{', IP core' if top == 'ip' else ''}"
                 f"{f', {prefilter}' if prefilter else ''}"
                 f"{f', grid of {grid}' if grid else ''}, {max_width} wide")
        throughput.plot(lanes, mpixels, marker="o", label=label)
        area.plot(lanes, luts, marker="o", label=label)
    for (label, lanes, mpixels, luts), marker in zip(_REFERENCES, ("D", "*")):
        for axes, value in ((throughput, mpixels), (area, luts)):
            axes.plot([lanes], [value], marker=marker, markersize=10, color="black",
                      linestyle="none")
            # Labelled towards the middle of the axis, so that the text stays inside it.
            right = lanes > 4
            axes.annotate(label, (lanes, value), textcoords="offset points",
                          xytext=(-8 if right else 8, -12), ha="right" if right else "left",
                          fontsize=8)
    plain = FuncFormatter(lambda value, _: f"{value:g}")
    # Of the minor ticks of a log axis only 2 and 5 (20, 50, 200, ...) are numbered: room.
    sparse = FuncFormatter(lambda value, _: f"{value:g}" if f"{value:g}"[0] in "25" else "")
    for axes, ylabel in ((throughput, "Mpixel/s (median Fmax x pixels per clock)"),
                         (area, "LUTs")):
        axes.set_xscale("log", base=2)
        axes.set_yscale("log")
        axes.set_xlim(_PLOTTED_LANES[0] / 1.3, _PLOTTED_LANES[-1] * 1.3)
        axes.set_xticks(_PLOTTED_LANES, [str(lanes) for lanes in _PLOTTED_LANES])
        axes.xaxis.set_minor_locator(NullLocator())
        axes.yaxis.set_major_formatter(plain)
        axes.yaxis.set_minor_formatter(sparse)
        axes.set_xlabel("pixels per clock")
        axes.set_ylabel(ylabel)
        axes.grid(True, which="both", alpha=0.3)
    if series:
        figure.legend(*throughput.get_legend_handles_labels(), loc="outside lower center",
                      ncols=3, fontsize=8)
    throughput.set_title("Throughput")
    area.set_title("LUTs")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # No "Software" entry: the same figures give the same file, whatever matplotlib wrote it.
    figure.savefig(path, dpi=100, metadata={"Software": None})
    return path


def report_files(output):
    """(the Markdown ``output``, the JSON and the plot beside it, of the same stem)."""
    output = Path(output)
    return output, output.with_suffix(".json"), output.with_suffix(".png")


def write_report(output, outcomes, *, command, seeds, timeout, lane_outcomes=None):
    """Write ``output`` (Markdown), and the JSON and the plot beside it; returns the three
    paths (:func:`report_files`)."""
    markdown, document, plot = report_files(output)
    versions = tool_versions()
    date = datetime.datetime.now(datetime.UTC).date().isoformat()
    details = dict(command=command, seeds=seeds, versions=versions, date=date,
                   timeout=timeout, lane_outcomes=lane_outcomes)
    write_plot(plot, lane_outcomes or {})
    write_text(markdown, render_markdown(outcomes, plot=plot.name, **details))
    write_json(document, render_json(outcomes, plot=plot.name, **details))
    return markdown, document, plot
