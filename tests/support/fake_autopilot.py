"""A pymavlink stand-in for ArduSub's side of the daemon's preflight, for integration tests.

`FakeArduSub` is a `MavPeer` (system 1, component 1) whose socket is read by a background
thread that answers, as ArduSub would: PARAM_REQUEST_READ by name from its `params` (a name it
does not have is not answered), PARAM_SET (stores, answers PARAM_VALUE), COMMAND_LONG
MAV_CMD_COMPONENT_ARM_DISARM (ACCEPTED, or `arm_result`; the armed bit follows), and sends its
HEARTBEAT (MAV_TYPE_SUBMARINE, MAV_AUTOPILOT_ARDUPILOTMEGA) every `heartbeat_s` to whoever last
sent to it, while `alive`. Every received message is also queued for `recv` / `collect`, so a
test reads the daemon's output exactly as from a plain `MavPeer`.

It checks nothing about thruster commands: the simulator's ArduSub flavour does that in the
end-to-end tests. `SCRIPT_SETUP` and `PASSTHROUGH_SETUP` are the documented set-ups.

What ArduSub answers is `ArduSubBehaviour`, a mixin of a `MavPeer`: `FakeArduSub` runs it on a
thread over UDP, `tests.support.sim_daemon.SimArduSub` on a simulated-time loop over the memory
network. `sensor_messages` is what `SensorFeed` sends (and the loop's feed too).
"""

from __future__ import annotations

import contextlib
import math
import queue
import socket
import threading
import time
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from service.autopilot.script import SCRIPT_VERSION
from tests.support.procs import MavPeer, receive_stamped

__all__ = ["PASSTHROUGH_SETUP", "SCRIPT_SETUP", "SERVO_SETUP", "ArduSubBehaviour", "FakeArduSub",
           "SensorFeed", "script_version", "sensor_messages"]


def script_version() -> float:
    """The version our script reports (RVA_VER)."""
    return float(SCRIPT_VERSION)


_STOCK: dict[str, float] = {
    "MAV_SYSID": 1, "MAV_GCS_SYSID": 255, "FRAME_CONFIG": 1, "RC_OVERRIDE_TIME": 3,
    **{f"SERVO{n}_FUNCTION": 32 + n for n in range(1, 9)},  # Motor1..8
}
# docs/autopilot-script.md: stock ArduSub + SCR_ENABLE=1 + our script at its defaults
SCRIPT_SETUP: dict[str, float] = {
    **_STOCK, "SCR_ENABLE": 1, "RVA_VER": script_version(), "RVA_SYSID": 0, "RVA_COMPID": 191,
    "RVA_HOLD_MS": 200, "RVA_FALLBACK": 0, "RVA_OUT_MASK": 63, "RVA_PWM_MIN": 1100,
    "RVA_PWM_MAX": 1900, "RVA_NEUTRAL": 1500,
}
# rc_override passthrough: outputs 1..6 pass RC 9..14 through
PASSTHROUGH_SETUP: dict[str, float] = {
    **_STOCK, **{f"SERVO{n}_FUNCTION": 58 + n for n in range(1, 7)},
}
# servo: outputs 1..6 free for DO_SET_SERVO
SERVO_SETUP: dict[str, float] = {**_STOCK, **{f"SERVO{n}_FUNCTION": 0 for n in range(1, 7)}}


_FOR_COMPONENT = frozenset({
    mavlink2.MAVLINK_MSG_ID_PARAM_REQUEST_READ, mavlink2.MAVLINK_MSG_ID_PARAM_SET,
    mavlink2.MAVLINK_MSG_ID_COMMAND_LONG,
})


class ArduSubBehaviour:
    """ArduSub's side of the preflight, for a `MavPeer` (mix in first): parameters, arming and
    the heartbeat message. `_answer(msg)` answers one received message as ArduSub would; the
    peer's transport calls it for every message while `alive`."""

    # provided by the MavPeer this is mixed into
    remote: tuple[str, int] | None
    last_sender: tuple[str, int] | None
    send: Callable[[Any], bytes]

    def _init_ardusub(self, params: dict[str, float] | None, heartbeat_s: float,
                      arm_result: int) -> None:
        self.params: dict[str, float] = dict(SCRIPT_SETUP if params is None else params)
        self.heartbeat_s = heartbeat_s
        self.arm_result = arm_result
        self.armed = False
        self.autopilot_type = mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA  # 12: present as PX4
        self.alive = True  # False: no heartbeat, no answers (a rebooting autopilot)
        self.reads: list[str] = []  # names asked for, in order
        self.sent = 0  # frames it sent
        self.arm_commands: list[float] = []

    def heartbeat_message(self) -> Any:
        """ArduSub's HEARTBEAT now (MAV_TYPE_SUBMARINE, the armed bit as `armed`)."""
        base = mavlink2.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0
        return mavlink2.MAVLink_heartbeat_message(
            mavlink2.MAV_TYPE_SUBMARINE, self.autopilot_type,
            base | mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 19, 4, 3)

    def set_param(self, name: str, value: float) -> None:
        """Change a parameter as the ground station would; announced with a PARAM_VALUE."""
        self.params[name] = value
        if self.remote or self.last_sender:
            self._param_value(name)

    def _param_value(self, name: str) -> None:
        names = sorted(self.params)
        self.send(mavlink2.MAVLink_param_value_message(
            name.encode(), float(self.params[name]), mavlink2.MAV_PARAM_TYPE_REAL32,
            len(names), names.index(name)))

    def _answer(self, msg: Any) -> None:
        mtype = msg.get_type()
        if (msg.get_msgId() in _FOR_COMPONENT and (msg.target_system, msg.target_component)
                not in ((1, 0), (1, 1))):
            return  # addressed to another system or component: not ArduSub's
        if mtype == "PARAM_REQUEST_READ":
            name = msg.param_id.split("\0", 1)[0]
            self.reads.append(name)
            if name in self.params:
                self._param_value(name)
        elif mtype == "PARAM_SET":
            name = msg.param_id.split("\0", 1)[0]
            self.params[name] = float(msg.param_value)
            self._param_value(name)
        elif mtype == "COMMAND_LONG":
            if msg.command == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM:
                self.arm_commands.append(msg.param1)
                if self.arm_result == mavlink2.MAV_RESULT_ACCEPTED:
                    self.armed = msg.param1 == 1.0
                self.send(mavlink2.MAVLink_command_ack_message(
                    msg.command, self.arm_result, 0, 0, msg.get_srcSystem(),
                    msg.get_srcComponent()))


class FakeArduSub(ArduSubBehaviour, MavPeer):
    """ArduSub's parameter, arming and heartbeat behaviour on a background thread."""

    def __init__(self, params: dict[str, float] | None = None, *, heartbeat_s: float = 0.5,
                 arm_result: int = mavlink2.MAV_RESULT_ACCEPTED,
                 remote: tuple[str, int] | None = None) -> None:
        MavPeer.__init__(self, system=1, component=1, remote=remote)
        self._init_ardusub(params, heartbeat_s, arm_result)
        self._queue: queue.Queue[tuple[float, Any]] = queue.Queue()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, name="fake-ardusub", daemon=True)
        self._thread.start()

    def use_signing(self, key: bytes, link_id: int = 1) -> None:
        """Sign what it sends with `key` (an autopilot on a signed link)."""
        with self._lock:
            self.mav.signing.secret_key = key
            self.mav.signing.link_id = link_id
            self.mav.signing.sign_outgoing = True
            self.mav.signing.timestamp = int((time.time() - 1420070400) * 100_000)

    def close(self) -> None:
        """Stop the thread, close the socket."""
        self._stop.set()
        self._thread.join(2.0)
        super().close()

    def send(self, msg: Any) -> bytes:
        """Encode and send (thread-safe: the server thread sends too)."""
        with self._lock:
            frame = MavPeer.send(self, msg)
            self.sent += 1
            return frame

    def _read(self, timeout_s: float) -> list[Any]:
        return self.read_stamped(timeout_s)[1]

    def read_stamped(self, timeout_s: float) -> tuple[float, list[Any]]:
        """The next message the server thread received, and when the kernel received it."""
        try:
            arrived_s, msg = self._queue.get(timeout=max(timeout_s, 0.001))
        except queue.Empty:
            return time.monotonic(), []
        return arrived_s, [msg]

    def _serve(self) -> None:
        next_beat = 0.0
        sock: socket.socket | None = None
        while not self._stop.is_set():
            if self.sock is not sock:  # a test may give it a fresh socket (rebinding)
                sock = self.sock
                sock.settimeout(0.02)
            now = time.monotonic()
            if self.alive and (self.remote or self.last_sender) and now >= next_beat:
                next_beat = now + self.heartbeat_s
                with contextlib.suppress(OSError):  # closed by the test: the autopilot is gone
                    self.send(self.heartbeat_message())
            try:
                arrived_s, data, addr = receive_stamped(sock)
            except (TimeoutError, BlockingIOError):
                continue
            except OSError:  # closed: wait for a new socket or the end
                self._stop.wait(0.02)
                continue
            self.last_sender = addr
            for msg in self._parser.parse_buffer(data) or []:
                if isinstance(msg, mavlink2.MAVLink_bad_data):
                    continue
                if self.alive:
                    self._answer(msg)
                self._queue.put((arrived_s, msg))


SENSOR_PERIOD_S = 0.04  # 25 Hz
_DEPTH_M = 2.0


def sensor_messages(t_s: float, *, depth_on: bool = True, roll_rocking_rad: float = 0.0,
                    roll_rocking_hz: float = 3.0) -> list[Any]:
    """What the autopilot's sensors say `t_s` after they started: ATTITUDE (the roll swinging
    `roll_rocking_rad` either side at `roll_rocking_hz`, yaw 0.5 rad) and, `depth_on`,
    SCALED_PRESSURE2 at 2 m deep."""
    ms = round(t_s * 1000)
    w = 2.0 * math.pi * roll_rocking_hz
    roll, p = (roll_rocking_rad * math.sin(w * t_s), roll_rocking_rad * w * math.cos(w * t_s))
    out: list[Any] = [mavlink2.MAVLink_attitude_message(ms, roll, 0.0, 0.5, p, 0, 0)]
    if depth_on:
        out.append(mavlink2.MAVLink_scaled_pressure2_message(
            ms, 1013.25 + 1000 * 9.81 * _DEPTH_M / 100.0, 0.0, 1500))
    return out


class SensorFeed(threading.Thread):
    """ATTITUDE and SCALED_PRESSURE2 (2 m deep) at 25 Hz from the autopilot, until `stop` is set
    (`depth_on` False: the pressure stops, the attitude goes on); what the assists need.
    `roll_rocking_rad` > 0: the roll swings that much either side at `roll_rocking_hz`."""

    def __init__(self, autopilot: FakeArduSub) -> None:
        super().__init__(daemon=True)
        self.autopilot = autopilot
        self.depth_on = True
        self.roll_rocking_rad = 0.0
        self.roll_rocking_hz = 3.0
        self.stop = threading.Event()

    def run(self) -> None:
        t0 = time.monotonic()
        while not self.stop.wait(SENSOR_PERIOD_S):
            for msg in sensor_messages(time.monotonic() - t0, depth_on=self.depth_on,
                                       roll_rocking_rad=self.roll_rocking_rad,
                                       roll_rocking_hz=self.roll_rocking_hz):
                self.autopilot.send(msg)
