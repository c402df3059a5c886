"""docs/quality.md, its JSON and its plots, from the averaged rows of :mod:`.benchmark`: the
tables, the best hardware configuration of each family, the one recommended to trackers, and
what the remaining gap to ORB is made of, every figure from the rows."""

from pathlib import Path

import numpy as np

from ..files import json_text, write_text
from .metrics import HOMOGRAPHY_PX
from .pairs import GEOMETRIC

__all__ = ["summarise", "render_markdown", "render_json", "plot", "NOISE_BAND", "TOLERANCE",
           "NOISE_GAIN"]

#: The noise levels a tracker on a real camera meets, where the prefilter earns its place.
NOISE_BAND = (8, 20)
#: A recommended configuration repeats at most this much less than OpenCV's FAST anywhere...
TOLERANCE = 0.02
#: ...and at least this much more under the noise of NOISE_BAND.
NOISE_GAIN = 0.05
#: The figure every table shows: OpenCV's FAST is the baseline each hardware row is held to.
BASELINE = "cv2-fast"


def headline(counts, epsilons):
    """The count and epsilon of the tables: 500 and 2 px when measured, else the nearest."""
    count = min(counts, key=lambda value: abs(value - 500))
    epsilon = min(epsilons, key=lambda value: abs(value - 2))
    return count, epsilon


def _figure(row, count, epsilon, what="repeatability"):
    figures = row["counts"][count]
    return figures[what] if what == "coverage" else figures[what][epsilon]


def summarise(rows, detectors, count, epsilon):
    """Per detector, the mean repeatability of each family (over its levels), of each real
    pair, and under the noise of :data:`NOISE_BAND`; then the best hardware configuration per
    column and the recommendation: {"columns", "table", "best", "recommended", ...}."""
    columns, table = [], {detector.name: {} for detector in detectors}
    families = list(dict.fromkeys(row["family"] for row in rows if row["family"] != "real"))
    for family in families:
        columns.append(family)
        for name in table:
            values = [_figure(row, count, epsilon) for row in rows
                      if row["family"] == family and row["detector"] == name]
            table[name][family] = float(np.mean(values)) if values else None
    band = [row for row in rows if row["family"] == "noise"
            and NOISE_BAND[0] <= row["level"] <= NOISE_BAND[1]]
    if band:
        column = f"noise {NOISE_BAND[0]}-{NOISE_BAND[1]}"
        columns.append(column)
        for name in table:
            values = [_figure(row, count, epsilon) for row in band if row["detector"] == name]
            table[name][column] = float(np.mean(values)) if values else None
    for level in dict.fromkeys(row["level"] for row in rows if row["family"] == "real"):
        columns.append(level)
        for row in rows:
            if row["family"] == "real" and row["level"] == level:
                table[row["detector"]][level] = _figure(row, count, epsilon)
    hardware = [detector.name for detector in detectors if detector.hardware]
    best = {column: max(hardware, key=lambda name: table[name].get(column) or -1)
            for column in columns} if hardware else {}
    summary = {"count": count, "epsilon": epsilon, "columns": columns, "table": table,
               "best": best, "recommended": None, "noise_column": column if band else None}
    if BASELINE in table and hardware:
        summary.update(_recommend(table, hardware, columns, summary["noise_column"]))
    return summary


def _recommend(table, hardware, columns, noise_column):
    """The hardware configuration for trackers: of those within TOLERANCE of OpenCV's FAST in
    every column, the one that gains most under noise; if none of those gains NOISE_GAIN, the
    one that gains most under noise among those within twice TOLERANCE, so that the report
    can say what it costs; failing that, the one whose worst column is closest."""
    baseline = table[BASELINE]

    def margins(name):
        return {column: table[name][column] - baseline[column] for column in columns
                if table[name].get(column) is not None and baseline.get(column) is not None}

    def worst(name):
        return min(margins(name).values())

    def gain(name):
        return margins(name).get(noise_column, 0.0) if noise_column else worst(name)

    choice = None
    for tolerance in (TOLERANCE, 2 * TOLERANCE):
        within = [name for name in hardware if worst(name) >= -tolerance - 1e-9]
        if within:
            choice = max(within, key=gain)
            if gain(choice) >= NOISE_GAIN:
                break
    if choice is None or (noise_column and gain(choice) < NOISE_GAIN
                          and worst(choice) < -TOLERANCE):
        within = [name for name in hardware if worst(name) >= -TOLERANCE - 1e-9]
        choice = max(within, key=gain) if within else max(hardware, key=worst)
    chosen = margins(choice)
    return {"recommended": choice, "margins": chosen,
            "within_tolerance": worst(choice) >= -TOLERANCE - 1e-9,
            "noise_gain": chosen.get(noise_column) if noise_column else None}


def _cell(value):
    return "" if value is None else f"{value:.2f}"


def _table(summary, names):
    columns = summary["columns"]
    lines = ["| detector | " + " | ".join(columns) + " |",
             "|---|" + "---|" * len(columns)]
    for name in names:
        row = summary["table"][name]
        cells = []
        for column in columns:
            text = _cell(row.get(column))
            cells.append(f"**{text}**" if summary["best"].get(column) == name else text)
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


def _per_level(rows, family, names, count, epsilon, what="repeatability"):
    levels = list(dict.fromkeys(row["level"] for row in rows if row["family"] == family))
    lines = ["| detector | " + " | ".join(str(level) for level in levels) + " |",
             "|---|" + "---|" * len(levels)]
    for name in names:
        cells = {row["level"]: _figure(row, count, epsilon, what) for row in rows
                 if row["family"] == family and row["detector"] == name}
        lines.append(f"| {name} | " + " | ".join(_cell(cells.get(level)) for level in levels)
                     + " |")
    return lines


def _matching(rows, detectors, count, epsilon):
    """The table of matching score and homography success per family, of the detectors with
    descriptors."""
    names = [detector.name for detector in detectors if detector.describes]
    if not names:
        return []
    families = list(dict.fromkeys(row["family"] if row["family"] != "real" else row["level"]
                                  for row in rows))
    lines = [f"## Matching (N = {count}, epsilon = {epsilon} px)", "",
             "For the detectors with descriptors: the share of correct matches (cross-checked "
             "nearest descriptors within epsilon of the true position) in the smaller set of "
             "keypoints both pictures see, then the share of pairs whose RANSAC homography from "
             f"the matches puts the picture's corners within {HOMOGRAPHY_PX:g} px of the true "
             "one, each the mean over the family's levels.", "",
             "| detector | " + " | ".join(families) + " |", "|---|" + "---|" * len(families)]
    for name in names:
        cells = []
        for family in families:
            mine = [row for row in rows if row["detector"] == name
                    and (row["family"] == family or row["level"] == family)]
            score = np.mean([row["counts"][count]["matching_score"][epsilon] for row in mine])
            success = np.mean([row["counts"][count]["homography_success"] for row in mine])
            cells.append(f"{score:.2f} / {success:.2f}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines + [""]


def _gap_to_orb(summary):
    table = summary["table"]
    recommended = summary["recommended"]
    if not recommended or "orb-1" not in table:
        return []
    lines = ["## What the gap to ORB is made of", ""]
    if "orb-8" in table and table["orb-8"].get("scale") is not None:
        lines.append(
            f"- **Scale, the pyramid**: ORB with eight levels repeats "
            f"{table['orb-8']['scale']:.2f} over the scale family, with one level "
            f"{table['orb-1']['scale']:.2f}, and {recommended} {table[recommended]['scale']:.2f}:"
            " a one-level detector cannot find a corner again at twice its size; the pyramid "
            "(a later issue) closes this part.")
    behind = [f"{column} {table['orb-1'][column]:.2f} against {table[recommended][column]:.2f}"
              for column in summary["columns"]
              if table["orb-1"].get(column) is not None
              and table[recommended].get(column) is not None
              and table["orb-1"][column] > table[recommended][column] + 0.005]
    lines.append(
        "- **One level**: ORB at one level is FAST with the corners ranked by their Harris "
        "response (cornerpipe's `+harris`) at its fastThreshold of 20, none within 31 px of the "
        "edge; where it still leads " + recommended + ": "
        + ("; ".join(behind) if behind else "nowhere") + ".")
    lines.append(
        "- **Orientation** does not move where a corner is found, so it does not enter "
        "repeatability: it matters for the descriptors that match corners from picture to "
        "picture, which the ORB features add (docs/spec.md).")
    return lines + [""]


def render_markdown(rows, summary, detectors, *, command, settings, plots):
    count, epsilon = summary["count"], summary["epsilon"]
    names = [detector.name for detector in detectors]
    lines = [
        "# How good are the corners?",
        "",
        f"Generated by `{command}`; do not edit this file by hand. The figures are in "
        "quality.json beside it.",
        "",
        "Repeatability at equal counts (Rosten and Drummond's criterion): each detector's "
        f"{count} strongest keypoints by its own response in each picture of a pair, a keypoint "
        f"repeated when its image under the pair's homography lies within {epsilon} px of one "
        "in the other picture; keypoints closer than "
        f"{settings['margin']} px to the edge of either picture are left out, and both "
        "directions are pooled. cornerpipe's configurations run through the CPU path, which is "
        "bit-exact with the processor, so their figures are the hardware's "
        f"(threshold {settings['threshold']}; "
        + "; ".join(text for part, text in _LEGEND.items()
                    if any(part in detector.name.split("+") for detector in detectors))
        + "). The pictures: "
        f"{', '.join(settings['images']) or 'none'}; the real pairs: "
        f"{', '.join(settings['real_pairs']) or 'none (Debian opencv-doc not installed)'}.",
        "",
        f"## Mean repeatability per family (N = {count}, epsilon = {epsilon} px)",
        "",
        "The mean over each family's levels and pictures; bold: the best hardware "
        "configuration of the column.",
        "",
        *_table(summary, names),
        "",
    ]
    if summary["best"]:
        lines += ["Best hardware configuration per column: "
                  + "; ".join(f"{column}: {name}" for column, name in summary["best"].items())
                  + ".", ""]
    recommended = summary.get("recommended")
    if recommended:
        margins = summary["margins"]
        worst = min(margins, key=margins.get)
        verdict = (f"it repeats within {TOLERANCE} of OpenCV's FAST in every column (its worst: "
                   f"{worst}, {margins[worst]:+.2f})" if summary["within_tolerance"] else
                   f"it does not stay within {TOLERANCE} of OpenCV's FAST in every column "
                   f"(its worst: {worst}, {margins[worst]:+.2f}); no configuration that does "
                   f"gains {NOISE_GAIN:+.2f} under noise")
        noise = summary.get("noise_gain")
        if noise is not None:
            verdict += (f", and under noise sigma {NOISE_BAND[0]} to {NOISE_BAND[1]} it "
                        f"repeats {noise:+.2f} against it ("
                        + ("at least" if noise >= NOISE_GAIN else "short of")
                        + f" the {NOISE_GAIN:+.2f} a tracker on a noisy camera wants)")
        lines += ["## For trackers", "",
                  f"**Use `{recommended}`**: {verdict}. On the command line: "
                  + _options_text(recommended) + ".", ""]
    lines += _matching(rows, detectors, count, epsilon)
    lines += _gap_to_orb(summary)
    for family in ("noise", "rotation", "scale"):
        if any(row["family"] == family for row in rows):
            lines += [f"## {family.capitalize()}, level by level (N = {count}, epsilon = "
                      f"{epsilon} px)", "", *_per_level(rows, family, names, count, epsilon),
                      ""]
    lines += ["## Localisation error and coverage", "",
              f"Mean distance (px) of the repeated keypoints to their counterparts, and the share "
              f"of 32 x 32 px cells holding one of the {count} keypoints, over every pair.", "",
              "| detector | localisation (px) | coverage |", "|---|---|---|"]
    for name in names:
        mine = [row for row in rows if row["detector"] == name]
        localisation = [_figure(row, count, epsilon, "localisation_px") for row in mine]
        localisation = [value for value in localisation if value is not None]
        cover = [_figure(row, count, epsilon, "coverage") for row in mine]
        lines.append(f"| {name} | {_cell(float(np.mean(localisation)) if localisation else None)}"
                     f" | {_cell(float(np.mean(cover)) if cover else None)} |")
    lines.append("")
    for title, path in plots:
        lines += [f"![{title}]({Path(path).name})", ""]
    return "\n".join(lines)


def _options_text(name):
    """The ``cornerpipe detect`` options of a configuration."""
    preset, *parts = name.split("+")
    options = [f"--preset {preset}"]
    words = {"harris": "--rank harris", "grid": "--grid 32x32 --per-cell 4",
             "fallback": "--fallback-threshold T", "orb": "--features orb --nfeatures N"}
    options += [words.get(part, f"--prefilter {part}") for part in parts]
    return "`cornerpipe detect " + " ".join(options) + "`"


#: What each part of a configuration's name adds, for the report's legend.
_LEGEND = {
    "harris": "`+harris` ranks the corners by their Harris response (docs/spec.md), which "
              "the processor computes with the keypoints",
    "gauss3": "`+gauss3` and `+gauss5` put the prefilter before the segment test",
    "grid": "`+grid` keeps the best 16 of each 32 x 32 cell and caps every cell's best "
            "first, then the strongest of the rest, "
            "`+fallback` adds ORB-SLAM's lower threshold where a cell found none",
    "orb": "`opencv+orb` is the ORB features (`cornerpipe.features`): the corners ranked as "
           "ORB ranks them, the 2N of highest score, then the N of highest Harris response (a cut "
           "of the processor's keypoint list with its Harris sums), with their descriptors "
           "(from the CPU path until the processor carries them)",
}


def render_json(rows, summary, *, command, settings, date):
    return json_text({"schema": 1, "generated_by": command, "date": date,
                      "settings": settings, "summary": summary, "rows": rows})


def plot(rows, detectors, count, epsilon, path):
    """Repeatability against each geometric family's and noise's and blur's level, a panel
    each, into ``path`` (PNG); and the real pairs as bars into the ``-pairs`` PNG beside it.
    Returns [(title, path)] of what it wrote."""
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib import pyplot

    path = Path(path)
    families = [family for family in (*GEOMETRIC, "noise", "blur")
                if any(row["family"] == family for row in rows)]
    written = []
    if families:
        columns = min(3, len(families))
        figure_rows = -(-len(families) // columns)
        figure, axes = pyplot.subplots(figure_rows, columns, figsize=(5 * columns,
                                                                      3.6 * figure_rows),
                                       squeeze=False)
        for axis, family in zip(axes.flat, families):
            for detector in detectors:
                points = sorted((row["level"], _figure(row, count, epsilon)) for row in rows
                                if row["family"] == family and row["detector"] == detector.name)
                if points:
                    axis.plot(*zip(*points), label=detector.name, marker=".",
                              linestyle="-" if detector.hardware else "--")
            axis.set_title(family)
            axis.set_ylim(0, 1)
            axis.set_ylabel("repeatability")
            axis.grid(alpha=0.3)
        for axis in list(axes.flat)[len(families):]:
            axis.axis("off")
        axes.flat[0].legend(fontsize=7)
        figure.suptitle(f"Repeatability at N = {count}, epsilon = {epsilon} px")
        figure.tight_layout()
        write_text(path, "")   # makes the folder, the way every output does
        figure.savefig(path, dpi=90)
        pyplot.close(figure)
        written.append(("repeatability against each warp", path))
    pairs = list(dict.fromkeys(row["level"] for row in rows if row["family"] == "real"))
    if pairs:
        bars = path.with_name(path.stem + "-pairs.png")
        figure, axis = pyplot.subplots(figsize=(max(5, 1.2 * len(detectors)), 3.6))
        width = 0.8 / len(pairs)
        for index, pair in enumerate(pairs):
            values = [next((_figure(row, count, epsilon) for row in rows
                            if row["level"] == pair and row["detector"] == detector.name), 0)
                      for detector in detectors]
            axis.bar(np.arange(len(detectors)) + index * width, values, width, label=pair)
        axis.set_xticks(np.arange(len(detectors)) + 0.4 - width / 2,
                        [detector.name for detector in detectors], rotation=45, ha="right",
                        fontsize=7)
        axis.set_ylim(0, 1)
        axis.set_ylabel("repeatability")
        axis.legend(fontsize=7)
        figure.tight_layout()
        figure.savefig(bars, dpi=90)
        pyplot.close(figure)
        written.append(("repeatability on the real pairs", bars))
    return written
