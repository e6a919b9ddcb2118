"""Whether the optional CommonRoad packages (the ``[commonroad]`` extra) are there."""

from __future__ import annotations

from importlib.util import find_spec

INSTALL_HINT = "pip install -e '.[commonroad]'"
PACKAGES = ("commonroad_rp", "commonroad", "commonroad_dc", "commonroad_clcs")  # import names


class CommonRoadMissingError(ImportError):
    """The CommonRoad packages the reactive planner needs are not installed (or do not import)."""


def missing_packages() -> tuple[str, ...]:
    """The import names of :data:`PACKAGES` that are not installed, without importing any
    (importing ``commonroad_rp`` takes seconds)."""
    return tuple(name for name in PACKAGES if find_spec(name) is None)


def require_commonroad() -> None:
    """Import the reactive planner's packages; raises :class:`CommonRoadMissingError` naming
    what to install when one is missing or does not import."""
    try:
        import commonroad_dc.pycrcc  # noqa: F401
        import commonroad_rp.reactive_planner  # noqa: F401
    except ImportError as err:
        raise CommonRoadMissingError(
            f"the reactive planner needs the CommonRoad packages ({err}): {INSTALL_HINT}"
        ) from None
