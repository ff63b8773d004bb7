"""micromacro: macroscopic elastic constants of particle models by periodic homogenization.

Pipeline (data flows one way)::

    Packing  ->  LinkNetwork  ->  stiffness system  ->  D_e  ->  elastic constants
    (packing)    (network)        (stiffness)          (solver)  (elastic)

Conventions, used everywhere: Voigt order xx, yy, zz, yz, zx, xy with engineering
shear strains γ = 2ε; ``kn``, ``ks`` are the link stiffnesses k_N, k_S of eq. (3–4);
``rint_ratio`` is R_int/R; ``alpha`` or ``ks_kn`` is k_S/k_N. Equation numbers refer
to Stránský, Jirásek & Šmilauer, "Macroscopic elastic properties of particle models".

Three lines in a notebook::

    net = links(read_packing("pack.txt"), rint_ratio=1.6)
    res = homogenize(net, kn=1.0, ks=0.2)
    res.E_mean, res.nu_mean, res.D
"""

from micromacro._version import __version__
from micromacro.core.homogenization import Homogenization, Homogenizer, homogenize
from micromacro.core.network import LinkNetwork, links
from micromacro.core.packing import Packing, read_packing, write_packing
from micromacro.errors import InputError, SingularNetworkError

# Stages with heavy imports (Numba, Dask, matplotlib) load on first use.
_LAZY = {
    "pack": ("generate.compaction", "pack"),
    "quality_report": ("generate.quality", "quality_report"),
    "load_study": ("studies", "load_study"),
    "run_study": ("studies", "run_study"),
    "calibrate": ("calibration", "calibrate"),
}

__all__ = [
    "__version__",
    "InputError",
    "SingularNetworkError",
    "Packing",
    "read_packing",
    "write_packing",
    "LinkNetwork",
    "links",
    "Homogenization",
    "Homogenizer",
    "homogenize",
    *_LAZY,
]


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        return getattr(importlib.import_module(f".{module}", __name__), attr)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
