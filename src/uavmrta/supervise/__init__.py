"""Supervision: a local web page that draws the mission and the UAVs flying it.

`uavmrta supervise --plan PLAN` follows a flying fleet from its multicast group (`live`,
server-sent events); `--replay DIR` replays a batch simulation's output (`replay`). Both are
served by a standard-library HTTP server bound to 127.0.0.1 (`server`); the page and its
script ship in ``static/`` and fetch nothing from the internet.
"""

from uavmrta.supervise.replay import find_plan, replay_document, scene_document
from uavmrta.supervise.server import SupervisionServer

__all__ = [
    "SupervisionServer",
    "find_plan",
    "replay_document",
    "scene_document",
]
