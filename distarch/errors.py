"""The errors distarch raises.

One small hierarchy, so that a caller can catch everything distarch raises with
``except DistarchError`` and still tell a bad file from a bad behavior. Every
message says what is wrong and what to fix.
"""

from __future__ import annotations

__all__ = [
    "BehaviorError",
    "ConfigError",
    "DistarchError",
    "InvalidRequestError",
    "UnknownVariableError",
]


class DistarchError(Exception):
    """Base class of every error distarch raises on purpose."""


class ConfigError(DistarchError):
    """A deployment, world or engine set-up that cannot work (names, links, files)."""


class InvalidRequestError(DistarchError):
    """A behavior reported a value the activation equation cannot take.

    Raised for a state distance that is negative (other than ``-1``, which means
    "cannot estimate"), NaN or infinite, for a counter with a negative count or a
    non-positive scale, and for an activation outside [0, 1].
    """

    def __init__(self, behavior: str, message: str) -> None:
        super().__init__(f"behavior {behavior!r}: {message}")
        self.behavior = behavior


class UnknownVariableError(InvalidRequestError):
    """A behavior used a variable type that is not in the deployment's vocabulary."""


class BehaviorError(DistarchError):
    """A behavior's own code raised while the engine ran one of its hooks."""

    def __init__(self, behavior: str, hook: str, error: BaseException) -> None:
        super().__init__(f"behavior {behavior!r} raised in {hook}(): {error!r}")
        self.behavior = behavior
        self.hook = hook
        self.error = error
