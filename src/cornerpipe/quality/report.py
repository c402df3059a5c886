"""docs/quality.md, its JSON and its plots, from the averaged rows of :mod:`.benchmark`: the
tables, the best hardware configuration of each family, the one recommended to trackers, and
what the remaining gap to ORB is made of, every figure from the rows."""

from pathlib import Path

import numpy as np

from ..files import json_text, write_text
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
    """The hardware configuration for trackers: of those within TOLERANCE of OpenCV's FAST
    in every column, the one that gains most under noise; if none is, the one whose worst
    column is closest."""
    baseline = table[BASELINE]

    def margins(name):
        return {column: table[name][column] - baseline[column] for column in columns
                if table[name].get(column) is not None and baseline.get(column) is not None}

    within = [name for name in hardware if min(margins(name).values()) >= -TOLERANCE]
    noise = (lambda name: margins(name).get(noise_column, 0.0)) if noise_column else \
        (lambda name: min(margins(name).values()))
    recommended = max(within, key=noise) if within else \
        max(hardware, key=lambda name: min(margins(name).values()))
    chosen = margins(recommended)
    return {"recommended": recommended, "margins": chosen,
            "within_tolerance": min(chosen.values()) >= -TOLERANCE,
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


def _gap_to_orb(summary):
    table = summary["table"]
    recommended = summary["recommended"]
    if not recommended or "orb-1" not in table:
        return []
    lines = ["## What the gap to ORB is made of", ""]
    if "orb-8" in table and table["orb-8"].get("scale") is not None:
        lines.append(
            f"- **Scale**: ORB with eight pyramid levels repeats {table['orb-8']['scale']:.2f} "
            f"of its keypoints over the scale family, with one level "
            f"{table['orb-1']['scale']:.2f}, and {recommended} "
            f"{table[recommended]['scale']:.2f}: the pyramid (a later issue) is what closes it; "
            "a one-level detector cannot find a corner again at twice its size.")
    for family in ("rotation", "perspective"):
        if table["orb-1"].get(family) is not None:
            lines.append(
                f"- **{family.capitalize()}**: ORB at one level {table['orb-1'][family]:.2f}, "
                f"{recommended} {table[recommended][family]:.2f}. Both find FAST corners; ORB "
                "keeps those of highest Harris response (our `harris` ranking) past its border "
                "of 31 px. Orientation does not move where a corner is found, so it does not "
                "enter repeatability: it matters for the descriptors that match the corners, "
                "which the ORB issue adds (with the matching score).")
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
        f"(threshold {settings['threshold']}; `opencv+gauss3` is the `opencv` preset behind the "
        "`gauss3` prefilter, `+harris` ranks by the Harris response). The pictures: "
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
                   f"no hardware configuration stays within {TOLERANCE} of OpenCV's FAST in "
                   f"every column; this one comes closest (its worst: {worst}, "
                   f"{margins[worst]:+.2f})")
        noise = summary.get("noise_gain")
        if noise is not None:
            verdict += (f", and under noise sigma {NOISE_BAND[0]} to {NOISE_BAND[1]} it "
                        f"repeats {noise:+.2f} against it ("
                        + ("at least" if noise >= NOISE_GAIN else "short of")
                        + f" the {NOISE_GAIN:+.2f} a tracker on a noisy camera wants)")
        lines += ["## For trackers", "",
                  f"**Use `{recommended}`**: {verdict}. Options: "
                  + _options_text(recommended) + ".", ""]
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
    preset, *parts = name.split("+")
    options = [f"`--preset {preset}`"]
    for part in parts:
        options.append("`--rank harris`" if part == "harris" else f"`--prefilter {part}`")
    return " ".join(options)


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
