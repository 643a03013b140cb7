"""SET_POSITION_TARGET_GLOBAL_INT / _LOCAL_NED read as a depth: frames, type_mask, values."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from service.daemon.position_target import DepthRequest, depth_request

Z_ONLY = 0b0000_1101_1111_1011  # every field ignored but z (POSITION_TARGET_TYPEMASK_*)
Z_IGNORE = int(mavlink2.POSITION_TARGET_TYPEMASK_Z_IGNORE)


def _global(alt_m: float, frame: int = 6, mask: int = Z_ONLY) -> DepthRequest:
    msg = mavlink2.MAVLink_set_position_target_global_int_message(
        0, 1, 191, frame, mask, 0, 0, alt_m, 0, 0, 0, 0, 0, 0, 0, 0)
    return depth_request(msg)


def _local(z_m: float, frame: int = 1, mask: int = Z_ONLY) -> DepthRequest:
    msg = mavlink2.MAVLink_set_position_target_local_ned_message(
        0, 1, 191, frame, mask, 0, 0, z_m, 0, 0, 0, 0, 0, 0, 0, 0)
    return depth_request(msg)


def test_relative_altitude_is_minus_the_depth() -> None:
    for frame in (3, 6):  # MAV_FRAME_GLOBAL_RELATIVE_ALT(_INT)
        req = _global(-2.5, frame)
        assert not req.refused and req.depth_m(10.0) == pytest.approx(2.5)


def test_local_ned_z_is_the_depth_or_an_offset_from_here() -> None:
    assert _local(2.5).depth_m(10.0) == pytest.approx(2.5)
    for frame in (7, 9):  # LOCAL_OFFSET_NED, BODY_OFFSET_NED: z down from here
        req = _local(0.5, frame)
        assert req.relative and req.depth_m(2.0) == pytest.approx(2.5)


def test_other_fields_do_not_matter_but_z_ignore_does() -> None:
    assert _global(-1.0, mask=0).depth_m(0.0) == pytest.approx(1.0)  # lat/lon/vel also "used"
    assert _global(-1.0, mask=Z_IGNORE).refused == "z_ignored"
    assert _local(1.0, mask=Z_ONLY | Z_IGNORE).refused == "z_ignored"


def test_frames_not_measured_from_the_surface_are_refused() -> None:
    for frame in (0, 5, 10, 11):  # mean sea level, terrain
        assert _global(-1.0, frame).refused == "bad_frame"
    for frame in (8, 12):  # BODY_NED, BODY_FRD: z along the body, not the vertical
        assert _local(1.0, frame).refused == "bad_frame"


def test_non_finite_values_are_refused() -> None:
    for value in (math.nan, math.inf, -math.inf):
        assert _global(value).refused == "bad_value"
        assert _local(value).refused == "bad_value"
