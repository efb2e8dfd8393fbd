"""Which finished trials a rerun may keep: same protocol, same parameters, same code.

    from vista.study.resume import plan_resume
    plan = plan_resume(previous, protocol=key, code=code_version(), params={"vista": {...}, ...})
    plan.keep      # finished trials to copy as they are
    plan.rerun     # {trial id: why it runs again}

A trial is kept when the previous document was written by the same code (`code.source`, see
`vista.study.provenance`; `ignore_code=True` skips that test), with the same shared protocol
(everything every trial's numbers depend on) and the same parameters of its own (a method's
config), and it finished; a trial kept across a code change carries that code as its own `code`
field (the document's `code` is the rerun's). Legacy documents (no code version) are never kept: their keys predate
the current layout, so nothing can show they match. With `schema` given, a document of another
schema version is never kept either (its trials lack the current fields, even with
`ignore_code`). `force=True` reruns everything. The trial
id is the field named `trial_id` ("method" for the NBV study; an episode id for another study).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

from vista.study.provenance import short
from vista.study.results import code_of


def plain(value):
    """A JSON round trip: tuples become lists, so keys compare as they will after loading."""
    return json.loads(json.dumps(value))


@dataclass
class ResumePlan:
    keep: list[dict] = field(default_factory=list)
    rerun: dict[str, str] = field(default_factory=dict)

    @property
    def nothing_to_do(self) -> bool:
        return not self.rerun


def plan_resume(previous: dict | None, *, protocol: dict, code: dict, params: dict[str, dict], trial_id: str = "method",
                force: bool = False, ignore_code: bool = False, schema: str | None = None) -> ResumePlan:
    """Split the requested trials (`params`: id -> own parameters) into kept and rerun ones."""
    plan = ResumePlan()
    wanted = list(params)
    if previous is None:
        plan.rerun = {t: "no earlier result" for t in wanted}
        return plan
    old_code = code_of(previous)
    if force:
        common = "force=true"
    elif schema is not None and previous.get("schema") != schema:
        common = f"results of schema {previous.get('schema')!r}, not {schema!r}: rerun"
    elif old_code is None:
        common = "legacy results (no code version): rerun"
    elif not ignore_code and old_code.get("source") != code.get("source"):
        common = f"the code changed ({short(old_code)} -> {short(code)}; resume.ignore_code=true keeps it)"
    elif plain(previous.get("protocol")) != plain(protocol):
        common = "the shared protocol changed"
    else:
        common = None
    finished = {t.get(trial_id): t for t in previous.get("trials", []) if t.get("complete")}
    for name in wanted:
        if common is not None:
            plan.rerun[name] = common
        elif name not in finished:
            plan.rerun[name] = "not finished"
        elif plain(finished[name].get("params")) != plain(params[name]):
            plan.rerun[name] = "its parameters changed"
        elif old_code.get("source") != code.get("source"):
            # Kept across a code change (ignore_code): the trial names the code that ran it.
            plan.keep.append({"code": old_code, **finished[name]})
        else:
            plan.keep.append(finished[name])
    return plan
