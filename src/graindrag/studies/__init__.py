"""The thesis's studies: plans of runs, their execution on Dask, analyses, figures, report.

* ``plan``: which scenarios each study runs, at each scale (tiny / small / thesis);
* ``sweep``: runs them (serially or on a Dask cluster), keyed by scenario digest, so
  a re-run skips finished runs and a killed sweep resumes;
* ``analysis``: steady-state detection, block averages, fits (pure functions);
* ``figures``: the matplotlib counterparts of the thesis's figures, named after them;
* ``report``: one HTML page setting our numbers beside the thesis's.
"""
