"""The viewer's sample apps, one module each.

Every module here that defines ``APP`` (a subclass of :class:`animkit.viewer.framework.App`)
is an app; ``ORDER`` (default 100) sorts them in the switcher. Adding an app is adding a
module.
"""

from __future__ import annotations

import importlib
import pkgutil


def discover() -> list[type]:
    """The app classes of this package, in their ``ORDER``."""
    found = []
    for info in pkgutil.iter_modules(__path__):
        mod = importlib.import_module(f"{__name__}.{info.name}")
        app = getattr(mod, "APP", None)
        if app is not None:
            found.append((getattr(mod, "ORDER", 100), info.name, app))
    return [a for _, _, a in sorted(found, key=lambda x: (x[0], x[1]))]
