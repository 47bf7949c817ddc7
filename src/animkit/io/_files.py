"""Reading input files: one place that turns OS errors into the library's ParseError."""

from __future__ import annotations

import os
from os import PathLike

from ..errors import ParseError


def read_bytes(path: str | PathLike[str]) -> bytes:
    """The file's contents; a missing or unreadable file raises :class:`ParseError`."""
    spath = os.fspath(path)
    try:
        with open(spath, "rb") as fh:
            return fh.read()
    except OSError as exc:
        raise ParseError(f"cannot read file: {exc.strerror or exc}", spath) from None


def stem(path: str | None, default: str = "") -> str:
    """The file name without folder and extension."""
    return os.path.splitext(os.path.basename(path))[0] if path else default
