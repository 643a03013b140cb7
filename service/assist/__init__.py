"""Pilot assists: STABILIZE and DEPTH HOLD on the autopilot's telemetry, anti-windup from the
allocator's attainable set. Pure Python and numpy, no I/O: plain numbers in, a wrench correction
out. See ``docs/assist.md`` for the design, the ArduSub facts it relies on and the measured
responses.

Per cycle (the daemon)::

    estimate.feed_attitude(t, ...) / feed_pressure(t, ...)      # as messages arrive
    out = assist.update(t, sticks, pilot_tau, estimate.snapshot(t), feedback)
    part, prio = split_for_allocation(out.mode, pilot_tau, out.tau_correction)
    allocation = allocator.allocate_priority(part, prio)        # the corrections first
    feedback = SaturationFeedback.from_priority_allocation(allocation, part, owners)
"""

from service.assist.controller import AssistController
from service.assist.errors import AssistError
from service.assist.gains import PARAM_IDS, AssistGains, AxisGains
from service.assist.guard import (
    GUARD_PARAMS,
    AxisReading,
    GuardAxis,
    GuardConfig,
    GuardCriterion,
    GuardParam,
    OscillationGuard,
)
from service.assist.hold import HoldPhase, wrap_pi
from service.assist.modes import AssistMode, ModeChange
from service.assist.pid import PidAxis, PidTerms
from service.assist.saturation import (
    NO_SATURATION,
    SaturationFeedback,
    blocked_directions,
    split_for_allocation,
    subsystem_of_dof,
)
from service.assist.sensing import (
    TELEMETRY_INTERVALS_US,
    Attitude,
    DepthSource,
    EstimateSnapshot,
    SensingConfig,
    VehicleEstimate,
)
from service.assist.signals import AssistOutput, PilotSticks

__all__ = [
    "GUARD_PARAMS",
    "NO_SATURATION",
    "PARAM_IDS",
    "TELEMETRY_INTERVALS_US",
    "AssistController",
    "AssistError",
    "AssistGains",
    "AssistMode",
    "AssistOutput",
    "Attitude",
    "AxisGains",
    "AxisReading",
    "DepthSource",
    "EstimateSnapshot",
    "GuardAxis",
    "GuardConfig",
    "GuardCriterion",
    "GuardParam",
    "HoldPhase",
    "ModeChange",
    "OscillationGuard",
    "PidAxis",
    "PidTerms",
    "PilotSticks",
    "SaturationFeedback",
    "SensingConfig",
    "VehicleEstimate",
    "blocked_directions",
    "split_for_allocation",
    "subsystem_of_dof",
    "wrap_pi",
]
