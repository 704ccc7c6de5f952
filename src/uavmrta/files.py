"""Writing output files and folders so that a reader never mistakes a partial or stale output
for a complete one, and no output lands outside the folder it was meant for.

Files: a reader (a ground station, the page, a later command) sees the old file or the new
one, never half of one, and a failed write leaves no debris. Every file is written under a
temporary name beside it (``.NAME.XXXXXXXX.tmp``) and renamed over it with `os.replace`, atomic
within one file system. This holds against an interrupted or failing process (Ctrl-C, a
crash, a full disk), not against a power cut: nothing is fsynced.

Folders: a command that writes a folder describes what it writes as an `OutputFolder` and
calls `prepare_output_folder` before any work: a missing folder is created, an empty one is
used, a non-empty one is refused unless the caller allows replacing it, and only the command's
own folder is ever replaced, its summary first and then only the files the command writes. The
command writes its summary last, so a folder that holds a summary is complete.

Names: a file named after an id (a robot's ``.plan``, a UAV's folder) is built with
`child_path`, which refuses any name that is not one plain entry of the folder.
"""

from __future__ import annotations

import json
import math
import os
import secrets
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from fnmatch import fnmatchcase
from pathlib import Path, PurePosixPath
from typing import IO, Any, TextIO, cast

from uavmrta.errors import InputError

TEMPORARY_GLOB = ".*.tmp"
"""What the temporary files of `open_text_atomic` and the writers over it look like."""

PLAN_COPY = "plan.json"
"""The copy of the plan flown that `simulate`, `run` and `fleet` write beside their logs, so
that the folder alone replays (`uavmrta supervise --replay`)."""

_SHOWN = 3
"""Strangers named in a refusal; the walk stops once it has found this many."""


@contextmanager
def _atomic(path: str | Path, mode: str) -> Iterator[IO[Any]]:
    """Yield a stream to a temporary file beside ``path``, renamed over it if the body ends.

    The temporary file is created with the usual permissions (0666 less the umask, as `open`
    would). Text is written verbatim (UTF-8, no newline translation), so a file has the same
    bytes on every platform. An `OSError` becomes an `InputError` naming the file; any
    failure, KeyboardInterrupt included, removes the temporary file and leaves ``path`` as it
    was.
    """
    target = Path(path)
    temporary = target.with_name(f".{target.name}.{secrets.token_hex(4)}.tmp")
    text = "b" not in mode
    try:
        fd = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        with os.fdopen(
            fd, mode, encoding="utf-8" if text else None, newline="" if text else None
        ) as stream:
            yield stream
        os.replace(temporary, target)
    except OSError as exc:
        temporary.unlink(missing_ok=True)
        raise InputError(f"cannot write: {exc.strerror or exc}", location=str(target)) from None
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


@contextmanager
def open_text_atomic(path: str | Path) -> Iterator[TextIO]:
    """Yield a text stream (UTF-8, ``newline=""`` as `csv` wants) whose content replaces
    ``path`` atomically when the ``with`` body ends; for files written row by row."""
    with _atomic(path, "w") as stream:
        yield cast(TextIO, stream)


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file renamed over it; return it.

    `InputError` naming the file when it cannot be written.
    """
    with _atomic(path, "w") as stream:
        stream.write(text)
    return Path(path)


def json_text(document: Any, indent: int | None = 1) -> str:
    """Return ``document`` as strict JSON text (RFC 8259): indented with a newline at the end,
    or (``indent=None``) compact on one line.

    JSON has no NaN or infinity, and parsers outside Python (a ground station, a browser, jq)
    refuse the tokens Python writes for them; a number that is not finite (a correlation of
    a constant series, a separation never measured) is written as null instead.
    """
    separators = (",", ":") if indent is None else None
    text = json.dumps(
        replace_non_finite(document), indent=indent, separators=separators, allow_nan=False
    )
    return text + "\n" if indent is not None else text


def write_json_atomic(path: str | Path, document: Any) -> Path:
    """Write ``document`` as indented strict JSON (`json_text`) atomically; return the path."""
    return write_text_atomic(path, json_text(document))


def replace_non_finite(value: Any, stand_in: Callable[[float], Any] = lambda x: None) -> Any:
    """Return ``value`` (nested dicts, lists, tuples) with every non-finite float replaced by
    ``stand_in`` of it: None (JSON null) by default; plan files write ``str`` of it (``"inf"``)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else stand_in(value)
    if isinstance(value, dict):
        return {k: replace_non_finite(v, stand_in) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [replace_non_finite(v, stand_in) for v in value]
    return value


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file renamed over it; return it."""
    with _atomic(path, "wb") as stream:
        stream.write(data)
    return Path(path)


def child_path(folder: str | Path, name: str) -> Path:
    """Return ``folder / name``, refusing a ``name`` that is not one plain entry of ``folder``.

    Ids that name files are checked where they are read; this is the check at the point of
    writing, so that an id that slipped through (``../x``, ``/etc/x``, ``a/b``, ``..``) or a
    symbolic link planted in the folder cannot send a file elsewhere. `InputError` naming the
    folder and the name.
    """
    separators = {"/", "\\", os.sep, os.altsep or "/"}
    plain = (
        bool(name)
        and name not in (".", "..")
        and not any(s in name for s in separators)
        and "\0" not in name
    )
    base = Path(folder)
    if plain:
        resolved_base = base.resolve()
        plain = (resolved_base / name).resolve().parent == resolved_base
    if not plain:
        raise InputError(f"{name!r} is not a file name inside the folder", location=str(base))
    return base / name


def remove_file(path: str | Path) -> None:
    """Remove a file if it is there; `InputError` naming it if it cannot be removed."""
    try:
        Path(path).unlink(missing_ok=True)
    except OSError as exc:
        raise InputError(f"cannot remove: {exc.strerror or exc}", location=str(path)) from None


def make_folder(path: str | Path) -> Path:
    """Return ``path`` as a folder that exists; `InputError` if it is a file or cannot be made."""
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise InputError("is a file, not a folder", location=str(folder))
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(
            f"cannot create the output folder: {exc.strerror or exc}", location=str(folder)
        ) from None
    return folder


@dataclass(frozen=True)
class OutputFolder:
    """What one command writes into its output folder, so that it can tell a folder of its own
    from anybody else's, and replace it without touching a file it did not write.

    Attributes:
        what: the output in words, for messages ("simulation logs").
        patterns: the paths it writes, relative and ``/``-separated; ``*`` stands for any part
            of one name, a trailing ``/`` marks a folder. The temporary files of an
            interrupted write (`TEMPORARY_GLOB`) are its own in the folder and its subfolders.
        summary: the file written last and removed first: a folder holding it is complete
            (None: the command writes no such file).
        summary_format: the summary's ``format`` field: a summary with another format is not
            this command's (one with none is taken for an older version's).
    """

    what: str
    patterns: tuple[str, ...]
    summary: str | None = None
    summary_format: str | None = None

    def owns(self, relative: PurePosixPath, is_folder: bool) -> bool:
        """Return whether the entry at ``relative`` is one this command writes."""
        parts = relative.parts
        if not is_folder and fnmatchcase(parts[-1], TEMPORARY_GLOB):
            return len(parts) == 1 or self.owns(PurePosixPath(*parts[:-1]), True)
        for pattern in self.patterns:
            if pattern.endswith("/") != is_folder:
                continue
            names = pattern.rstrip("/").split("/")
            if len(names) == len(parts) and all(map(fnmatchcase, parts, names)):
                return True
        return False

    def including(self, *patterns: str) -> OutputFolder:
        """Return this layout with ``patterns`` written too (a command writing more files)."""
        return replace(self, patterns=(*self.patterns, *patterns))

    def summary_kind(self, folder: Path) -> str:
        """Return what the summary in ``folder`` says of it: ``"ours"`` (a summary of this
        command's format), ``"foreign"`` (of another format), or ``"unknown"`` (none, cut
        short, or an older version's without a format)."""
        if self.summary is None or self.summary_format is None:
            return "unknown"
        try:
            document = json.loads((folder / self.summary).read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            return "unknown"
        if not isinstance(document, dict):
            return "foreign"
        found = document.get("format")
        return "unknown" if found is None else "ours" if found == self.summary_format else "foreign"


def _entries(
    folder: Path, layout: OutputFolder, limit: int | None
) -> tuple[list[Path], list[Path], list[str]]:
    """Walk ``folder``: return its owned files, its owned subfolders (deepest first) and its
    strangers (relative names), not descending into a folder that is not its own.

    Symbolic links are entries, never followed. The walk stops at the ``limit``-th stranger
    (None: never), so that a folder given by mistake (a home folder) is refused without
    reading all of it.
    """
    files: list[Path] = []
    folders: list[Path] = []
    strangers: list[str] = []
    pending = [PurePosixPath()]
    while pending and (limit is None or len(strangers) < limit):
        here = pending.pop()
        with os.scandir(folder / here) as scan:
            for entry in sorted(scan, key=lambda e: e.name):
                relative = here / entry.name
                is_folder = entry.is_dir(follow_symlinks=False)
                if not layout.owns(relative, is_folder):
                    strangers.append(f"{relative}{'/' if is_folder else ''}")
                    if limit is not None and len(strangers) == limit:
                        break
                elif is_folder:
                    folders.append(folder / relative)
                    pending.append(relative)
                else:
                    files.append(folder / relative)
    folders.sort(key=lambda p: len(p.parts), reverse=True)
    return files, folders, strangers


def _walk(
    folder: Path, layout: OutputFolder, limit: int | None
) -> tuple[list[Path], list[Path], list[str]]:
    try:
        return _entries(folder, layout, limit)
    except OSError as exc:
        raise InputError(
            f"cannot read the output folder: {exc.strerror or exc}", location=str(folder)
        ) from None


def prepare_output_folder(path: str | Path, layout: OutputFolder, *, overwrite: bool) -> bool:
    """Make ``path`` ready for a command that writes ``layout``, before the command's work.

    A missing folder is created and an empty one used as it is. A non-empty folder is refused
    unless ``overwrite``. With ``overwrite`` the earlier output is replaced if the folder is
    the command's own: every entry in it is one the command writes, or its summary is one of
    the command's format (a complete earlier output). The summary is removed first, so that a
    run stopped half-way is never taken for complete, then every other file and subfolder the
    command writes; anything else (a user's notes, a copy of the plan) is left where it is.
    A folder that is not the command's own (another command's output, a home folder given by
    mistake) is never emptied: it is refused, naming what is in the way. Return whether an
    earlier output was removed.

    Raises `InputError` naming the folder (exit status 2): a file in the way, a folder that
    cannot be created or written, a non-empty folder without ``overwrite``, a foreign one.
    """
    folder = make_folder(path)
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(
            "cannot write in the output folder: permission denied", location=str(folder)
        )
    files, folders, strangers = _walk(folder, layout, _SHOWN)
    if not files and not folders and not strangers:
        return False
    kind = layout.summary_kind(folder)
    if kind == "foreign":
        strangers.insert(0, f"{layout.summary} of another kind")
    if strangers and kind != "ours":
        more = ", ..." if len(strangers) >= _SHOWN else ""
        raise InputError(
            f"not empty, and not {layout.what} only ({', '.join(strangers[:_SHOWN])}{more}): "
            "nothing replaced; choose another folder, or move those out",
            location=str(folder),
        )
    if not overwrite:
        others = f" (and {', '.join(strangers)}, kept)" if strangers else ""
        raise InputError(
            f"holds earlier {layout.what}; give --overwrite to replace them{others}",
            location=str(folder),
        )
    if strangers:  # our own output, with the user's files beside it: find all of ours
        files, folders, strangers = _walk(folder, layout, None)
    summary = folder / layout.summary if layout.summary is not None else None
    if summary is not None:
        remove_file(summary)
    for file in files:
        if file != summary:
            remove_file(file)
    for sub in folders:
        try:
            sub.rmdir()
        except OSError as exc:
            if not strangers:  # else a user's file may be in it: the folder stays
                raise InputError(
                    f"cannot remove: {exc.strerror or exc}", location=str(sub)
                ) from None
    return True


CAMPAIGN_OUTPUT = OutputFolder(
    "campaign results",
    (
        "runs.parquet",
        "summary.json",
        "report.html",
        "figures/",
        "figures/*.png",
        "figures/*.svg",
    ),
    summary="summary.json",
    summary_format="uavmrta.campaign-summary",
)
"""What ``uavmrta campaign`` writes (`uavmrta.report.campaign`): ``runs.parquet`` as runs end,
the figures and the report, and ``summary.json`` last."""
