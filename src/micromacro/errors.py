"""Exceptions raised by micromacro for bad input.

Every error a user can cause raises :class:`InputError` (a ``ValueError``) with a
one-line message; the CLI prints that line and exits with status 2, never a traceback.
"""


class InputError(ValueError):
    """Bad user input: file, parameter or model that cannot be homogenized."""


class SingularNetworkError(InputError):
    """The link network cannot carry load in some direction (D_e singular)."""


class IllConditionedError(InputError):
    """The solve was too ill-conditioned to trust: D_e violates the affine bound (eq. 11)."""
