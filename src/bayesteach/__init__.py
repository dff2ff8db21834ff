"""bayesteach: learn a task from ambiguous human signals by Bayesian inference."""

__version__ = "0.1.0"
