"""Variable types: the shared names under which state distances are compared.

Maxima are taken per variable type, so two behaviors can only be compared on a
variable if they call it by the same name. A :class:`Vocabulary` pins the names a
deployment uses, so that a typo (``distance`` for ``distance_m``) is an error
instead of a variable that silently never has a rival.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

from .errors import ConfigError, UnknownVariableError

__all__ = ["STANDARD_VARIABLES", "Vocabulary"]

#: The variable types of the paper's experiments, with their units.
STANDARD_VARIABLES: Mapping[str, str] = {
    "distance_m": "Euclidean distance to the goal position, metres",
    "yaw_rad": "absolute change in heading needed to face the goal, radians",
    "time_to_start_s": "time left until the goal must start, max(0, t_start - t), seconds",
    "pan_rad": "pan angle the camera must still sweep, radians",
    "pan_error_rad": "absolute pan error of a tracked blob from the image centre, radians",
    "tilt_rad": "tilt the camera must still move, radians",
    "grip_m": "distance from the gripper paddles to the object to grasp, metres",
}

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class Vocabulary:
    """The set of variable types a deployment accepts.

    ``Vocabulary.standard()`` holds :data:`STANDARD_VARIABLES`; ``extended`` adds a
    deployment's own. ``open=True`` accepts any well-formed name (for quick
    experiments; deployments should list their names).
    """

    names: frozenset[str] = field(default_factory=lambda: frozenset(STANDARD_VARIABLES))
    open: bool = False

    def __post_init__(self) -> None:
        for name in self.names:
            if not _NAME.match(name):
                raise ConfigError(
                    f"variable type {name!r} is not a valid name: use letters, digits and _,"
                    " starting with a letter (for example 'distance_m')"
                )

    @classmethod
    def standard(cls) -> Vocabulary:
        """The paper's variable types (:data:`STANDARD_VARIABLES`)."""
        return cls()

    def extended(self, names: Iterable[str]) -> Vocabulary:
        """This vocabulary plus ``names``."""
        return Vocabulary(self.names | frozenset(names), self.open)

    def check(self, behavior: str, name: str) -> None:
        """Raise :class:`UnknownVariableError` unless ``name`` is in the vocabulary."""
        if name in self.names:
            return
        if self.open and _NAME.match(name):
            return
        known = ", ".join(sorted(self.names))
        raise UnknownVariableError(
            behavior,
            f"unknown variable type {name!r}; known types are: {known}."
            " Fix the name, or add it to the deployment's vocabulary",
        )
