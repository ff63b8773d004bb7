"""Exceptions raised by micromacro for bad input.

Every error a user can cause raises :class:`InputError` (a ``ValueError``) with a
one-line message; the CLI prints that line and exits with status 2, never a traceback.
"""


class InputError(ValueError):
    """Bad user input: file, parameter or model that cannot be homogenized.

    The base class of every error a user can cause (a ``ValueError``); its message is one
    line, which the CLI prints before exiting with status 2.

    See Also
    --------
    SingularNetworkError : a network that cannot carry load.
    IllConditionedError : a solve too ill-conditioned to trust.

    Examples
    --------
    >>> import micromacro as mm
    >>> try:
    ...     mm.Cell([1.0, 2.0])
    ... except mm.InputError as err:
    ...     print(err)
    cell must be 1 (cube), 3 (orthorhombic) or 9 numbers (cell vectors a, b, c), got 2
    """


class SingularNetworkError(InputError):
    """The link network cannot carry load in some direction (D_e singular).

    Raised by :func:`micromacro.homogenize` for a network without links, a singular D_e
    or (force-based link rules) a network without static equilibrium.

    See Also
    --------
    micromacro.homogenize : raises it when ``check`` is true.

    Examples
    --------
    A loose packing (φ = 0.3, no contacts) has no links at R_int/R = 1:

    >>> import micromacro as mm
    >>> loose = mm.pack(30, seed=1, fraction=0.3)
    >>> try:
    ...     mm.homogenize(mm.links(loose, rint_ratio=1.0))
    ... except mm.SingularNetworkError as err:
    ...     print(err)
    the network has no links (rint_ratio=1): use a larger rint_ratio or a denser packing
    """


class IllConditionedError(InputError):
    """The solve was too ill-conditioned to trust: D_e violates the affine bound (eq. 11).

    Raised by :func:`micromacro.homogenize` (with ``check=True``) when the computed D_e
    exceeds the affine (Voigt) bound of eq. 11, which no exact solution can.

    See Also
    --------
    micromacro.homogenize : raises it when ``check`` is true.

    Examples
    --------
    Both network errors are input errors, so one ``except`` catches every bad model:

    >>> import micromacro as mm
    >>> issubclass(mm.IllConditionedError, mm.InputError)
    True
    >>> issubclass(mm.SingularNetworkError, mm.InputError)
    True
    """
