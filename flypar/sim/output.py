"""Output folders: checked before a run starts, never silently overwritten.

The convention: a run writes into one folder (``--out``). A folder that already
holds another run's results (its ``summary.json`` or ``log.npz``; a sweep's
``runs.csv``) is refused unless the caller says ``overwrite``, and a sweep can
``resume`` instead. The check comes before any simulation time is spent, so a
mistyped ``--out`` costs nothing and a good result is never replaced by accident.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from ..errors import InputError, OutputError

#: Files that mark a folder as holding a run (``flypar square``, ``flypar stabilise``).
RUN_FILES = ("summary.json", "log.npz")
#: Files that mark a folder as holding a sweep.
SWEEP_FILES = ("runs.csv",)
#: Figure formats a run can write.
FIGURE_FORMATS = ("png", "pdf", "svg")


def prepare_folder(
    path: str | Path,
    *,
    overwrite: bool = False,
    markers: Sequence[str] = RUN_FILES,
    allow_existing: bool = False,
    remedy: str = "choose another --out, or pass --overwrite to replace it",
) -> Path:
    """Check that ``path`` can receive a run's results (it is created when they are written).

    Parameters
    ----------
    path : path
        The output folder.
    overwrite : bool
        Accept a folder that already holds results (they are replaced when the
        new ones are written).
    markers : sequence of str
        File names that mean "this folder holds results".
    allow_existing : bool
        Accept existing results without ``overwrite`` (a sweep's ``resume``).
    remedy : str
        What the refusal tells the caller to do (the CLI's flags by default).

    Returns
    -------
    pathlib.Path
        The folder.

    Raises
    ------
    OutputError
        If ``path`` is a file, cannot be created or written, or holds results
        and neither ``overwrite`` nor ``allow_existing`` is set.
    """
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise OutputError(folder, "exists and is not a folder; choose another --out")
    found = [name for name in markers if (folder / name).exists()]
    if found and not (overwrite or allow_existing):
        raise OutputError(
            folder,
            f"already holds another run ({', '.join(found)}); {remedy}",
        )
    existing = folder
    while not existing.exists():  # the folder is created when the results are written
        existing = existing.parent
    if not existing.is_dir():
        raise OutputError(folder, f"cannot be created: {existing} is not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise OutputError(folder, f"cannot be written ({existing} is not writable)")
    return folder


def parse_formats(text: str) -> tuple[str, ...]:
    """Figure formats from ``"png,pdf"``; an unknown or empty entry is refused."""
    formats = tuple(part.strip().lower() for part in text.split(","))
    bad = [f for f in formats if f not in FIGURE_FORMATS]
    if not formats or bad:
        raise InputError(
            f"figure formats must be a comma-separated list of {', '.join(FIGURE_FORMATS)}; "
            f"got {text!r}"
        )
    return tuple(dict.fromkeys(formats))
