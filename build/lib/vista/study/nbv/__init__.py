"""The next-best-view study (paper Sec. V-A) as a library; `python -m experiments.nbv` runs it.

    from vista.study.configs import compose
    from vista.study.nbv import run, write_report
    data = run(compose("nbv", ["+preset=tiny", "method=[vista,random]"]), "outputs/nbv/try")
    print(write_report("outputs/nbv"))

Modules: config (checks, tags, resume key), views (pool, test views, initial views and points),
methods (the built-in methods' targets, NBVContext, GreedyBatch), trial (one method's phases),
results (results.json schema, per-run table and plot), study (`run`), report (aggregation and
paired statistics). The protocol and its decisions: docs/nbv.md.
"""

from vista.study.nbv.report import write_report
from vista.study.nbv.results import SCHEMA, validate_results
from vista.study.nbv.study import run

__all__ = ["SCHEMA", "run", "validate_results", "write_report"]
