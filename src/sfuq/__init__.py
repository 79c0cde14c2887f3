"""sfuq: Monte Carlo uncertainty quantification of the spacefaring envelope.

The physics is the coupled model of Som, "Multistage Rocket Optimization, Geophysics, and the
Spacefaring Envelope of Habitable Super-Earths" (IAU Symp. 404), as specified by docs/model.md.
Everything inside the package is SI; planet mass is in Earth masses and surface pressure in bar
only at the edges (API arguments, files, tables).

Imports
-------
Every module imports what it uses at its top, so its header says what it depends on; the
layers and the rule that a module imports only its own layer or lower ones are checked by the
test suite (``tests/test_layers.py``). A few imports are deferred into the function that needs
them, each for one of these reasons, and only these:

* the compiled kernel (``sfuq._kernel``, through ``sfuq.model`` and ``sfuq.envelope``: numba)
  stays out of the study parser and of the report: ``sfuq.runs.planets.evaluate_rows`` imports
  the model and the model forms (``sfuq.forms``), ``sfuq.runner`` (which ``sfuq.results``
  imports) imports the model, the envelope and the model forms in ``ceiling_search`` and
  ``evaluate_chunk``;
  ``sfuq.forms`` imports the optimal delta-v split (``sfuq.dvsplit``, compiled) only for the
  rows that use it; and the analyses that check stored
  results against the model (``sfuq.analyses.base``, ``sfuq.analyses.common``,
  ``sfuq.analyses.frontier``, ``sfuq.analyses.maps``, ``sfuq.analyses.model_form``,
  ``sfuq.analyses.planets``, ``sfuq.analyses.spread``) import it in the function that needs
  it;
  ``sfuq.analyses.regional`` imports the compiled delta estimator (``sfuq.stats.delta``,
  numba) in the tasks that run it, and ``sfuq.stats.sobol`` the compiled bootstrap sums
  (``sfuq.stats.sobol_sums``) in the analysis that adds them;
* one vehicle of ``sfuq solve`` runs the compiled kernel's own source in the interpreter
  (``sfuq._jit.interpreted``), without numba, whose import and start-up take far longer than
  that vehicle: ``sfuq.model`` imports the compiled kernel in ``kernel_module`` only, when
  the compiled code is asked for;
* the analyses package (and matplotlib, which its figures use) stays out of the study parser
  and of the readers that need no reduction: ``sfuq.study`` imports the analyses' options in
  ``analysis_options`` and ``_parse_analyses``, ``sfuq.storage`` the reductions' unpacking in
  ``load_npz``;
* the command line builds its parsers without the scientific stack (numpy, pandas, scipy,
  numba, matplotlib), so that ``sfuq --help``, ``sfuq COMMAND --help`` and argument errors are
  quick: ``sfuq.cli`` imports ``sfuq.commands.<name>_command`` by name, only the one of the
  command that runs (all of them for ``sfuq --help``), and every command module imports at its
  top only what builds its parser (``sfuq.conventions``, ``sfuq.errors``, ``sfuq.constants``),
  and what runs the command in the functions that run it: ``sfuq.commands.run_command`` the
  study parser, the priors, the plausibility warnings, the resume hint and the engine;
  ``sfuq.commands.solve_command`` the model (and, but for one vehicle of the budget model,
  the compiled kernel), the parameters,
  the geophysics, the staging, the plausibility warnings, and with ``--priors``
  the priors and the probabilities, the known-planets rules (``sfuq.runs.planets``) for
  ``--radius`` and the integrated ascent (``sfuq.ascent``) only for ``--ascent integrated``;
  ``sfuq.commands.report_command``,
  ``sfuq.commands.compare_command`` and ``sfuq.commands.priors_command`` the report, the
  comparison, the priors and the samplers; ``sfuq.commands.verify_command`` the integrity
  checks, the locks and the fingerprint; ``sfuq.commands.reproduce_command`` the paper's
  tables, and its figures (seaborn) only when it draws them. A command module that imported
  anything heavier at its top would fail ``tests/test_layers.py``, which builds every parser
  in a fresh process and looks at what it loaded.

Of the third-party packages, numba and pandas are deferred for the same reason: ``sfuq.model``
imports numba with the compiled kernel (above) and pandas in ``Solution.to_frame`` only, so
that one vehicle of ``sfuq solve`` loads the model and numpy, and neither numba (nor the scipy
that numba's start-up imports) nor pandas.
"""

__version__ = "0.1.0"
