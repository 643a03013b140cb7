"""OutputPacer on a simulated clock: deadlines without drift, input at once, the frame budget,
and input that is not news kept from the token that news needs."""

from __future__ import annotations

import random
from collections.abc import Callable

from service.daemon.pacing import BURST, INPUT_GRACE, NEAR_US, OutputPacer


class _Sim:
    """Drives a pacer as ThrustControl and the output loop do; records each frame's time."""

    def __init__(self, refresh_hz: float = 50.0, max_hz: float = 75.0) -> None:
        self.pacer = OutputPacer(refresh_hz, max_hz, 0.0)
        self.frames: list[float] = []
        self.deferred_s: float | None = None
        self.input_delays_s: list[float] = []
        self._input_s: float | None = None
        self.pwm: list[int] | None = None  # the command in force (None: every input is news)
        self.frame_pwm: list[list[int] | None] = []  # what each frame carried

    def tick(self, now_s: float) -> None:
        if self.deferred_s is not None and now_s >= self.deferred_s:
            self._send_input(now_s)
        if self.pacer.refresh_due(now_s):
            self.deferred_s = None
            self._input_s = None
            self.frames.append(now_s)
            self.frame_pwm.append(self.pwm)
            self.pacer.sent_refresh(now_s, self.pwm)

    def new_input(self, now_s: float, pwm: list[int] | None = None) -> None:
        self.pwm = pwm
        at_s = self.pacer.input_send_at(now_s, pwm)
        if at_s is None:  # not news, no token spare: the refresh carries it
            return
        if self._input_s is None:
            self._input_s = now_s
        if at_s <= now_s:
            self._send_input(now_s)
        elif self.deferred_s is None:
            self.deferred_s = at_s

    def _send_input(self, now_s: float) -> None:
        if self._input_s is not None:
            self.input_delays_s.append(now_s - self._input_s)
        self._input_s = None
        self.deferred_s = None
        self.frames.append(now_s)
        self.frame_pwm.append(self.pwm)
        self.pacer.sent_input(now_s, self.pwm)


def _run(sim: _Sim, seconds: float, input_times: list[float], rng: random.Random,
         pwm_at: Callable[[float], list[int]] | None = None) -> None:
    """Wake at the next deadline (late by 0-1 ms, as a loaded loop) or at the next input (its
    command `pwm_at(time)`, or news each time)."""
    now_s, inputs = 0.0, iter(sorted(input_times))
    next_input = next(inputs, None)
    while now_s < seconds:
        wake_s = sim.pacer.refresh_due_s
        if sim.deferred_s is not None:
            wake_s = min(wake_s, sim.deferred_s)
        wake_s += rng.uniform(0.0, 0.001)
        if next_input is not None and next_input < wake_s:
            now_s = next_input
            sim.new_input(now_s, None if pwm_at is None else pwm_at(now_s))
            next_input = next(inputs, None)
        else:
            now_s = wake_s
            sim.tick(now_s)


def test_idle_refresh_keeps_its_rate_despite_late_wake_ups() -> None:
    sim = _Sim()
    _run(sim, 10.0, [], random.Random(1))
    assert abs(len(sim.frames) - 500) <= 1


def test_a_pilot_at_the_refresh_rate_sets_the_pace_alone() -> None:
    rng = random.Random(2)
    inputs = [0.5 + k * 0.02 + rng.uniform(-0.004, 0.004) for k in range(450)]  # 9 s at 50 Hz
    sim = _Sim()
    _run(sim, 9.5, inputs, rng)
    during = [t for t in sim.frames if 0.6 <= t <= 9.4]
    assert len(during) / 8.8 < 51.0  # no refresh frames between the pilot's
    assert max(sim.input_delays_s) == 0.0  # every input went out at once


def test_fast_input_is_held_to_the_budget_with_a_bounded_delay() -> None:
    rng = random.Random(3)
    sim = _Sim(max_hz=75.0)
    _run(sim, 5.0, [k * 0.001 for k in range(5000)], rng)
    for second in range(1, 5):
        n = sum(1 for t in sim.frames if second <= t < second + 1)
        assert n <= 75 + BURST
    assert max(sim.input_delays_s) <= 1.0 / 75.0 + 0.002


def test_refresh_after_input_waits_the_grace_and_after_a_stall_does_not_catch_up() -> None:
    pacer = OutputPacer(50.0, 75.0, 0.0)
    pacer.sent_input(1.0)
    assert not pacer.refresh_due(1.0 + 0.02)
    assert pacer.refresh_due(1.0 + INPUT_GRACE * 0.02)
    pacer.sent_refresh(3.0)  # two seconds late: restart from now, one frame, no burst
    assert abs(pacer.refresh_due_s - 3.02) < 1e-9


def _level_us(change_s: list[float], t_s: float) -> int:
    """Thruster 1's PWM of a stick held between changes at `change_s`."""
    return 1500 + 100 * (sum(1 for c in change_s if c <= t_s) % 4)


def test_a_change_after_a_held_stick_at_1000_hz_goes_at_once() -> None:
    # 1,000 frames a second, the stick held 120-220 ms between changes, a joystick's noise of
    # 1 µs: the noise never takes the last token, so every change goes at once
    rng = random.Random(4)
    changes = [0.5]
    while changes[-1] < 9.0:
        changes.append(changes[-1] + rng.uniform(0.12, 0.22))
    sim = _Sim(max_hz=75.0)
    _run(sim, 10.0, [k * 0.001 for k in range(10_000)], rng,
         lambda t: [_level_us(changes, t) + rng.randint(-1, 1), 1500])
    delays = []
    for c in changes:
        level = _level_us(changes, c)
        first = next(t for t, p in zip(sim.frames, sim.frame_pwm, strict=True)
                     if t >= c and p is not None and abs(p[0] - level) <= NEAR_US)
        delays.append(first - c)
    assert len(delays) >= 40
    assert max(delays) <= 0.0011  # the change's own frame (or the next input's)
    for second in range(1, 10):  # and the output stays within the budget, above the refresh
        n = sum(1 for t in sim.frames if second <= t < second + 1)
        assert 50 - 1 <= n <= 75 + BURST


def test_without_the_news_rule_the_change_waits_for_a_slot() -> None:
    # the same stream with every input taken for news: a change waits up to 1/OUT_MAX_HZ
    rng = random.Random(4)
    sim = _Sim(max_hz=75.0)
    _run(sim, 5.0, [k * 0.001 for k in range(5000)], rng)
    assert max(sim.input_delays_s) > 0.5 / 75.0


def test_input_that_is_not_news_leaves_a_token_and_the_refresh_carries_it() -> None:
    pacer = OutputPacer(50.0, 75.0, 0.0)
    pacer.sent_input(0.0, [1600, 1500])  # three tokens, one spent
    assert pacer.input_send_at(0.0, [1600 + NEAR_US, 1500]) == 0.0  # a spare token: at once
    pacer.sent_input(0.0, [1600 + NEAR_US, 1500])
    assert pacer.input_send_at(0.0, [1600, 1500 - NEAR_US]) is None  # the last token: kept
    assert pacer.input_send_at(0.0, [1600, 1500 + NEAR_US + 1]) == 0.0  # news takes it
    assert pacer.input_send_at(0.0) == 0.0  # a command not given: news
    due_s = pacer.refresh_due_s
    assert due_s == INPUT_GRACE * 0.02  # held back input moves no deadline: the refresh is due
    pacer.sent_refresh(due_s, [1700, 1500])
    pacer.sent_input(due_s, [1700, 1500])
    pacer.sent_input(due_s, [1700, 1500])  # the bucket is empty
    assert pacer.input_send_at(due_s, [1700, 1501]) is None  # compared with the last frame's
    at_s = pacer.input_send_at(due_s, [1800, 1500])
    assert at_s is not None and abs(at_s - (due_s + 1.0 / 75.0)) < 1e-9  # news: the next token
