"""sinew.batch: six clips x two conditions locally, on Ray and on Dask, with identical results."""

import json
import os
import pathlib
import time

import pytest

import sinew
import sinew.batch
from conftest import ROOT, require_shared, run_cli, strip_times

SIX = ROOT / "examples" / "batch" / "six_clips.json"


def outputs(folder: pathlib.Path):
    """Every motion's bytes and every report without its wall-clock figures."""
    motions = {p.name: p.read_bytes() for p in sorted(folder.glob("*.mot"))}
    reports = {
        p.name: strip_times(json.loads(p.read_text())) for p in sorted(folder.glob("*.report.json"))
    }
    return motions, reports


@pytest.fixture(scope="module")
def six_clips(tmp_path_factory):
    """The six clips x two conditions, run once per engine (2 workers each)."""
    require_shared()
    base = tmp_path_factory.mktemp("six")
    runs = {}
    for engine in ("local", "ray", "dask"):
        start = time.perf_counter()
        records = sinew.batch.run(SIX, base / engine, engine=engine, workers=2)
        runs[engine] = (records, time.perf_counter() - start)
        print(f"{engine}: {len(records)} items in {runs[engine][1]:.1f} s")
    return base, runs


def test_six_clips_by_two_conditions_run_on_every_engine(six_clips):
    base, runs = six_clips
    records, _ = runs["local"]
    assert len(records) == 12
    assert {r["status"] for r in records} == {"done"}
    assert [r["id"] for r in records][:2] == ["walk-base", "walk-weak_right_leg"]
    assert (base / "local" / "summary.csv").read_text().count("\n") == 13


@pytest.mark.parametrize("engine", ["ray", "dask"])
def test_ray_and_dask_give_the_local_results(six_clips, engine):
    base, runs = six_clips
    local_motions, local_reports = outputs(base / "local")
    motions, reports = outputs(base / engine)
    assert len(local_motions) == 12
    assert motions.keys() == local_motions.keys()
    for name in motions:
        assert motions[name] == local_motions[name], f"{engine}: {name} differs"
    assert reports == local_reports
    strip = lambda rs: [{k: v for k, v in r.items() if k != "seconds"} for r in rs]
    assert strip(runs[engine][0]) == strip(runs["local"][0])


def test_the_batch_equals_the_command_line(six_clips, tmp_path):
    base, _ = six_clips
    cli = run_cli("batch", str(SIX), "--out", str(tmp_path / "cli"), "--jobs", "2")
    assert cli.returncode == 0, cli.stderr
    assert outputs(tmp_path / "cli") == outputs(base / "local")


def test_a_finished_batch_resumes_in_no_time(six_clips):
    base, runs = six_clips
    start = time.perf_counter()
    records = sinew.batch.run(SIX, base / "dask", engine="dask", workers=1)
    assert {r["status"] for r in records} == {"skipped"}
    assert time.perf_counter() - start < runs["dask"][1]


def test_a_failed_item_is_recorded_and_the_batch_goes_on(tmp_path):
    manifest = tmp_path / "m.json"
    manifest.write_text(json.dumps([
        {"id": "ok", "motion": "walk", "window": [0.2, 0.9], "settings": {"rate": 30, "iterations": 5}},
        {"id": "bad", "motion": str(tmp_path / "no_such.bvh")},
    ]))
    for engine in ("local", "dask"):
        with pytest.warns(UserWarning, match="bad: failed"):
            records = sinew.batch.run(manifest, tmp_path / engine, engine=engine, workers=2)
        status = {r["id"]: r["status"] for r in records}
        assert status == {"ok": "done", "bad": "failed"}, records
        assert "no_such.bvh" in (tmp_path / engine / "bad.error.txt").read_text()
    with pytest.raises(sinew.SinewError, match="unknown field"):
        bad = tmp_path / "typo.json"
        bad.write_text(json.dumps([{"motion": "walk", "conditons": {}}]))
        sinew.batch.run(bad, tmp_path / "never")
    with pytest.raises(ValueError, match="engine"):
        sinew.batch.run(manifest, tmp_path / "x", engine="spark")
