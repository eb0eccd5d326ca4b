"""distarch: behavior-based robot control with mutex auctions.

An implementation of Towle and Nicolescu's distributed architecture: goals link to
behaviors; behaviors report state distances and counters; each actuator's mutex
auctions it, every cycle, to the behavior with the highest activation level.

This package's top level is the pure core (no I/O); the distributed runtime lives
in :mod:`distarch.runtime` and the process entry points in :mod:`distarch.hosts`.
"""

from .activation import (
    CANNOT_ESTIMATE,
    Activation,
    Counter,
    CounterSpec,
    compute_activation,
    maxima_of,
    merge_maxima,
)
from .auction import DENIAL, AuctionResult, Bid, MutexAuction, Reason, Request, select_winner
from .behavior import AbstractBehavior, Behavior, Snapshot
from .commands import Command, Rejection, RejectReason, gate, select_offered
from .cycle import CycleMachine, Phase, PhaseError
from .engine import ActMode, CycleResult, Engine, EngineStatistics, MaximaMode, exchange_maxima
from .errors import (
    BehaviorError,
    ConfigError,
    DistarchError,
    InvalidRequestError,
    UnknownVariableError,
)
from .goals import BehaviorFault, DiscoveryRule, Goal, GoalEvent, GoalEventKind, GoalSet
from .variables import STANDARD_VARIABLES, Vocabulary

__version__ = "0.1.0"

__all__ = [
    "CANNOT_ESTIMATE",
    "DENIAL",
    "STANDARD_VARIABLES",
    "AbstractBehavior",
    "ActMode",
    "Activation",
    "AuctionResult",
    "Behavior",
    "BehaviorError",
    "BehaviorFault",
    "Bid",
    "Command",
    "ConfigError",
    "Counter",
    "CounterSpec",
    "CycleMachine",
    "CycleResult",
    "DiscoveryRule",
    "DistarchError",
    "Engine",
    "EngineStatistics",
    "Goal",
    "GoalEvent",
    "GoalEventKind",
    "GoalSet",
    "InvalidRequestError",
    "MaximaMode",
    "MutexAuction",
    "Phase",
    "PhaseError",
    "Reason",
    "RejectReason",
    "Rejection",
    "Request",
    "Snapshot",
    "UnknownVariableError",
    "Vocabulary",
    "__version__",
    "compute_activation",
    "exchange_maxima",
    "gate",
    "maxima_of",
    "merge_maxima",
    "select_offered",
    "select_winner",
]
