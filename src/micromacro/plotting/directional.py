"""The directional Young's modulus E(n) of one homogenization, over all directions.

A figure of how anisotropic a packing's D_e is, independent of how the cell's axes lie
(eq. 26–29 measure along the axes only): a map of E(n)/E_iso over the sphere of
directions n (azimuth and elevation, E_iso of the isotropic projection), and E(n) in the
three coordinate planes against the isotropic fit. ``micromacro homogenize ... --plot
FILE``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from micromacro.core.elastic import directional_range, directional_young, isotropic_fit
from micromacro.errors import InputError
from micromacro.plotting.style import save, style, subplots

__all__ = ["directional_map", "plot_directional_young", "FORMATS"]

#: figure formats by extension
FORMATS = ("png", "pdf", "svg")


def directional_map(D: np.ndarray, n_az: int = 181, n_el: int = 91) -> dict[str, np.ndarray]:
    """E(n) on an azimuth × elevation grid (degrees), with its min, max and mean.

    Parameters
    ----------
    D : (6, 6) array_like
        D_e (Voigt order of :mod:`micromacro.conventions`).
    n_az, n_el : int
        Grid points in azimuth (−180…180°, from x towards y) and elevation (−90…90°).

    Returns
    -------
    dict
        ``azimuth`` (n_az,), ``elevation`` (n_el,), ``E`` (n_el, n_az); ``min``, ``max``
        and ``mean`` (the mean over the sphere, area-weighted).
    """
    az = np.linspace(-180.0, 180.0, n_az)
    el = np.linspace(-90.0, 90.0, n_el)
    A, B = np.meshgrid(np.radians(az), np.radians(el))
    n = np.stack([np.cos(B) * np.cos(A), np.cos(B) * np.sin(A), np.sin(B)], -1).reshape(-1, 3)
    E = np.asarray(directional_young(D, n)).reshape(B.shape)
    w = np.cos(B)
    return {
        "azimuth": az,
        "elevation": el,
        "E": E,
        "min": np.asarray(E.min()),
        "max": np.asarray(E.max()),
        "mean": np.asarray((E * w).sum() / w.sum()),
    }


def _planes(ax: Any, D: np.ndarray, E_iso: float) -> None:
    """E(θ)/E_iso in the xy, yz and zx planes (θ from the first axis of the plane towards
    the second; E(n) = E(−n), so 0–180° is all of it), with the isotropic fit at 1."""
    deg = np.linspace(0.0, 180.0, 181)
    t = np.radians(deg)
    c, s, z = np.cos(t), np.sin(t), np.zeros_like(t)
    for label, n in (("xy: x → y", (c, s, z)), ("yz: y → z", (z, c, s)), ("zx: z → x", (s, z, c))):
        ax.plot(deg, directional_young(D, np.column_stack(n)) / E_iso, label=label)
    ax.axhline(1.0, color="k", ls="--", lw=0.8, label="isotropic fit")
    ax.set(xlabel="angle in the plane (°)", ylabel=r"$E(\mathbf{n})\,/\,E_\mathrm{iso}$")
    ax.set_xlim(0, 180)
    ax.set_xticks(range(0, 181, 45))
    ax.set_title("in the coordinate planes", fontsize=9)
    ax.legend(fontsize=7)


def plot_directional_young(
    D: np.ndarray, path: str | Path, title: str = "", dpi: int = 200
) -> list[str]:
    """Draw E(n)/E_iso over the sphere and E in the coordinate planes; write ``path``.

    Parameters
    ----------
    D : (6, 6) array_like
        D_e.
    path : str or Path
        The figure; its extension (.png, .pdf, .svg) picks the format.
    title : str
        A first title line (e.g. the packing and the model).
    dpi : int
        Resolution of a PNG.

    Returns
    -------
    list of str
        The file written.

    Raises
    ------
    InputError
        An unknown extension, or a D_e with no stiffness along any direction (k_N = 0).

    Examples
    --------
    >>> import os, tempfile
    >>> import micromacro as mm
    >>> from micromacro.plotting import plot_directional_young
    >>> res = mm.homogenize(mm.links(mm.pack(50, seed=0), rint_ratio=1.5), kn=1.0, ks=0.2)
    >>> path = os.path.join(tempfile.mkdtemp(), "young.png")
    >>> plot_directional_young(res.D, path, title="50 spheres") == [path]
    True
    """
    path = Path(path)
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in FORMATS:
        raise InputError(f"{path}: figure format {fmt!r}; use .png, .pdf or .svg")
    D = np.asarray(D, dtype=np.float64)
    grid = directional_map(D)
    E_iso = float(isotropic_fit(D)["E"])
    if not float(grid["max"]) > 0.0:
        raise InputError(f"{path}: E(n) = 0 in every direction (k_N = 0): nothing to draw")
    with style():
        fig = _figure(grid, D, E_iso, title)
        return save(fig, path.with_suffix(""), [fmt], dpi)


def _figure(grid: dict, D: np.ndarray, E_iso: float, title: str) -> Any:
    """The two panels of :func:`plot_directional_young`."""
    fig, _ = subplots(1, 1, figsize=(7.2, 3.0))
    fig.clear()
    ax = fig.add_subplot(1, 2, 1)
    ratio = grid["E"] / E_iso
    spread = max(float(np.abs(ratio - 1.0).max()), 1e-6)
    mesh = ax.pcolormesh(
        grid["azimuth"],
        grid["elevation"],
        ratio,
        cmap="RdBu_r",
        vmin=1 - spread,
        vmax=1 + spread,
        shading="auto",
    )
    for name, (a, e) in {"x": (0, 0), "y": (90, 0)}.items():
        ax.plot(a, e, "k+", ms=6)
        ax.annotate(name, (a, e), xytext=(3, 3), textcoords="offset points", fontsize=7)
    ax.set(xlabel="azimuth (°, from x to y)", ylabel="elevation (°; ±90: ±z)", xlim=(-180, 180))
    ax.set_xticks(range(-180, 181, 90))
    ax.set_yticks(range(-90, 91, 45))
    ax.grid(False)
    ax.set_title(r"$E(\mathbf{n})\,/\,E_\mathrm{iso}$, all directions", fontsize=9)
    fig.colorbar(mesh, ax=ax, shrink=0.9)
    _planes(fig.add_subplot(1, 2, 2), D, E_iso)
    r = directional_range(D)  # the numbers homogenize prints
    lo, hi, mean = r["min"], r["max"], r["mean"]
    stats = (
        f"E(n): min {lo:.4g}, max {hi:.4g}, mean {mean:.4g}, isotropic fit {E_iso:.4g}; "
        f"(max − min)/mean = {(hi - lo) / mean:.2%}"
    )
    fig.suptitle(f"{title}\n{stats}" if title else stats, fontsize=9)
    return fig
