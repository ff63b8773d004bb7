"""Parameter studies: resumable sweeps of packings × R_int/R × k_S/k_N on Dask.

A study file (TOML) names one or more *sweeps*; each sweep is a grid of particle
numbers ``N``, interaction radii ``rint_ratio`` = R_int/R and stiffness ratios
``ks_kn`` = k_S/k_N, repeated over ``seeds`` packings per point::

    [study]
    name = "quick"

    [defaults]                 # inherited by every [[sweep]] (all optional)
    seeds = 2                  # a count (seeds 0..n-1) or a list of seeds
    radius = 1.0
    packing = { protocol = "jam" }      # keyword options of micromacro.pack
    homogenize = { solver = "auto" }    # keyword options of micromacro.homogenize

    [[sweep]]
    name = "size"              # unique; used by the figures and in the tables
    figures = ["fig2", "fig3"] # default: fig2+fig3 if several N, fig5..fig9 if several ks_kn
    N = [50, 100, 200]
    rint_ratio = [1.6]
    ks_kn = [0.2, 1.0]         # a list (inf allowed: the limit k_N = 0) ...

    [[sweep]]
    name = "ks"
    N = [1000]
    rint_ratio = [1.05, 1.3, 1.6]
    ks_kn = { start = 0.01, stop = 100, num = 17, zero = true, infinity = true }  # ... or a log range

The model axes ``psd`` (a grading of :mod:`micromacro.generate.psd`, ``"none"`` = equal
spheres), ``area`` and ``link_rule`` (:mod:`micromacro.core.rules`) go in ``[defaults]``
or a ``[[sweep]]``, each a value or a list (a grid axis like ``rint_ratio``)::

    psd = "fuller:1,4"                  # or ["none", "uniform:0.3"]; sieve:FILE is read
    link_rule = ["paper", "yade-cpm"]   # from the study file's folder
    area = "min"

The ``network`` axis (issue 25, :func:`micromacro.core.network.links`) is ``"cutoff"``
(the default: links within R_int, a point per ``rint_ratio``), ``"voronoi"`` or
``"laguerre"`` (the lattice models: one link per facet of the periodic tessellation,
area = facet area, link rules ``facet`` or ``oofem-lattice``; no R_int, so **one** point
per packing, link rule and ``ks_kn``, with ``rint_ratio`` empty in the tables; a sweep
of tessellation networks only may omit ``rint_ratio``). ``min_area`` (a number in
[0, 1), default 0) drops the tessellation networks' facets below that fraction of the
mean facet area; it is refused by a sweep without a tessellation network::

    network = ["cutoff", "voronoi", "laguerre"]
    link_rule = ["paper", "oofem-lattice"]   # each network takes the rules that fit it
    min_area = 0.01                           # voronoi/laguerre only

They are columns of the tables (``network``, ``min_area``: 0 for the cutoff network) and
parts of the store keys only where not at their defaults (:mod:`.axes`), so a study
without them keeps its keys. ``micromacro calibrate --from OUT --network voronoi``
calibrates from a study's rows of that network (:mod:`micromacro.calibration`).

``ks_kn = 0`` is run as k_N = 1, k_S = 0; ``ks_kn = inf`` as k_N = 0, k_S = 1 (then E and
G are in units of k_S, column ``units``); otherwise k_N = 1, k_S = ks_kn. Every sweep
is checked before any work starts: the cell of the smallest N must hold a grading's
largest sphere, estimated at packing fraction :data:`PHI_MAX` (any R_int fits: a narrower
cell links pairs at several images, :func:`micromacro.core.network.links`).

Work is split in two kinds of task: a *packing* task per (N, seed, radius, packing
options), and a *link* task per (packing, network, rint_ratio, rules) that builds the link network
once and homogenizes it for every missing ``ks_kn`` of that pair. Tasks exchange only
small dicts and file paths; workers read packings from the store. Tasks run longest
first; a link task estimated to take far longer than the others (R_int/R = 5: ≈ 35 s
per point) is split into chunks of its ``ks_kn`` list so that the workers stay busy
(each chunk rebuilds the network, which costs < 1 % of one of its solves there).
Workers are single-threaded (BLAS/OpenMP/Numba limited to one thread per worker).

Result store (inside the output folder)::

    OUT/store/packings/<key>.txt    packing (micromacro text format) + <key>.json (its stats
                                    and the SHA-256 of the .txt)
    OUT/store/results/<key>.json    one point: a flat record, or a failure with its error

Keys are SHA-256 hashes of every input of the stage plus the code version
(:func:`code_version`). Each file is written once, atomically (temporary name, then
rename), by the worker the moment it is computed, so a killed study loses at most the
points in flight; running it again computes only what is missing. A point that fails
with :class:`~micromacro.errors.InputError` (e.g. a singular network) is stored as a
failure and not retried (``retry_failed=True`` retries it); any other error (a lost
worker, a full disk, a bug, a packing missing or damaged in the store) is stored as a
transient failure and retried next time. What is read back is verified: a damaged
result counts as missing, a packing that does not match its hash is regenerated (with a
warning). An output folder holding a *different* study is refused (``force=True``).

Tables written into the output folder: ``results.csv`` and ``results.parquet`` (one row
per packing × network × rint_ratio × ks_kn, failures included with ``status`` and
``error``), ``summary.csv`` (mean, standard deviation and 95 % confidence half-width over
seeds per (N, the model axes, rint_ratio, ks_kn, options)), ``failures.csv``, ``study.json`` (the resolved
study) and ``run.json`` (counts, times, peak worker memory).

Modules, in the order of a run: :mod:`.spec` (the TOML schema, :func:`load_study`),
:mod:`.locate` (file:line of a key, for error messages), :mod:`.axes` (psd, network,
area, link_rule, moment ratios, min_area), :mod:`.checks` (options,
cell size, memory, study size: before any work), :mod:`.plan` (points, keys, tasks,
load balance), :mod:`.store` (atomic JSON, verified packings), :mod:`.tasks` (what
the workers run), :mod:`.executors` (Dask, synchronous), :mod:`.run` (:func:`run_study`
and its console summary), :mod:`.tables` (results and summary tables; statistics by
:func:`micromacro.stats.summarize`).

The core never imports plotting; :mod:`micromacro.plotting.study` reads these files.
"""

from micromacro._version import __version__ as __version__
from micromacro.provenance import code_version
from micromacro.studies.checks import PHI_MAX
from micromacro.studies.checks import min_particles as min_particles
from micromacro.studies.run import run_study
from micromacro.studies.spec import ResolvedSweep as ResolvedSweep
from micromacro.studies.spec import StudySpec, load_study, parse_study
from micromacro.studies.spec import Sweep as Sweep
from micromacro.studies.tables import RESULT_COLUMNS, build_tables

__all__ = [
    "StudySpec",
    "load_study",
    "parse_study",
    "run_study",
    "code_version",
    "build_tables",
    "PHI_MAX",
    "RESULT_COLUMNS",
]
