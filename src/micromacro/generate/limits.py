"""The protocols of :func:`micromacro.generate.compaction.pack` and the fractions they reach.

Plain constants without imports: ``micromacro pack``'s parser shows them in its help
(without loading pydantic or Numba); :mod:`.options` checks ``fraction`` against them.
"""

__all__ = ["REACHABLE", "REACHABLE_PSD"]

#: highest target fraction each protocol can stop at (its quench jams above ≈ 0.64);
#: its keys are the protocols
REACHABLE = {"jam": 0.645}
#: highest target fraction accepted with a grading (``psd``): polydisperse spheres jam
#: higher (0.644 for radii 0.7–1.3, ≈ 0.668 for 0.5–2.0, more for wide gradings), so only
#: the crystal bound applies up front; a quench that jams before F is an InputError
REACHABLE_PSD = 0.74
