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

from ._version import __version__
from .errors import InputError, SingularNetworkError
from .network import LinkNetwork, links
from .packing import Packing, read_packing, write_packing

__all__ = [
    "__version__", "InputError", "SingularNetworkError",
    "Packing", "read_packing", "write_packing", "LinkNetwork", "links",
]

try:  # stages that are built later; keep the package importable meanwhile
    from .homogenization import Homogenization, homogenize  # noqa: F401
    __all__ += ["Homogenization", "homogenize"]
except ImportError:  # pragma: no cover
    pass
