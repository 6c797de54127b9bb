"""The results layer: what the jobs write and the verdict and the report read.

Between the jobs (``isocert.jobs``, which write results.json, analysis.json,
certificate.json, stress.json) and their readers (``isocert.evidence.verdict``,
``isocert.report``): the JSON Schemas (``schemas``), reading and validating a file
(``io``: every error names the file, the key path and the command that re-makes it) and a
results folder (``folder``), and typed, frozen views of the files (``analysis``) so that
readers use attributes with units in their names, not string keys. No simulation, no
rendering, no verdict here.
"""
