"""vista.study.resume / results / provenance: which trials a rerun keeps, atomic files, code versions."""

from __future__ import annotations

import json
import subprocess

import pytest

from tests.helpers import REPO
from vista.study import results as study_results
from vista.study.provenance import code_version, git_state, short, source_hash
from vista.study.resume import plan_resume

CODE = {"version": "0.1.0", "commit": "a" * 40, "dirty": False, "source": "s1"}
PROTOCOL = {"seed": 0, "protocol": {"iterations": 10}}


def _previous(code=CODE, protocol=PROTOCOL, complete=("vista", "random")):
    trials = [{"method": m, "params": {"p": 1}, "complete": m in complete} for m in ("vista", "random")]
    doc = {"protocol": protocol, "trials": trials}
    if code is not None:
        doc["code"] = code
    return doc


def test_plan_keeps_finished_trials_of_the_same_code_protocol_and_parameters():
    params = {"vista": {"p": 1}, "random": {"p": 1}}
    plan = plan_resume(_previous(), protocol=PROTOCOL, code=CODE, params=params)
    assert [t["method"] for t in plan.keep] == ["vista", "random"] and plan.nothing_to_do
    plan = plan_resume(_previous(complete=("vista",)), protocol=PROTOCOL, code=CODE, params=params)
    assert plan.rerun == {"random": "not finished"}
    plan = plan_resume(_previous(), protocol=PROTOCOL, code=CODE, params={"vista": {"p": 2}, "random": {"p": 1}})
    assert plan.rerun == {"vista": "its parameters changed"} and [t["method"] for t in plan.keep] == ["random"]
    plan = plan_resume(_previous(), protocol={"seed": 1}, code=CODE, params=params)
    assert set(plan.rerun.values()) == {"the shared protocol changed"} and not plan.keep
    assert plan_resume(None, protocol=PROTOCOL, code=CODE, params=params).rerun == {m: "no earlier result" for m in params}
    assert set(plan_resume(_previous(), protocol=PROTOCOL, code=CODE, params=params, force=True).rerun.values()) == {"force=true"}


def test_other_code_is_stale_unless_ignored_and_legacy_is_never_kept():
    params = {"vista": {"p": 1}}
    other = dict(CODE, commit="b" * 40, source="s2")
    plan = plan_resume(_previous(), protocol=PROTOCOL, code=other, params=params)
    assert plan.rerun["vista"].startswith("the code changed (aaaaaaa -> bbbbbbb")
    kept = plan_resume(_previous(), protocol=PROTOCOL, code=other, params=params, ignore_code=True)
    assert kept.nothing_to_do
    assert kept.keep[0]["code"] == CODE  # it names the code that ran it, not the rerun's
    again = plan_resume({"code": other, "protocol": PROTOCOL, "trials": kept.keep}, protocol=PROTOCOL,
                        code=dict(CODE, source="s3"), params=params, ignore_code=True)
    assert again.keep[0]["code"] == CODE  # kept twice: still the first code
    same = plan_resume(_previous(), protocol=PROTOCOL, code=CODE, params=params)
    assert "code" not in same.keep[0]
    # A different commit with the same source (a commit of results or docs only) keeps the trial.
    assert plan_resume(_previous(), protocol=PROTOCOL, code=dict(CODE, commit="c" * 40), params=params).nothing_to_do
    legacy = plan_resume(_previous(code=None), protocol=PROTOCOL, code=CODE, params=params, ignore_code=True)
    assert legacy.rerun["vista"].startswith("legacy results")


def test_another_schema_version_is_never_kept():
    params = {"vista": {"p": 1}}
    old = dict(_previous(), schema="study/1")
    assert plan_resume(old, protocol=PROTOCOL, code=CODE, params=params).nothing_to_do  # no schema asked: kept
    for ignore in (False, True):
        plan = plan_resume(old, protocol=PROTOCOL, code=CODE, params=params, schema="study/2", ignore_code=ignore)
        assert plan.rerun == {"vista": "results of schema 'study/1', not 'study/2': rerun"} and not plan.keep
    same = plan_resume(dict(_previous(), schema="study/2"), protocol=PROTOCOL, code=CODE, params=params,
                       schema="study/2")
    assert same.nothing_to_do


def test_results_files_are_replaced_whole_and_bad_ones_read_as_absent(tmp_path, caplog):
    path = tmp_path / "results.json"
    study_results.write_json(path, {"a": 1})
    with pytest.raises(TypeError):
        study_results.write_json(path, {"a": object()})  # fails before anything is written
    assert json.loads(path.read_text()) == {"a": 1} and [p.name for p in tmp_path.iterdir()] == ["results.json"]
    path.write_text('{"a": ')
    before = study_results.unreadable_files
    with caplog.at_level("WARNING"):
        assert study_results.load_json(path) is None
    assert study_results.unreadable_files == before + 1 and "unreadable" in caplog.text
    assert study_results.load_json(tmp_path / "absent.json") is None
    assert study_results.code_of({"code": CODE}) == CODE and study_results.code_of({}) is None


def test_code_version_names_the_checkout_and_hashes_the_sources(tmp_path):
    code = code_version()
    assert set(code) == {"version", "commit", "dirty", "source"} and len(code["source"]) == 64
    # The hash follows file contents and names, nothing else.
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "a.py").write_text("x = 1\n")
    (tmp_path / "pkg" / "notes.md").write_text("ignored")
    first = source_hash({"pkg": tmp_path / "pkg"})
    (tmp_path / "pkg" / "notes.md").write_text("still ignored")
    assert source_hash({"pkg": tmp_path / "pkg"}) == first
    (tmp_path / "pkg" / "a.py").write_text("x = 2\n")
    assert source_hash({"pkg": tmp_path / "pkg"}) != first
    # Outside a git checkout there is no commit.
    assert git_state({"vista": tmp_path / "pkg" / "vista", "configs": tmp_path}) == (None, None)
    inside = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=REPO)
    if inside.returncode == 0:
        assert code["commit"] == inside.stdout.strip()
    assert short(code).startswith((code["commit"] or "v")[:7]) and short(None) == "legacy"
    assert short({"version": "0.1.0", "commit": None, "source": "abcdef123"}) == "v0.1.0 src abcdef1"


def test_committed_legacy_results_are_read_and_never_kept():
    # The paper-sized sweep's files (schema vista.nbv/1, no "code") as the lead's resume meets them.
    from vista.study.nbv.results import validate_results

    files = sorted((REPO / "docs" / "nbv_paper_h100").rglob("results.json"))
    if not files:
        pytest.skip("no committed legacy sweep under docs/nbv_paper_h100")
    for path in files[:3]:
        previous = study_results.load_json(path)
        validate_results(previous)
        assert study_results.code_of(previous) is None
        methods = [t["method"] for t in previous["trials"]]
        plan = plan_resume(previous, protocol=previous["protocol"], code=CODE, params={m: {} for m in methods}, ignore_code=True)
        assert not plan.keep and all(why.startswith("legacy results") for why in plan.rerun.values())
