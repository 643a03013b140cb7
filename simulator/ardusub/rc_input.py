"""ArduSub's RC input channels 1..16: a receiver's value or a ground station's override.

As ``libraries/RC_Channel/RC_Channel.cpp`` (``RC_Channel::update``, ``has_override``,
``set_override``, ``norm_input``) does it: every loop each channel takes its override while one
is live, else the receiver's value if a receiver was ever seen, else it **keeps the value it
had**. An override is live while it is non-zero and younger than ``RC_OVERRIDE_TIME`` seconds
(negative: never expires; 0: overrides are off). Setting 0 releases the channel. So with no
receiver (a BlueROV2 has none) the last override is held indefinitely after it expires.

Before any input a channel reads 0 (no pulse), except the six control channels, which ArduSub
sets to 1500 at start (``Sub::init_rc_in``). Times are simulation seconds.
"""

from __future__ import annotations

import enum

from simulator.ardusub.joystick import float32

__all__ = ["RC_INPUTS", "RC_MAX_US", "RC_MIN_US", "RC_TRIM_US", "RcInputs", "RcReceiver"]

RC_INPUTS = 16  # NUM_RC_CHANNELS
RC_MIN_US, RC_TRIM_US, RC_MAX_US = 1100, 1500, 1900  # RCn_MIN/TRIM/MAX defaults
_CONTROL_CHANNELS = 6  # pitch, roll, throttle, yaw, forward, lateral
# RCn_DZ: Sub::init_rc_in gives the control channels a dead zone, yaw a wider one
_DEAD_ZONES = {1: 30, 2: 30, 3: 30, 4: 40, 5: 30, 6: 30}
# norm_input's divisors, (float)(trim - min) and (float)(max - trim)
_SPAN_DOWN, _SPAN_UP = float32(RC_TRIM_US - RC_MIN_US), float32(RC_MAX_US - RC_TRIM_US)


class RcReceiver(enum.Enum):
    """What RC receiver the autopilot has."""

    NONE = "none"  # never seen one (a BlueROV2): expired overrides are held
    NEUTRAL = "neutral"  # one that reports 1500 µs on every channel
    NO_PULSE = "no_pulse"  # one that reports no pulse (0) on every channel

    @property
    def value_us(self) -> int | None:
        """What the receiver reports on every channel, None without a receiver."""
        return {RcReceiver.NONE: None, RcReceiver.NEUTRAL: RC_TRIM_US,
                RcReceiver.NO_PULSE: 0}[self]


class RcInputs:
    """The 16 RC input channels of one boot (1-based channel numbers)."""

    def __init__(self, receiver: RcReceiver = RcReceiver.NONE) -> None:
        self.receiver = receiver
        self._override_us = [0] * RC_INPUTS
        self._override_at_s = [0.0] * RC_INPUTS
        start = receiver.value_us
        self._radio_in_us = [
            RC_TRIM_US if i < _CONTROL_CHANNELS else (0 if start is None else start)
            for i in range(RC_INPUTS)]

    def set_override(self, channel: int, value_us: int, now_s: float) -> None:
        """Override ``channel`` with ``value_us`` from ``now_s`` (0 releases it)."""
        if 1 <= channel <= RC_INPUTS:
            self._override_us[channel - 1] = int(value_us)
            self._override_at_s[channel - 1] = now_s

    def has_override(self, channel: int, now_s: float, timeout_s: float) -> bool:
        """True while ``channel``'s override is live under ``RC_OVERRIDE_TIME`` = ``timeout_s``."""
        i = channel - 1
        if self._override_us[i] == 0:
            return False
        if timeout_s < 0.0:
            return True
        if timeout_s == 0.0:
            return False
        return now_s - self._override_at_s[i] < timeout_s

    def update(self, now_s: float, timeout_s: float) -> None:
        """One loop of ArduSub: every channel takes its override, its receiver or keeps."""
        receiver = self.receiver.value_us
        radio_in, override_at_s = self._radio_in_us, self._override_at_s
        # has_override, written out: this runs every physics step
        for i, override in enumerate(self._override_us):
            if override != 0 and (timeout_s < 0.0 or (
                    timeout_s != 0.0 and now_s - override_at_s[i] < timeout_s)):
                radio_in[i] = override
            elif receiver is not None:
                radio_in[i] = receiver

    def radio_in(self, channel: int) -> int:
        """The channel's current input (µs; 0 = no pulse)."""
        return self._radio_in_us[channel - 1] if 1 <= channel <= RC_INPUTS else 0

    def set_radio_in(self, channel: int, value_us: int) -> None:
        """Write the input directly (ArduSub's neutral controls on a failsafe)."""
        if 1 <= channel <= RC_INPUTS:
            self._radio_in_us[channel - 1] = int(value_us)

    @staticmethod
    def dead_zone(channel: int) -> int:
        """RCn_DZ (µs)."""
        return _DEAD_ZONES.get(channel, 0)

    def norm_input(self, channel: int) -> float:
        """The input in [-1, 1] about the trim (float32, as ``RC_Channel::norm_input``).

        A channel without a pulse (0) reads as centred: ArduSub's RC failsafe, which handles
        that case on a real receiver, is not modelled.
        """
        radio_in = self.radio_in(channel)
        if radio_in == 0:
            return 0.0
        span = _SPAN_DOWN if radio_in < RC_TRIM_US else _SPAN_UP
        value = float32((radio_in - RC_TRIM_US) / span)
        return min(max(value, -1.0), 1.0)
