"""One exception family for telemanip: every error names the offending value."""


class TelemanipError(Exception):
    """Base class of every error telemanip raises on purpose."""


class ConfigurationError(TelemanipError, ValueError):
    """A parameter, option or input file is invalid (the message names it)."""


class UnreachableTargetError(TelemanipError, ValueError):
    """A target or scenario point lies outside what the arm can reach through the trocar."""


class PlantDivergenceError(TelemanipError, RuntimeError):
    """The simulated robot diverged (NaN, inf or runaway speed) or was sent a non-finite torque.

    Args:
        message: what diverged, where and when.
        trial: in a batch, the index of the trial that diverged (None for a single run).
    """

    def __init__(self, message: str, trial: int | None = None) -> None:
        super().__init__(message)
        self.trial = trial
