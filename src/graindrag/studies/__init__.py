"""The studies: sweeps of drag runs, their analyses, figures and reports.

Each study is one module that declares itself (``STUDIES``, a tuple of ``base.Study``)
and one line of ``registry.MODULES``; the CLI and the sweep find it by name
(``registry.get``, ``registry.runs``, ``registry.write_report``).  Below the studies, the
framework they share:

* ``plan``: ``Run``, ``BedShape``, the material variants, the bed rules per scale and the
  run builders;
* ``sweep``: runs them (serially or on a Dask cluster), keyed by scenario digest, so
  a re-run skips finished runs and a killed sweep resumes;
* ``collect``: a study folder read back;
* ``analysis``, ``added_mass``: steady-state detection, fits, ensembles, the added mass
  (pure functions);
* ``report``: the one report framework (template, figure helper, ``summary.json``);
  ``beds``: the bed studies' shared summary head and settling section.
"""
