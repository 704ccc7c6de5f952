"""Four UAV processes on loopback multicast, at scaled time (each run takes a few seconds)."""

from __future__ import annotations

import csv
import itertools
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections import deque
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fleet_support import (
    KEY,
    OTHER_KEY,
    PACKET,
    free_udp_port,
    layered,
    minmax_plan,
    skip_without_multicast,
)

from uavmrta.cli.fleet import mavlink_missions
from uavmrta.fleet.auth import TAG_BYTES
from uavmrta.fleet.journal import JOURNAL_FILE, read_journal
from uavmrta.fleet.mesh import DROP_REASONS
from uavmrta.fleet.packet import TelemetryPacket
from uavmrta.fleet.runner import FleetConfig, run_fleet
from uavmrta.fleet.transport import DEFAULT_GROUP, MulticastTransport
from uavmrta.planning.mission_plan import MissionPlan
from uavmrta.sim.dynamics import GpsNoiseParams
from uavmrta.sim.mission_state import ExitStatus
from uavmrta.sim.simulator import simulate

SPEED = 30.0
#: Least true 3-D distance between two airborne UAVs the fleet must hold, m: the batch
#: simulator's test figure (half D-bar). It holds on a loaded host because the UAV processes
#: keep their mission clocks together (`vehicle.CLOCK_SLACK_S`): 5.55-6.04 m beside two CPU
#: burners over 10 runs (lockstep 5.87 m), where without that they came down to 5.01 m.
MIN_SEPARATION_M = 5.0
#: A collision: two F450-class frames (0.45 m across) touching, with margin, m.
COLLISION_M = 1.0
#: Batch against fleet on the legs the planner priced (transit: energy and time). They differ
#: by the GPS noise draws, by which UAV reaches a shared site first (the other waits, which the
#: transit leg excludes) and by the encounters that follow (a detour round a UAV landing at the
#: depot). The fleet flies a little more (a waiting UAV holds until the one leaving is out of
#: the site's sphere; yields): per robot -4 to +22 % seen, once +30 %, 35 % allowed; on the
#: fleet's total +1.7 to +9.6 % over 10 runs (+3.2 % in lockstep), 15 % allowed.
COST_TOLERANCE, TOTAL_TOLERANCE = 0.35, 0.15


@pytest.fixture(scope="module")
def plan() -> MissionPlan:
    skip_without_multicast()
    return minmax_plan()


class _Fuzzer(threading.Thread):
    """Attacks the mesh while the fleet flies.

    Without the key, as anyone on the LAN can: random bytes; truncated packets; the forgeries of
    issue 13, r2 impersonated with a huge sequence number claiming a7 ('inspect'), tagged with
    another key or untagged (as version 1 was); datagrams larger than any packet; and replays
    of the fleet's own packets sniffed a second before. With the key, as a key holder
    misbehaving might: a packet of another group, and r1's first packet (sequence 0).
    """

    def __init__(self, port: int, group_id: str) -> None:
        super().__init__(daemon=True)
        self.port, self.group_id, self.sent, self.replayed = port, group_id, 0, 0
        self.halt = threading.Event()

    def run(self) -> None:
        rng = np.random.default_rng(7)

        def genuine() -> TelemetryPacket:
            return replace(PACKET, group=self.group_id, uav="r1", index=0, seq=0, t=0.0,
                           wall=time.time())  # fmt: skip

        def impostor() -> TelemetryPacket:
            return replace(genuine(), uav="r2", index=1, seq=10**12, t=1e5, state="inspect")

        def truncated() -> bytes:
            data = genuine().encode(KEY)
            return data[: int(rng.integers(1, len(data)))]

        sniffed: list[tuple[float, bytes]] = []  # the fleet's packets of the last 2 s
        sent: deque[bytes] = deque(maxlen=500)  # this thread's own, not to be replayed

        def replay() -> bytes:
            old = [d for t, d in sniffed if time.monotonic() - t > 1.0]
            if not old:
                return genuine().encode(OTHER_KEY)
            self.replayed += 1
            return old[-1]

        kinds = [
            lambda: rng.bytes(int(rng.integers(1, 1500))),
            truncated,
            lambda: impostor().encode(OTHER_KEY),
            lambda: impostor().encode(KEY)[:-TAG_BYTES],
            lambda: rng.bytes(3000),
            replay,
            lambda: replace(genuine(), group="intruder", seq=int(rng.integers(10**6))).encode(KEY),
            lambda: genuine().encode(KEY),
        ]
        ear = MulticastTransport(DEFAULT_GROUP, self.port)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton("127.0.0.1"))
            while not self.halt.wait(0.02):
                # Packets are not secret: the fleet's are told apart by their readable header.
                now = time.monotonic()
                heard = [
                    d
                    for d in ear.receive()
                    if d.startswith(b'{"format":"uavmrta.telemetry"') and d not in sent
                ]
                sniffed = [(t, d) for t, d in sniffed if now - t < 2.0]
                sniffed += [(now, d) for d in heard]
                data = kinds[self.sent % len(kinds)]()
                sent.append(data)
                s.sendto(data, (DEFAULT_GROUP, self.port))
                self.sent += 1
        ear.close()


class _MavlinkSink(threading.Thread):
    def __init__(self) -> None:
        super().__init__(daemon=True)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.1)
        self.port = self.sock.getsockname()[1]
        self.datagrams: list[bytes] = []
        self.halt = threading.Event()

    def run(self) -> None:
        while not self.halt.is_set():
            try:
                self.datagrams.append(self.sock.recv(65535))
            except TimeoutError:
                continue
        self.sock.close()


@pytest.fixture(scope="module")
def full_run(
    plan: MissionPlan, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[tuple[dict[str, Any], Path, list[bytes], int]]:
    out = tmp_path_factory.mktemp("fleet")
    port, group_id = free_udp_port(), "test-full"
    sink, fuzz = _MavlinkSink(), _Fuzzer(port, group_id)
    sink.start()
    fuzz.start()
    plan_path = out.parent / "minmax-plan.json"
    plan.save(plan_path)
    t0 = time.monotonic()
    summary = run_fleet(
        plan,
        FleetConfig(
            speed=SPEED,
            port=port,
            out_dir=str(out),
            group_id=group_id,
            mavlink=f"udpout:127.0.0.1:{sink.port}",
            mavlink_missions=mavlink_missions(str(plan_path), 0.0),
            key=KEY,
        ),
    )
    print(f"full run: {time.monotonic() - t0:.1f} s wall")
    fuzz.halt.set()
    time.sleep(0.2)
    sink.halt.set()
    sink.join()
    assert fuzz.replayed > 10
    yield summary, out, sink.datagrams, fuzz.sent


def test_four_processes_fly_the_minmax_plan(full_run: Any) -> None:
    summary, out, _, _ = full_run
    assert summary["status"] == "complete" and summary["lost"] == []
    assert len(summary["robots"]) == 4
    assert summary["tasks_performed"] == summary["tasks_planned"] > 0
    assert all(r["status"] == ExitStatus.MISSION_COMPLETE.value for r in summary["robots"].values())
    assert summary["min_separation_m"] >= MIN_SEPARATION_M
    assert json.loads((out / "summary.json").read_text()) == {
        k: v for k, v in summary.items() if k != "out_dir"
    }
    for robot in summary["robots"]:
        for name in ("track.csv", "legs.csv", "inspections.csv", "timeseries.csv"):
            assert (out / robot / name).exists()


def test_every_uav_journals_what_it_completed(full_run: Any) -> None:
    summary, out, _, _ = full_run
    for robot, r in summary["robots"].items():
        progress = read_journal(out / robot / JOURNAL_FILE, "test-full", robot)
        assert progress.skipped == 0 and progress.status == ExitStatus.MISSION_COMPLETE.value
        assert list(progress.inspections) == r["inspections"]
        assert len(progress.tasks) == r["tasks_performed"] == r["tasks_planned"]
        assert progress.t_s == pytest.approx(r["flight_time_s"], abs=1e-6)
        assert progress.energy_wh == pytest.approx(r["energy_wh"], rel=1e-4)


def test_garbage_on_the_mesh_is_counted_and_harmless(full_run: Any) -> None:
    # Harmless: every task done, separations held (test_four_processes_fly_the_minmax_plan).
    summary, out, _, sent = full_run
    assert sent > 50
    for robot, r in summary["robots"].items():
        counts = r["packets"]
        assert counts["unauthenticated"] > sent / 8, robot  # the five kinds of forgery
        assert counts["malformed"] > 0 and counts["foreign"] > 0, robot
        assert counts["joined"] >= 3
        assert r["neighbours_heard"] == sorted(set(summary["robots"]) - {robot})
        # The key holder's r1 packet is stale (sequence 0) for the others, r1's own for r1.
        assert counts["own" if robot == "r1" else "stale"] > 0
        # r2's impersonator was never believed: had it been, r2's real packets (a third of
        # those accepted, some 500) were stale. Only the r1 packets and the replays, a quarter
        # of what was sent, may be stale or duplicates.
        assert counts.get("stale", 0) + counts.get("duplicate", 0) <= sent / 4 + 10, robot
        print(robot, counts)
    totals = summary["packets"]
    assert list(totals["dropped"]) == list(DROP_REASONS)
    for reason in DROP_REASONS:
        heard = sum(r["packets"].get(reason, 0) for r in summary["robots"].values())
        assert totals["dropped"][reason] == heard
    assert totals["accepted"] == sum(r["packets"]["accepted"] for r in summary["robots"].values())
    # The key reaches no output.
    for path in out.rglob("*"):
        if path.is_file():
            text = path.read_bytes()
            assert KEY.secret not in text and KEY.secret.hex().encode() not in text, path


def test_mavlink_stream_decodes_into_positions_and_battery(
    full_run: Any, plan: MissionPlan
) -> None:
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink.dialects.v20 import common as mavlink2

    summary, out, datagrams, _ = full_run
    assert datagrams and all(d[0] == 0xFD for d in datagrams)  # MAVLink 2 frames only
    parser = mavlink2.MAVLink(None)
    parser.robust_parsing = True
    by_system: dict[int, list[Any]] = {}
    for d in datagrams:
        for msg in parser.parse_buffer(d) or []:
            by_system.setdefault(msg.get_srcSystem(), []).append(msg)
    index = {r.id: r.index for r in plan.robots}
    assert set(by_system) == {index[k] + 1 for k in summary["robots"]}
    levels = sorted(summary["altitudes_m"].values())
    base = plan.to_document()["mission"]["map"]["georef"].get("flight_altitude")
    assert levels[0] == base and all(b - a >= 5.0 - 1e-9 for a, b in itertools.pairwise(levels))
    for robot in summary["robots"]:
        msgs = by_system[index[robot] + 1]
        kinds = {m.get_type() for m in msgs}
        assert {
            "HEARTBEAT", "GLOBAL_POSITION_INT", "BATTERY_STATUS", "SYS_STATUS", "MISSION_CURRENT"
        } <= kinds  # fmt: skip
        beat = next(m for m in msgs if m.get_type() == "HEARTBEAT")
        assert beat.autopilot == mavlink2.MAV_AUTOPILOT_GENERIC
        assert beat.type == mavlink2.MAV_TYPE_QUADROTOR
        with (out / robot / "track.csv").open() as fh:
            rows = list(csv.DictReader(fh))
        fixes = np.array([[float(r[k]) for k in ("lat_deg", "lon_deg", "alt_m")] for r in rows])
        matched = 0
        low, high = (f(float(r["battery_percent"]) for r in rows) for f in (min, max))
        for m in msgs:
            if m.get_type() == "GLOBAL_POSITION_INT":
                # time_boot_ms is wall time: the nearest fix logged (every 5 steps, <= 0.5 m)
                sent = np.array([m.lat / 1e7, m.lon / 1e7, m.alt / 1e3])
                metres = np.abs(fixes - sent) * (1.1e5, 0.7e5, 1.0)  # deg -> m at 49 deg N
                k = int(np.argmin(metres.sum(axis=1)))
                assert metres[k].sum() < 3.0  # L1, m; AMSL = ellipsoidal with N = 0
                matched += 1
            elif m.get_type() == "BATTERY_STATUS":
                # Sent at 1 Hz of wall time: no logged row to pair it with; within the log's.
                assert low - 0.501 <= m.battery_remaining <= high + 0.501
        # 5 a wall-clock second: checked as a rate over the stream's own span of time_boot_ms
        # (wall time), not as a count, which would depend on how fast the machine ran.
        boot = [m.time_boot_ms for m in msgs if m.get_type() == "GLOBAL_POSITION_INT"]
        span_s = (max(boot) - min(boot)) / 1e3
        assert matched >= 5 and matched >= 3.0 * span_s, (matched, span_s)
        print(f"{robot}: {matched} positions, {len(msgs)} MAVLink messages")
        heights = np.array(
            [m.relative_alt / 1e3 for m in msgs if m.get_type() == "GLOBAL_POSITION_INT"]
        )
        # Each UAV at its altitude layer (the fleet's default, as the export's). The height is
        # the fix's above the home fixed at take-off: the receiver's vertical bias (3 m sd,
        # drifting over the flight) moves it, so the cruise's median is compared, within 3 sd.
        cruise = heights[heights > 0.8 * heights.max()]
        bias_sd = GpsNoiseParams().bias_sigma_m[2]
        assert np.median(cruise) == pytest.approx(summary["altitudes_m"][robot], abs=3 * bias_sd)
        final = [m for m in msgs if m.get_type() == "BATTERY_STATUS"][-1]
        assert final.battery_remaining < 100
        # Numbered as the exported items (1 Hz of wall time: not every item is seen), in order.
        seqs = [m.seq for m in msgs if m.get_type() == "MISSION_CURRENT"]
        total = next(m.total for m in msgs if m.get_type() == "MISSION_CURRENT")
        stops = len(next(r for r in plan.robots if r.id == robot).stops)
        assert seqs == sorted(seqs) and stops < max(seqs) < total


def _transit(out: Path, robot: str) -> tuple[float, float]:
    wh = s = 0.0
    with (out / robot / "legs.csv").open() as fh:
        for row in csv.DictReader(fh):
            if row["kind"] == "transit":
                wh += float(row["energy_wh"])
                s += float(row["flight_time_s"])
    return wh, s


def test_batch_and_fleet_fly_the_same_costs(
    full_run: Any, plan: MissionPlan, tmp_path: Path
) -> None:
    summary, out, _, _ = full_run
    batch = simulate(layered(plan), seed=0)  # at the fleet's altitude layers
    legs: dict[str, list[float]] = {}
    for leg in batch.legs:
        if leg.kind == "transit":
            e = legs.setdefault(leg.robot, [0.0, 0.0])
            e[0] += leg.energy_wh
            e[1] += leg.flight_time_s
    total_batch = total_fleet = 0.0
    for robot in summary["robots"]:
        wh, s = _transit(out, robot)
        assert wh == pytest.approx(legs[robot][0], rel=COST_TOLERANCE), robot
        assert s == pytest.approx(legs[robot][1], rel=COST_TOLERANCE), robot
        total_batch += legs[robot][0]
        total_fleet += wh
    assert total_fleet == pytest.approx(total_batch, rel=TOTAL_TOLERANCE)


def test_a_killed_uav_is_reported_lost_and_the_others_finish(
    plan: MissionPlan, tmp_path: Path
) -> None:
    # r3 inspects its first site (a2, one task) at about 44 s, its second (a3) at about 84 s;
    # killed at 60 s, the others (r2 lands at about 106 s) still fly long enough to drop it.
    victim = "r3"
    summary = run_fleet(
        plan,
        FleetConfig(
            speed=SPEED, port=free_udp_port(), out_dir=str(tmp_path), crash_at_s={victim: 60.0}
        ),
    )
    assert summary["lost"] == [victim] and summary["status"] == "lost UAVs"
    assert summary["robots"][victim]["exit_code"] == -signal.SIGKILL
    # What it completed before it was killed survives it, from its journal.
    killed = summary["robots"][victim]
    assert killed["status"] == ExitStatus.LOST.value
    stops = next(r for r in plan.robots if r.id == victim).stops
    assert killed["inspections"] == [stops[0].site_id] * len(stops[0].tasks)
    assert 0 < killed["tasks_performed"] == len(stops[0].tasks) < killed["tasks_planned"]
    assert killed["journal"]["skipped"] == 0 and killed["journal"]["status"] is None
    assert summary["tasks_performed"] == sum(
        r["tasks_performed"] for r in summary["robots"].values()
    )
    for robot, r in summary["robots"].items():
        if robot != victim:
            assert r["status"] == ExitStatus.MISSION_COMPLETE.value
            assert r["tasks_performed"] == r["tasks_planned"]
            assert r["packets"]["dropped"] >= 1  # the victim fell silent
    assert summary["min_separation_m"] > COLLISION_M


def test_ten_percent_loss_no_collision(plan: MissionPlan, tmp_path: Path) -> None:
    summary = run_fleet(
        plan, FleetConfig(speed=SPEED, port=free_udp_port(), out_dir=str(tmp_path), loss=0.1)
    )
    assert summary["status"] == "complete"
    assert summary["tasks_performed"] == summary["tasks_planned"]
    for r in summary["robots"].values():
        lost = r["injected_loss"] / (r["injected_loss"] + sum(r["packets"].values()))
        assert 0.05 < lost < 0.15
    assert summary["min_separation_m"] > COLLISION_M
    print(f"10 % loss: min separation {summary['min_separation_m']:.2f} m")


def _descendants(pid: int) -> set[int]:
    found, todo = set(), [pid]
    while todo:
        p = todo.pop()
        try:
            kids = Path(f"/proc/{p}/task/{p}/children").read_text().split()
        except OSError:
            continue
        for k in map(int, kids):
            if k not in found:
                found.add(k)
                todo.append(k)
    return found


def _running(pid: int) -> bool:
    # A zombie has exited: only its new parent (init, once orphaned) has not reaped it yet.
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    return "State:\tZ" not in status


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux /proc")
def test_ctrl_c_stops_every_process(plan: MissionPlan, tmp_path: Path) -> None:
    plan_path = tmp_path / "plan.json"
    plan.save(plan_path)
    code = "from uavmrta.cli.fleet import fleet; fleet()"
    args = [sys.executable, "-c", code, str(plan_path), "--speed", "5", "--no-supervise"]
    args += ["--port", str(free_udp_port()), "--out", str(tmp_path / "out")]
    proc = subprocess.Popen(args, start_new_session=True, stderr=subprocess.PIPE, text=True)
    children: set[int] = set()
    deadline = time.monotonic() + 120.0
    # In flight: every UAV has logged a step of its track (flushed every 0.5 s of wall clock).
    tracks = [tmp_path / "out" / k / "track.csv" for k in ("r1", "r2", "r3", "r4")]
    while time.monotonic() < deadline and not all(_rows(t) >= 2 for t in tracks):
        children |= _descendants(proc.pid)
        time.sleep(0.1)
    children |= _descendants(proc.pid)
    os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C does: the whole foreground group
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "interrupted in flight" in stderr
    assert len(children) >= 4
    time.sleep(0.2)
    alive = [c for c in children if _running(c)]
    assert not alive, f"orphans left: {alive}"
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    assert {r["status"] for r in summary["robots"].values()} == {"interrupted"}


def _rows(path: Path) -> int:
    try:
        return len(path.read_bytes().splitlines())
    except OSError:
        return 0


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux /proc")
def test_ctrl_c_while_the_uavs_start_interrupts_every_one(
    plan: MissionPlan, tmp_path: Path
) -> None:
    # Ctrl-C as soon as the runner has spawned the UAV processes: their interpreters are
    # still starting (importing takes them a second or more), none is ready.
    plan_path = tmp_path / "plan.json"
    plan.save(plan_path)
    code = "from uavmrta.cli.fleet import fleet; fleet()"
    args = [sys.executable, "-c", code, str(plan_path), "--speed", "5", "--no-supervise"]
    args += ["--port", str(free_udp_port()), "--out", str(tmp_path / "out")]
    proc = subprocess.Popen(args, start_new_session=True, stderr=subprocess.PIPE, text=True)
    assert proc.stderr is not None
    before: list[str] = []
    for line in proc.stderr:  # the runner's line once every process is spawned
        before.append(line)
        if " UAV processes on " in line:
            break
    children = _descendants(proc.pid)
    os.killpg(proc.pid, signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    stderr = "".join(before) + stderr
    assert proc.returncode == 130, stderr
    assert "interrupted while starting (0 of 4 UAVs ready)" in stderr, stderr
    assert "Traceback" not in stderr and "lost" not in stderr, stderr
    assert len(children) >= 4
    time.sleep(0.2)
    alive = [c for c in children if _running(c)]
    assert not alive, f"orphans left: {alive}"
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["lost"] == []
    assert {r["status"] for r in summary["robots"].values()} == {"interrupted"}
    assert {r["tasks_performed"] for r in summary["robots"].values()} == {0}


def test_two_runners_fly_one_fleet_each_its_share(plan: MissionPlan, tmp_path: Path) -> None:
    # As two hosts would: disjoint robots, one fleet id, one key (file), one start time.
    port, group_id = free_udp_port(), "test-split"
    start_at = time.time() + 15.0  # time for both runners to spawn and compile
    shares = {"a": ("r1", "r2"), "b": ("r3", "r4")}
    summaries: dict[str, dict[str, Any]] = {}

    def fly(host: str) -> None:
        summaries[host] = run_fleet(
            plan,
            FleetConfig(
                speed=SPEED, port=port, out_dir=str(tmp_path / host), group_id=group_id,
                robots=shares[host], start_at=start_at, key=KEY,
            ),
        )  # fmt: skip

    threads = [threading.Thread(target=fly, args=(host,)) for host in shares]
    for t in threads:
        t.start()
    for t in threads:
        t.join(300)
    assert set(summaries) == {"a", "b"}
    for host, summary in summaries.items():
        assert sorted(summary["robots"]) == list(shares[host])
        assert summary["status"] == "complete"
        for robot, r in summary["robots"].items():
            assert r["status"] == ExitStatus.MISSION_COMPLETE.value
            # each UAV heard all three others, the other host's included
            assert r["neighbours_heard"] == sorted(set(plan_robots(plan)) - {robot})
    assert sum(s["tasks_performed"] for s in summaries.values()) == len(plan.tasks)


def plan_robots(plan: MissionPlan) -> list[str]:
    return [r.id for r in plan.robots if r.sites]


def test_a_robot_that_flies_no_route_is_refused(plan: MissionPlan, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="r9 fly no route"):
        run_fleet(plan, FleetConfig(robots=("r9",), out_dir=str(tmp_path)))
