"""``python -m cornerpipe.formal [NAME ...]``: run every property set (or those named) and print
a table of what each gave. Exits 1 unless all pass."""

import sys

from .checks import CHECKS, run_check


def main(argv=None):
    names = sys.argv[1:] if argv is None else argv
    unknown = set(names) - {check.name for check in CHECKS}
    if unknown:
        print(f"unknown checks: {', '.join(sorted(unknown))}; known: "
              f"{', '.join(check.name for check in CHECKS)}", file=sys.stderr)
        return 2
    checks = [check for check in CHECKS if not names or check.name in names]
    header = ("check", "set", "configuration", "engine", "mode", "depth", "status", "seconds")
    print(" | ".join(header))
    total, failed = 0.0, 0
    for check in checks:
        result = run_check(check)
        total += result.seconds
        failed += not result.passed
        print(" | ".join((check.name, check.property_set, check.config, result.engine,
                          result.mode, str(result.depth), result.status,
                          f"{result.seconds:.1f}")), flush=True)
    print(f"{len(checks) - failed} of {len(checks)} passed in {total:.1f} s of sby time")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
