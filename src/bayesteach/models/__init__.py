"""Task models: what hypotheses exist and how signals depend on them."""

from ..registry import Registry
from .base import LearnedTask, describe_task
from .progress import Progress, ProgressMoment, ProgressParams, ProgressRest
from .woodward2009 import Woodward2009, Woodward2009Params

__all__ = [
    "DEFAULT_MODEL", "MODELS", "LearnedTask", "Progress", "ProgressMoment", "ProgressParams",
    "ProgressRest", "Woodward2009", "Woodward2009Params", "describe_task",
]

#: models by name: ``MODELS["progress"].for_balls(3)``
MODELS: Registry[type] = Registry("model", {"progress": Progress,
                                             "progress-moment": ProgressMoment,
                                             "progress-rest": ProgressRest,
                                             "woodward2009": Woodward2009})

#: the model every command uses unless told otherwise: ``progress`` whose teacher may reward
#: the target as the robot gets there or once it has come to rest there (docs/progress-model.md,
#: section 7: chosen on the teachers written blind to the model)
DEFAULT_MODEL = "progress-rest"
