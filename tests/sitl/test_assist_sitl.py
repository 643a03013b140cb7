"""The daemon's DEPTH HOLD and STABILIZE flying ArduSub SITL, against ArduSub's own ALT_HOLD and
STABILIZE on the same SITL (issue 18).

ArduSub SITL (``ARDUSUB_SITL``; without it every test here skips, saying so) is the plant, on
its ``vectored`` frame with ``config/bluerov2.yaml`` and on ``vectored_6dof`` with
``config/bluerov2_heavy.yaml``. `rovalloc setup-autopilot --apply` prepares it for script mode;
the daemon runs the shipped config (pilot gain 0.5, ArduSub's ``JS_GAIN_DEFAULT``). A pilot at
20 Hz flies the manoeuvres of assist_flights.py through the daemon, then straight to ArduSub;
both are measured on ArduSub's own telemetry (GLOBAL_POSITION_INT ``relative_alt``, ATTITUDE,
SERVO_OUTPUT_RAW), every hold after a dive to 3 m. The daemon flies twice with one parameter
file, restarted in between: a vehicle new to the assists, then the same vehicle once it has
flown (what the first flight taught them is kept in ``AS_LRN_*``). On the second flight each
figure must meet the issue's target and trail ArduSub's own by no more than 2 cm / 1°; on the
first, every figure but the two that only a flight can teach (the tilt and the heading drift in
full surge and sway: SITL's vehicle is not the vehicle file's). Real time: about seven minutes
per frame, flown once per frame (module fixture).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import asdict
from typing import Any

import pytest

from tests.sitl.assist_flights import (
    DEPTH_STEP_M,
    FRAMES,
    MARGIN,
    TARGETS,
    WORKING_DEPTH_M,
    Figures,
    fly_ardusub,
    fly_daemon,
    plant,
)
from tests.sitl.sitl_link import sitl_paths

Flights = tuple[Figures, Figures, dict[str, Any]]
#: What only a flight can teach the assists on a vehicle that is not its file (service.assist.
#: coupling): the first flight's figures of these are reported, not held to the target.
LEARNED = ("stabilize_tilt_deg", "stabilize_heading_drift_deg")
# the first test of a frame flies its three flights in its fixture: about seven minutes of
# real time, beyond the suite's default of 300 s
pytestmark = pytest.mark.timeout(900)


@pytest.fixture(scope="module", params=list(FRAMES))
def all_flights(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
                ) -> Iterator[tuple[Figures, Flights]]:
    """The daemon's first flight, and (its second flight, ArduSub's, the daemon's last status)
    for one frame."""
    sitl_paths()  # skip, saying why, before anything starts
    frame = FRAMES[request.param]
    work = tmp_path_factory.mktemp(f"assist-{frame.model}")
    (work / "sitl").mkdir()
    (work / "daemon").mkdir()
    with plant(work / "sitl", frame) as sitl:
        first, _ = fly_daemon(sitl, frame, work / "daemon")
        ours, status = fly_daemon(sitl, frame, work / "daemon")  # the same parameter file
        theirs = fly_ardusub(sitl, frame)
    print(f"\n{frame.model}: daemon, first flight {asdict(first)}\nsecond {asdict(ours)}\n"
          f"ArduSub {asdict(theirs)}\ndaemon assist status {status.get('assist')}")
    yield first, (ours, theirs, status)


@pytest.fixture
def flights(all_flights: tuple[Figures, Flights]) -> Flights:
    """The daemon's second flight (the vehicle has flown once), ArduSub's, the status."""
    return all_flights[1]


@pytest.mark.parametrize("name", [n for n in TARGETS if n not in LEARNED])
def test_a_first_flight_meets_what_needs_no_learning(all_flights: tuple[Figures, Flights],
                                                     name: str) -> None:
    first, (_, theirs, _) = all_flights
    assert first.notes == [], first.notes
    value = getattr(first, name)
    assert value is not None and value <= TARGETS[name], (name, value, getattr(theirs, name))


def test_daemon_stays_in_its_modes(flights: Flights) -> None:
    """No drop out of DEPTH HOLD or STABILIZE, no oscillation-guard trip, the dive made."""
    ours, _, _ = flights
    assert ours.notes == [], ours.notes
    assert not [line for line in ours.log if "oscillating" in line], ours.log


def test_the_flights_hold_below_the_surface_layer(flights: Flights) -> None:
    ours, theirs, _ = flights
    for figures in (ours, theirs):
        assert figures.working_depth_m is not None, figures.notes
        assert figures.working_depth_m >= WORKING_DEPTH_M - 0.1, figures.trace


def test_the_commanded_depth_moves_both(flights: Flights) -> None:
    """The step is no figure of a hold that ignored it: both go about 0.5 m deeper."""
    ours, theirs, _ = flights
    for figures in (ours, theirs):
        assert figures.step_moved_m is not None, figures.notes
        assert abs(figures.step_moved_m - DEPTH_STEP_M) <= 0.1, (figures.pilot, figures.trace)


def test_daemon_flies_on_the_autopilots_depth(flights: Flights) -> None:
    _, _, status = flights
    accepted = status["assist"]["accepted"]
    assert accepted["GLOBAL_POSITION_INT"] > 0, accepted


@pytest.mark.parametrize("name", [n for n in TARGETS if n != "thrash_fraction"])
def test_daemon_meets_the_target_and_trails_ardusub_by_no_more_than_the_margin(
        flights: Flights, name: str) -> None:
    ours, theirs, _ = flights
    value, other = getattr(ours, name), getattr(theirs, name)
    assert value is not None, f"{name} not measured: {ours.notes}"
    assert value <= TARGETS[name], f"{name}: daemon {value:.4f} (ArduSub {other})"
    if other is not None:
        margin = MARGIN["deg"] if name.endswith("_deg") else MARGIN["m"]
        assert value <= other + margin, f"{name}: daemon {value:.4f}, ArduSub {other:.4f}"


def test_commanded_step_has_no_steady_error(flights: Flights) -> None:
    ours, theirs, _ = flights
    assert ours.step_steady_err_m is not None
    assert abs(ours.step_steady_err_m) <= TARGETS["step_err_after_5s_m"], (
        ours.step_steady_err_m, theirs.step_steady_err_m)


def test_no_thrashing_with_the_sticks_centred(flights: Flights) -> None:
    ours, theirs, _ = flights
    assert ours.thrash_fraction is not None
    assert ours.thrash_fraction <= TARGETS["thrash_fraction"], (
        ours.thrash_fraction, theirs.thrash_fraction)


def test_descent_on_full_down_stick(flights: Flights) -> None:
    """Full down stick descends (the rate itself is reported next to ArduSub's)."""
    ours, theirs, _ = flights
    print(f"descent: daemon {ours.descent_rate_m_s} m/s, ArduSub {theirs.descent_rate_m_s} m/s")
    assert ours.descent_rate_m_s is not None and ours.descent_rate_m_s > 0.1
