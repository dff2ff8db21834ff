"""Generic inference over a :class:`TaskModel`: engines know nothing about balls."""

from ..registry import Registry
from .base import Engine
from .collapsed import CollapsedEngine
from .enumerate import DEFAULT_MEMORY_CAP, EnumerateEngine
from .errors import InconsistentEvidence, MemoryCapExceeded, TypeHistoryNotKept
from .particles import ParticleEngine
from .posterior import Posterior, Samples, entropy_bits
from .protocol import TaskModel

__all__ = [
    "ENGINES", "Engine", "CollapsedEngine", "EnumerateEngine", "DEFAULT_MEMORY_CAP",
    "InconsistentEvidence", "MemoryCapExceeded", "ParticleEngine", "Posterior", "Samples",
    "TaskModel", "TypeHistoryNotKept", "entropy_bits",
]

#: engines by name: ``ENGINES["collapsed"](model, start)``
ENGINES: Registry[type[Engine]] = Registry("engine", {
    "enumerate": EnumerateEngine,
    "collapsed": CollapsedEngine,
    "particles": ParticleEngine,
})
