# Aggregation of next-best-view results: python -m experiments.report DIR (or dir=DIR)
defaults:
  - override hydra/job_logging: stdout   # console only: the default's file handler creates report.log in the cwd
  - _self_

dir: null                 # folder holding results.json files (any depth)
out: null                 # where report.md and report_psnr.png go (null: dir)
treatment: vista          # the method whose paired differences against every other are reported
interval: t               # t (Student's t over seeds) | bootstrap (percentile, seeded)
level: 0.95               # confidence level of the intervals

hydra:                    # a report writes nothing of Hydra's own: no run directory, no log file
  output_subdir: null
  run:
    dir: .
  job:
    chdir: false
