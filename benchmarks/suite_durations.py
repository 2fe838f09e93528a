"""Where the test suite's time goes: the durations pytest reports, summed per file and per phase.

    .venv/bin/pytest --durations=0 -q [PATHS] > durations.log
    python benchmarks/suite_durations.py durations.log [--top N]

A fixture's cost is in the ``setup`` of the first test that uses it (of its scope), so a
file whose setup column is large makes something once per test that its tests could
share. The figures are those of one run: on a shared machine compare files of the same
run, not runs.
"""

from __future__ import annotations

import argparse
import re
from collections import defaultdict
from pathlib import Path

LINE = re.compile(r"^\s*(?P<seconds>[\d.]+)s (?P<phase>setup|call|teardown)\s+(?P<file>[^:\s]+)::")
PHASES = ("setup", "call", "teardown")


def durations(log: str) -> dict[str, dict[str, float]]:
    """File -> phase -> seconds, from the lines of pytest's --durations report."""
    by_file: dict[str, dict[str, float]] = defaultdict(lambda: dict.fromkeys(PHASES, 0.0))
    for line in log.splitlines():
        found = LINE.match(line)
        if found:
            by_file[found["file"]][found["phase"]] += float(found["seconds"])
    return dict(by_file)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("log", type=Path, help="the output of a pytest run with --durations=0")
    parser.add_argument("--top", type=int, default=30, help="how many files to list (default 30)")
    args = parser.parse_args()
    by_file = durations(args.log.read_text(encoding="utf-8"))
    totals = {file: sum(phases.values()) for file, phases in by_file.items()}
    overall = {phase: sum(phases[phase] for phases in by_file.values()) for phase in PHASES}
    print(
        f"{sum(overall.values()):.0f} s in {len(by_file)} files: "
        + ", ".join(f"{phase} {overall[phase]:.0f} s" for phase in PHASES)
    )
    print(f"{'total [s]':>10} {'setup':>8} {'call':>8} {'teardown':>8}  file")
    for file in sorted(totals, key=totals.__getitem__, reverse=True)[: args.top]:
        total, phases = totals[file], by_file[file]
        print(f"{total:10.1f} " + " ".join(f"{phases[phase]:8.1f}" for phase in PHASES) + f"  {file}")


if __name__ == "__main__":
    main()
