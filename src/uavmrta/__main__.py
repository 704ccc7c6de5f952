"""``python -m uavmrta``: the ``uavmrta`` command."""

from uavmrta.cli import main

main()
