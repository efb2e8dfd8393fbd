"""The closed-loop object-search study (paper Sec. V-B, Table I) as a library;
`python -m experiments.explore` runs it.

    from vista.study.explore import compose, make_episode, run, write_report
    cfg = compose(["+preset=tiny", "method=[vista,random]"])
    result = make_episode(cfg, "vista").run()        # one configured episode (or step() it)
    records = run(cfg, "outputs/explore/try")        # every selected method into a run directory
    print(write_report("outputs/explore"))           # SR / TTR / SPL over every results.json below

Modules: study (configs, `make_episode`, `run`: one run directory, resume), results (the
episode record's schema, results.json, its table), report (aggregation, paired McNemar, the
perception breakdown), plots (trajectory.png, perception.png, sr.png). The episode itself is
vista.explore; the protocol and its decisions are in docs/explore.md.
"""

from vista.study.explore.report import write_report
from vista.study.explore.results import (
    EPISODE_SCHEMA,
    SCHEMA,
    Results,
    episode_table,
    read_episodes,
    validate_episode,
    validate_results,
)
from vista.study.explore.study import compose, config_root, episode_config, make_episode, make_scene_of, run

__all__ = [
    "EPISODE_SCHEMA",
    "SCHEMA",
    "Results",
    "compose",
    "config_root",
    "episode_config",
    "episode_table",
    "make_episode",
    "make_scene_of",
    "read_episodes",
    "run",
    "validate_episode",
    "validate_results",
    "write_report",
]
