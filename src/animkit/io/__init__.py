"""File formats: :func:`load` and :func:`save` dispatch on the file extension.

Conversions between a file's conventions (units, up axis, Euler angles in degrees) and
animkit's (Y-up, quaternions) happen here and nowhere else.
"""

from __future__ import annotations

import os
from os import PathLike
from typing import Any

from ..errors import AnimkitError, ParseError
from ..motion import Motion
from .bvh import read_bvh, write_bvh

__all__ = ["load", "read_bvh", "save", "write_bvh"]

BUILTIN_PREFIX = "builtin:"


def load(path: str | PathLike[str], **options: Any) -> Motion:
    """Load a file (or a built-in motion) by its extension.

    * ``.bvh``: :func:`animkit.io.bvh.read_bvh` (options ``position_mode``, ``scale``, ``up``).
    * ``.amc``: :func:`animkit.io.asf_amc.read_amc`; the skeleton is ``asf=`` or found beside
      it (``01.asf`` for ``01_01.amc``, or the only ``.asf`` in the folder).
    * ``.asf``: the skeleton alone, as a one-frame motion in its rest pose.
    * ``builtin:NAME``: a motion of the built-in character (``builtin:walk``, ...), see
      :func:`animkit.data.load_default`.

    Raises:
        ParseError: the file cannot be read (names the file, line and field).
    """
    spath = os.fspath(path)
    if spath.startswith(BUILTIN_PREFIX):
        from ..data import builtin_motion

        fps = options.pop("fps", 30.0)
        if options:
            raise TypeError(f"unexpected options for a built-in motion: {sorted(options)}")
        return builtin_motion(spath[len(BUILTIN_PREFIX) :], fps=fps)
    ext = os.path.splitext(spath)[1].lower()
    if ext == ".bvh":
        return read_bvh(spath, **options)
    if ext in (".amc", ".asf"):
        from .asf_amc import read_amc, read_asf_motion

        if ext == ".asf":
            return read_asf_motion(spath, **options)
        return read_amc(spath, **options)
    raise ParseError(
        f"unknown file type {ext or '(no extension)'!r}; animkit reads .bvh, .asf and .amc",
        spath,
    )


def save(obj: Any, path: str | PathLike[str], **options: Any) -> None:
    """Save ``obj`` by the extension of ``path`` (``.bvh``: a :class:`~animkit.Motion`).
    The write is atomic: on failure the previous file is left intact."""
    spath = os.fspath(path)
    ext = os.path.splitext(spath)[1].lower()
    if ext == ".bvh":
        if not isinstance(obj, Motion):
            raise AnimkitError(f"cannot save a {type(obj).__name__} as BVH; need a Motion")
        write_bvh(obj, spath, **options)
        return
    raise AnimkitError(f"cannot save to {ext or '(no extension)'!r}; animkit writes .bvh")
