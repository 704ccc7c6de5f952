"""Writing output files atomically: a reader (a ground station, the page, a later command)
sees the old file or the new one, never half of one, and a failed write leaves no debris."""

from __future__ import annotations

import os
import secrets
from pathlib import Path

from uavmrta.errors import InputError


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file renamed over it; return it.

    The temporary file is created beside the target with the usual permissions (0666 less the
    umask, as `open` would), so the rename stays on one file system. `InputError` naming the
    file when it cannot be written.
    """
    target = Path(path)
    temporary = target.with_name(f".{target.name}.{secrets.token_hex(4)}.tmp")
    try:
        fd = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        with os.fdopen(fd, "w", encoding="utf-8") as stream:
            stream.write(text)
        os.replace(temporary, target)
    except OSError as exc:
        temporary.unlink(missing_ok=True)
        raise InputError(f"cannot write: {exc.strerror or exc}", location=str(target)) from None
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    return target
