"""What the studies share: results files, resume keys, code versions, statistics, tables, plots.

    vista.study.results     write_json / load_json: atomic results.json rewrites, tolerant reads
    vista.study.provenance  code_version(): package version, git commit + dirty flag, source hash
    vista.study.resume      plan_resume(previous, protocol=, code=, params=): which trials to keep
    vista.study.methods     methods as Hydra _target_s: MethodContext, method_configs, build_method
    vista.study.collect     collect_trials(root, validate=, key=): every results.json under a folder
    vista.study.stats       mean_std, t / bootstrap intervals, paired_difference, wilson_interval
    vista.study.tables      markdown_table, pm, interval
    vista.study.plots       mean_curves: a metric over training, mean +- std over seeds per panel
    vista.study.progress    Progress: a terminal bar and one line per finished trial
    vista.study.configs     config_dir, compose, group_options: the Hydra configs (checkout or wheel)
    vista.study.nbv         the next-best-view study itself (python -m experiments.nbv)
    vista.study.explore     the closed-loop object-search study (python -m experiments.explore)

Each study is a sub-package of the same shape (study: `run(cfg, out_dir)`, results: the schema
and results.json, report: aggregation, plots) with its own trial record, protocol key and
metrics; docs/study.md describes the contract.
"""
