"""Control-system names to classes: the one place that lists them."""

from __future__ import annotations

from controllers.cartesian import CartesianSystem
from controllers.errors import UnknownSystemError
from controllers.point_and_go import PointAndGo, PointAndGoVelocity
from controllers.settings import ControlSettings
from controllers.system import MODES, ControlSystem

SYSTEMS: dict[str, type[ControlSystem]] = {
    system.name: system for system in (CartesianSystem, PointAndGo, PointAndGoVelocity)
}
SYSTEM_NAMES: tuple[str, ...] = tuple(SYSTEMS)


def make_system(
    name: str, settings: ControlSettings | None = None, modes: tuple[str, ...] = MODES
) -> ControlSystem:
    """A control system by name, reset at the home pose; ``modes`` restricts it (ablations)."""
    try:
        system_type = SYSTEMS[name]
    except KeyError:
        raise UnknownSystemError(name, SYSTEM_NAMES) from None
    return system_type(settings, modes)
