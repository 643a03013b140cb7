"""The family of plants the assists are judged on: named members, corners and SITL's vehicle.

A :class:`PlantCase` is a plant (the buoyant BlueROV2 of ``config/sim_bluerov2.yaml``, or
another sim file such as ArduPilot SITL's submarine, varied by a ``simulator.PlantSection``)
and the sensing the assists get of it (:class:`~tests.assist.assist_loop.Sensors`). The
allocator and the assists are built for ``config/bluerov2.yaml`` (or the member's
``vehicle_file``), as the daemon's: a member is a plant they were not tuned on. The ranges
covered, one axis at a time and at the corners: mass and linear added mass x0.5-2, inertia
x0.33-3, thrust per PWM x0.5-1.5, damping x0.3-3, net buoyancy -10..+10 N, link latency up to
100 ms, ATTITUDE down to 10 Hz and depth down to 5 Hz, SITL's vehicle with its depth noise and
with the EKF's depth, and SITL's vectored_6dof vehicle flown with the Heavy's file.

Flown by ``bench/assist_family.py`` through ``tests.assist.manoeuvres``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

from allocator import load_vehicle
from service.assist import AssistGains
from simulator import PlantSection, SimConfig
from tests.assist.assist_loop import (
    HEAVY_FILE,
    SITL_FILE,
    SITL_HEAVY_FILE,
    SITL_SENSORS,
    ClosedLoop,
    DepthFeed,
    Sensors,
    cached_sim_config,
    plant_config,
)

__all__ = ["FAMILY", "PlantCase", "case_named"]


@dataclass(frozen=True)
class PlantCase:
    """One member of the family: ``plant`` varies the base (``sim_file``: None, the buoyant
    BlueROV2), ``sensors`` is what the assists hear of it."""

    name: str
    plant: PlantSection = field(default_factory=PlantSection)
    sensors: Sensors = field(default_factory=Sensors)
    sim_file: Path | None = None
    vehicle_file: Path | None = None  # the daemon's vehicle file (None: config/bluerov2.yaml)

    def config(self) -> SimConfig:
        """The simulated vehicle."""
        base = None if self.sim_file is None else cached_sim_config(self.sim_file)
        return plant_config(base).with_plant(self.plant)

    def loop(self, gains: AssistGains | None = None, *, pilot_gain: float = 1.0,
             seed: int = 1) -> ClosedLoop:
        """A fresh closed loop on this plant, assists and allocator for the BlueROV2."""
        vehicle = None if self.vehicle_file is None else load_vehicle(self.vehicle_file)
        return ClosedLoop(gains, plant=self.config(), sensors=self.sensors, vehicle=vehicle,
                          pilot_gain=pilot_gain, seed=seed)


_SLOW_SENSING = Sensors(attitude_hz=10.0, depth_hz=5.0)
_SITL_EKF = dataclasses.replace(SITL_SENSORS, depth_feed=DepthFeed.EKF)
_FASTEST = PlantSection(mass_scale=0.5, added_mass_scale=0.5, inertia_scale=0.33,
                        thrust_scale=1.5, damping_scale=0.3)
_SLOWEST = PlantSection(mass_scale=2.0, added_mass_scale=2.0, inertia_scale=3.0,
                        thrust_scale=0.5)

FAMILY: tuple[PlantCase, ...] = (
    PlantCase("nominal"),
    PlantCase("mass_x0.5", PlantSection(mass_scale=0.5, added_mass_scale=0.5)),
    PlantCase("mass_x2", PlantSection(mass_scale=2.0, added_mass_scale=2.0)),
    PlantCase("inertia_x0.33", PlantSection(inertia_scale=0.33)),
    PlantCase("inertia_x3", PlantSection(inertia_scale=3.0)),
    PlantCase("thrust_x0.5", PlantSection(thrust_scale=0.5)),
    PlantCase("thrust_x1.5", PlantSection(thrust_scale=1.5)),
    PlantCase("damping_x0.3", PlantSection(damping_scale=0.3)),
    PlantCase("damping_x3", PlantSection(damping_scale=3.0)),
    PlantCase("buoyancy_-10N", PlantSection(buoyancy_n=-10.0)),
    PlantCase("buoyancy_+10N", PlantSection(buoyancy_n=10.0)),
    PlantCase("latency_100ms", sensors=Sensors(latency_s=0.1)),
    PlantCase("att10_depth5", sensors=_SLOW_SENSING),
    PlantCase("sitl", sensors=SITL_SENSORS, sim_file=SITL_FILE),
    # SITL's depth through the EKF (GLOBAL_POSITION_INT), its barometer's noise unfiltered:
    # at the daemon's 25 Hz request, and at 5 Hz
    PlantCase("sitl_ekf", sensors=_SITL_EKF, sim_file=SITL_FILE),
    PlantCase("sitl_ekf_5hz", sensors=dataclasses.replace(_SITL_EKF, depth_hz=5.0),
              sim_file=SITL_FILE),
    # SITL's vectored_6dof vehicle flown with the Heavy's file, whose horizontals sit 8.5 cm
    # below the centre of mass where SITL's act at it
    PlantCase("sitl_heavy", sensors=_SITL_EKF, sim_file=SITL_HEAVY_FILE,
              vehicle_file=HEAVY_FILE),
    # the corners: the fastest plant (light, strong thrust, low damping), the same heard late,
    # the slowest (heavy, weak thrust) heard seldom
    PlantCase("fastest", _FASTEST),
    PlantCase("fastest_late", _FASTEST, Sensors(latency_s=0.1)),
    PlantCase("slowest_att10_depth5", _SLOWEST, _SLOW_SENSING),
)


def case_named(name: str) -> PlantCase:
    """The member called ``name`` (KeyError naming the members otherwise)."""
    for case in FAMILY:
        if case.name == name:
            return case
    raise KeyError(f"no plant case {name!r} (have {', '.join(c.name for c in FAMILY)})")
