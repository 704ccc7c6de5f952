from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from fleet_support import PACKET

from uavmrta.fleet.packet import PACKET_FORMAT, PACKET_VERSION, PacketError, TelemetryPacket


def test_round_trip_and_header() -> None:
    data = PACKET.encode()
    assert TelemetryPacket.decode(data) == PACKET
    body = json.loads(data)
    assert (body["format"], body["version"]) == (PACKET_FORMAT, PACKET_VERSION)
    assert len(data) < 400


def test_random_bytes_are_refused_not_crashing() -> None:
    rng = np.random.default_rng(0)
    for n in [0, 1, 7, 64, 300, 1500, 5000] * 30:
        with pytest.raises(PacketError):
            TelemetryPacket.decode(rng.bytes(n))


def test_every_truncation_is_refused() -> None:
    data = PACKET.encode()
    for k in range(len(data)):
        with pytest.raises(PacketError):
            TelemetryPacket.decode(data[:k])


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("format", "mavlink"),
        ("version", 2),
        ("lat", 91.0),
        ("lat", "48"),
        ("seq", -1),
        ("seq", True),
        ("seq", 1.5),
        ("battery", 120.0),
        ("vel_enu", [1.0, 2.0]),
        ("state", "flying"),
        ("tasks", [-1]),
        ("site", 7),
        ("airborne", 1),
        ("uav", ""),
    ],
)
def test_bad_fields_are_refused(key: str, value: object) -> None:
    body = json.loads(PACKET.encode())
    body[key] = value
    with pytest.raises(PacketError):
        TelemetryPacket.decode(json.dumps(body).encode())


def test_non_finite_numbers_are_refused() -> None:
    text = PACKET.encode().decode().replace('"alt":71.2', '"alt":NaN')
    with pytest.raises(PacketError, match="alt"):
        TelemetryPacket.decode(text.encode())
    with pytest.raises(ValueError):
        replace(PACKET, t=float("inf")).encode()


def test_json_that_is_not_an_object() -> None:
    for text in (b"[]", b"null", b"42", b'"x"'):
        with pytest.raises(PacketError):
            TelemetryPacket.decode(text)


@pytest.mark.parametrize(
    "data",
    [
        b"[" * 1024 + b"]" * 1024,  # killed every UAV process and the page's feed (RecursionError)
        b'{"a":' * 300 + b"1" + b"}" * 300,
        b'{"format":"uavmrta.telemetry","x":[[[[1]]]]}',
    ],
    ids=["deep-list", "deep-object", "four-deep"],
)
def test_deep_nesting_is_refused_before_parsing(data: bytes) -> None:
    with pytest.raises(PacketError, match="nested"):
        TelemetryPacket.decode(data)


@pytest.mark.parametrize(
    ("key", "value"),
    [("seq", 10**40), ("index", 2**53), ("lat", 10**300), ("t", -(10**30)), ("tasks", [2**60])],
)
def test_huge_integers_are_refused_not_overflowing(key: str, value: object) -> None:
    body = json.loads(PACKET.encode())
    body[key] = value
    with pytest.raises(PacketError):
        TelemetryPacket.decode(json.dumps(body).encode())


def test_a_string_holding_brackets_is_not_nesting() -> None:
    packet = replace(PACKET, site="[[[[{{{{")
    assert TelemetryPacket.decode(packet.encode()) == packet
