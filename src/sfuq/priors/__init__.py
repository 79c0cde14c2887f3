"""Prior distributions of the model parameters, read from ``priors/*.toml`` files.

A prior file holds one table per parameter, keyed by the :class:`sfuq.params.Params` field name::

    [structural_fraction]
    dist = "uniform"
    low = 0.06
    high = 0.14
    unit = "-"
    source = "Hill & Petersen (1992), Table 12.1.I: flown stages"
    note = "optional free text"

``dist`` is one of :data:`DISTRIBUTIONS` (a class per family, :mod:`sfuq.priors.families`) and
takes exactly the arguments listed there; ``unit``
must be the unit of the parameter in :data:`sfuq.params.PARAMETERS` (so ``pump_pressure_rise`` is
in bar, everything else SI) and ``source`` cites where the range comes from. Parameters that the
file does not name keep their nominal values. Loading checks everything and raises
:class:`sfuq.errors.InputFileError` naming the file, the parameter and the problem, including a
distribution whose support leaves the physical domain of the parameter.

Every distribution is a frozen :mod:`scipy.stats` distribution, so that samplers map points of
the unit hypercube to parameter values through its inverse CDF (``ppf``).

Priors are independent unless the file has an optional ``[correlation]`` table::

    [correlation]
    method = "spearman"    # rank correlations (or "kendall"), realized through a Gaussian copula
    pairs = [["isp_lower", "pump_pressure_rise", 0.5],
             ["structural_fraction", "stage_reliability", 0.3]]
    source = "optional citation"
    note = "optional free text"

Each pair names two sampled parameters and their rank correlation in (-1, 1); pairs not listed
are uncorrelated. The dependence is a Gaussian copula (:mod:`sfuq.priors.copula`): every
marginal stays exactly the prior above, and the copula's Pearson correlation of the normal scores is
r = 2 sin(pi rho / 6) for Spearman's rho, r = sin(pi tau / 2) for Kendall's tau (exact for
continuous marginals; rounding an integer parameter adds ties and lowers its rank correlation a
little). The resulting matrix must be positive definite; otherwise the error says which pairs to
relax. ``pairs = []`` states independence explicitly. The table is read as a whole and checked
against the final set of priors, so that a file built on another can replace it as a unit.

Scenarios: a prior file may build on another::

    extends = "default.toml"           # relative to this file
    description = "isp_lower known to 340-360 s"

    [isp_lower]                        # no dist: change single keys of the extended table
    low = 340.0
    note = "a scenario: kerosene engines at least as good as the RD-180"

    [drag_coefficient]                 # with dist: replace the whole table
    dist = "fixed"
    value = 0.3
    unit = "-"
    source = "a scenario"

A table with ``dist`` replaces the extended file's table of that parameter; a table without
it changes only the keys it gives (the parameter must be in the extended file). A
``[correlation]`` table replaces the extended one as a whole. Without a ``description`` the
file is described as extending the other (so that a report never shows the extended file's
description for another scenario). Files may extend files that extend others; a cycle is
refused. The same changes can be given without a file, as overrides
(``sfuq run --set isp_lower.low=340``; :func:`parse_overrides`): ``NAME.KEY=VALUE`` changes one
key of a parameter's table, ``NAME=VALUE`` fixes the parameter at that value. The resolved
priors remember the chain of files (:attr:`PriorSet.chain`), the overrides and which file set
each parameter (:attr:`PriorSet.origins`); :meth:`PriorSet.resolved` is the whole resolved file
as data, which :func:`parse_priors` turns back into the same priors.

The package: :mod:`~sfuq.priors.families` (one class per distribution family and their
registry), :mod:`~sfuq.priors.priorset` (:class:`Prior`, :class:`PriorSet`, reading the tables of
a file), :mod:`~sfuq.priors.correlation` (the ``[correlation]`` table),
:mod:`~sfuq.priors.copula` (the Gaussian copula) and :mod:`~sfuq.priors.files` (files,
``extends`` and overrides). Everything public is re-exported here.
"""


from .copula import (
    MIN_EIGENVALUE,
    GaussianCopula,
    iman_conover,
    kendall_to_pearson,
    pearson_to_kendall,
    pearson_to_spearman,
    spearman_to_pearson,
)
from .correlation import CORRELATION_KEYS, CORRELATION_METHODS, CorrelationSpec, parse_correlation
from .families import (
    DISTRIBUTIONS,
    BoundedFamily,
    Family,
    check_args,
    family,
    freeze,
    register,
    support,
    unregister,
)
from .files import MAX_EXTENDS, apply_overrides, load_priors, parse_overrides, resolve_prior_file
from .priorset import META_KEYS, TOP_LEVEL_KEYS, Prior, PriorSet, parse_prior, parse_priors

__all__ = [
    "CORRELATION_KEYS",
    "CORRELATION_METHODS",
    "CorrelationSpec",
    "DISTRIBUTIONS",
    "BoundedFamily",
    "DistributionSpec",
    "Family",
    "GaussianCopula",
    "MAX_EXTENDS",
    "META_KEYS",
    "MIN_EIGENVALUE",
    "Prior",
    "PriorSet",
    "TOP_LEVEL_KEYS",
    "apply_overrides",
    "check_args",
    "family",
    "freeze",
    "iman_conover",
    "kendall_to_pearson",
    "load_priors",
    "parse_correlation",
    "parse_overrides",
    "parse_prior",
    "parse_priors",
    "pearson_to_kendall",
    "pearson_to_spearman",
    "register",
    "resolve_prior_file",
    "spearman_to_pearson",
    "support",
    "unregister",
]

DistributionSpec = Family
"""The former name of :class:`Family` (an entry of :data:`DISTRIBUTIONS`: ``name``, ``args``,
``description``)."""

# The key lists under their former names, which the documentation's tests still read.
_META_KEYS = META_KEYS
_TOP_LEVEL_KEYS = TOP_LEVEL_KEYS
_CORRELATION_KEYS = CORRELATION_KEYS
