"""``python -m uavmrta.cli``: the ``uavmrta`` command."""

from uavmrta.cli import main

main()
