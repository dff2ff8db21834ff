"""Task models: what hypotheses exist and how signals depend on them."""

from ..registry import Registry
from .woodward2009 import LearnedTask, Woodward2009, Woodward2009Params

__all__ = ["DEFAULT_MODEL", "MODELS", "LearnedTask", "Woodward2009", "Woodward2009Params"]

#: models by name: ``MODELS["woodward2009"](params)``
MODELS: Registry[type] = Registry("model", {"woodward2009": Woodward2009})

#: the model every command uses unless told otherwise
DEFAULT_MODEL = "woodward2009"
