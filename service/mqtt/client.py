"""The aiomqtt client of one broker session: MQTT 5, our last will, our packet limit.

Built fresh for every session by `service.mqtt.link.MqttLink` (aiomqtt clients are not reusable
across a failed connection). MQTT 5 rather than 3.1.1 gives the link three things it needs:

* Maximum Packet Size in CONNECT: the broker drops larger packets for this client instead of
  delivering them, so a huge ``tuning/set`` costs our event loop nothing;
* the retain-as-published subscription option (`RETAIN_AS_PUBLISHED`): a retained request keeps
  its retain flag even when it is published while we are subscribed, so it can be refused;
* DISCONNECT reason 0x04, "disconnect with will message" (:func:`let_will_fire`).

Any MQTT 5 broker will do (mosquitto >= 1.6, EMQX, HiveMQ, VerneMQ).
"""

from __future__ import annotations

import contextlib
import logging
import ssl

import aiomqtt
from paho.mqtt.packettypes import PacketTypes
from paho.mqtt.properties import Properties
from paho.mqtt.reasoncodes import ReasonCode
from paho.mqtt.subscribeoptions import SubscribeOptions

from service.config.mqtt_config import MqttConfig

__all__ = ["RETAIN_AS_PUBLISHED", "let_will_fire", "session_client"]

_PACKET_OVERHEAD_BYTES = 1024  # fixed header, topic and properties around a payload
_INCOMING_QUEUE_SIZE = 64

RETAIN_AS_PUBLISHED = SubscribeOptions(qos=1, retainAsPublished=True)
"""QoS 1 subscription that keeps the publisher's retain flag on every delivered message."""


def session_client(
    config: MqttConfig,
    *,
    password: str | None,
    tls_context: ssl.SSLContext | None,
    client_id: str,
    will: aiomqtt.Will,
    logger: logging.Logger,
) -> aiomqtt.Client:
    """A not yet connected MQTT 5 client for one session (clean start, no session kept)."""
    connect = Properties(PacketTypes.CONNECT)  # type: ignore[no-untyped-call]
    connect.MaximumPacketSize = config.max_payload_bytes + _PACKET_OVERHEAD_BYTES
    return aiomqtt.Client(
        config.host,
        config.port,
        username=config.username,
        password=password,
        identifier=client_id,
        protocol=aiomqtt.ProtocolVersion.V5,
        will=will,
        keepalive=config.keepalive_s,
        tls_context=tls_context,
        clean_start=True,
        properties=connect,
        timeout=10.0,
        max_queued_incoming_messages=_INCOMING_QUEUE_SIZE,
        logger=logger,
    )


def let_will_fire(client: aiomqtt.Client) -> None:
    """End the session so that the broker publishes our will.

    A plain DISCONNECT (what leaving ``async with client`` sends) makes the broker discard the
    will; when the goodbye was not confirmed (cancelled, timed out, a worker failed) that
    would leave ``online`` retained for a daemon that is gone. Reason code 0x04 asks the broker
    for the will; it is queued before the plain DISCONNECT that follows, and the broker closes
    the connection on the first. If the process exits before it is written, the socket closes
    without any DISCONNECT, which fires the will too. aiomqtt takes no reason code, hence its
    paho client.
    """
    with contextlib.suppress(Exception):  # no connection left: the will fires anyway
        client._client.disconnect(
            reasoncode=ReasonCode(PacketTypes.DISCONNECT, "Disconnect with will message")
        )
