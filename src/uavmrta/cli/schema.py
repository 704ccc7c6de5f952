"""``uavmrta schema``: print the mission file's JSON Schema."""

from __future__ import annotations

import json

import click


@click.command()
def schema() -> None:
    """Print the JSON Schema of the mission file."""
    from uavmrta.mission.schema import mission_json_schema

    click.echo(json.dumps(mission_json_schema(), indent=1))
