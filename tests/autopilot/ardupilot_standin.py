"""ArduSub as rovalloc.lua sees it, under a real Lua 5.3 (lupa): bindings, scheduler, clock.

`StandIn` loads the shipped script into a sandbox like ArduPilot's (the safe base functions, math,
string, table and the bindings; no io, os, debug, load, print) and runs it the way ArduPilot's
scripting engine does: the chunk returns (function, period_ms); each run is a protected call under
an instruction-count limit (SCR_VM_I_COUNT, 10000 by default) that raises on every instruction
once reached, and a run that errors or returns anything but (function, number) unloads the script
for good. The clock only moves when the test moves it.

The bindings are Python callables, which Lua calls through C as it calls ArduPilot's C++ bindings,
so that the instruction count is the script's alone. They are as strict as the real ones where the
script could trip: argument counts, integers where the C side takes integers (a float with a
fraction is an error), ranges, the receive queue's depth and registered ids, parameter table
limits (argument checks, records and the parameters: standin_bindings.py). Frames are laid out
as the C struct mavlink_message_t that receive_chan() hands a script, built from pymavlink's own
encoding (mavlink_frames.py).
"""

from __future__ import annotations

from collections import deque
from typing import Any

from lupa import lua53  # ArduPilot embeds Lua 5.3 (libraries/AP_Scripting/lua/src/lua.h)

from service.autopilot.script import SCRIPT_NAME, script_text
from tests.autopilot.mavlink_frames import message_struct
from tests.autopilot.standin_bindings import (
    BindingError,
    NamedFloat,
    OutputWrite,
    ScriptParameters,
    Text,
    argcount,
    integer_arg,
)

VM_INSTRUCTION_LIMIT = 10000
QUEUE_LIMIT = 25

_BASE = ("assert", "error", "getmetatable", "ipairs", "next", "pairs", "pcall", "rawequal",
         "rawget", "rawlen", "rawset", "select", "setmetatable", "tonumber", "tostring", "type",
         "xpcall", "math", "string", "table")

# ArduPilot's hook (lua_scripts::hook): once the count is reached, raise, and keep raising on
# every instruction, so that the run ends in an error even where the script catches the first.
_HOOK_LUA = """
vm = {count = 0}
function arm_instruction_limit(limit)
    vm.count = 0
    debug.sethook(function()
        local count = vm.count + 1
        vm.count = count
        if count >= limit then
            error('Exceeded CPU time', 0)
        end
    end, '', 1)
end
"""


class StandIn:
    """One ArduSub with rovalloc.lua loaded; the test drives its clock, queue and parameters."""

    def __init__(
        self,
        params: dict[str, float] | None = None,
        *,
        stored: dict[str, float] | None = None,
        now_ms: int = 10_000,
        signed_millis: bool = False,
    ) -> None:
        # The vehicle's own parameters (ArduSub 4.7 names by default).
        self.params: dict[str, float] = {"MAV_SYSID": 1.0, "SCR_ENABLE": 1.0}
        self.params.update(params or {})
        self.clock_ms = now_ms
        # ArduPilot builds Lua with LUA_32BITS: millis():toint() is a signed 32-bit integer,
        # negative from 2^31 ms (24.8 days) of uptime on; lupa's Lua has 64-bit integers
        self.signed_millis = signed_millis
        self.outputs: list[OutputWrite] = []
        self.texts: list[Text] = []
        self.named: list[NamedFloat] = []
        self.queue: deque[tuple[bytes, int, int]] = deque()
        self.queue_depth: int | None = None
        self.id_slots = 0
        self.rx_ids: list[int] = []
        self.dropped = 0
        self.failures: dict[str, int] = {}
        self.max_instructions = 0
        self.alive = False
        self.unload_reason: str | None = None

        self.lua = lua53.LuaRuntime(unpack_returned_tuples=True)
        self.lua.execute(_HOOK_LUA)
        self.script_params = ScriptParameters(self.params, dict(stored or {}), self.lua,
                                              self._maybe_fail)
        self.tables = self.script_params.tables
        self.table_params = self.script_params.table_params
        self.sandbox = self._make_sandbox()
        self._fn: Any = None
        self.period_ms: int | None = None
        self.next_run_ms = 0

    # --- the engine --------------------------------------------------------------------------

    def load(self) -> StandIn:
        """Compile the shipped script and run its chunk, as ArduPilot does at boot."""
        chunk = self.lua.globals().load(script_text(), "@" + SCRIPT_NAME, "t", self.sandbox)
        if not isinstance(chunk, tuple) and chunk is not None:
            self._fn = chunk
        else:
            raise AssertionError(f"{SCRIPT_NAME} does not compile: {chunk}")
        self.alive = True
        self._call()
        return self

    def _call(self) -> None:
        start_ms = self.clock_ms
        lua_globals = self.lua.globals()
        lua_globals.arm_instruction_limit(VM_INSTRUCTION_LIMIT)
        try:
            returned = self._fn()
        except lua53.LuaError as exc:
            returned = exc
        finally:
            lua_globals.debug.sethook()
        self.max_instructions = max(self.max_instructions, int(lua_globals.vm.count))
        if isinstance(returned, lua53.LuaError):
            self._unload(f"error: {returned}")
            return
        if returned is None:
            results: tuple[Any, ...] = ()
        elif isinstance(returned, tuple):
            results = returned
        else:
            results = (returned,)
        if len(results) == 2 and self.lua.eval("type")(results[0]) == "function" \
                and isinstance(results[1], int | float):
            self._fn = results[0]
            self.period_ms = int(results[1])
            self.next_run_ms = start_ms + self.period_ms
        elif not results:
            self._unload("finished")
        else:
            self._unload(f"bad return: {results!r}")

    def _unload(self, reason: str) -> None:
        self.alive = False
        self.unload_reason = reason

    def run_once(self) -> None:
        """One scheduled run now, whatever the period says."""
        assert self.alive, f"script unloaded: {self.unload_reason}"
        self._call()

    def advance(self, ms: int) -> None:
        """Move the clock by `ms`, 1 ms at a time, running the script whenever it is due."""
        for _ in range(ms):
            self.clock_ms += 1
            if self.alive and self.clock_ms >= self.next_run_ms:
                self._call()

    # --- what the test feeds in --------------------------------------------------------------

    def push(self, wire: bytes, chan: int = 0, *, raw: bytes | None = None) -> bool:
        """A frame received on `chan` now; False when ArduPilot would drop it (id, full queue)."""
        data = raw if raw is not None else message_struct(wire)
        msgid = int.from_bytes(data[9:12], "little") if len(data) >= 12 else -1
        if self.queue_depth is None or (raw is None and msgid not in self.rx_ids):
            return False
        if len(self.queue) >= self.queue_depth:
            self.dropped += 1
            return False
        self.queue.append((data, chan, self.clock_ms))
        return True

    def fail_next(self, binding: str, times: int = 1) -> None:
        """The next `times` calls of `binding` raise a Lua error."""
        self.failures[binding] = self.failures.get(binding, 0) + times

    # --- what the test reads -----------------------------------------------------------------

    def writes_since(self, t_ms: int) -> list[OutputWrite]:
        """The writes made after `t_ms` (a frame pushed at t is applied by a later run)."""
        return [w for w in self.outputs if w.t_ms > t_ms]

    def last_pwm(self) -> dict[int, int]:
        """The last value written to each output, by 1-based output number."""
        return {w.chan + 1: w.pwm for w in self.outputs}

    def held_at(self, t_ms: int) -> dict[int, int]:
        """What ArduSub's SRV_Channels outputs at `t_ms` from the script's writes: {output: pwm}
        of every output whose latest write's hold still runs. A write counts from the ms after
        it was made (ArduSub's loop may run between a hold's end and the script's next write)."""
        latest: dict[int, OutputWrite] = {}
        for w in self.outputs:
            if w.t_ms < t_ms:
                latest[w.chan + 1] = w
        return {n: w.pwm for n, w in latest.items() if t_ms < w.t_ms + w.timeout_ms}

    def named_last(self, name: str) -> float | None:
        values = [n.value for n in self.named if n.name == name]
        return values[-1] if values else None

    def texts_with(self, fragment: str) -> list[Text]:
        return [t for t in self.texts if fragment in t.text]

    # --- the bindings -----------------------------------------------------------------------

    def _make_sandbox(self) -> Any:
        lua_globals = self.lua.globals()
        table = self.lua.table_from
        env = table({name: lua_globals[name] for name in _BASE})
        env.millis = self._millis
        env.gcs = table({"send_text": self._send_text, "send_named_float": self._send_named_float})
        env.SRV_Channels = table({"set_output_pwm_chan_timeout": self._set_output})
        env.mavlink = table({
            "init": self._mavlink_init,
            "register_rx_msgid": self._register_rx_msgid,
            "receive_chan": self._receive_chan,
        })
        env.param = table(self.script_params.bindings())
        env.Parameter = self.script_params.parameter
        env._G = env
        return env

    def _maybe_fail(self, name: str) -> None:
        left = self.failures.get(name, 0)
        if left > 0:
            self.failures[name] = left - 1
            raise BindingError(f"{name}: injected failure")

    def _uint32(self, value: int) -> Any:
        """uint32_t_ud: a number the script reads with :toint() or :tofloat()."""
        value %= 1 << 32
        as_int = value - (1 << 32) if self.signed_millis and value >= 1 << 31 else value
        return self.lua.table_from({
            "toint": lambda _self: as_int,
            "tofloat": lambda _self: float(value),
        })

    def _millis(self, *args: Any) -> Any:
        argcount(args, 0, "millis")
        self._maybe_fail("millis")
        return self._uint32(self.clock_ms)

    def _send_text(self, _self: Any, *args: Any) -> None:
        argcount(args, 2, "gcs:send_text")
        severity = integer_arg(args[0], 0, 7, "gcs:send_text severity")
        if not isinstance(args[1], str):
            raise BindingError("gcs:send_text: text must be a string")
        self._maybe_fail("send_text")
        self.texts.append(Text(self.clock_ms, severity, args[1]))

    def _send_named_float(self, _self: Any, *args: Any) -> None:
        argcount(args, 2, "gcs:send_named_float")
        name, value = args
        if not isinstance(name, str) or len(name) > 10:
            raise BindingError(f"gcs:send_named_float: bad name {name!r}")
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise BindingError("gcs:send_named_float: value must be a number")
        self._maybe_fail("send_named_float")
        self.named.append(NamedFloat(self.clock_ms, name, float(value)))

    def _set_output(self, _self: Any, *args: Any) -> None:
        argcount(args, 3, "SRV_Channels:set_output_pwm_chan_timeout")
        chan = integer_arg(args[0], 0, 15, "set_output_pwm_chan_timeout chan")
        pwm = integer_arg(args[1], 0, 65535, "set_output_pwm_chan_timeout pwm")
        timeout_ms = integer_arg(args[2], 0, 65535, "set_output_pwm_chan_timeout timeout_ms")
        self._maybe_fail("set_output_pwm_chan_timeout")
        self.outputs.append(OutputWrite(self.clock_ms, chan, pwm, timeout_ms))

    def _mavlink_init(self, _self: Any, *args: Any) -> None:
        argcount(args, 2, "mavlink:init")
        depth = integer_arg(args[0], 0, QUEUE_LIMIT, "mavlink:init depth")
        n_ids = integer_arg(args[1], 0, QUEUE_LIMIT, "mavlink:init ids")
        if self.queue_depth is None:  # a second init keeps the first buffer, as ArduPilot does
            self.queue_depth = depth
            self.id_slots = n_ids

    def _register_rx_msgid(self, _self: Any, *args: Any) -> bool:
        argcount(args, 1, "mavlink:register_rx_msgid")
        msgid = integer_arg(args[0], 0, (1 << 24) - 1, "register_rx_msgid id")
        if msgid in self.rx_ids or len(self.rx_ids) >= self.id_slots:
            return False
        self.rx_ids.append(msgid)
        return True

    def _receive_chan(self, _self: Any, *args: Any) -> tuple[Any, ...] | None:
        argcount(args, 0, "mavlink:receive_chan")
        if self.queue_depth is None:
            raise BindingError("RX not initialized")
        self._maybe_fail("receive_chan")
        if not self.queue:
            return None
        data, chan, stamp_ms = self.queue.popleft()
        return data, chan, self._uint32(stamp_ms)
