"""Step and disturbance responses of the pilot assists on the simulator, for docs/assist.md.

Run: `.venv/bin/python bench/assist_response.py [--plot out.png]` (about 40 s). Prints the
figures and writes bench/results/assist.json. The loop is tests/assist/assist_loop.py: the
project's simulator (BlueROV2, made 4.9 N positively buoyant), ATTITUDE at 50 Hz and depth at
25 Hz with a 10 ms link latency, the assists at 50 Hz, the real allocator (exact stage 1).
Not a test: the figures are what the default gains give; the tests hold the bounds.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from service.assist import AssistGains, AssistMode  # noqa: E402
from tests.assist.assist_loop import ClosedLoop, heading_unwrapped, step_metrics  # noqa: E402

RESULTS = ROOT / "bench" / "results" / "assist.json"


def depth_figures(loop_kw: dict[str, float]) -> dict[str, Any]:
    loop = ClosedLoop(**loop_kw)
    loop.run(0.2)
    loop.request(AssistMode.DEPTH_HOLD)
    loop.run(4.0)
    t0, start = loop.sim.time_s, loop.trace.depth_m[-1]
    loop.assist.set_depth_target(start + 0.5, loop.estimate.snapshot(t0))
    loop.run(8.0)
    tr = loop.trace
    target = start + 0.5
    m = step_metrics(tr.array("time_s"), tr.array("depth_m"), start, target, t0, 0.02)
    curve = [(round(float(t - t0), 2), round(float(d - start), 4))
             for t, d in zip(tr.array("time_s"), tr.array("depth_m"), strict=True)
             if t0 <= t <= t0 + 4.0 + 1e-9 and round((t - t0) * 50) % 10 == 0]
    out: dict[str, Any] = {"step_0p5_m": {"rise_s": m.rise_s, "settle_2cm_s": m.settle_s,
                                          "overshoot_m": m.overshoot_m,
                                          "steady_error_m": m.steady_error_m},
                           "step_curve_s_m": curve}
    span = loop.run(10.0, x=1000)
    out["full_forward_max_dev_m"] = float(np.abs(tr.array("depth_m")[span] - target).max())
    out["full_forward_max_pitch_deg"] = math.degrees(
        float(np.abs(tr.array("pitch_rad")[span]).max()))
    loop.run(5.0)
    loop.sim.set_external_force_ned(0.0, 0.0, 20.0)
    t1 = loop.sim.time_s
    span = loop.run(10.0)
    err = np.abs(tr.array("depth_m")[span] - target)
    t = tr.array("time_s")[span] - t1
    outside = np.nonzero(err > 0.02)[0]
    back: float | None = 0.0  # None: not back within 2 cm in the 10 s flown
    if outside.size:
        back = float(t[outside[-1] + 1]) if outside[-1] + 1 < t.size else None
    out["tug_20n"] = {"peak_m": float(err.max()), "back_within_2cm_s": back}
    loop.sim.set_external_force_ned(0.0, 0.0, 0.0)
    loop.run(5.0)
    span = loop.run(10.0, x=1000, r=1000)
    out["forward_and_yaw_max_dev_m"] = float(np.abs(tr.array("depth_m")[span] - target).max())
    return out


def attitude_figures(loop_kw: dict[str, float]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    loop = ClosedLoop(**loop_kw)
    loop.run(0.2)
    loop.request(AssistMode.STABILIZE)
    loop.run(2.0)
    psi0 = heading_unwrapped(loop.trace)[-1]
    span = loop.run(60.0, x=1000, y=1000)
    out["heading_drift_60s_surge_sway_deg"] = math.degrees(
        float(np.abs(heading_unwrapped(loop.trace)[span] - psi0).max()))
    loop = ClosedLoop(**loop_kw)
    loop.run(0.2)
    loop.request(AssistMode.STABILIZE)
    loop.run(2.0)
    psi0 = heading_unwrapped(loop.trace)[-1]
    while heading_unwrapped(loop.trace)[-1] - psi0 < math.radians(90.0):
        loop.cycle(r=1000)
    released, rate = heading_unwrapped(loop.trace)[-1], loop.trace.yaw_rate_rad_s[-1]
    span = loop.run(5.0)
    after = heading_unwrapped(loop.trace)[span]
    out["yaw_release"] = {"rate_at_release_deg_s": math.degrees(rate),
                          "max_past_release_deg": math.degrees(float(np.abs(after - released)
                                                                     .max())),
                          "final_deg": math.degrees(float(after[-1] - released))}
    loop = ClosedLoop(**loop_kw)
    loop.run(0.2)
    loop.request(AssistMode.STABILIZE)
    loop.run(2.0)
    span = loop.run(10.0, y=1000)
    out["full_sway_max_roll_deg"] = math.degrees(
        float(np.abs(loop.trace.array("roll_rad")[span]).max()))
    manual = ClosedLoop(**loop_kw)
    span = manual.run(10.0, y=1000)
    out["full_sway_max_roll_manual_deg"] = math.degrees(
        float(np.abs(manual.trace.array("roll_rad")[span]).max()))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plot", type=Path, help="write the depth step as a PNG (matplotlib)")
    args = parser.parse_args()
    results: dict[str, Any] = {"gains": AssistGains().params()}
    for name, loop_kw in (("nominal", {}), ("latency_30ms", {"latency_s": 0.03}),
                          ("depth_10hz", {"depth_hz": 10.0})):
        results[name] = {**depth_figures(loop_kw), **attitude_figures(loop_kw)}
        print(f"== {name}")
        for key, value in results[name].items():
            if key != "step_curve_s_m":
                print(f"  {key}: {value}")
    RESULTS.write_text(json.dumps(results, indent=1) + "\n", encoding="utf-8")
    print(f"wrote {RESULTS.relative_to(ROOT)}")
    if args.plot:
        import matplotlib.pyplot as plt

        t, d = zip(*results["nominal"]["step_curve_s_m"], strict=True)
        plt.plot(t, d, label="depth - start (m)")
        plt.axhline(0.5, linestyle="--", label="target")
        plt.xlabel("s")
        plt.legend()
        plt.savefig(args.plot)


if __name__ == "__main__":
    main()
