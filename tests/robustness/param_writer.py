"""A small child process for the SIGKILL test: the real `service.params.registry` registry, writing.

    python tests/robustness/param_writer.py PARAM_FILE

reads one cycle number per line on stdin; for each it forks a writer and waits for it. The
writer loads PARAM_FILE with the registry (so every start also checks what the previous, killed,
writer left), prints "ready PID", then sets {"SCALE_X": i / 2**20, "SCALE_Y": CYCLE / 1024} for
i = 1, 2, ... in one `set_many` each (one atomic file write each) and prints "ack i" after each
accepted write, until it is killed. When the writer is gone this process prints "exit STATUS"
(minus the signal's number when a signal ended it). Forking a process that has imported the
registry once costs milliseconds where a new interpreter costs half a second. Only the names
and ranges of the daemon's parameters it touches are declared; the parent re-reads the file
with the daemon's full parameter set.
"""

from __future__ import annotations

import os
import sys

from service.params.registry import ParameterRegistry, ParamSpec

SPECS = [
    ParamSpec("SCALE_X", 1.0, 0.0, 1.0, "Fraction of the full-stick X demand"),
    ParamSpec("SCALE_Y", 1.0, 0.0, 1.0, "Fraction of the full-stick Y demand"),
]


def write_until_killed(path: str, cycle: int) -> int:
    registry = ParameterRegistry(SPECS, path)
    out = sys.stdout
    out.write(f"ready {os.getpid()}\n")
    out.flush()
    i = 0
    while True:
        i += 1
        results = registry.set_many({"SCALE_X": i / 2**20, "SCALE_Y": cycle / 1024})
        if not all(r.ok for r in results):
            out.write(f"refused {i} {results}\n")
            out.flush()
            return 1
        out.write(f"ack {i}\n")
        out.flush()


def main() -> int:
    path = sys.argv[1]
    for line in sys.stdin:
        sys.stdout.flush()
        pid = os.fork()
        if pid == 0:
            os._exit(write_until_killed(path, int(line)))
        _, status = os.waitpid(pid, 0)
        code = -os.WTERMSIG(status) if os.WIFSIGNALED(status) else os.WEXITSTATUS(status)
        sys.stdout.write(f"exit {code}\n")
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
