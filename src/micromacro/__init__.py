"""micromacro: macroscopic elastic constants of particle models by periodic homogenization.

Pipeline (data flows one way; each stage is a subpackage)::

    Packing  ->  LinkNetwork  ->  stiffness system  ->  D_e  ->  elastic constants
    generate/, io/   core/network     core/stiffness       core/solver/   core/elastic
                                                                 -> studies/, calibration/

``core/`` is the model (packing, neighbour search, links and link rules, assembly,
solver backends, constants, :func:`homogenize`); ``generate/`` makes packings
(:func:`pack`, size distributions, quality report); ``io/`` reads and writes them;
``studies/`` runs parameter sweeps on Dask; ``calibration/`` solves the inverse problem;
``io/``, ``studies/``, ``plotting/`` and ``cli/`` sit on top and are never imported by the
core (tests/test_layering.py). Single-file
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

from __future__ import annotations

from typing import TYPE_CHECKING

from micromacro._lazy import lazy_names
from micromacro._version import __version__
from micromacro.errors import IllConditionedError, InputError, SingularNetworkError

if TYPE_CHECKING:
    from micromacro.calibration import calibrate
    from micromacro.core.cell import Cell
    from micromacro.core.homogenization import Homogenization, Homogenizer, homogenize
    from micromacro.core.network import LinkNetwork, links
    from micromacro.core.packing import Packing
    from micromacro.generate.compaction import pack
    from micromacro.generate.quality import quality_report
    from micromacro.io import read_packing, write_packing
    from micromacro.studies import load_study, run_study

#: public name -> the module (relative to this package) that defines it. Every stage
#: loads on first use, so ``import micromacro`` and the CLI start without NumPy, SciPy,
#: Numba, Dask or pandas (tests/test_startup.py).
_LAZY = {
    "Cell": "core.cell",
    "Packing": "core.packing",
    "read_packing": "io",
    "write_packing": "io",
    "LinkNetwork": "core.network",
    "links": "core.network",
    "Homogenization": "core.homogenization",
    "Homogenizer": "core.homogenization",
    "homogenize": "core.homogenization",
    "pack": "generate.compaction",
    "quality_report": "generate.quality",
    "load_study": "studies",
    "run_study": "studies",
    "calibrate": "calibration",
}

__all__ = [
    "__version__",
    "InputError",
    "SingularNetworkError",
    "IllConditionedError",
    "Cell",
    "Packing",
    "read_packing",
    "write_packing",
    "LinkNetwork",
    "links",
    "Homogenization",
    "Homogenizer",
    "homogenize",
    "pack",
    "quality_report",
    "load_study",
    "run_study",
    "calibrate",
]


__getattr__, __dir__ = lazy_names(__name__, globals(), _LAZY)
