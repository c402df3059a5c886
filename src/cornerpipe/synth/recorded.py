"""The runs an earlier report recorded, for a sweep to take instead of running them again
(``cornerpipe report --reuse docs/results.json``).

A report's JSON keeps, for every design that finished, its resources, the Fmax of each seed
and the work directory its runs were made in, which is named by the first 16 hex digits of the
netlist's digest (the Verilog without source locations, the synthesis script and yosys's
version: :func:`~cornerpipe.synth.runs.netlist_identity`). A run of a design whose netlist has
that digest today, on the same target and device, with the same nextpnr goal, router, seed
and tool versions, would run the tools on the same inputs: the recorded result is what it
would give. nextpnr is deterministic for a seed; a run that timed out is taken as timed out
only under the same time limit. Failures and designs none of whose runs finished are not
recorded by design (their work directory is not in the JSON): they run again.
"""

from typing import NamedTuple

__all__ = ["RunKey", "recorded_runs"]

#: The hex digits of the netlist digest that name a work directory (sweeps.Placement.run).
KEY_DIGITS = 16


class RunKey(NamedTuple):
    """What a placement run's result depends on besides the tools' versions: the netlist (the
    first :data:`KEY_DIGITS` hex digits of its digest), the target and device (the speed grade
    included), nextpnr's goal and router, and the seed (None: synthesis only)."""
    netlist: str
    target: str
    device: str
    goal_mhz: float | None
    router: str | None
    seed: int | None


def recorded_runs(document):
    """{RunKey: the run's result, as :meth:`~cornerpipe.synth.sweeps.Placement.run` gives it,
    with "cycles" (the design's cycles per frame and their simulator) and "recorded_on" (the
    date the run was made)} of a report's JSON ``document``: every finished result of its
    tables and of its lane runs, each seed apart."""
    results = [*document.get("results", ()),
               *(lane["result"] for lane in document.get("lanes", ()) if "result" in lane)]
    runs = {}
    for result in results:
        key = RunKey(result["work_dir"].rsplit("-", 1)[-1], result["target"], result["device"],
                     result["goal_mhz"], result["router"], None)
        if not result["fmax_mhz"]:      # synthesis only: one run, whatever the seeds
            runs[key] = _run(result, document, None, fmax_mhz=None, critical_path=None)
            continue
        slowest = min(result["fmax_mhz"])
        for seed, fmax in zip(result["seeds"], result["fmax_mhz"]):
            # The JSON keeps the slowest seed's critical path, the one a result reports.
            runs[key._replace(seed=seed)] = _run(
                result, document, seed, fmax_mhz=fmax,
                critical_path=result["critical_path"] if fmax == slowest else None)
        for seed in result["timed_out_seeds"]:
            runs[key._replace(seed=seed)] = _run(result, document, seed,
                                                 timed_out=result["timeout"])
    return runs


def _run(result, document, seed, **outcome):
    """The run of ``seed`` (None: the one run without place and route) of a recorded
    ``result``, with its ``outcome`` (its Fmax and critical path, or the limit it timed out
    at) and when it was made: the ``document``'s date, or, for a run that report took from an
    earlier one in turn, that run's."""
    reused = result.get("reused_seeds", ())
    earlier = seed in reused if seed is not None else bool(reused)
    return {"seed": seed, **outcome, "resources": result["resources"],
            "pin_limited": result["pin_limited"], "tools": result["tools"],
            "cycles": (result["cycles_per_frame"], result["cycles_simulator"]),
            "recorded_on": result["recorded_on"] if earlier else document["date"]}
