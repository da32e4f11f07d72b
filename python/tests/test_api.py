"""The Python API: the issue's example, results equal to the CLI's, errors, progress, the GIL."""

import json
import threading
import time

import numpy as np
import pytest

import sinew
from conftest import run_cli, strip_times


def test_the_model_and_the_motion_come_with_names_and_units():
    model = sinew.load_model("gait2392")
    assert len(model.coordinates) == 23 and len(model.muscles) == 92
    assert model.coordinates[0] == "pelvis_tilt" and "soleus_r" in model.muscles
    assert 70 < model.mass < 80
    motion = sinew.open_motion("walk", model=model)
    assert 2.8 < motion.duration < 2.9
    t, q = motion.sample(100.0)
    assert q.shape == (len(t), 23) and q.dtype == np.float64
    assert abs(t[-1] - motion.duration) < 1e-9
    # pelvis_tx moves forward about a metre per second in the walk.
    tx = q[:, motion.coordinates.index("pelvis_tx")]
    assert 0.8 < (tx[-1] - tx[0]) / motion.duration < 1.6


def test_the_issues_example_equals_sinew_transform(tmp_path):
    model = sinew.load_model("gait2392")
    motion = sinew.open_motion("walk", model=model)
    result = sinew.transform(motion, conditions={"strength": {"right_leg": 0.2}}, window=(0, 1.6))
    result.save(tmp_path / "limp.mot")
    report = result.report
    assert [p["name"] for p in report["passes"]] == ["first pass", "second pass"]
    assert report["conditions"]["strength"] == [["right_leg", 0.2]]
    assert result.verdict in ("feasible", "not_converged", "not_feasible")
    cli = run_cli(
        "transform", "--motion", "walk", "--window", "0,1.6", "--strength", "right_leg=0.2",
        "--out", str(tmp_path / "cli.mot"), "--report", str(tmp_path / "cli.json"),
    )
    assert cli.returncode == 0, cli.stderr
    assert (tmp_path / "limp.mot").read_bytes() == (tmp_path / "cli.mot").read_bytes()
    cli_report = json.loads((tmp_path / "cli.json").read_text())
    assert strip_times(cli_report) == strip_times(report)
    # The result as arrays: the window's 1.6 s (its duration is a variable of the optimization).
    t, q = result.sample(60.0)
    assert abs(t[-1] - result.duration) < 1e-9 and abs(result.duration - 1.6) < 0.08 and q.shape[1] == 23


def test_errors_are_sinew_errors_with_the_clis_message(tmp_path):
    with pytest.raises(sinew.SinewError, match="no_such_clip.bvh"):
        sinew.open_motion("no_such_clip.bvh")
    cli = run_cli("transform", "--motion", "no_such_clip.bvh", "--out", str(tmp_path / "x.mot"))
    assert cli.returncode != 0
    with pytest.raises(sinew.SinewError) as e:
        sinew.open_motion("no_such_clip.bvh")
    assert str(e.value) in cli.stderr
    motion = sinew.open_motion("walk")
    with pytest.raises(sinew.SinewError, match="strenght"):
        sinew.transform(motion, conditions={"strenght": {"right_leg": 0.2}})
    with pytest.raises(sinew.SinewError, match="gravity.tilt"):
        sinew.transform(motion, conditions={"gravity": {"tilt": {"degrees": 95}}})
    with pytest.raises(sinew.SinewError, match="settings.rate"):
        sinew.transform(motion, settings={"rate": 0})
    with pytest.raises(sinew.SinewError, match="unknown field `rte`"):
        sinew.transform(motion, settings={"rte": 30})
    with pytest.raises(sinew.SinewError, match="right_lg"):
        sinew.static_optimization(motion, strength={"right_lg": 0.5})


def test_progress_is_reported_and_can_cancel():
    motion = sinew.open_motion("walk", window=(0.2, 0.9))
    seen = []

    def progress(pass_index, name, iteration, j, total):
        seen.append((pass_index, name, iteration, j, total))

    # Five iterations do not converge: said as a Python warning naming the pass.
    with pytest.warns(UserWarning, match="first pass: not converged after 5 iterations"):
        result = sinew.transform(motion, settings={"rate": 30, "iterations": 5}, progress=progress)
    assert seen and seen[0][1] == "first pass" and all(np.isfinite(s[3]) for s in seen)
    assert max(s[2] for s in seen) == result.report["passes"][0]["iterations"]
    # Returning False cancels: the best iterate so far, status Cancelled.
    result = sinew.transform(motion, settings={"rate": 30, "iterations": 50}, progress=lambda *a: False)
    assert result.verdict == "failed" and result.report["passes"][0]["status"] == "cancelled"
    # An exception in the callback stops the run and is raised.
    def boom(*a):
        raise RuntimeError("from the callback")

    with pytest.raises(RuntimeError, match="from the callback"):
        sinew.transform(motion, settings={"rate": 30, "iterations": 50}, progress=boom)


def test_the_gil_is_released_while_computing():
    motion = sinew.open_motion("walk")
    ticks = []
    done = threading.Event()

    def work():
        sinew.transform(motion, window=(0.0, 1.6))
        done.set()

    worker = threading.Thread(target=work)
    start = time.perf_counter()
    worker.start()
    while not done.is_set():
        ticks.append(time.perf_counter())
        time.sleep(0.001)
    worker.join()
    elapsed = time.perf_counter() - start
    # The main thread kept running: ticks all along (were the GIL held, there would be a few).
    assert elapsed > 0.3 and len(ticks) > 0.3 * elapsed / 0.001 / 3, (elapsed, len(ticks))


def test_static_optimization_returns_arrays_with_names():
    motion = sinew.open_motion("walk")
    so = sinew.static_optimization(motion, rate=60.0)
    t, f, a, r = so["time"], so["forces"], so["activations"], so["residuals"]
    assert f.shape == (len(t), len(so["force_names"])) and r.shape == (len(t), 23)
    assert so["force_names"][:92] == sinew.load_model("gait2392").muscles
    assert np.all(np.isfinite(f)) and np.all(a[:, :92] >= -1e-9) and np.all(a[:, :92] <= 1 + 1e-9)
    # Peak soleus force in the walk: hundreds of newtons to a few kN.
    soleus = f[:, so["force_names"].index("soleus_r")]
    assert 300 < soleus.max() < 7000
    # A weak right soleus carries less.
    weak = sinew.static_optimization(motion, strength={"soleus_r": 0.3}, rate=60.0)
    assert weak["forces"][:, so["force_names"].index("soleus_r")].max() < soleus.max()


def test_a_motion_from_numpy_arrays_transforms_like_the_file_it_came_from():
    walk = sinew.open_motion("walk")
    t, q = walk.sample(100.0)
    mine = sinew.motion_from_arrays(t, q, name="my_walk")
    assert abs(mine.duration - walk.duration) < 1e-9 and mine.coordinates == walk.coordinates
    t2, q2 = mine.sample(100.0)
    assert np.max(np.abs(q2 - q)) < 0.01  # the refit follows the samples (rad, m)
    settings = {"rate": 30, "iterations": 20}
    a = sinew.transform(walk, window=(0.2, 1.0), settings=settings)
    b = sinew.transform(mine, window=(0.2, 1.0), settings=settings)
    _, qa = a.sample(50.0)
    _, qb = b.sample(50.0)
    knee = walk.coordinates.index("knee_angle_r")
    n = min(len(qa), len(qb))
    assert np.degrees(np.max(np.abs(qa[:n, knee] - qb[:n, knee]))) < 3.0
    so = sinew.static_optimization(mine, rate=60.0)
    assert so["forces"].shape[0] > 100 and np.all(np.isfinite(so["forces"]))
    with pytest.raises(sinew.SinewError, match="shape"):
        sinew.motion_from_arrays(t, q[:, :5])
    with pytest.raises(sinew.SinewError, match="increasing"):
        sinew.motion_from_arrays(t[::-1].copy(), q)


def test_keep_optimizing_goes_on_from_the_last_iterate():
    motion = sinew.open_motion("walk", window=(0.4, 1.4))
    settings = {"rate": 40, "iterations": 3}
    with pytest.warns(UserWarning, match="not converged"):
        stopped = sinew.transform(motion, conditions={"strength": {"right_leg": 0.5}}, settings=settings)
    last = stopped.report["passes"][-1]
    assert last["name"] == "second pass" and last["status"] == "max_iterations"
    seen = []
    more = stopped.keep_optimizing(iterations=400, progress=lambda *a: seen.append(a))
    passes = more.report["passes"]
    # The first pass is kept as it was; the second starts where it stopped and converges lower.
    assert [p["name"] for p in passes] == ["first pass", "second pass"]
    kept, before = passes[0], stopped.report["passes"][0]
    assert all(kept[k] == before[k] for k in ("iterations", "status", "before", "after", "j_history"))
    # (its residual is measured again on the window, from the same iterate: to rounding)
    assert abs(kept["residual"]["rms"] - before["residual"]["rms"]) <= 1e-12 * before["residual"]["rms"]
    assert seen[0][2] == 0 and abs(seen[0][4] - last["after"]["total"]) <= 1e-9 * last["after"]["total"]
    assert passes[1]["status"] == "converged" and passes[1]["after"]["total"] < last["after"]["total"]
    # Repetitions are refused by name.
    reps = {
        "strength": {"right_leg": 0.5},
        "repetitions": {"count": 2, "rest": 1.0, "model": "three_compartment", "fatigability": 10.0},
    }
    with pytest.warns(UserWarning):
        stopped_reps = sinew.transform(motion, conditions=reps, settings={"rate": 40, "iterations": 2})
    with pytest.raises(sinew.SinewError, match="repetitions"):
        stopped_reps.keep_optimizing()
