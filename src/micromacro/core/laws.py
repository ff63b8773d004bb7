r"""The one link model: per link, the contact arms as vectors, the torque arms and β.

A link i→j with image shift k has the branch vector d = x_j + H k − x_i, the normal
n = d/L and a contact point c. Its **contact arms** are the vectors

.. math::

    r_i = c - x_i, \qquad r_j = c - (x_j + H k) = r_i - d,

and the relative displacement of the two rigid bodies at c, with the translation part
scaled by :math:`M_\beta = nn^T + \beta (I - nn^T)`, is

.. math::

    \Delta = M_\beta\,(u_j - u_i + G(Hk)\,E) + [r_i]_\times \varphi_i - [r_j]_\times \varphi_j

(:math:`[a]_\times b = a \times b`; :math:`\varphi \times r = -[r]_\times \varphi`), i.e. the
kinematic maps :math:`B_i = [-M_\beta,\ [r_i]_\times]`, :math:`B_j = [M_\beta,\ -[r_j]_\times]`.
The force :math:`f = W\Delta` acts on i at the **torque arm** t_i and −f on j at t_j:
:math:`T_i = [-I,\ [t_i]_\times]`, :math:`T_j = [I,\ -[t_j]_\times]`; K = Tᵀ W B. The
energy-based rules have β = 1 and t = r (T = B, K symmetric).

Each rule of :mod:`micromacro.core.rules` is one function here giving its arms from the
network; a contact point off the centre line (``LinkNetwork.contact``) is taken as it
is by the energy-based rules. The facet networks of the tessellations have their own
rules: ``facet`` (at the centroid) and ``oofem-lattice`` (the centroid moved along n to
the mid-plane). A new link geometry is one
function in :data:`LAWS`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from micromacro.core.rules import (
    FACET_RULES,
    LINK_RULES,
    RULES,
    Arms,
    check_network_rule,
    check_rule,
    link_arms,
)
from micromacro.core.stiffness import skew
from micromacro.errors import InputError

if TYPE_CHECKING:
    from micromacro.core.network import LinkNetwork

__all__ = [
    "LinkArms",
    "LAWS",
    "arms_of_network",
    "on_centre_line",
    "vector_maps",
    "along_n",
]


@dataclass(frozen=True, eq=False)
class LinkArms:
    """Per-link contact arms r_i, r_j, torque arms t_i, t_j (each (m, 3)) and β (m,).

    ``energy_based``: β = 1 and t = r for every link (K symmetric).
    """

    r_i: np.ndarray
    r_j: np.ndarray
    t_i: np.ndarray
    t_j: np.ndarray
    beta: np.ndarray
    energy_based: bool

    def take(self, sel: slice | np.ndarray) -> LinkArms:
        """The arms of the links ``sel``."""
        return LinkArms(
            self.r_i[sel],
            self.r_j[sel],
            self.t_i[sel],
            self.t_j[sel],
            self.beta[sel],
            self.energy_based,
        )


def _along_n(net: LinkNetwork, rule: str) -> LinkArms:
    """Arms along n from the scalar arms of :func:`micromacro.core.rules.link_arms`."""
    r = np.asarray(net.radii)
    return along_n(net.normal, link_arms(rule, net.length, r[net.i], r[net.j]))


def along_n(normal: np.ndarray, a: Arms) -> LinkArms:
    """The vector arms r_i = b_i n, r_j = −b_j n (t alike) of scalar :class:`Arms`."""
    n = np.asarray(normal, dtype=np.float64)
    return LinkArms(
        a.b_i[:, None] * n,
        -a.b_j[:, None] * n,
        a.t_i[:, None] * n,
        -a.t_j[:, None] * n,
        np.asarray(a.beta, dtype=np.float64),
        a.energy_based,
    )


def _explicit(net: LinkNetwork, rule: str) -> LinkArms:
    """Energy-based arms at the network's own contact points (β = 1, t = r)."""
    if not RULES[rule]:
        raise InputError(
            f"link rule {rule!r} places its contact on the centre line; a network with its "
            "own contact points (off the line) takes an energy-based rule (paper, gap)"
        )
    assert net.contact is not None
    r_i = np.asarray(net.contact, dtype=np.float64)
    r_j = r_i - net.d
    return LinkArms(r_i, r_j, r_i, r_j, np.ones(net.count), True)


def _facet(net: LinkNetwork, rule: str) -> LinkArms:
    """``facet``: energy-based arms at the facet centroid, r_i = c − x_i (β = 1, t = r)."""
    assert net.contact is not None
    r_i = np.asarray(net.contact, dtype=np.float64)
    r_j = r_i - net.d
    return LinkArms(r_i, r_j, r_i, r_j, np.ones(net.count), True)


def _oofem_lattice(net: LinkNetwork, rule: str) -> LinkArms:
    """``oofem-lattice``: the centroid's offset across the link, on the mid-plane.

    r_i = P_t (c − x_i) + (L/2) n, r_j = r_i − d (OOFEM ``lattice3d``; β = 1, t = r).
    """
    assert net.contact is not None
    c = np.asarray(net.contact, dtype=np.float64)
    n = net.normal
    along = 0.5 * net.length - np.einsum("md,md->m", c, n)
    r_i = c + along[:, None] * n
    r_j = r_i - net.d
    return LinkArms(r_i, r_j, r_i, r_j, np.ones(net.count), True)


def vector_maps(normal: np.ndarray, arms: LinkArms) -> tuple[np.ndarray, ...]:
    """(m, 3, 6) maps B_i, B_j, T_i, T_j and the (m, 3, 3) translation part M_β."""
    n = np.asarray(normal, dtype=np.float64)
    m = n.shape[0]
    nn = n[:, :, None] * n[:, None, :]
    eye = np.broadcast_to(np.eye(3), (m, 3, 3))
    M = nn + arms.beta[:, None, None] * (eye - nn)
    Bi = np.concatenate([-M, skew(arms.r_i)], axis=2)
    Bj = np.concatenate([M, -skew(arms.r_j)], axis=2)
    Ti = np.concatenate([-eye, skew(arms.t_i)], axis=2)
    Tj = np.concatenate([eye, -skew(arms.t_j)], axis=2)
    return Bi, Bj, Ti, Tj, M


#: link rule -> the function giving its arms (the rule dispatch, written once)
LAWS: dict[str, Callable[[LinkNetwork, str], LinkArms]] = dict.fromkeys(LINK_RULES, _along_n)
LAWS.update({"facet": _facet, "oofem-lattice": _oofem_lattice})


def arms_of_network(net: LinkNetwork, link_rule: str | None = None) -> LinkArms:
    """The :class:`LinkArms` of the network's links under ``link_rule`` (default: its own).

    Links with their own contact points (``net.contact``) keep them; the rules place
    theirs on the centre line otherwise.
    """
    rule = check_rule(link_rule or net.link_rule)[0]
    check_network_rule(net.network, rule)
    if net.contact is not None and rule not in FACET_RULES:
        return _explicit(net, rule)
    return LAWS[rule](net, rule)


def on_centre_line(net: LinkNetwork) -> bool:
    """True when every contact lies on the centre line (the closed-form assembly applies)."""
    return net.contact is None
