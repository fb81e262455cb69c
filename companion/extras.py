"""Optional dependencies: which extra of ``homing`` brings which module, and the one-line
message a command prints when it needs one that is not installed (exit 2, like a bad flag).

The runtime (``pip install homing``) is what the companion flies with; ``homing detect``
needs OpenCV (``homing[detect]``), the simulator's plots matplotlib (``homing[sim]``) and
``homing bench --cluster`` Dask (``homing[cluster]``), the live view (``--foxglove``) the
Foxglove SDK (``homing[live]``).
"""

from __future__ import annotations

import importlib

EXTRAS: dict[str, str] = {"cv2": "detect", "matplotlib": "sim", "distributed": "cluster",
                          "dask": "cluster", "foxglove": "live"}
"""Top-level module -> the extra of ``homing`` that installs it."""


class MissingExtra(ImportError):  # noqa: N818 (named for what is missing, like ImportError)
    """A command needs an optional dependency that is not installed."""

    def __init__(self, module: str, extra: str, what: str | None = None) -> None:
        self.module = module
        self.extra = extra
        need = f"{what} needs" if what else "needs"
        super().__init__(f"{need} {module}, which is not installed: "
                         f"pip install 'homing[{extra}]'", name=module)


def extra_for(exc: ImportError) -> MissingExtra | None:
    """The :class:`MissingExtra` an import error means, or None if the module is not an
    optional dependency's (then it is a broken install or a bug, and must not be hidden)."""
    if not isinstance(exc, ModuleNotFoundError):
        return None
    name = (exc.name or "").split(".")[0]
    extra = EXTRAS.get(name)
    return None if extra is None else MissingExtra(name, extra)


def require(module: str, what: str | None = None) -> None:
    """Import ``module`` now (before a command starts its work) or raise
    :class:`MissingExtra` naming the extra that installs it."""
    top = module.split(".", maxsplit=1)[0]
    try:
        importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if (exc.name or "").split(".")[0] != top:
            raise  # the module is there but one of its own imports is not: show it
        raise MissingExtra(top, EXTRAS[top], what) from exc
    # Any other ImportError (a shared library missing under cv2) propagates as it is: the
    # package is installed, and "pip install" would not help.
