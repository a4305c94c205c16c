"""The exceptions of flypar.

Every error the package raises on purpose derives from :class:`FlyparError`, so
a caller can catch them all at once, and each message names the culprit.
"""

from __future__ import annotations


class FlyparError(Exception):
    """Base class of every error raised by flypar on purpose."""

    def __reduce__(self):
        # Pickled with the arguments it was made from (errors cross process pools).
        return type(self), getattr(self, "_arguments", self.args)


class ParameterError(FlyparError, ValueError):
    """A robot parameter is missing, unknown, of the wrong type or physically impossible.

    Attributes
    ----------
    field : str
        Name of the offending parameter (``"file"`` for a file-level problem).
    value : object
        The offending value.
    """

    def __init__(self, field: str, value: object, reason: str) -> None:
        self._arguments = (field, value, reason)
        self.field = field
        self.value = value
        self.reason = reason
        super().__init__(f"parameter {field!r} = {value!r}: {reason}")


class ResourceError(FlyparError, FileNotFoundError):
    """A file the package needs (the hector quadrotor of example-robot-data, a URDF) is missing."""


class ModelMismatchError(FlyparError, ValueError):
    """A URDF file does not describe the robot of the given parameters."""


class OutputError(FlyparError, OSError):
    """An output folder cannot be written, or holds another run's results.

    Attributes
    ----------
    path : str
        The offending path.
    """

    def __init__(self, path: object, reason: str) -> None:
        self._arguments = (path, reason)
        self.path = str(path)
        super().__init__(f"output {self.path}: {reason}")


class SchedulerError(FlyparError, ConnectionError):
    """A Dask scheduler cannot be reached."""


class EngineError(FlyparError, RuntimeError):
    """The compiled engine (``engine="compiled"``) is not built, or was built against
    another Pinocchio than the one installed; the message says how to build it."""


class InputError(FlyparError, ValueError):
    """An array passed to a public function has the wrong shape or holds NaN or inf."""


class SingularityError(FlyparError, ArithmeticError):
    """A configuration is too close to a Type-2 singularity (the two links aligned)."""


class SimulationError(FlyparError, RuntimeError):
    """A simulation cannot go on (NaN state, loop opened, divergence); says when and why.

    Attributes
    ----------
    time : float or None
        Simulated time (s) at which it happened.
    """

    def __init__(self, message: str, time: float | None = None) -> None:
        self._arguments = (message, time)
        self.time = time
        prefix = "" if time is None else f"t = {time:.4f} s: "
        super().__init__(prefix + message)


class TrajectoryError(FlyparError, ValueError):
    """A desired trajectory is unsafe: near a Type-2 singularity, or the drones would collide.

    The message starts with the time (``t = 4.680 s: …``); ``message`` says what happens
    there, without the time again.

    Attributes
    ----------
    time : float
        The first time (s) along the trajectory where it happens.
    value : float
        The offending value (|sin q21|, or the distance between the drones in m).
    """

    def __init__(self, message: str, time: float, value: float) -> None:
        self._arguments = (message, time, value)
        self.time = time
        self.value = value
        super().__init__(f"t = {time:.3f} s: {message}")


class DivergenceError(SimulationError):
    """A closed-loop run diverged and was stopped; ``result`` holds the log up to then.

    Attributes
    ----------
    reason : str
        ``"nan"``, ``"loop_residual"``, ``"tracking_error"`` or ``"singularity"``.
    result : flypar.Result or None
        The run up to the last complete tick, with ``summary["diverged"]`` set.
    """

    def __init__(self, message: str, time: float, reason: str, result=None) -> None:
        self.reason = reason
        self.result = result
        super().__init__(message, time)
        self._arguments = (message, time, reason, result)
