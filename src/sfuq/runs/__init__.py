"""Run kinds: what one kind of run of a study evaluates, one module per kind.

A run kind's module holds the sample matrix its rows are drawn from (its design) and the layout
of those rows, so that the engine can evaluate them in chunks and the analyses can find a row
again: :mod:`sfuq.runs.frontier` for the ``frontier`` run (grids of two parameters, the others
nominal or drawn from the priors). The other run kinds' designs are still in :mod:`sfuq.runner`,
:mod:`sfuq.planetrun` and :mod:`sfuq.analyses.shapley`; they are to move here, each with its
study-table schema and the columns it stores.

The modules of this package import the model's parameters, the priors, the samplers and the
study's records; never the analyses or the report.
"""
