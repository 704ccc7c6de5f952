from __future__ import annotations

import socket
import time
from dataclasses import replace

import numpy as np
import pytest
from fleet_support import PACKET, free_udp_port, skip_without_multicast

from uavmrta.fleet.mesh import NeighbourTable
from uavmrta.fleet.transport import (
    DEFAULT_GROUP,
    LocalBus,
    LossyTransport,
    MulticastTransport,
)
from uavmrta.mission.geo import GeoOrigin, geodetic_to_enu
from uavmrta.sim.mission_state import Phase

ORIGIN = GeoOrigin(48.123, -1.5, 60.0)
SITES = {"a0": 0, "a7": 7, "a8": 8}


def table(**kw: float) -> NeighbourTable:
    return NeighbourTable(PACKET.group, "r1", ORIGIN, SITES, **kw)  # type: ignore[arg-type]


def test_counts_every_kind_of_bad_datagram() -> None:
    t = table()
    assert t.receive(PACKET.encode(), 1.0) == PACKET
    assert t.receive(PACKET.encode(), 1.0) is None  # duplicate
    assert t.receive(replace(PACKET, seq=41, t=12.0).encode(), 1.1) is None  # older
    assert t.receive(replace(PACKET, group="other").encode(), 1.1) is None
    assert t.receive(replace(PACKET, uav="r1").encode(), 1.1) is None
    assert t.receive(b"\x00\xff garbage", 1.1) is None
    assert t.receive(PACKET.encode()[:50], 1.1) is None
    assert t.receive(b"[" * 1024 + b"]" * 1024, 1.1) is None  # once a RecursionError
    assert dict(t.counts) == {
        "accepted": 1,
        "joined": 1,
        "duplicate": 1,
        "stale": 1,
        "foreign": 1,
        "own": 1,
        "malformed": 3,
    }


def test_neighbour_position_is_its_fix_in_enu() -> None:
    t = table()
    t.receive(PACKET.encode(), 0.0)
    nb = t.neighbours(0.0)
    e, n, u = geodetic_to_enu(PACKET.lat, PACKET.lon, PACKET.alt, ORIGIN)
    np.testing.assert_allclose(nb.position_enu, [[e, n, u]], atol=1e-9)
    assert nb.active.tolist() == [True]
    assert nb.sites == {7: (int(Phase.INSPECT), 1)}


def test_silent_uav_is_dropped_and_late_joiner_taken_in() -> None:
    t = table(timeout_s=2.0)
    t.receive(PACKET.encode(), 0.0)
    assert len(t.neighbours(1.9)) == 1
    assert len(t.neighbours(2.1)) == 0 and t.counts["dropped"] == 1
    late = replace(PACKET, uav="r3", index=2, seq=0, state="transit", site="a8")
    t.receive(late.encode(), 5.0)
    t.receive(replace(PACKET, seq=99, t=30.0).encode(), 5.0)  # r2 back: joins again
    nb = t.neighbours(5.0)
    assert len(nb) == 2 and t.counts["joined"] == 3
    assert nb.sites == {7: (int(Phase.INSPECT), 1)}  # r3 only flies towards a8


def test_wall_clock_silence_also_needed_to_drop() -> None:
    t = table(timeout_s=2.0, min_silence_wall_s=0.5)
    t.receive(PACKET.encode(), 0.0, wall_s=100.0)
    assert len(t.neighbours(10.0, wall_s=100.2)) == 1  # 10 s of mission time, 0.2 s of wall
    assert len(t.neighbours(10.0, wall_s=100.6)) == 0


def test_site_claims_inspect_first_then_lowest_index() -> None:
    t = table()
    t.receive(replace(PACKET, uav="r4", index=3, state="approach").encode(), 0.0)
    t.receive(replace(PACKET, uav="r3", index=2, state="approach").encode(), 0.0)
    assert t.neighbours(0.0).sites == {7: (int(Phase.APPROACH), 2)}
    t.receive(replace(PACKET, uav="r4", index=3, seq=43, state="inspect").encode(), 0.0)
    assert t.neighbours(0.0).sites == {7: (int(Phase.INSPECT), 3)}


def test_local_bus_and_injected_loss() -> None:
    bus = LocalBus()
    a, b = bus.endpoint(), bus.endpoint()
    lossy = LossyTransport(b, 0.1, np.random.default_rng(0))
    for k in range(2000):
        a.send(str(k).encode())
    assert len(a.receive()) == 2000  # the sender hears itself, as with multicast loopback
    got = lossy.receive()
    assert len(got) + lossy.dropped == 2000
    assert 150 < lossy.dropped < 250
    with pytest.raises(ValueError):
        LossyTransport(a, 1.0, np.random.default_rng(0))


def test_garbage_sent_to_the_real_port_is_counted() -> None:
    skip_without_multicast()
    port = free_udp_port()
    rx = MulticastTransport(DEFAULT_GROUP, port)
    tx = MulticastTransport(DEFAULT_GROUP, port)
    rng = np.random.default_rng(1)
    good = PACKET.encode()
    datagrams = [rng.bytes(int(n)) for n in rng.integers(1, 1400, 50)]
    datagrams += [good[:k] for k in range(0, len(good), 7)]
    datagrams += [replace(PACKET, group="forged").encode(), good, good]
    datagrams += [replace(PACKET, seq=1, t=1.0).encode()]  # stale: older than `good`
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as plain:
        # Plain unicast to the group's port from a socket that never joined: still heard.
        plain.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton("127.0.0.1"))
        for d in datagrams[:50]:
            plain.sendto(d, (DEFAULT_GROUP, port))
    for d in datagrams[50:]:
        tx.send(d)
    t = table()
    end = time.monotonic() + 2.0
    seen = 0
    while seen < len(datagrams) and time.monotonic() < end:
        got = rx.receive()
        for d in got:
            t.receive(d, 0.0)
        seen += len(got)
        time.sleep(0.01)
    rx.close()
    tx.close()
    n_trunc = len(range(0, len(good), 7))
    assert seen == len(datagrams)
    assert t.counts["malformed"] == 50 + n_trunc
    assert t.counts["foreign"] == 1 and t.counts["accepted"] == 1
    assert t.counts["duplicate"] == 1 and t.counts["stale"] == 1
