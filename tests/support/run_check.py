"""The test step of `make check`: the unit and property tests, in two pytest processes at once.

The machine has two cores and pytest uses one; the folders are split into two shards of about
the same time, each run with `-p tests.support.no_io` (no sockets, no processes, the listed I/O
tests deselected). Each shard's output is printed whole once both are done, then one line with
the counts of both; the exit status is the worse of the two. Extra arguments go to both pytest
runs (`python -m tests.support.run_check -x`).
"""

from __future__ import annotations

import re
import subprocess
import sys
import time
from collections import Counter
from collections.abc import Sequence

__all__ = ["SHARDS", "main"]

#: The folders of `make check`, in two shards of about equal time.
SHARDS: tuple[tuple[str, ...], ...] = (
    ("tests/allocator", "tests/assist", "tests/autopilot"),
    ("tests/simulator", "tests/mavlink_bridge", "tests/service", "tests/support",
     "tests/packaging/test_readme.py"),
)
_COUNT = re.compile(r"(\d+) (passed|failed|skipped|deselected|errors?|xfailed|xpassed)")


def _counts(output: str) -> Counter[str]:
    lines = [line for line in output.splitlines() if " in " in line and _COUNT.search(line)]
    found: Counter[str] = Counter()
    if lines:
        for number, word in _COUNT.findall(lines[-1]):
            found["errors" if word.startswith("error") else word] += int(number)
    return found


def main(argv: Sequence[str] = ()) -> int:
    """Run the shards side by side; their output, the summed counts, the worse exit status."""
    start = time.monotonic()
    runs = [subprocess.Popen([sys.executable, "-m", "pytest", "-q", "-p", "tests.support.no_io",
                              *shard, *argv],
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            for shard in SHARDS]
    outputs = [run.communicate()[0] for run in runs]
    total: Counter[str] = Counter()
    for shard, output in zip(SHARDS, outputs, strict=True):
        sys.stdout.write(f"==== {' '.join(shard)}\n{output}")
        total += _counts(output)
    extras = ", ".join(f"{total[k]} {k}" for k in ("skipped", "deselected", "errors") if total[k])
    print(f"{total['passed']} passed, {total['failed']} failed"
          + (f", {extras}" if extras else "") + f" in {time.monotonic() - start:.1f}s (2 shards)")
    return max(run.returncode for run in runs)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
