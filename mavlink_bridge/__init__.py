"""MAVLink 2 over UDP on the asyncio loop: endpoints, signing, routing, message builders; an
in-memory network as the UDP transport's twin (`mavlink_bridge.memory`).

Imports pymavlink only (its v20 common dialect, imported directly — no process-wide
MAVLINK20/MAVLINK_DIALECT environment switches).
"""

from pymavlink.dialects.v20 import common as mavlink2

from mavlink_bridge.counters import Counters, LinkCounters
from mavlink_bridge.endpoint import (
    DEFAULT_MAX_REMOTES,
    DEFAULT_PEER_TIMEOUT_S,
    Clock,
    MavlinkEndpoint,
    MessageHandler,
    Peer,
)
from mavlink_bridge.errors import BridgeError, EndpointURLError, SigningKeyError
from mavlink_bridge.fast_codec import FrameEncoder, decode_frame
from mavlink_bridge.memory import MemoryNetwork
from mavlink_bridge.messages import (
    MAV_CMD_DO_SET_ACTUATOR,
    RC_CHANNELS,
    RC_IGNORE_HIGH,
    RC_IGNORE_LOW,
    RC_RELEASE_HIGH,
    RC_RELEASE_LOW,
    STATUSTEXT_LEN,
    MessageError,
    actuator_output_status,
    command_ack,
    command_long,
    do_set_actuator,
    do_set_servo,
    heartbeat,
    named_value_float,
    param_value,
    rc_channels_override,
    statustext,
)
from mavlink_bridge.ratelimit import RateLimitedLog, RateLimiter, RateLimitFilter
from mavlink_bridge.router import DEFAULT_CONSUMED, Router, frame_source
from mavlink_bridge.signing import (
    SignatureCheck,
    SignatureVerifier,
    SigningConfig,
    load_signing_key,
    signing_timestamp_now,
)
from mavlink_bridge.url import EndpointKind, EndpointURL, parse_endpoint_url

__all__ = [
    "DEFAULT_CONSUMED",
    "DEFAULT_MAX_REMOTES",
    "DEFAULT_PEER_TIMEOUT_S",
    "MAV_CMD_DO_SET_ACTUATOR",
    "RC_CHANNELS",
    "RC_IGNORE_HIGH",
    "RC_IGNORE_LOW",
    "RC_RELEASE_HIGH",
    "RC_RELEASE_LOW",
    "STATUSTEXT_LEN",
    "BridgeError",
    "Clock",
    "Counters",
    "EndpointKind",
    "EndpointURL",
    "EndpointURLError",
    "FrameEncoder",
    "LinkCounters",
    "MavlinkEndpoint",
    "MemoryNetwork",
    "MessageError",
    "MessageHandler",
    "Peer",
    "RateLimitFilter",
    "RateLimitedLog",
    "RateLimiter",
    "Router",
    "SignatureCheck",
    "SignatureVerifier",
    "SigningConfig",
    "SigningKeyError",
    "actuator_output_status",
    "command_ack",
    "command_long",
    "decode_frame",
    "do_set_actuator",
    "do_set_servo",
    "frame_source",
    "heartbeat",
    "load_signing_key",
    "mavlink2",
    "named_value_float",
    "param_value",
    "parse_endpoint_url",
    "rc_channels_override",
    "signing_timestamp_now",
    "statustext",
]
