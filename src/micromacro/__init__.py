"""micromacro: macroscopic elastic constants of particle models by periodic homogenization.

Pipeline (data flows one way; each stage is a subpackage)::

    Packing  ->  LinkNetwork  ->  stiffness system  ->  D_e  ->  elastic constants
    generate/, io/   core/network     core/stiffness       core/solver/   core/elastic
                                                                 -> studies/, calibration/

``core/`` is the model (packing, neighbour search, links and link rules, assembly,
solver backends, constants, :func:`homogenize`); ``generate/`` makes packings
(:func:`pack`, size distributions, quality report); ``io/`` reads and writes them;
``studies/`` runs parameter sweeps on Dask; ``calibration/`` solves the inverse problem;
``plotting/`` and ``cli/`` sit on top and are never imported by the core. Single-file
modules hold what every stage shares, one copy each: :mod:`micromacro.conventions`
(Voigt order, vocabulary, units), :mod:`micromacro.theory` (eq. 16–17),
:mod:`micromacro.stats`, :mod:`micromacro.provenance` (code hash of cache keys) and
:mod:`micromacro.util`.

Conventions, used everywhere (:mod:`micromacro.conventions`): Voigt order xx, yy, zz,
yz, zx, xy with engineering shear strains γ = 2ε; ``kn``, ``ks`` are the link stiffnesses
k_N, k_S of eq. (3–4); ``rint_ratio`` is R_int/R; ``ks_kn`` is k_S/k_N. Equation numbers
refer to Stránský, Jirásek & Šmilauer, "Macroscopic elastic properties of particle models".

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
