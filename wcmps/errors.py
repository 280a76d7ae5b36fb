"""Error types with one-line messages meant for the user, not a traceback."""


class SceneError(ValueError):
    """A scene file is invalid: the message names the key and the valid range."""


class SimulationError(RuntimeError):
    """A run stopped because it became unphysical (NaN, escape, over-compression).

    The message names the step, the simulated time and the cause.
    """
