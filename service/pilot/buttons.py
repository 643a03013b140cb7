"""The joystick buttons the daemon owns: which function each has, and when a press counts.

MANUAL_CONTROL carries 32 buttons: ``buttons`` bits 0..15, ``buttons2`` bits 16..31 (as
ArduSub merges them, ``ArduSub/joystick.cpp``). `pilot.buttons` maps a button number to one of
`ButtonFunction` (the configuration's vocabulary, with `DEFAULT_BUTTONS`:
`service.config.pilot_controls`); those buttons are the daemon's: they act here and are cleared
from what is passed on to the autopilot (`owned_mask`), every other button reaches ArduSub
untouched.

`ButtonEdges` turns the button bits of accepted frames into presses:

* the press edge only: a button held over many frames acts once (ArduSub acts on a held button
  again for arm, disarm and the modes; here nothing repeats);
* a frame that repeats the previous one's sequence number (the same frame twice, e.g. over two
  routes) is ignored, and a press within `DEBOUNCE_S` of the same button's last accepted press
  is a bounce (a release and press that fast is contact chatter or a reordered datagram, not a
  pilot: a deliberate double press takes longer);
* the first frame of a pilot (after start, a failsafe or a change of ground station) only sets
  what is held: a button held while the link came back is not a press;
* a frame that presses opposite functions at once (arm and disarm, gain up and down, two
  modes) is not a pilot's: none of its presses acts (a corrupted or hostile buttons field);
* the caller hands over accepted frames only, so the bits of a frame refused (wrong sender or
  target, too old, another pilot's) never act.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from mavlink_bridge.counters import Counters
from service.config.pilot_controls import ButtonFunction

__all__ = [
    "DEBOUNCE_S",
    "ButtonCounters",
    "ButtonEdges",
    "owned_mask",
]

DEBOUNCE_S = 0.1
_ALL = 0xFFFFFFFF
_MODE_FUNCTIONS = frozenset({"mode_manual", "mode_stabilize", "mode_depth_hold"})


def owned_mask(buttons: Mapping[int, ButtonFunction]) -> int:
    """The 32-bit mask of the buttons in `buttons` (bit n = button n)."""
    mask = 0
    for button in buttons:
        mask |= 1 << button
    return mask


@dataclass
class ButtonCounters(Counters):
    """Button presses and the ones not taken (plain ints)."""

    presses: int = 0  # press edges acted on
    held_at_start: int = 0  # buttons already held in a pilot's first frame (not presses)
    duplicates: int = 0  # frames with the previous frame's sequence number: ignored
    bounces: int = 0  # presses within DEBOUNCE_S of the same button's last press
    conflicts: int = 0  # frames pressing opposite functions at once: none acted on


class ButtonEdges:
    """Press edges of the owned buttons, over the accepted frames of the pilot in control."""

    def __init__(self, buttons: Mapping[int, ButtonFunction],
                 debounce_s: float = DEBOUNCE_S) -> None:
        self.functions = dict(buttons)
        self.mask = owned_mask(buttons)
        self.debounce_s = debounce_s
        self.counters = ButtonCounters()
        self._held = 0
        self._pilot: tuple[int, int] | None = None
        self._seq = -1
        self._last_press_s: dict[int, float] = {}

    def presses(self, pilot: tuple[int, int], seq: int, bits: int, now_s: float,
                first: bool) -> list[ButtonFunction]:
        """The functions pressed in this frame, in button order.

        `bits`: the frame's 32 buttons (``buttons | buttons2 << 16``); `seq` its MAVLink
        sequence number; `first`: the frame ends a silence (start, failsafe).
        """
        if pilot == self._pilot and seq == self._seq and not first:
            self.counters.duplicates += 1
            return []
        self._seq = seq
        bits &= self.mask & _ALL
        if first or pilot != self._pilot:
            self._pilot = pilot
            self._held = bits
            if bits:
                self.counters.held_at_start += 1
            return []
        new = bits & ~self._held
        self._held = bits
        if not new:
            return []
        pressed: list[int] = []
        for button in sorted(self.functions):
            if not new >> button & 1:
                continue
            last_s = self._last_press_s.get(button)
            if last_s is not None and now_s - last_s < self.debounce_s:
                self.counters.bounces += 1
                continue
            pressed.append(button)
        out = [self.functions[button] for button in pressed]
        if len(out) > 1 and _conflicting(out):
            self.counters.conflicts += 1
            return []
        for button in pressed:
            self._last_press_s[button] = now_s
        self.counters.presses += len(out)
        return out


def _conflicting(functions: list[ButtonFunction]) -> bool:
    """Whether presses of one frame ask for opposite things."""
    kinds = {f.value for f in functions}
    return ({"arm", "disarm"} <= kinds or {"gain_up", "gain_down"} <= kinds
            or len(kinds & _MODE_FUNCTIONS) > 1)
