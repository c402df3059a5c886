"""``cornerpipe report``: synthesis results for both presets over the targets, beside the
paper's Table 1, written to docs/results.md and a machine-readable docs/results.json.

Both files are generated; :mod:`cornerpipe.demo` reads ``fmax_mhz.kraft2008["ice40-hx8k"]``
from the JSON.
"""

import datetime
from pathlib import Path
from typing import NamedTuple

from .. import spec
from ..files import write_json, write_text
from ..tools import ToolError
from . import synthesize
from .runs import tool_versions
from .targets import ECP5_SPEEDS, FAMILIES, LABELS, TARGETS

__all__ = ["PAPER", "PRESETS", "XFOPENCV", "LaneRun", "LANE_RUNS", "run_report",
           "run_lane_report", "render_markdown", "render_json", "write_report"]

PRESETS = ("kraft2008", "opencv")

#: Kraft, Schmidt and Kasinski 2008, Table 1 (Xilinx ISE on a Spartan-3 XC3S200).
PAPER = {"device": "Spartan-3 XC3S200", "luts": 2368, "flip_flops": 1547, "block_rams": 12,
         "fmax_mhz": 130.0, "frames_per_second": "about 500", "frame": (512, 512)}

#: Xilinx Vitis Vision's xf::cv::fast at 8 pixels per clock, as its documentation gives it.
XFOPENCV = {"name": "xf::cv::fast", "device": "Zynq UltraScale+ ZU9EG", "lanes": 8,
            "luts": 20956}



class LaneRun(NamedTuple):
    """A run with the keypoint list: the processor (``top`` "processor") or the IP core around
    it (``top`` "ip", see :func:`~cornerpipe.synth.synthesize`)."""
    preset: str
    target: str
    lanes: int
    max_width: int
    top: str = "processor"

    @property
    def argument(self):
        """The run as ``--lane-runs`` spells it."""
        suffix = "" if self.top == "processor" else f":{self.top}"
        return f"{self.target}:{self.lanes}:{self.max_width}{suffix}"


#: The default runs: 1, 2 and 4 lanes on the iCE40 HX8K (the largest that fits is its
#: answer), 1 and 8 lanes on the big ECP5, and the IP core beside the 1-lane processor on both.
LANE_RUNS = (LaneRun("kraft2008", "ice40-hx8k", 1, 512), LaneRun("kraft2008", "ice40-hx8k", 2, 512),
             LaneRun("kraft2008", "ice40-hx8k", 4, 512), LaneRun("kraft2008", "ecp5-85k", 1, 512),
             LaneRun("kraft2008", "ecp5-85k", 8, 1024),
             LaneRun("kraft2008", "ice40-hx8k", 1, 512, "ip"),
             LaneRun("kraft2008", "ecp5-85k", 1, 512, "ip"))


def run_report(targets=tuple(TARGETS), seeds=(1, 2, 3), max_width=512, progress=None):
    """{(preset, target): SynthResult, or the ToolError's message when a tool failed (a design
    that does not fit a device, say)} for every preset in PRESETS and every target: the
    processor with the paper's interface, the dense output stream only (no keypoint list)."""
    say = progress or (lambda message: None)
    outcomes = {}
    for preset in PRESETS:
        for target in targets:
            say(f"== {preset} on {target}")
            try:
                outcomes[preset, target] = synthesize(target, max_width=max_width,
                                                      preset=preset, seeds=seeds,
                                                      keypoints=False, progress=progress)
            except ToolError as problem:
                say(f"{preset} on {target} failed: {problem}")
                outcomes[preset, target] = str(problem)
    return outcomes


def run_lane_report(runs=LANE_RUNS, seeds=(1, 2, 3), progress=None):
    """{LaneRun: SynthResult or the ToolError's message} for each of ``runs`` (LaneRuns or
    tuples of their fields)."""
    say = progress or (lambda message: None)
    outcomes = {}
    for run in map(LaneRun._make, runs):
        what = "the IP core" if run.top == "ip" else run.preset
        say(f"== {what} on {run.target}, {run.lanes} pixels per clock, max_width "
            f"{run.max_width}")
        try:
            outcomes[run] = synthesize(run.target, max_width=run.max_width, preset=run.preset,
                                       lanes=run.lanes, seeds=seeds, top=run.top,
                                       progress=progress)
        except ToolError as problem:
            say(f"{what} on {run.target} with {run.lanes} lanes failed: {problem}")
            outcomes[run] = str(problem)
    return outcomes


def _lane_section(lane_outcomes):
    if not lane_outcomes:
        return []
    lines = [
        "## With the keypoint list, and several pixels per clock",
        "",
        "The same `kraft2008` processor with its keypoint-list output stream (x, y, score of "
        "every corner after NMS), at one and several pixels per clock.",
        "",
        f"{XFOPENCV['name']} takes {XFOPENCV['lanes']} pixels per clock in "
        f"{XFOPENCV['luts']} LUTs on a {XFOPENCV['device']} "
        f"({XFOPENCV['luts'] / XFOPENCV['lanes']:.0f} LUTs per lane). A failed run is a design "
        "that does not fit its device (or another tool failure, as quoted).",
        "",
        "| design | preset | target | pixels per clock | max_width | LUTs | LUTs per lane | "
        "flip-flops | block RAMs | Fmax per seed (MHz) | median Fmax (MHz) | Mpixel/s | "
        "frames/s at max_width squared |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|",
    ]
    for run, result in lane_outcomes.items():
        design = _DESIGNS[run.top]
        if isinstance(result, str):
            lines.append(f"| {design} | {run.preset} | {run.target} | {run.lanes} | "
                         f"{run.max_width} | failed: {result.replace('|', '/')} "
                         "| | | | | | | |")
            continue
        r = result.resources
        per_seed = ", ".join(f"{mhz:.1f}" for mhz in result.fmax_mhz) or "-"
        wrapped = " (pin-limited wrapper)" if result.pin_limited else ""
        lines.append(
            f"| {design} | {run.preset} | {result.device}{wrapped} | {run.lanes} | "
            f"{run.max_width} | {r.luts} | {r.luts / run.lanes:.0f} | {r.flip_flops} | "
            f"{r.block_rams} | {per_seed} | {_fmt(result.median_fmax_mhz, 1)} | "
            f"{_fmt(result.mpixels_per_second, 1)} | {_fmt(result.frames_per_second)} |")
    return lines + [""] + _ip_section(lane_outcomes)


#: How the lane section names each top.
_DESIGNS = {"processor": "processor", "ip": "IP core"}


def _ip_section(lane_outcomes):
    """What the IP core's wrapper costs: each IP run beside the processor run of the same
    preset, target, lanes and max_width, when both are in the report and placed."""
    pairs = []
    for run, wrapped in lane_outcomes.items():
        bare = lane_outcomes.get(run._replace(top="processor"))
        if run.top == "ip" and not isinstance(wrapped, str) and bare is not None \
                and not isinstance(bare, str):
            pairs.append((run, bare, wrapped))
    if not pairs:
        return []
    lines = [
        "### The IP core beside the bare processor",
        "",
        "`cornerpipe synth --top ip`: the processor behind AXI4-Stream and AXI4-Lite "
        "interfaces, with its registers, keypoint cap and interrupt (docs/ip.md), beside the "
        "processor alone with the same settings. The wrapper's goal: at most 15 % more LUTs "
        "and at most 5 % less Fmax (medians over the seeds).",
        "",
        "| target | pixels per clock | max_width | LUTs (processor, IP) | LUTs added | "
        "flip-flops (processor, IP) | median Fmax, MHz (processor, IP) | Fmax change |",
        "|---|---:|---:|---|---:|---|---|---:|",
    ]
    for run, bare, wrapped in pairs:
        luts = (bare.resources.luts, wrapped.resources.luts)
        fmax = (bare.median_fmax_mhz, wrapped.median_fmax_mhz)
        change = "-" if None in fmax else f"{100 * (fmax[1] / fmax[0] - 1):+.1f} %"
        limited = " (the IP in the pin-limited wrapper)" if wrapped.pin_limited and \
            not bare.pin_limited else ""
        lines.append(
            f"| {wrapped.device}{limited} | {run.lanes} | {run.max_width} | "
            f"{luts[0]}, {luts[1]} | "
            f"{100 * (luts[1] / luts[0] - 1):+.1f} % | {bare.resources.flip_flops}, "
            f"{wrapped.resources.flip_flops} | {_fmt(fmax[0], 1)}, {_fmt(fmax[1], 1)} | "
            f"{change} |")
    return lines + [""]


def _fmt(value, digits=0):
    if value is None:
        return "-"
    return f"{value:.{digits}f}" if isinstance(value, float) else str(value)


def _frame(outcomes):
    results = [result for result in outcomes.values() if not isinstance(result, str)]
    return results[0].frame if results else None


def render_markdown(outcomes, *, command, seeds, versions, date, lane_outcomes=None):
    """The text of docs/results.md."""
    frame = _frame(outcomes)
    size = f"{frame[0]} x {frame[1]}" if frame else "-"
    targets = list(dict.fromkeys(target for _, target in outcomes))
    lines = [
        "# Synthesis results",
        "",
        f"Generated by `{command}` on {date}; do not edit this file by hand, rerun the "
        "command (it also writes `results.json` beside it).",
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
        if isinstance(result, str):
            lines.append(f"| {preset} | {target} | failed | | | | |")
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
            if isinstance(result, str):
                lines.append(f"| {target} | failed: {result.replace('|', '/')} "
                             "| | | | | | | | | | | |")
                continue
            r = result.resources
            wrapped = " (pin-limited wrapper)" if result.pin_limited else ""
            per_seed = ", ".join(f"{mhz:.1f}" for mhz in result.fmax_mhz) or "-"
            lines.append(
                f"| {target}{wrapped} | {r.luts} | {_fmt(r.logic_cells)} | {r.flip_flops} | "
                f"{r.carry_cells} | {r.block_rams} | {r.block_ram_bits / 1024:g} | "
                f"{r.lut_rams} | {r.dsps} | {per_seed} | {_fmt(result.median_fmax_mhz, 1)} | "
                f"{_fmt(result.mpixels_per_second, 1)} | {_fmt(result.frames_per_second)} |")
        lines.append("")
    lines += _lane_section(lane_outcomes)
    results = [result for result in outcomes.values() if not isinstance(result, str)]
    cycles = sorted({(result.options["preset"], result.cycles_per_frame) for result in results})
    goals = {result.target: result.goal_mhz for result in results if result.goal_mhz}
    lines += [
        "## Where the numbers come from",
        "",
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
        "median is over the seeds. Mpixel/s is the median Fmax times the pixels per clock.",
        "- ECP5 rows are generated with `registered_rams`: a register behind every block RAM "
        "read, there the output register of the DP16KD blocks, instantiated by the processor "
        "(without it an ECP5 block RAM delivers its data over 4 ns after the clock). The other "
        "rows are without.",
        f"- frames/s: median Fmax over the cycles one {size} frame (scikit-image's `camera`, "
        f"t = {spec.DEFAULT_THRESHOLD}) takes in the Verilator simulation of the same "
        "processor, keypoint list "
        "included: " + ", ".join(f"{preset} {count} cycles" for preset, count in cycles) + ".",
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


def render_json(outcomes, *, command, seeds, versions, date, lane_outcomes=None):
    """The document of docs/results.json."""
    fmax, fps = {}, {}
    for (preset, target), result in outcomes.items():
        if not TARGETS[target].placed:
            continue
        placed = not isinstance(result, str)
        fmax.setdefault(preset, {})[target] = result.median_fmax_mhz if placed else None
        fps.setdefault(preset, {})[target] = result.frames_per_second if placed else None
    return {
        "generated_by": command,
        "note": "generated by cornerpipe report; do not edit by hand",
        "date": date,
        "seeds": list(seeds),
        "tools": versions,
        "frame": list(_frame(outcomes) or ()),
        "paper": PAPER,
        "fmax_mhz": fmax,
        "frames_per_second": fps,
        "results": [result.to_dict() for result in outcomes.values()
                    if not isinstance(result, str)],
        "failures": [{"preset": preset, "target": target, "error": result}
                     for (preset, target), result in outcomes.items()
                     if isinstance(result, str)],
        "lanes": [{**run._asdict(),
                   **({"error": result} if isinstance(result, str) else
                      {"result": result.to_dict()})}
                  for run, result in (lane_outcomes or {}).items()],
        "xf_cv_fast": XFOPENCV,
    }


def write_report(output, outcomes, *, command, seeds, lane_outcomes=None):
    """Write ``output`` (Markdown) and the JSON beside it; returns the JSON's path."""
    output = Path(output)
    versions = tool_versions()
    date = datetime.datetime.now(datetime.UTC).date().isoformat()
    write_text(output, render_markdown(outcomes, command=command, seeds=seeds,
                                       versions=versions, date=date,
                                       lane_outcomes=lane_outcomes))
    return write_json(output.with_suffix(".json"),
                      render_json(outcomes, command=command, seeds=seeds, versions=versions,
                                  date=date, lane_outcomes=lane_outcomes))
