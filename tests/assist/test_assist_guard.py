"""The oscillation guard on synthetic signals, and in the controller without a vehicle."""

from __future__ import annotations

import math
import random
from collections.abc import Callable

import pytest

from service.assist import (
    GUARD_PARAMS,
    AssistController,
    AssistError,
    AssistMode,
    AxisReading,
    GuardAxis,
    GuardConfig,
    GuardCriterion,
    ModeChange,
    OscillationGuard,
    PilotSticks,
    SaturationFeedback,
    VehicleEstimate,
)
from service.params.registry import PARAM_ID_MAX_LEN

DT_S = 0.02  # the daemon's 50 Hz cycle
BOUND_NM = 8.0  # the roll loop's out_max
Signal = Callable[[float], AxisReading]


def fly(guard: OscillationGuard, signal: Signal, seconds: float, *, t0: float = 0.0,
        axis: GuardAxis = GuardAxis.ROLL) -> float | None:
    """Feed ``signal(t - t0)`` every cycle for ``seconds``; the time after t0 of the first trip."""
    for k in range(round(seconds / DT_S)):
        t = t0 + k * DT_S
        if guard.update(t, {axis: signal(t - t0)}) is not None:
            return t - t0
    return None


def square(freq_hz: float, amplitude: float = BOUND_NM, *, error_rad: float = 0.0,
           command: bool = False) -> Signal:
    """A correction alternating between ±amplitude at ``freq_hz`` (two sign changes a period)."""
    def signal(t: float) -> AxisReading:
        side = 1.0 if math.sin(2.0 * math.pi * freq_hz * t + 0.3) >= 0.0 else -1.0
        return AxisReading(side * amplitude, BOUND_NM, 0, -side * error_rad,
                           side if command else 0.0)
    return signal


def sine(freq_hz: float, amplitude: float, error_rad: float) -> Signal:
    """A correction and a hold error swinging together (the correction opposing the error)."""
    def signal(t: float) -> AxisReading:
        s = math.sin(2.0 * math.pi * freq_hz * t)
        u = min(max(amplitude * s, -BOUND_NM), BOUND_NM)
        return AxisReading(u, BOUND_NM, 0, -error_rad * s)
    return signal


# -- criterion (a): saturated reversals --------------------------------------------------------
@pytest.mark.parametrize("freq_hz", [1.5, 3.0, 4.0, 6.0])
def test_a_saturated_sign_alternating_correction_trips_after_about_a_second(
        freq_hz: float) -> None:
    guard = OscillationGuard()
    tripped_s = fly(guard, square(freq_hz), 3.0)
    assert tripped_s is not None and 1.0 <= tripped_s <= 1.5
    assert guard.tripped is GuardAxis.ROLL
    assert guard.last_trip is not None and guard.last_trip[1] is GuardCriterion.SATURATED
    assert guard.trips[GuardAxis.ROLL] == 1 and sum(guard.trips.values()) == 1


def test_the_allocator_blocking_the_dof_counts_as_saturated() -> None:
    # Half the bound only, but the allocator could not deliver it: the same limit cycle.
    def blocked(t: float) -> AxisReading:
        r = square(4.0, 0.5 * BOUND_NM)(t)
        return AxisReading(r.correction, BOUND_NM, 1 if r.correction > 0 else -1)
    assert fly(OscillationGuard(), blocked, 3.0) is not None
    assert fly(OscillationGuard(), square(4.0, 0.5 * BOUND_NM), 3.0) is None  # not saturated


def test_reversals_at_2_hz_or_slower_or_short_of_the_bound_do_not_trip() -> None:
    assert fly(OscillationGuard(), square(0.9), 10.0) is None  # 1.8 sign changes a second
    assert fly(OscillationGuard(), square(4.0, 0.9 * BOUND_NM), 10.0) is None


def test_reversals_the_pilot_asks_for_are_not_the_loops() -> None:
    # The stick on the axis reversed with the correction (a pilot rocking the yaw stick).
    assert fly(OscillationGuard(), square(3.0, command=True), 5.0) is None
    assert fly(OscillationGuard(), square(3.0), 5.0) is not None


def test_a_steady_saturating_push_does_not_trip() -> None:
    def push(t: float) -> AxisReading:  # at the bound, blocked, the error growing: a drift
        return AxisReading(BOUND_NM, BOUND_NM, 1, -0.05 * t)
    assert fly(OscillationGuard(), push, 20.0) is None


def test_sensor_noise_around_zero_is_no_reversal() -> None:
    rng = random.Random(3)
    def noise(t: float) -> AxisReading:
        return AxisReading(rng.uniform(-0.09, 0.09) * BOUND_NM, BOUND_NM, 0,
                           rng.gauss(0.0, 0.002))
    assert fly(OscillationGuard(), noise, 30.0) is None


# -- criterion (b): held swing -----------------------------------------------------------------
def test_an_unsaturated_held_swing_beyond_the_bound_trips_within_two_periods() -> None:
    guard = OscillationGuard()
    tripped_s = fly(guard, sine(1.0, 0.5 * BOUND_NM, math.radians(5.0)), 5.0)  # 10° p2p, 1 Hz
    assert tripped_s is not None and tripped_s <= 2.0
    assert guard.last_trip is not None and guard.last_trip[1] is GuardCriterion.HOLD_SWING


def test_a_held_swing_within_the_bound_does_not_trip() -> None:
    assert fly(OscillationGuard(), sine(1.0, 0.5 * BOUND_NM, math.radians(2.5)), 20.0) is None


def test_a_slow_swing_does_not_trip() -> None:
    # 0.3 Hz, 20° peak to peak, the correction at its bound half the time: a pilot's slow
    # rocking, or a swell, not a limit cycle (one swing in the window, reversals too slow).
    assert fly(OscillationGuard(), sine(0.3, 2.0 * BOUND_NM, math.radians(10.0)), 30.0) is None


def test_a_single_large_disturbance_does_not_trip() -> None:
    # Knocked 30° over, the correction saturated against it, then a lightly damped return
    # ringing at 1.5 Hz (damping ratio 0.2, 50 % overshoot): swings of 46°, 25°, 13°, 7°, ...
    # all beyond the bound at first, but dying out.
    def knock(t: float) -> AxisReading:
        decay = math.exp(-0.2 * 2.0 * math.pi * 1.5 * t)
        angle = math.radians(30.0) * decay * math.cos(2.0 * math.pi * 1.5 * t)
        u = min(max(-60.0 * angle - 2.0 * BOUND_NM * decay * math.sin(2.0 * math.pi * 1.5 * t),
                    -BOUND_NM), BOUND_NM)
        return AxisReading(u, BOUND_NM, 0, -angle)
    assert fly(OscillationGuard(), knock, 10.0) is None
    # the same knock, repeated every 0.66 s (a loop that cannot settle), does trip
    assert fly(OscillationGuard(), lambda t: knock(t % 0.66), 10.0) is not None


def test_the_held_swing_is_judged_in_the_hold_only() -> None:
    def rate_phase(t: float) -> AxisReading:  # the stick in use: no hold error
        r = sine(1.0, 0.5 * BOUND_NM, math.radians(10.0))(t)
        return AxisReading(r.correction, r.bound, 0, None)
    assert fly(OscillationGuard(), rate_phase, 10.0) is None


@pytest.mark.parametrize(("axis", "swing"), [(GuardAxis.ROLL, math.radians(6.0)),
                                              (GuardAxis.PITCH, math.radians(6.0)),
                                              (GuardAxis.YAW, math.radians(8.0)),
                                              (GuardAxis.DEPTH, 0.25)])
def test_each_axis_has_its_own_swing_bound(axis: GuardAxis, swing: float) -> None:
    def signal(scale: float) -> Signal:
        w = 2.0 * math.pi  # 1 Hz
        return lambda t: AxisReading(0.5 * math.sin(w * t), 1.0, 0,
                                     0.5 * scale * swing * math.sin(w * t))
    assert GuardConfig().swing_bound(axis) == pytest.approx(swing)
    assert fly(OscillationGuard(), signal(0.9), 10.0, axis=axis) is None
    guard = OscillationGuard()
    assert fly(guard, signal(1.2), 10.0, axis=axis) is not None
    assert guard.tripped is axis


# -- state: trips latch, reset only on request, gaps forget ------------------------------------
def test_a_trip_latches_until_reset_and_counts_once() -> None:
    guard = OscillationGuard()
    assert fly(guard, square(4.0), 3.0) is not None
    assert fly(guard, square(4.0), 10.0, t0=3.0) is None  # still oscillating: no second trip
    assert guard.tripped is GuardAxis.ROLL and guard.trips[GuardAxis.ROLL] == 1
    guard.reset()
    assert guard.tripped is None and guard.trips[GuardAxis.ROLL] == 1  # counts are kept
    assert fly(guard, square(4.0), 3.0, t0=13.0) is not None
    assert guard.trips[GuardAxis.ROLL] == 2
    assert guard.last_trip is not None and guard.last_trip[2] > 13.0


def test_a_gap_in_the_updates_or_an_absent_axis_forgets_what_was_seen() -> None:
    guard = OscillationGuard()
    assert fly(guard, square(4.0), 0.8) is None
    assert fly(guard, square(4.0), 0.8, t0=1.3) is None  # 0.5 s without an update between
    assert fly(guard, lambda t: AxisReading(0.0, BOUND_NM), 0.2, t0=2.1, axis=GuardAxis.YAW
               ) is None  # ROLL absent for 0.2 s
    assert fly(guard, square(4.0), 0.8, t0=2.3) is None


def test_disabled_it_never_trips() -> None:
    guard = OscillationGuard(GuardConfig(enabled=False))
    assert fly(guard, square(4.0), 10.0) is None
    guard.configure(GuardConfig())
    assert fly(guard, square(4.0), 3.0, t0=10.0) is not None


# -- config and parameters ---------------------------------------------------------------------
def test_config_is_validated_against_its_parameter_ranges() -> None:
    with pytest.raises(AssistError, match="window_s"):
        GuardConfig(window_s=0.1)
    with pytest.raises(AssistError, match="hold_swings"):
        GuardConfig(hold_swings=2.5)  # type: ignore[arg-type]
    with pytest.raises(AssistError, match="hysteresis_fraction"):
        GuardConfig(hysteresis_fraction=0.5, saturation_fraction=0.5)
    with pytest.raises(AssistError, match="enabled"):
        GuardConfig(enabled=1)  # type: ignore[arg-type]


def test_parameters_round_trip_and_fit_mavlink() -> None:
    ids = [p.param_id for p in GUARD_PARAMS.values()]
    assert len(set(ids)) == len(ids) and all(i.startswith("AS_GUARD") for i in ids)
    assert all(len(i) <= PARAM_ID_MAX_LEN for i in ids)
    defaults = GuardConfig()
    assert GuardConfig.from_params(defaults.params()) == defaults
    changed = GuardConfig.from_params({"AS_GUARD": 0.0, "AS_GUARD_SWING": 5.0,
                                       "AS_GUARD_RLL": 0.2})
    assert changed.enabled is False and changed.hold_swings == 5 and changed.roll_p2p_rad == 0.2
    for name, spec in GUARD_PARAMS.items():
        assert spec.min_value <= float(getattr(defaults, name)) <= spec.max_value
    with pytest.raises(AssistError, match="unknown"):
        GuardConfig.from_params({"AS_GUARD_X": 1.0})


# -- in the controller -------------------------------------------------------------------------
BLUEROV2_OWNERS = (0, 0, 1, 1, None, 0)  # horizontal X Y N, vertical Z K, no M
NO_FEEDBACK = SaturationFeedback((0.0,) * 6, (0.0,) * 6, (1.0, 1.0))


class Rocking:
    """A controller in STABILIZE whose ATTITUDE rocks ±amplitude in roll at ``freq_hz``."""

    def __init__(self, freq_hz: float = 3.0, amplitude_deg: float = 10.0) -> None:
        self.est = VehicleEstimate()
        self.ctl = AssistController(owners=BLUEROV2_OWNERS)
        self.freq_hz, self.amplitude = freq_hz, math.radians(amplitude_deg)
        self.t = 0.0
        self.rocking = True
        self.sense()

    def sense(self) -> None:
        w = 2.0 * math.pi * self.freq_hz
        a = self.amplitude if self.rocking else 0.0
        self.est.feed_attitude(self.t, a * math.sin(w * self.t), 0.0, 0.0,
                               a * w * math.cos(w * self.t), 0.0, 0.0)

    def step(self, sticks: PilotSticks | None = None) -> tuple[float, ...]:
        self.t += DT_S
        self.sense()
        self.out = self.ctl.update(self.t, sticks or PilotSticks(), (0.0,) * 6,
                                   self.est.snapshot(self.t), NO_FEEDBACK)
        return self.out.tau_correction


def test_the_controller_drops_to_manual_naming_the_axis_and_stays_there() -> None:
    b = Rocking()
    assert b.ctl.request_mode(AssistMode.STABILIZE, b.est.snapshot(b.t))[0] is ModeChange.ACCEPTED
    events: list[str] = []
    tripped_at = None
    for _ in range(round(3.0 / DT_S)):
        correction = b.step()
        events += b.out.events
        if b.out.mode is AssistMode.MANUAL:
            tripped_at = b.t
            break
        assert abs(correction[3]) > 0.0  # the roll loop was working until then
    assert tripped_at is not None and tripped_at <= 1.6
    assert events[-1] == "ASSIST: ROLL oscillating, MANUAL"
    assert b.out.tau_correction == (0.0,) * 6  # zero from the tripping cycle on
    assert b.out.guard_tripped is GuardAxis.ROLL
    assert b.ctl.guard.trips[GuardAxis.ROLL] == 1
    # It never re-engages by itself: still rocking, then calm, the mode stays MANUAL.
    for k in range(round(10.0 / DT_S)):
        b.rocking = k < 250
        assert b.step() == (0.0,) * 6
        assert b.out.mode is AssistMode.MANUAL and not b.out.events
    # The pilot asks again: accepted, the trip cleared, the loops working.
    change, _ = b.ctl.request_mode(AssistMode.STABILIZE, b.est.snapshot(b.t))
    assert change is ModeChange.ACCEPTED
    b.step()
    assert b.out.mode is AssistMode.STABILIZE and b.out.guard_tripped is None
    assert b.ctl.guard.trips[GuardAxis.ROLL] == 1


def test_asking_for_manual_again_does_not_clear_the_trip() -> None:
    b = Rocking()
    b.ctl.request_mode(AssistMode.STABILIZE, b.est.snapshot(b.t))
    while b.ctl.mode is not AssistMode.MANUAL:
        b.step()
        assert b.t < 3.0
    change, _ = b.ctl.request_mode(AssistMode.MANUAL, b.est.snapshot(b.t))
    assert change is ModeChange.UNCHANGED
    b.step()
    assert b.out.guard_tripped is GuardAxis.ROLL


def test_the_controller_does_not_trip_on_a_slow_roll_or_with_the_roll_stick_in_use() -> None:
    slow = Rocking(freq_hz=0.3, amplitude_deg=10.0)
    slow.ctl.request_mode(AssistMode.STABILIZE, slow.est.snapshot(slow.t))
    for _ in range(round(20.0 / DT_S)):
        slow.step()
    assert slow.ctl.mode is AssistMode.STABILIZE
    flown = Rocking()  # the pilot rolls with the roll stick: the roll loop is the pilot's
    flown.ctl.request_mode(AssistMode.STABILIZE, flown.est.snapshot(flown.t))
    for _ in range(round(10.0 / DT_S)):
        flown.step(PilotSticks(roll=0.5))
    assert flown.ctl.mode is AssistMode.STABILIZE
