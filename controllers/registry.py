"""Control-system names to classes: the one place that lists them."""

from __future__ import annotations

from controllers.cartesian import CartesianSystem
from controllers.errors import UnknownSystemError
from controllers.point_and_go import PointAndGo, PointAndGoVelocity
from controllers.scl.system import SCLSystem
from controllers.settings import ControlSettings
from controllers.system import MODES, ControlSystem

SYSTEMS: dict[str, type[ControlSystem]] = {
    system.name: system for system in (CartesianSystem, PointAndGo, PointAndGoVelocity, SCLSystem)
}
SYSTEM_NAMES: tuple[str, ...] = tuple(SYSTEMS)


def make_system(
    name: str,
    settings: ControlSettings | None = None,
    modes: tuple[str, ...] = MODES,
    scene: str | None = None,
) -> ControlSystem:
    """A control system by name, reset at the home pose, as it runs in ``scene`` (a
    scene's name: SCL takes that task's weights and runs only where it has them;
    the others are the same everywhere); ``modes`` restricts it (ablations)."""
    return _system_type(name).for_scene(settings, modes, scene)


def system_modes(name: str) -> tuple[str, ...]:
    """The modes a system has (SCL: its one; the others: translation and rotation)."""
    return _system_type(name).checked_modes(MODES)


def system_identity(name: str, scene: str | None) -> dict[str, str]:
    """What system ``name``'s commands in ``scene`` depend on besides its settings and
    modes, without building it (SCL: its weights' task and digest; the others: nothing)."""
    return _system_type(name).identity_in(scene)


def _system_type(name: str) -> type[ControlSystem]:
    try:
        return SYSTEMS[name]
    except KeyError:
        raise UnknownSystemError(name, SYSTEM_NAMES) from None
