"""Estimators that know nothing of studies, runs, results directories or reports.

The layer below :mod:`sfuq.analyses` (and the runs' designs): functions and small classes on
plain arrays and tables, each with its statistical reference in the docstring.

* :mod:`sfuq.stats.intervals` - order-statistic intervals, censored and bootstrap quantiles,
  binomial proportions, replicate (randomized QMC) intervals, value checks;
* :mod:`sfuq.stats.sketch` - mergeable log-bucket histograms and pair sums;
* :mod:`sfuq.stats.nonfinite` - the one reader of the non-finite rule ("error", "clip:<v>");
* :mod:`sfuq.stats.sobol` - Sobol' indices and their convergence (a SALib wrapper);
* :mod:`sfuq.stats.shapley` - Shapley effects under dependent priors (design and estimator);
* :mod:`sfuq.stats.modelform` - the share of the variance a discrete model choice explains
  (paired design, law of total variance, bootstrap interval);
* :mod:`sfuq.stats.delta` - SALib's delta of one parameter, bit for bit, compiled;
* :mod:`sfuq.stats.sobol_sums` - the bootstrap sums of SALib's Sobol' estimators, compiled.

These modules import numpy, scipy, pandas, SALib (numba: :mod:`sfuq.stats.delta`,
:mod:`sfuq.stats.sobol_sums`) and, where an estimator needs a distribution or a design,
:mod:`sfuq.priors`, :mod:`sfuq.priors.copula` and :mod:`sfuq.sampling`; never a module that
reads a study, a run or a report. Units are those of the values passed in.
"""
