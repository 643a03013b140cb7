"""What the thrusters are commanded to do: pilot input, arming, failsafe, the live allocator.

`ThrustControl` holds the one command in force (an `Allocation`) and every rule that changes
it. Its hot path, `on_manual_control`, is synchronous and lean (no awaits, no logging):
source/target/age check → the sender's order (`service.pilot.ordering`) →
`PilotMapper.wrench` → `SlewLimiter.shape` → `Allocator.allocate` →
`OutputSender.send`.
One pilot drives at a time: the first allowed ground station heard keeps control until its
input times out; frames of another are counted, and `take_notices` hands the daemon what to say.
Neutral (zero thrust, 1500 µs) whenever disarmed, in failsafe (unless its action holds depth,
`service.daemon.failsafe`: the assists' command on a zero pilot wrench), or when allocation fails.
When each frame goes is `service.daemon.pacing`'s rule: new input at once within the `OUT_MAX_HZ`
budget (over it: at the next slot, as the newest command), the refresh on deadlines, neutral
always at once.
Parameter changes apply live; those that need a new `Allocator` are built in a worker thread
(`service.daemon.rebuild`) and swapped in between two hot-path calls; so is one for a new battery
voltage (`service.daemon.battery`: the thruster curve follows the autopilot's measurement).
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable
from typing import Any

from allocator import Allocation, Allocator, AllocatorError, Vehicle
from mavlink_bridge import Clock, MavlinkEndpoint, mavlink2
from service.assist import PilotSticks
from service.config.daemon_config import OutputMode, ServiceConfig
from service.config.values import FailsafeAction
from service.daemon.arming import Arming
from service.daemon.assists import DaemonAssists
from service.daemon.battery import BATTERY_INPUTS, BatteryFollower, FollowSettings
from service.daemon.failsafe import FailsafeHold
from service.daemon.motor_test import MotorTest
from service.daemon.output import MAX_OUTPUT_CHANNEL, OutputSender
from service.daemon.pacing import OutputPacer
from service.daemon.status import DaemonCounters
from service.errors import ConfigError
from service.params.failsafe_params import FS_ACTION
from service.params.motor_dir import mirrored_bounds
from service.params.registry import ParameterRegistry
from service.params.slew_params import apply_slew
from service.params.table import (
    AllocatorSpec,
    Effect,
    allocator_spec,
    apply_pilot,
    build_allocator,
    effect_of,
)
from service.pilot.mapping import PilotMapper
from service.pilot.ordering import FrameOrder
from service.pilot.shaping import SlewLimiter

__all__ = ["FailsafeEvent", "ThrustControl", "default_channels"]

_log = logging.getLogger(__name__)
_WARNING = mavlink2.MAV_SEVERITY_WARNING
_NOTICE = mavlink2.MAV_SEVERITY_NOTICE


def default_channels(mode: OutputMode, vehicle: Vehicle) -> tuple[int, ...]:
    """Output channels when the config names none: RC inputs 9, 10, ... for rc_override
    (ArduSub with SERVOn_FUNCTION = RCIN9..14), the vehicle file's channels (servo outputs)
    otherwise: script, servo and actuator."""
    if mode is OutputMode.RC_OVERRIDE:
        return tuple(range(9, 9 + vehicle.n_thrusters))
    return tuple(t.channel for t in vehicle.thrusters)


def _check_vehicle_channels(vehicle: Vehicle, channels: tuple[int, ...]) -> None:
    # the vehicle file's channels are only bounded below by the allocator (it knows no
    # autopilot); the output messages address channels 1..MAX_OUTPUT_CHANNEL
    for i, channel in enumerate(channels):
        if not 1 <= channel <= MAX_OUTPUT_CHANNEL:
            raise ConfigError(
                vehicle.source,
                f"thrusters[{i}].channel",
                channel,
                f"must be in [1, {MAX_OUTPUT_CHANNEL}] (the outputs a command can address)",
            )


class FailsafeEvent:
    """What `ThrustControl.tick` observed (plain constants; no enum lookup on the loop)."""

    NONE = 0
    LOST = 1  # input timed out: neutral now
    RESUMED = 2  # input came back after a failsafe


class ThrustControl:
    """The command in force and the rules that change it."""

    def __init__(
        self, config: ServiceConfig, vehicle: Vehicle, registry: ParameterRegistry, *,
        clock: Clock = time.monotonic,
    ) -> None:
        """Build the first Allocator from the parameters in force (raises ConfigError).

        ``clock`` (s) is the time of every decision here and in the parts built here (failsafe,
        input age, pacing, assists, battery, buttons): the monotonic clock in production, a
        simulation's in tests. Frames are dated by their endpoint, on the same clock.
        """
        self.clock = clock
        self.vehicle = vehicle
        self.registry = registry
        self.counters = DaemonCounters()
        channels = config.output.channels or default_channels(config.output.mode, vehicle)
        if len(channels) != vehicle.n_thrusters:
            raise ConfigError(
                config.source,
                "output.channels",
                list(channels),
                f"needs one channel per thruster ({vehicle.n_thrusters})",
            )
        if config.output.channels is None:
            _check_vehicle_channels(vehicle, channels)
        self.output = OutputSender(
            config.output.mode,
            tuple(channels),
            target_system=config.links.autopilot_system_id,
            target_component=config.links.autopilot_component_id,
            actuator_index=config.output.actuator_index,
            own_ids=(config.identity.system_id, config.identity.component_id),
            source_system=config.output.source_system,
        )
        values = registry.snapshot()
        self.pilot = PilotMapper(config.pilot)
        apply_pilot(self.pilot, values)
        self.shaper = SlewLimiter(config.pilot.full_stick)
        apply_slew(self.shaper, values)
        # the first allocator is at SUPPLY_V: no battery sample yet
        self.param_spec: AllocatorSpec = allocator_spec(values, vehicle.n_thrusters)
        self.spec: AllocatorSpec = self.param_spec  # what the allocator in force was built from
        self.allocator = build_allocator(vehicle, self.spec)
        self.neutral: Allocation = self.allocator.neutral()
        self.command: Allocation = self.neutral
        self.arming = Arming(config.arming.start_armed)
        self.motor_test = MotorTest()  # DO_MOTOR_TEST: one thruster, disarmed only
        self.failsafe = True  # no pilot input yet: neutral, not announced
        self.timeout_s = values["FS_TIMEOUT"]
        # the pilot's commands in the sender's order (service.pilot.ordering)
        self.order = FrameOrder(self.timeout_s)
        self.fs = FailsafeHold(FailsafeAction.of_code(values[FS_ACTION]), values["FS_HOLD_S"])
        self.stopped = False  # the daemon is stopping: neutral from now on, whatever comes
        self._restoring = False  # putting parameters back after a refused rebuild
        self.pacer = OutputPacer(values["OUT_RATE_HZ"], values["OUT_MAX_HZ"], clock())
        self._autopilot: MavlinkEndpoint | None = None  # set once the link is open
        self.system_id = config.identity.system_id
        self._gcs_ids = frozenset(config.pilot.gcs_system_ids)
        self._resumed = False
        self._last_input_s = 0.0
        self._tau_d: list[float] = [0.0] * 6
        self.rebuild_event = asyncio.Event()  # set: `service.daemon.rebuild` looks again
        self._pilot: tuple[int, int] | None = None  # (system, component) in control
        self._ignored: set[tuple[int, int]] = set()  # others heard (and said) meanwhile
        self._notices: list[tuple[int, str]] = []  # (MAV_SEVERITY, text) for the daemon to say
        self._loop: asyncio.AbstractEventLoop | None = None
        self._deferred: asyncio.TimerHandle | None = None  # an input frame over the budget
        # the pilot's buttons of an accepted frame (service.daemon.buttons), and whether the
        # frame ends a silence
        self._on_buttons: Callable[[Any, bool], None] | None = None
        self.assists = DaemonAssists(vehicle, values, self.notice, clock=clock)
        self.assists.set_param = lambda name, value: _set_quietly(registry, name, value)
        self._battery_config = config.battery
        self.battery = BatteryFollower(
            self._follow_settings(values), vehicle.curve_table.voltage_range_v,
            self.spec.supply_voltage_v, self.rebuild_event.set,
            self.notice, clock=clock)
        registry.subscribe(self._on_param_change)

    @property
    def period_s(self) -> float:
        """The refresh period, s (1/OUT_RATE_HZ)."""
        return self.pacer.period_s

    # ------------------------------------------------------------------ wiring

    def attach_autopilot(self, endpoint: MavlinkEndpoint | None) -> None:
        """Send the commands on ``endpoint`` from now on (the autopilot's link, once open)."""
        self._autopilot = endpoint

    def set_buttons_handler(self, handler: Callable[[Any, bool], None] | None) -> None:
        """Hand the buttons of every accepted MANUAL_CONTROL to ``handler(msg, first)``
        (`service.daemon.buttons`; ``first``: the frame ends a silence), before its sticks."""
        self._on_buttons = handler

    # ------------------------------------------------------------------ notices

    def notice(self, severity: int, text: str) -> None:
        """Queue ``text`` (MAV_SEVERITY ``severity``) for the daemon to log and say."""
        self._notices.append((severity, text))

    @property
    def notices(self) -> tuple[tuple[int, str], ...]:
        """The (MAV_SEVERITY, text) queued and not yet taken."""
        return tuple(self._notices)

    def take_notices(self) -> list[tuple[int, str]]:
        """The (MAV_SEVERITY, text) queued, oldest first; the queue is empty afterwards."""
        notices, self._notices = self._notices, []
        return notices

    # ------------------------------------------------------------------ hot path

    def on_manual_control(self, msg: Any, endpoint: MavlinkEndpoint | None) -> bool:
        """Accept one MANUAL_CONTROL from an allowed GCS addressed to us, and act on it now;
        returns whether it was accepted.

        `endpoint` is the link it came in on; its `rx_time_s` dates the frame (None: a frame
        handed over in-process, dated now).
        """
        if msg.get_srcSystem() not in self._gcs_ids:
            self.counters.manual_wrong_sender += 1
            if endpoint is not None:
                endpoint.counters.rejected_sender += 1
            return False
        if msg.target != self.system_id:
            self.counters.manual_wrong_target += 1
            return False
        # age from when the frame reached the host: a frame that waited out a stall (SIGSTOP,
        # a blocked loop) in the socket is as old as it is, and older than the timeout moves
        # no thruster
        now_s = self.clock()
        rx_s = now_s if endpoint is None else endpoint.rx_time_s
        if now_s - rx_s > self.timeout_s:
            self.counters.stale_input += 1
            return False
        pilot = (msg.get_srcSystem(), msg.get_srcComponent())
        if pilot != self._pilot and not self._take_control(pilot, rx_s):
            return False
        if not self.order.admit(pilot, msg.get_seq(), rx_s):
            return False  # older than, or a copy of, a frame applied: counted there
        self.counters.manual_control += 1
        if self._on_buttons is not None:  # before the sticks: a gain step counts for this frame
            self._on_buttons(msg, self.failsafe)
        self._tau_d = self.pilot.wrench_values(
            msg.x, msg.y, msg.z, msg.r, msg.s, msg.t, msg.enabled_extensions
        )
        self._last_input_s = rx_s
        self.assists.sticks = PilotSticks.from_manual_control(
            msg.x, msg.y, msg.z, msg.r, msg.s, msg.t, msg.enabled_extensions)
        if self.failsafe:
            self.failsafe = False
            self._resumed = True
            self.fs.cancel()
            self.shaper.reset()  # the demand ramps up from zero, not from before the failsafe
        self.drive()
        return True

    def _take_control(self, pilot: tuple[int, int], rx_s: float) -> bool:
        """Whether `pilot` may drive: the active pilot keeps control until its input times out
        (two ground stations with opposite sticks must not take turns frame by frame)."""
        active = self._pilot
        if active is not None and rx_s - self._last_input_s <= self.timeout_s:
            self.counters.manual_other_pilot += 1
            if pilot not in self._ignored:
                self._ignored.add(pilot)
                # one STATUSTEXT (50 characters): "Pilot 255/190 ignored: 254/190 in control"
                self._notices.append((_WARNING, f"Pilot {pilot[0]}/{pilot[1]} ignored: "
                                     f"{active[0]}/{active[1]} in control"))
            return False
        if active is not None:
            self._notices.append((_NOTICE, f"Pilot {pilot[0]}/{pilot[1]} in control"))
        self._pilot = pilot
        self._ignored = set()
        return True

    def drive(self) -> None:
        """Allocate the current demand (neutral when disarmed or in failsafe) and send it."""
        self.command = self._allocate()
        now_s = self.clock()
        send_at_s = self.pacer.input_send_at(now_s, self.command.pwm_list())
        if send_at_s is None:
            return  # not news, no token spare: the refresh (or a deferred frame) carries it
        if send_at_s <= now_s or self._loop is None:
            self._send_now(now_s)
        elif self._deferred is None:
            # relative to now: the loop's own clock need not be ours
            self._deferred = self._loop.call_later(send_at_s - now_s, self._send_deferred)

    def _allocate(self) -> Allocation:
        now_s = self.clock()
        armed = self.arming.armed and not self.stopped
        if (test := self.motor_test.current(now_s, self.arming.armed or self.stopped)) is not None:
            return test
        if self.failsafe:
            # the input timed out: no pilot demand at all (holding depth, the assists' command)
            self.shaper.reset()
            pilot, engaged = [0.0] * 6, armed and self.fs.holding(now_s, self.assists.mode)
        elif armed:
            pilot, engaged = self.shaper.shape(self._tau_d, now_s), True
        else:
            self.shaper.reset()  # neutral is never slewed; arming ramps from zero
            pilot, engaged = self._tau_d, False
        # the assists run every cycle, engaged or not (they relax while disengaged)
        try:
            return self.assists.allocate(self.allocator, pilot, engaged, self.neutral)
        except AllocatorError:
            self.counters.allocation_errors += 1
            return self.neutral

    def neutral_now(self, *, final: bool = False) -> None:
        """Command and send neutral at once (whatever the budget); ``final``: the daemon is
        stopping, no later cycle may command thrust again (a refresh before the tasks end)."""
        self.stopped = self.stopped or final
        self.fs.cancel()
        self.shaper.reset()
        self.command = self.neutral
        self._send_now(self.clock())

    def _send_now(self, now_s: float) -> None:
        if self._deferred is not None:
            self._deferred.cancel()  # this frame carries the newest command already
            self._deferred = None
        if self._input_stale(now_s):
            # whatever sends (an input, a deferred input, neutral), thrust from input older than
            # the timeout never goes out: the process may have been frozen between accepting a
            # frame and sending it, or a timer may run before the failsafe tick after a stall
            self.command = self.neutral
        self.output.send(self.command, self._autopilot)
        self.pacer.sent_input(now_s, self.command.pwm_list())

    def _send_deferred(self) -> None:
        self._deferred = None
        self._send_now(self.clock())

    def _input_stale(self, now_s: float) -> bool:
        """The input in force is older than the timeout: it must move no thruster."""
        return not self.failsafe and now_s - self._last_input_s > self.timeout_s

    # ------------------------------------------------------------------ periodic

    def start_clock(self) -> None:
        """Start the failsafe clock and the output deadlines (call on the running loop, when
        input starts being accepted)."""
        self._loop = asyncio.get_running_loop()
        self._last_input_s = self.clock()

    def tick(self, now_s: float) -> int:
        """Enforce the failsafe, refresh the command if due; returns a FailsafeEvent.

        Call again at `next_tick_s()`.
        """
        # the expiry first, always: an input accepted just before a stall (a resume) must not
        # skip it, or the refresh below would send that input's thrust after the stall
        if self._input_stale(now_s):
            self._resumed = False
            self.failsafe = True
            self.counters.failsafe_events += 1
            self.command = self.neutral
            self.shaper.reset()
            if self.fs.on_lost(now_s, self.arming.armed and not self.stopped, self.assists):
                self.command = self._allocate()  # the assists' hold, on a zero pilot wrench
            self._send_now(now_s)
            return FailsafeEvent.LOST
        if self.failsafe and (ended := self.fs.ended(now_s, self.assists.mode)) is not None:
            self._notices.append((_WARNING, ended))
            self.command = self.neutral
            self._send_now(now_s)
        event = FailsafeEvent.NONE
        if self._resumed:
            self._resumed = False
            event = FailsafeEvent.RESUMED
        if self.pacer.refresh_due(now_s):
            if self._deferred is not None:  # the refresh carries the newest command
                self._deferred.cancel()
                self._deferred = None
            self.command = self._allocate()  # the assists' cycle: their correction moves
            self.output.send(self.command, self._autopilot)
            self.pacer.sent_refresh(now_s, self.command.pwm_list())
        return event

    def next_tick_s(self) -> float:
        """When `tick` is next needed: the refresh deadline, or the failsafe's if sooner."""
        due_s = self.pacer.refresh_due_s
        if not self.failsafe:
            # just past the timeout: the failsafe trips on "older than", not "as old as"
            failsafe_s = self._last_input_s + self.timeout_s + 1e-4
            if failsafe_s < due_s:
                due_s = failsafe_s
        return due_s

    # ------------------------------------------------------------------ autopilot telemetry

    def on_autopilot(self, msg: Any, rx_s: float) -> bool:
        """One message of the autopilot, dated `rx_s`; whether it was a sensor's (the assists'
        or the battery's: read here, not passed on)."""
        if msg.get_type() in BATTERY_INPUTS:
            self.battery.on_autopilot(msg, rx_s)
            return True
        return self.assists.on_autopilot(msg, rx_s)

    def stream_requests(self, target_system: int, target_component: int) -> list[Any]:
        """MAV_CMD_SET_MESSAGE_INTERVAL for every stream the daemon reads."""
        return [*self.assists.stream_requests(target_system, target_component),
                self.battery.stream_request(target_system, target_component)]

    def telemetry(self) -> list[Any]:
        """The NAMED_VALUE_FLOAT of the assists and of the supply voltage."""
        return [*self.assists.telemetry(), *self.battery.telemetry()]

    def _follow_settings(self, values: dict[str, float]) -> FollowSettings:
        return FollowSettings.of(values, self._battery_config.filter_tau_s,
                                 self._battery_config.max_jump_v)

    # ------------------------------------------------------------------ allocator in force

    def install_allocator(self, allocator: Allocator, spec: AllocatorSpec,
                          params: AllocatorSpec) -> None:
        """Put ``allocator`` in force (call between two hot-path calls, on the loop's thread):
        ``spec`` is what it was built from, ``params`` the parameters' spec (the same but for
        the supply voltage); the command in force goes through it at once when armed and not
        in failsafe, else the command is its neutral."""
        # plain attribute swaps between two hot-path calls (same thread): atomic for them
        self.allocator, self.neutral, self.spec = allocator, allocator.neutral(), spec
        self.param_spec = params
        self.counters.rebuilds += 1
        if self.arming.armed and not self.failsafe:
            self.drive()  # the pilot's current demand, through the new allocator
        else:
            self.command = self.neutral

    def set_param_spec(self, params: AllocatorSpec) -> None:
        """The parameters' spec is now ``params``, and the allocator in force already fits it."""
        self.param_spec = params

    @property
    def restoring(self) -> bool:
        """Parameters are being put back (`restore_params`): not changes to act on."""
        return self._restoring

    def restore_params(self, values: dict[str, float]) -> None:
        """Put ``values`` back into the registry after a refused rebuild: those that differ,
        as a restore (``MOTn_DIR`` mirrors no bounds), not as a change to act on."""
        registry = self.registry
        self._restoring = True
        try:
            registry.set_many({k: v for k, v in values.items() if registry.get(k) != v})
        finally:
            self._restoring = False

    # ------------------------------------------------------------------ parameters

    def _on_param_change(self, name: str, value: float) -> None:
        effect = effect_of(self.registry, name)  # as declared with the parameter
        if effect is Effect.PILOT:
            apply_pilot(self.pilot, self.registry.snapshot())
        elif effect is Effect.FAILSAFE:
            values = self.registry.snapshot()
            self.timeout_s = self.order.gap_s = values["FS_TIMEOUT"]
            self.fs.action = FailsafeAction.of_code(values[FS_ACTION])
            self.fs.hold_s = values["FS_HOLD_S"]
        elif effect is Effect.SHAPING:
            apply_slew(self.shaper, self.registry.snapshot())
        elif effect is Effect.ASSIST:
            self.assists.on_param(name, value)
        elif effect is Effect.BATTERY:
            self.battery.configure(self._follow_settings(self.registry.snapshot()))
        elif effect is Effect.OUTPUT_RATE:
            values = self.registry.snapshot()
            self.pacer.set_rates(values["OUT_RATE_HZ"], values["OUT_MAX_HZ"])
        elif effect is Effect.MOTOR_DIRECTION:
            if not self.restoring:
                # the thruster's own forward and reverse limits now push the other way along d_b
                self.registry.set_many(mirrored_bounds(self.registry.snapshot(), name))
            self.rebuild_event.set()
        elif effect is Effect.ALLOCATOR:
            self.rebuild_event.set()


def _set_quietly(registry: ParameterRegistry, name: str, value: float) -> None:
    # the assists' mode follows a command or a stale-sensor drop: AS_MODE shows it
    if registry.get(name) != value:
        registry.set_many({name: value})
