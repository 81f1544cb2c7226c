"""Domain randomization: nominal envs unchanged, seeded draws, each randomizer changing what it claims, replay."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import grasp_env  # noqa: F401  (registers the envs)
from grasp_env.config import ConfigError
from grasp_env.envs.scenes import Scene
from grasp_env.sim.camera_models import CAMERA_MODELS
from grasp_env.sim.randomization import (
    DEFAULT_RANDOMIZATION,
    AppearanceRandomization,
    CameraJitter,
    DepthNoise,
    ObjectRandomization,
    Randomization,
    RandomizationConfig,
    SurfaceRandomization,
    draw_randomization,
    resolve_randomization,
)
from grasp_env.sim.randomized_world import noisy_depth

SIZE = 48
KWARGS = {"objects": ["box"], "robot": "gripper", "image_size": SIZE}


def make(**kwargs):
    return gym.make("GraspTuple-v0", **{**KWARGS, **kwargs}).unwrapped


def test_nominal_env_is_bit_identical_to_one_without_the_argument():
    plain, nominal = make(), make(randomization=None)
    for seed in (1, 2):
        a, info_a = plain.reset(seed=seed)
        b, info_b = nominal.reset(seed=seed)
        assert np.array_equal(a, b) and info_a["scene"] == info_b["scene"] and info_b["randomization"] is None
        action = np.array([0.0, 0.0, 0.25])
        assert plain.step(action)[4]["sim_steps"] == nominal.step(action)[4]["sim_steps"]
    # an all-off config is the nominal env too
    assert resolve_randomization(RandomizationConfig()) is None


def test_resolve_accepts_default_yaml_and_config_and_refuses_others(tmp_path):
    assert resolve_randomization("default") == DEFAULT_RANDOMIZATION
    path = tmp_path / "r.yaml"
    path.write_text("objects:\n  mass_scale: [0.5, 2.0]\ndepth:\n  holes: [1, 2]\n")
    config = resolve_randomization(str(path))
    assert config is not None and config.objects.mass_scale == (0.5, 2.0) and config.depth.holes == (1, 2)
    assert config.surfaces == SurfaceRandomization()
    path.write_text("objects:\n  mass: [0.5, 2.0]\n")
    with pytest.raises(ConfigError, match="mass"):
        resolve_randomization(str(path))
    with pytest.raises(ValueError, match="no file"):
        resolve_randomization("nope.yaml")
    with pytest.raises(TypeError):
        resolve_randomization(3)
    with pytest.raises(ValueError, match="mass_scale"):
        ObjectRandomization(mass_scale=(2.0, 1.0))


def test_a_seed_reproduces_every_draw_and_draws_round_trip():
    a = draw_randomization(DEFAULT_RANDOMIZATION, 7, 3, (SIZE, SIZE))
    assert a == draw_randomization(DEFAULT_RANDOMIZATION, 7, 3, (SIZE, SIZE))
    assert a != draw_randomization(DEFAULT_RANDOMIZATION, 8, 3, (SIZE, SIZE))
    assert Randomization.from_dict(a.to_dict()) == a
    env_a, env_b = make(randomization="default"), make(randomization="default")
    for seed in (3, 4):
        obs_a, info_a = env_a.reset(seed=seed)
        obs_b, info_b = env_b.reset(seed=seed)
        assert info_a["randomization"] == info_b["randomization"] and np.array_equal(obs_a, obs_b)
    # unseeded resets go on drawing anew from the stream
    assert env_a.reset()[1]["randomization"] != info_a["randomization"]


def test_each_randomizer_draws_only_its_own_values():
    nominal = Randomization()
    configs = {
        "objects": RandomizationConfig(objects=ObjectRandomization(mass_scale=(0.5, 2.0))),
        "surfaces": RandomizationConfig(surfaces=SurfaceRandomization(table_friction=(0.3, 0.9))),
        "camera": RandomizationConfig(camera=CameraJitter(position=0.01)),
        "depth": RandomizationConfig(depth=DepthNoise(gaussian_std=(0.001, 0.002))),
        "appearance": RandomizationConfig(appearance=AppearanceRandomization(light_colour=(0.5, 1.5))),
    }
    changed = {
        "objects": {"objects"},
        "surfaces": {"table_friction"},
        "camera": {"camera_offset"},
        "depth": {"depth_gaussian_std"},
        "appearance": {"light_colour"},
    }
    for name, config in configs.items():
        draw = draw_randomization(config, 5, 1, (SIZE, SIZE))
        differ = {f.name for f in dataclasses.fields(draw) if getattr(draw, f.name) != getattr(nominal, f.name)}
        assert differ - {"noise_seed", "objects"} == changed[name] - {"objects"}, name
        if name == "objects":
            assert draw.objects[0].mass_scale != 1.0 and dataclasses.replace(draw.objects[0], mass_scale=1.0) == (
                nominal.object(0)
            )
    # turning a second randomizer on leaves the first one's values as they were
    both = RandomizationConfig(
        objects=configs["objects"].objects, surfaces=configs["surfaces"].surfaces, depth=DEFAULT_RANDOMIZATION.depth
    )
    assert (
        draw_randomization(both, 5, 1, (SIZE, SIZE)).objects
        == draw_randomization(configs["objects"], 5, 1, (SIZE, SIZE)).objects
    )


def test_randomizers_change_the_world_they_claim():
    env = make(randomization=RandomizationConfig(surfaces=SurfaceRandomization(table_friction=(0.2, 0.3))))
    env.reset(seed=1)
    friction = env.sim.client.getDynamicsInfo(env.sim.table, -1)[1]
    assert 0.2 <= friction <= 0.3
    env = make(randomization=RandomizationConfig(objects=ObjectRandomization(mass_scale=(1.5, 2.0), com_offset=0.01)))
    _, info = env.reset(seed=1)
    draw = info["randomization"]["objects"][0]
    body = env.object_body
    mass, _, _, inertial_position = env.sim.client.getDynamicsInfo(body, -1)[:4]
    nominal = make()
    nominal.reset(seed=1)
    nominal_mass = nominal.sim.client.getDynamicsInfo(nominal.object_body, -1)[0]
    assert mass == pytest.approx(nominal_mass * draw["mass_scale"])
    assert np.allclose(inertial_position, draw["com_offset"])
    # the camera's jitter changes the image, not the calibrated extrinsics the env deprojects with
    plain_obs, plain_info = nominal.reset(seed=2)
    jitter = make(randomization=RandomizationConfig(camera=CameraJitter(position=0.01, tilt_deg=2.0)))
    obs, info = jitter.reset(seed=2)
    assert np.array_equal(info["extrinsics"], plain_info["extrinsics"]) and not np.array_equal(obs, plain_obs)
    assert info["scene"]["position"] == plain_info["scene"]["position"]  # the scene itself is the nominal one


def test_depth_noise_models():
    depth = np.full((SIZE, SIZE), 0.5, np.float32)
    depth[10:20, 10:20] = 0.4
    draw = Randomization(depth_edge_dropout=1.0, noise_seed=3)
    out = noisy_depth(depth, draw)
    assert (out[9:21, 9:21] == 0).any() and (out[30:, 30:] == 0.5).all() and out[15, 15] == pytest.approx(0.4)
    holes = noisy_depth(depth, Randomization(depth_holes=((40.0, 40.0, 3.0),)))
    assert holes[39, 39] == 0 and holes[5, 5] == 0.5
    gamma = noisy_depth(depth, Randomization(depth_gamma_shape=1000.0, noise_seed=1))
    assert abs(float(np.std(gamma[30:, 30:] / 0.5)) - 1000**-0.5) < 0.01
    assert np.array_equal(gamma, noisy_depth(depth, Randomization(depth_gamma_shape=1000.0, noise_seed=1)))


def test_a_replayed_randomized_scene_equals_the_original_also_in_a_nominal_env():
    env = make(randomization="default")
    obs, info = env.reset(seed=11)
    env.reset(seed=12)  # another draw in between
    again, info_again = env.reset(options={"scene": info["scene"]})
    assert np.array_equal(obs, again) and np.array_equal(info["depth"], info_again["depth"])
    assert info_again["randomization"] == info["randomization"] and info_again["settle"]["steps"] == 0
    action = np.array([0.05, -0.05, 0.3])
    first = env.step(action)[4]
    env.reset(options={"scene": info["scene"]})
    second = env.step(action)[4]
    assert [second[k] for k in ("sim_steps", "lift_height", "failure_reason")] == [
        first[k] for k in ("sim_steps", "lift_height", "failure_reason")
    ]
    other = make()  # a nominal env replays the scene with its draw too
    replay, replay_info = other.reset(options={"scene": info["scene"]})
    assert np.array_equal(replay, obs) and replay_info["randomization"] == info["randomization"]
    # and then a nominal scene exactly as a never-randomized env does
    fresh = make()
    nominal_obs, nominal_info = fresh.reset(seed=5)
    assert np.array_equal(other.reset(options={"scene": nominal_info["scene"]})[0], nominal_obs)


def test_scene_dict_round_trip_keeps_the_draw():
    draw = draw_randomization(DEFAULT_RANDOMIZATION, 2, 2, (SIZE, SIZE))
    scene = Scene("pile", (), draw)
    assert (
        Scene.from_dict(
            {
                "layout": "pile",
                "objects": [{"object": "box", "position": [0.5, 0, 0.02], "orientation": [0, 0, 0, 1]}],
                "randomization": draw.to_dict(),
            },
            ["box"],
        ).randomization
        == draw
    )
    without = scene.without([0]).randomization
    assert without is not None and without.objects == draw.objects[1:]
    with pytest.raises(ValueError, match="unknown keys"):
        Randomization.from_dict({"mass": 2})


def test_camera_presets():
    env = make(camera="d435")
    _, info = env.reset(seed=1)
    fx, fy = info["intrinsics"][0, 0], info["intrinsics"][1, 1]
    assert fx == pytest.approx(SIZE / 2 / np.tan(np.radians(87 / 2))) and fy == pytest.approx(
        SIZE / 2 / np.tan(np.radians(58 / 2))
    )
    assert CAMERA_MODELS["d405"].width == 1280 and CAMERA_MODELS["d435"].width == 848
    ideal = make(camera="ideal")
    assert np.array_equal(ideal.reset(seed=1)[0], make().reset(seed=1)[0])
    with pytest.raises(ValueError, match="camera"):
        make(camera="kinect")


def test_clear_env_takes_randomization():
    env = gym.make(
        "GraspClear-v0", objects=["box"], robot="gripper", image_size=SIZE, num_objects=2, randomization="default"
    ).unwrapped
    obs, info = env.reset(seed=3)
    assert len(info["randomization"]["objects"]) == 2
    again, _ = env.reset(options={"scene": info["scene"]})
    assert np.array_equal(obs, again)
