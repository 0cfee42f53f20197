"""Error hierarchy of pbrdf_fit.

Every error message follows one recipe: what failed, which name, the bad value, what is allowed,
and (where useful) what to do next.
"""

__all__ = ["PbrdfError", "ModelError", "ConfigError", "DataError", "FitError", "ExportRefused",
           "DataWarning"]


class PbrdfError(Exception):
    """Base class of every error raised deliberately by pbrdf_fit."""


class ModelError(PbrdfError, ValueError):
    """A model, preset, option, parameter or geometry is invalid."""


class ConfigError(PbrdfError, ValueError):
    """A run configuration is invalid."""


class DataError(PbrdfError, ValueError):
    """Input data (a file, a column, a row) is invalid."""


class FitError(PbrdfError, RuntimeError):
    """A fit could not be carried out or did not produce a usable result."""


class ExportRefused(PbrdfError):
    """A material failed its suitability tests, so it was not exported (``force`` overrides).

    Not a :class:`ModelError`: nothing is wrong with the model or the input, the material is
    simply not fit for a simulator. Callers that report "not exported" catch only this.
    """


class DataWarning(UserWarning):
    """Input data was accepted with a caveat: rows dropped under a documented policy (the message
    gives the count), or numbers that look like another unit than the stated one (zenith angles
    read in degrees that all fit in π/2: ``radians?``)."""
