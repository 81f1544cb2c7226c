"""Every benchmark and maintenance program of scripts/bench/ runs on a tiny budget (its own small arguments, written
into a temporary folder) and prints or writes what it promises: its figure lines with numbers that agree with each
other and with the files it wrote. The figures themselves are not checked: on a tiny budget they measure start-up.
The benchmark logic stays in the programs; these tests only drive them."""

from __future__ import annotations

import importlib.util
import json
import re

import numpy as np
import pytest
from script_helpers import REPO, bench_programs, lines_starting, numbers, one_line, run_ok, run_script
from store_helpers import STORE_ATTRS
from worker_helpers import import_ray

from grasp_env.objects import OBJECT_SETS
from grasp_env.store import GraspDataset, TrialTable, write_dataset
from grasp_env.testing import random_scene_record

#: The programs each test below runs; a new program in scripts/bench/ needs a test of its tiny run.
TESTED = {
    "bench_collect.py",
    "bench_dataset.py",
    "bench_env.py",
    "bench_export.py",
    "bench_kinematics.py",
    "bench_learner.py",
    "bench_randomization.py",
    "bench_scene_size.py",
    "bench_workers.py",
    "build_ur10_urdf.py",
    "check_reference_grasps.py",
    "compare_box_methods.py",
    "mode_agreement.py",
    "validate_physics.py",
}
ALL_OBJECTS = list(OBJECT_SETS["all"])


def test_every_bench_program_has_a_tiny_run():
    assert {path.name for path in bench_programs()} == TESTED


def positive(text: str) -> list[float]:
    """The numbers of ``text``, asserting there are some and that each is > 0."""
    values = numbers(text)
    assert values and all(v > 0 for v in values), text
    return values


def not_negative(text: str) -> list[float]:
    """The numbers of ``text``, asserting there are some and that each is >= 0 (times printed so coarsely that a
    fast machine rounds them to 0)."""
    values = numbers(text)
    assert values and all(v >= 0 for v in values), text
    return values


# --- the collector and the worker pool ---------------------------------------------------------------------------
@pytest.mark.slow
def test_bench_collect_prints_its_figures_and_writes_its_stores(tmp_path):
    out = tmp_path / "out"
    stdout = run_ok(
        "bench_collect.py",
        "--objects",
        "bar",
        "--trials",
        "20",
        "--trials-per-scene",
        "5",
        "--image-size",
        "32",
        "--out-dir",
        str(out),
        cwd=tmp_path,
    )
    rates = re.search(
        r"^20 trials of bar: 1 worker ([\d.]+) s \(([\d.]+) trials/s\), "
        r"2 workers ([\d.]+) s \(([\d.]+) trials/s\)",
        stdout,
        re.MULTILINE,
    )
    assert rates and all(float(figure) > 0 for figure in rates.groups()[1::2]), stdout  # trials/s of 1 and 2 workers
    assert not_negative(one_line(stdout, "speed-up of 2 workers over 1:"))[2] > 0  # after the 2 and the 1
    positive(one_line(stdout, "projected 11 objects x 1000 trials"))
    positive(one_line(stdout, "bytes on disk per 1000 trials (bar):"))
    assert not_negative(one_line(stdout, "measured 1 objects x 20 trials on 2 workers"))[-1] > 0  # trials/s
    for name in ("one_w1", "one_w2", "one_w0", "full_w2"):
        with GraspDataset(out / f"{name}.h5") as ds:
            assert ds.num_trials == 20 and set(ds.object_names) == {"bar"}
    with GraspDataset(out / "full_w2.h5") as ds:
        successes = int(ds.trials().success.sum())
    ratio, wins, trials = numbers(one_line(stdout, "bar "))[:3]  # the per-object ratio of the run over all objects
    assert (wins, trials) == (successes, 20) and ratio == pytest.approx(successes / 20, abs=5e-4)


@pytest.mark.slow
def test_bench_collect_compares_with_a_baseline_grasp_env(tmp_path):
    """This checkout as its own baseline: each side measured in a fresh process with its own files."""
    out = tmp_path / "out"
    stdout = run_ok(
        "bench_collect.py",
        "--baseline",
        str(REPO),
        "--baseline-only",
        "--trials",
        "10",
        "--trials-per-scene",
        "5",
        "--image-size",
        "32",
        "--baseline-trials-per-object",
        "1",
        "--out-dir",
        str(out),
        cwd=tmp_path,
    )
    for objects, trials in (("bar", 10), ("all", len(ALL_OBJECTS))):
        row = one_line(stdout, f"{objects} ")
        assert row.split()[1:3] == [str(trials), "trials:"], row
        positive(row.split(":", 1)[1])  # the rates of both sides, their ratio and the target
    assert "speed-up of 2 workers" not in stdout  # --baseline-only
    for side in ("this", "baseline"):
        with GraspDataset(out / side / "measure.h5") as ds:
            assert ds.num_trials == len(ALL_OBJECTS)  # the last measurement: 1 trial of every object


@pytest.mark.slow
def test_bench_workers_prints_every_figure_and_its_backends_agree(tmp_path):
    import_ray()
    out = tmp_path / "out"
    stdout = run_ok(
        "bench_workers.py",
        "--trials",
        "10",
        "--trials-per-scene",
        "5",
        "--image-size",
        "32",
        "--rounds",
        "1",
        "--ceiling-scenes",
        "8",
        "--out-dir",
        str(out),
        cwd=tmp_path,
    )
    assert "every run wrote the same scenes and trials: yes" in stdout
    for configuration in ("local x1", "local x2", "ray x2"):
        # trials/s, per worker CPU, the driver's time and CPU per scene, all CPU per trial
        assert len(positive(one_line(stdout, configuration + " ").split(maxsplit=2)[2])) == 5
        positive(one_line(stdout, f"round 1: {configuration}:"))
    ceilings = lines_starting(stdout, "local ") + lines_starting(stdout, "ray ")
    assert sum("in flight:" in line for line in ceilings) == 4 and all(positive(line) for line in ceilings)
    for backend in ("local", "ray"):
        assert numbers(one_line(stdout, f"{backend}: d = "))[0] > 0
    assert len(lines_starting(stdout, "1M trials on N nodes of 16 cores")) == 2
    for backend, workers in (("local", 1), ("local", 2), ("ray", 2)):
        with GraspDataset(out / f"{backend}_{workers}.h5") as ds:
            assert ds.num_trials == 10
    for backend in ("local", "ray"):
        with GraspDataset(out / f"ceiling_{backend}.h5") as ds:
            assert ds.num_scenes == 8


def test_compare_box_methods_tabulates_the_stores_it_collects(tmp_path):
    from grasp_env.collection.policies import BOX_METHODS

    out = tmp_path / "out"
    stdout = run_ok(
        "compare_box_methods.py",
        "--objects",
        "bar",
        "--trials",
        "4",
        "--trials-per-scene",
        "2",
        "--workers",
        "0",
        "--image-size",
        "32",
        "--out-dir",
        str(out),
        cwd=tmp_path,
    )
    assert one_line(stdout, "| object |") == "| object | " + " | ".join(BOX_METHODS) + " |"
    for row in (one_line(stdout, "| bar |"), one_line(stdout, "| all |")):
        cells = [cell.strip() for cell in row.strip("|").split("|")][1:]
        for method, cell in zip(BOX_METHODS, cells, strict=True):
            ratio, wins, trials = numbers(cell)
            with GraspDataset(out / f"{method}.h5") as ds:
                assert ds.num_trials == trials == 4 and int(ds.trials().success.sum()) == wins
            assert ratio == pytest.approx(wins / trials, abs=5e-4)


# --- the learner ---------------------------------------------------------------------------------------------------
@pytest.mark.slow
def test_bench_learner_runs_every_measurement_on_its_tiny_budget(tmp_path):
    import yaml

    stdout = run_ok(
        "bench_learner.py", "--tiny", "--compare-theta", "--compare-ewc", "--workdir", str(tmp_path), cwd=tmp_path
    )
    total, backbone, head = numbers(one_line(stdout, "parameters:"))[:3]
    assert total == backbone + head > 0
    assert numbers(one_line(stdout, "training (forward + backward + Adam").rsplit(":", 1)[1])[0] > 0
    forward, propose = numbers(one_line(stdout, "inference (1 thread, batch 1):").split(":", 1)[1])
    assert 0 < forward and 0 < propose
    assert one_line(stdout, "synthetic data:").startswith("synthetic data: 11 objects x 2 scenes x 10 trials, 32 x 32")
    config = yaml.safe_load((REPO / "configs" / "sequence" / "paper_simple_first.yaml").read_text())
    names = [task["name"] for task in config["tasks"]]
    for name in names:  # each task trained for the tiny budget's one epoch, with its validation figures
        task = one_line(stdout, name + " ").split()
        assert task[2:4] == ["1", "epochs"] and task[-7:-5] == ["val", "loss"], task
    schedule = one_line(stdout, "paper schedule")
    assert ", ".join(f"{name} 1" for name in names) in schedule and numbers(schedule.rsplit(":", 1)[1])[0] > 0
    for encoding in ("cos_sin", "direct"):  # 4 held-out scenes
        at_1, at_4 = numbers(one_line(stdout, encoding + " "))[1:4:2]
        assert at_1 <= at_4 and 4 * at_1 == int(4 * at_1) and 4 * at_4 == int(4 * at_4)
    assert [numbers(line)[0] for line in lines_starting(stdout, "lambda_reg")] == [0.0, 1000.0]
    assert not list(tmp_path.iterdir())  # the synthetic stores went to a temporary folder under --workdir


# --- the store -----------------------------------------------------------------------------------------------------
def check_dataset_figures(stdout: str, label: str, scenes: int, trials: int, raw_per_scene: int) -> None:
    first = one_line(stdout, f"{label}: ")  # after pybullet's banner, when it rendered
    assert first.startswith(f"{label}: {scenes} scenes, {trials} trials, raw images "), first
    assert numbers(first.rsplit("raw images", 1)[1])[0] == pytest.approx(
        raw_per_scene * scenes / trials * 1e-3, abs=0.006
    )
    for name in ("gzip-1", "gzip-4", "gzip-6", "lzf"):
        row = one_line(stdout, name + " ")
        megabytes, _, _, rate = not_negative(row.split(maxsplit=1)[1])  # MB/1000 trials, write s, read s, MB/s
        assert megabytes > 0 and rate > 0, row
    assert len(not_negative(one_line(stdout, "CollectionWriter: add_scene"))) == 4  # ms/scene, 3 scenes, 2 times


@pytest.mark.parametrize("images", ["render", "random"])
def test_bench_dataset_prints_a_row_per_compression(tmp_path, images):
    stdout = run_ok(
        "bench_dataset.py", "--scenes", "3", "--trials-per-scene", "2", "--size", "32", "--images", images, cwd=tmp_path
    )
    check_dataset_figures(stdout, f"{images} 32x32", 3, 6, 32 * 32 * (3 + 4 + 1))  # rgb, depth float32, mask
    assert not list(tmp_path.iterdir())  # its files went to a temporary folder of its own


def test_bench_dataset_reencodes_an_existing_store(tmp_path):
    rng = np.random.default_rng(0)
    data = [random_scene_record(rng, i, 24, 24, 3) for i in range(2)]
    store = tmp_path / "store.h5"
    write_dataset(
        store,
        [scene for scene, _ in data],
        TrialTable.concat([trials.with_scene_index(i) for i, (_, trials) in enumerate(data)]),
        STORE_ATTRS,
    )
    stdout = run_ok("bench_dataset.py", "--from", str(store), cwd=tmp_path)
    check_dataset_figures(stdout, str(store), 2, 6, 24 * 24 * (3 + 4 + 1))


def test_bench_export_exports_the_store_it_collects(tmp_path):
    formats = [fmt for fmt in ("minari",) if importlib.util.find_spec(fmt) is not None]
    if not formats:
        pytest.skip("no export format is installed in this interpreter")
    out = tmp_path / "out"
    stdout = run_ok(
        "bench_export.py", "--trials", "1", "--size", "32", "--out-dir", str(out), "--formats", *formats, cwd=tmp_path
    )
    store = out / "all_1_32.h5"
    with GraspDataset(store) as ds:
        assert ds.num_trials == len(ALL_OBJECTS) and ds.image_size == (32, 32)
    assert one_line(stdout, "store ").startswith(f"store {store}: {len(ALL_OBJECTS)} trials, 32x32 images")
    for fmt in formats:
        seconds, rate, megabytes = numbers(one_line(stdout, fmt + " ").split(maxsplit=1)[1])
        assert seconds >= 0 and rate > 0 and megabytes > 0
        exported = sum(p.stat().st_size for p in (out / f"all_1_32_{fmt}").rglob("*") if p.is_file())
        assert megabytes == pytest.approx(exported / len(ALL_OBJECTS) * 1e-3, abs=0.06)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # nothing under runs/ of the working directory


# --- the env, the kinematics, the physics --------------------------------------------------------------------------
ENV_COLUMNS = (
    "per_cpu_s",
    "per_wall_s",
    "ms",
    "settle_ms",
    "render_ms",
    "grasp_ms",
    "rest_ms",
    "settle_steps",
    "grasp_steps",
    "step_us",
    "success",
)


def env_rows(stdout: str, label: str) -> dict[tuple[str, str], dict[str, float]]:
    """(robot, kind) -> the figures of bench_env's rows labelled ``label``, checked: positive rates and times, the
    split of a trial's time adding up to its time."""
    rows = {}
    for line in lines_starting(stdout, label + " "):
        parts = line.split()
        row = dict(zip(ENV_COLUMNS, map(float, parts[3 : 3 + len(ENV_COLUMNS)]), strict=True))
        assert row["per_cpu_s"] > 0 and row["per_wall_s"] > 0 and row["ms"] > 0 and row["step_us"] > 0, line
        split = [row[k] for k in ("settle_ms", "render_ms", "grasp_ms", "rest_ms")]
        assert min(split) >= 0 and sum(split) == pytest.approx(row["ms"], abs=0.08), line
        assert 0 <= row["success"] <= 1, line
        rows[(parts[1], parts[2])] = row
    return rows


@pytest.mark.slow
def test_bench_env_prints_every_figure_and_agrees_with_its_baseline(tmp_path):
    """This checkout as its own baseline: same seeds, same code, so the same physics steps and successes."""
    stdout = run_ok(
        "bench_env.py",
        "--trials",
        "1",
        "--image-size",
        "32",
        "--baseline",
        str(REPO),
        "--memory-episodes",
        "2",
        "--warmup-episodes",
        "1",
        "--random-trials",
        "1",
        cwd=tmp_path,
    )
    this, baseline = env_rows(stdout, "this"), env_rows(stdout, "baseline")
    assert (
        set(this)
        == set(baseline)
        == {(robot, kind) for robot in ("gripper", "ur10") for kind in ("episode", "on_object")}
    )
    for key, row in this.items():
        assert {k: row[k] for k in ("settle_steps", "grasp_steps", "success")} == {
            k: baseline[key][k] for k in ("settle_steps", "grasp_steps", "success")
        }, key
    assert len(lines_starting(stdout, "gripper ")) + len(lines_starting(stdout, "ur10 ")) == 4  # the speed-ups
    before, warmup, after, more, growth = numbers(one_line(stdout, "memory: RSS"))
    assert (warmup, more) == (1, 2) and before > 0 and growth == pytest.approx(after - before, abs=0.11)
    rates = {line.split()[0]: float(line.split()[1]) for line in stdout.split("robot=gripper):\n", 1)[1].splitlines()}
    assert list(rates) == ALL_OBJECTS and all(rate in (0.0, 1.0) for rate in rates.values())


@pytest.mark.slow
def test_bench_env_measures_the_uniform_trials(tmp_path):
    stdout = run_ok("bench_env.py", "--trials", "2", "--image-size", "32", "--skip-extras", cwd=tmp_path)
    rows = env_rows(stdout, "this")
    assert set(rows) == {(robot, kind) for robot in ("gripper", "ur10") for kind in ("episode", "on_object", "uniform")}
    assert "memory:" not in stdout


@pytest.mark.slow
def test_bench_env_prices_clutter_against_single_objects(tmp_path):
    stdout = run_ok(
        "bench_env.py", "--clutter", "--trials", "2", "--image-size", "32", "--num-objects", "2", cwd=tmp_path
    )
    single = env_rows(stdout, "single")
    for layout in ("pile", "packed"):
        rows = env_rows(stdout, layout)
        assert set(rows) == set(single) == {("gripper", "episode"), ("gripper", "collector")}
        for kind in ("episode", "collector"):
            cost = one_line(stdout, f"gripper  {kind:10s} {layout} costs")
            ratio = numbers(cost.split("costs", 1)[1])[0]
            assert ratio == pytest.approx(
                rows[("gripper", kind)]["ms"] / single[("gripper", kind)]["ms"], rel=0.01, abs=0.01
            ), cost


def test_bench_env_splits_a_pile_episode_into_its_phases(tmp_path):
    stdout = run_ok(
        "bench_env.py", "--phases", "pile", "--trials", "1", "--image-size", "32", "--num-objects", "2", cwd=tmp_path
    )
    header = one_line(stdout, "where a whole episode's physics goes")
    total, physics = numbers(header.split("):", 1)[1])[:2]
    assert 0 < physics <= total, header
    rows = {line[:22].strip(): numbers(line[22:]) for line in stdout.splitlines()[2:]}
    assert {"reset: drops", "reset: settle", "reset: replay check"} <= set(rows), stdout
    assert sum(row[1] for row in rows.values()) == pytest.approx(physics, rel=0.02, abs=0.05), stdout
    for steps, _, per_step in rows.values():
        assert steps > 0 and per_step > 0, stdout


def test_bench_kinematics_prints_microseconds_per_call(tmp_path):
    stdout = run_ok("bench_kinematics.py", "--calls", "5", "--repeats", "1", "--path-calls", "1", cwd=tmp_path)
    for figure in ("forward_kinematics", "jacobian", "IK, random reachable pose", "IK, top-down workspace"):
        line = one_line(stdout, figure)
        assert line.endswith(" us") and positive(line.split(figure, 1)[1]), line
    for path in ("joint_space_path", "cartesian_line_path"):
        samples, _microseconds = positive(one_line(stdout, path))[:2]
        assert samples == int(samples) > 1


@pytest.mark.slow
def test_bench_randomization_prices_a_randomized_episode_against_a_nominal_one(tmp_path):
    stdout = run_ok("bench_randomization.py", "--episodes", "2", "--blocks", "2", "--image-size", "32", cwd=tmp_path)
    per_episode = {
        name: positive(one_line(stdout, f"{name} ").split("ms CPU")[0])[0] for name in ("nominal", "randomized")
    }
    ratio = float(one_line(stdout, "ratio randomized / nominal").split(":")[1].split()[0])
    assert ratio == pytest.approx(per_episode["randomized"] / per_episode["nominal"], abs=0.02)
    assert "2 episodes each" in stdout


@pytest.mark.slow
def test_bench_scene_size_prints_a_row_per_size_with_its_settled_spread(tmp_path):
    stdout = run_ok(
        "bench_scene_size.py",
        "--layout",
        "packed",
        "--num-objects",
        "2",
        "3",
        "--scenes",
        "1",
        "--objects",
        "simple",
        cwd=tmp_path,
    )
    rows = [line.split() for line in stdout.splitlines()[2:]]
    assert [int(row[0]) for row in rows] == [2, 3]
    for row in rows:
        failed, spread = int(row[-4]), float(row[-3])
        assert failed == 0 and 0 < spread <= 1.0, row  # every scene built, settled within the view
    from grasp_env.sim.kinematics import URDF_PATH

    urdf = tmp_path / "ur10.urdf"
    assert run_ok("build_ur10_urdf.py", "--output", str(urdf), cwd=tmp_path).strip() == f"wrote {urdf}"
    assert urdf.read_text() == URDF_PATH.read_text()
    assert (
        run_ok("build_ur10_urdf.py", "--check", "--output", str(urdf), cwd=tmp_path).strip() == f"{urdf} is up to date"
    )
    urdf.write_text(urdf.read_text().replace('name="ur10"', 'name="ur5"'))
    stale = run_script("build_ur10_urdf.py", "--check", "--output", str(urdf), cwd=tmp_path)
    assert stale.returncode == 1 and f"{urdf} is out of date" in stale.stderr


def test_check_reference_grasps_prints_a_rate_per_grasp_and_the_worst(tmp_path):
    stdout = run_ok(
        "check_reference_grasps.py", "--poses", "2", "--objects", "bar", "--robots", "gripper", "ur10", cwd=tmp_path
    )
    rows = [line.split() for line in lines_starting(stdout, "bar ")]
    assert {row[1] for row in rows} == {"gripper", "ur10"} and {row[2] for row in rows} == {"good", "bad"}
    rates = {kind: [float(row[3]) for row in rows if row[2] == kind] for kind in ("good", "bad")}
    assert all(rate in (0.0, 0.5, 1.0) for rate in rates["good"] + rates["bad"])  # 2 poses each
    worst_good, _, worst_bad, _, poses = numbers(one_line(stdout, "worst known-good success rate"))
    assert (worst_good, worst_bad, poses) == (min(rates["good"]), max(rates["bad"]), 2)


def test_mode_agreement_counts_every_grasp_once(tmp_path):
    stdout = run_ok("mode_agreement.py", "--trials", "2", "--objects", "bar", cwd=tmp_path)
    assert one_line(stdout, "identical images:") == "identical images: 2/2"  # both modes render the same scene
    agreement = numbers(one_line(stdout, "outcome agreement"))[0]
    per_object, grasps = numbers(one_line(stdout, "bar "))
    assert grasps == 2 and per_object == agreement and agreement in (0.0, 0.5, 1.0)
    pairs = stdout.split("-> count:\n", 1)[1].splitlines()
    assert sum(int(line.rsplit(":", 1)[1]) for line in pairs) == 2


def test_validate_physics_replays_its_own_record_identically(tmp_path):
    """A record replayed by the code that made it agrees on every trial, whole outcome included."""
    record = tmp_path / "record.json"
    stdout = run_ok(
        "validate_physics.py",
        "record",
        str(record),
        "--objects",
        "bar",
        "--gripper-scenes",
        "1",
        "--ur10-scenes",
        "1",
        "--trials-per-scene",
        "1",
        cwd=tmp_path,
    )
    trials = json.loads(record.read_text())["trials"]
    assert len(trials) == 4  # 2 robots x 1 scene x (1 quasi-random + 1 on-object grasp)
    assert "recorded 4 trials ({'gripper': 2, 'ur10': 2})" in stdout
    stdout = run_ok("validate_physics.py", "replay", str(record), cwd=tmp_path)
    rows = [line.split() for line in stdout.splitlines() if line.split()[:1] in (["gripper"], ["ur10"], ["all"])]
    assert len(rows) == 7  # (robot, bar), (robot, all), (robot, all on_object) per robot; (all, all)
    for row in rows:
        agree, agree_physics, reason, same = map(float, row[-8:-4])  # the columns after trials and physics trials
        assert agree == reason == same == 1.0 and (agree_physics == 1.0 or np.isnan(agree_physics)), row
    assert stdout.rstrip().endswith(": ok")
