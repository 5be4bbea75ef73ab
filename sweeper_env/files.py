"""Output files the command lines write at the end of their work, checked before it starts."""

from __future__ import annotations

import os
from pathlib import Path

#: What matplotlib can save a figure as (by the file name's suffix).
PICTURE_SUFFIXES = (".png", ".pdf", ".svg", ".svgz", ".jpg", ".jpeg", ".eps", ".ps", ".tif", ".tiff", ".webp", ".pgf")


def output_file(path: str | os.PathLike, what: str, suffixes: tuple[str, ...] | None = None) -> Path:
    """``path`` as the file an option asks to write; a ValueError naming the option (``what``) where it could
    not be written once the work is done: a folder, a name without one of ``suffixes``, a folder that does
    not exist or is not writable."""
    p = Path(path)
    if p.is_dir():
        raise ValueError(f"{what} {path}: is a folder; give a file name")
    if suffixes and p.suffix.lower() not in suffixes:
        raise ValueError(f"{what} {path}: give a file name ending in one of {', '.join(suffixes)}")
    parent = p.parent
    if not parent.is_dir():
        raise ValueError(f"{what} {path}: the folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise ValueError(f"{what} {path}: the folder {parent} is not writable")
    return p
