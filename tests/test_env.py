"""GraspTuple-v0 as a Gymnasium citizen: registration, spaces, API checks, determinism, replay, bad input."""

import hashlib
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest

import grasp_env
from grasp_env.conventions import DEPTH_MAX, DEPTH_MIN, FAILURE_REASONS, decode_depth, encode_depth
from grasp_env.envs.grasp_tuple import GraspTupleEnv
from grasp_env.objects import world_vertices


@pytest.fixture
def env(make_env):
    return make_env(robot="gripper", objects="all", image_size=64)


def episode_digest(seed: int, episodes: int, robot: str = "gripper") -> str:
    """A hash of everything several seeded episodes return."""
    environment = gym.make("GraspTuple-v0", robot=robot, image_size=48)
    environment.action_space.seed(seed)
    digest = hashlib.sha256()
    obs, info = environment.reset(seed=seed)
    for _ in range(episodes):
        digest.update(obs.tobytes())
        digest.update(repr(info["scene"]).encode())
        # Aim at the object so that the physics really runs.
        rows, cols = np.nonzero(info["mask"])
        centre = np.array([cols.mean() + 0.5, rows.mean() + 0.5])
        theta = environment.action_space.sample()[2]
        action = np.array([2 * centre[0] / 48 - 1, 2 * centre[1] / 48 - 1, theta], dtype=np.float32)
        obs, reward, terminated, truncated, step_info = environment.step(action)
        digest.update(
            repr(
                (
                    reward,
                    terminated,
                    truncated,
                    step_info["failure_reason"],
                    step_info["lift_height"],
                    step_info["grasp_pose"].tolist(),
                )
            ).encode()
        )
        obs, info = environment.reset()
    environment.close()
    return digest.hexdigest()


def test_registered_both_ways(make_env):
    assert grasp_env.ENV_ID in gym.registry
    for env_id in ("GraspTuple-v0", "grasp_env:GraspTuple-v0"):
        environment = make_env(env_id, robot="gripper", image_size=32)
        assert isinstance(environment.unwrapped, GraspTupleEnv)


def test_gymnasium_check_env_passes_without_warnings():
    from gymnasium.utils.env_checker import check_env

    environment = GraspTupleEnv(robot="gripper", image_size=48)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(environment, skip_render_check=True)
    environment.close()


def test_sb3_check_env_passes_without_warnings():
    from stable_baselines3.common.env_checker import check_env

    environment = GraspTupleEnv(robot="gripper")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(environment, warn=True)
    environment.close()


def test_spaces_and_observation(env):
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    assert obs.shape == (64, 64, 4) and obs.dtype == np.uint8
    assert env.action_space.shape == (3,) and env.action_space.dtype == np.float32
    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
    # The depth channel decodes to the metric depth of info to within the quantisation step.
    step = (DEPTH_MAX - DEPTH_MIN) / 255
    inside = (info["depth"] > DEPTH_MIN) & (info["depth"] < DEPTH_MAX)
    error = np.abs(decode_depth(obs[..., 3]) - info["depth"])[inside]
    assert error.max() <= step / 2 + 1e-6
    assert info["mask"].sum() > 5, "the object must be visible"
    assert info["object"] in grasp_env.objects.OBJECT_SETS["all"]


def test_depth_encoding_round_trip():
    depth = np.linspace(DEPTH_MIN, DEPTH_MAX, 1000).astype(np.float32)
    assert np.abs(decode_depth(encode_depth(depth)) - depth).max() <= (DEPTH_MAX - DEPTH_MIN) / 510 + 1e-6
    assert encode_depth(np.array([0.0, 5.0])).tolist() == [0, 255]


def test_float32_observation_holds_exact_metric_depth(make_env):
    environment = make_env(robot="gripper", image_size=32, observation_mode="float32")
    obs, info = environment.reset(seed=1)
    assert obs.dtype == np.float32 and environment.observation_space.contains(obs)
    np.testing.assert_array_equal(obs[..., 3], info["depth"])
    assert 0.0 <= obs[..., :3].min() and obs[..., :3].max() <= 1.0


def test_depth_noise_is_optional_and_seeded(make_env):
    clean = make_env(robot="gripper", image_size=32)
    noisy = make_env(robot="gripper", image_size=32, depth_noise=0.004)
    _, clean_info = clean.reset(seed=5)
    _, noisy_info = noisy.reset(seed=5)
    difference = noisy_info["depth"] - clean_info["depth"]
    assert 0.003 < difference.std() < 0.005
    again = make_env(robot="gripper", image_size=32, depth_noise=0.004)
    np.testing.assert_array_equal(again.reset(seed=5)[1]["depth"], noisy_info["depth"])


def test_step_returns_one_trial(env):
    _obs, info = env.reset(seed=0)
    obs2, reward, terminated, truncated, step_info = env.step(env.action_space.sample())
    assert terminated and not truncated
    assert reward in (0.0, 1.0) and step_info["is_success"] == (reward == 1.0)
    assert step_info["failure_reason"] in FAILURE_REASONS
    assert (step_info["failure_reason"] == "none") == step_info["is_success"]
    assert step_info["grasp_pose"].shape == (7,)
    assert step_info["object"] == info["object"]
    assert env.observation_space.contains(obs2)


def test_nothing_under_pixel_is_reported(make_env):
    environment = make_env(robot="gripper", objects="sphere", image_size=64)
    _, info = environment.reset(seed=0)
    rows, cols = np.nonzero(info["mask"] == 0)
    action = np.array([2 * (cols[0] + 0.5) / 64 - 1, 2 * (rows[0] + 0.5) / 64 - 1, 0.0], dtype=np.float32)
    _, reward, _, _, step_info = environment.step(action)
    assert reward == 0.0 and step_info["failure_reason"] == "nothing_under_pixel"


def test_same_seed_same_episodes_within_process():
    assert episode_digest(11, 4) == episode_digest(11, 4)
    assert episode_digest(11, 4) != episode_digest(12, 4)


def test_same_seed_same_episodes_across_processes():
    code = "from tests.test_env import episode_digest; print(episode_digest(11, 4))"
    result = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        cwd=str(__import__("pathlib").Path(__file__).resolve().parents[1]),
    )
    assert result.stdout.strip().splitlines()[-1] == episode_digest(11, 4)


@pytest.mark.parametrize("robot", ["gripper", "ur10"])
def test_scene_replay_is_bit_identical(make_env, robot):
    environment = make_env(robot=robot, objects="box", image_size=48)
    obs, info = environment.reset(seed=4)
    scene = info["scene"]
    rows, cols = np.nonzero(info["mask"])
    action = np.array([2 * (cols.mean() + 0.5) / 48 - 1, 2 * (rows.mean() + 0.5) / 48 - 1, 0.3], dtype=np.float32)
    first = environment.step(action)
    for _ in range(2):
        environment.reset(seed=99)  # something else in between
        environment.step(environment.action_space.sample())
        replay_obs, _replay_info = environment.reset(options={"scene": scene})
        np.testing.assert_array_equal(replay_obs, obs)
        again = environment.step(action)
        assert again[1] == first[1]
        assert again[4]["lift_height"] == first[4]["lift_height"]
        np.testing.assert_array_equal(again[4]["grasp_pose"], first[4]["grasp_pose"])


def test_several_envs_are_independent(make_env):
    a = make_env(robot="gripper", image_size=32)
    b = make_env(robot="gripper", image_size=32)
    obs_a, _ = a.reset(seed=7)
    b.reset(seed=8)
    b.step(b.action_space.sample())
    alone = make_env(robot="gripper", image_size=32)
    obs_alone, _ = alone.reset(seed=7)
    np.testing.assert_array_equal(obs_a, obs_alone)
    assert a.unwrapped.sim.client._client != b.unwrapped.sim.client._client


@pytest.mark.parametrize(
    "action, message",
    [
        (np.array([0.0, 0.0]), "shape"),
        (np.array([0.0, np.nan, 0.0]), "finite"),
        (np.array([0.0, 0.0, np.inf]), "finite"),
        (np.array([1.5, 0.0, 0.0]), r"\[-1, 1\]"),
        (np.array([0.0, -1.01, 0.0]), r"\[-1, 1\]"),
        (np.array([0.1 + 0.5j, 0.0, 0.0]), r"real numbers.*0\.1\+0\.5j"),
        ([True, False, True], "real numbers"),
        (["0.1", "0.2", "0.3"], "real numbers"),
        (None, "real numbers"),
    ],
)
def test_bad_actions_raise_clear_errors(env, action, message):
    env.reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a complex action was once taken with a numpy ComplexWarning only
        with pytest.raises(ValueError, match=message):
            env.step(action)


def test_unknown_object_lists_valid_names():
    with pytest.raises(ValueError, match="hammer"):
        gym.make("GraspTuple-v0", objects=["hamer"])


@pytest.mark.parametrize(
    "kwargs, error, message",
    [
        ({"robot": "kuka"}, ValueError, r"robot: expected one of \['gripper', 'ur10'\], got 'kuka'"),
        ({"robot": ["ur10"]}, TypeError, r"robot: expected one of \['gripper', 'ur10'\] \(a string\), got \['ur10'\]"),
        ({"robot": 10}, TypeError, "robot: expected one of"),
        ({"observation_mode": "rgb"}, ValueError, "observation_mode"),
        ({"observation_mode": np.uint8}, TypeError, "observation_mode"),
        ({"render_mode": "video"}, ValueError, "render_mode: expected None or one of"),
        ({"render_mode": True}, TypeError, "render_mode: expected None or one of"),
        ({"renderer": "vulkan"}, ValueError, r"renderer: expected one of \['opengl', 'tiny'\]"),
        ({"renderer": None}, TypeError, "renderer: expected one of"),
        (
            {"depth_noise": -1.0},
            ValueError,
            r"depth_noise: expected a finite number >= 0 \(a standard deviation in m\), got -1.0",
        ),
        ({"depth_noise": "0.01"}, TypeError, "depth_noise: expected a finite number"),
        ({"depth_noise": None}, TypeError, "depth_noise: expected a finite number"),
        ({"image_size": (64, 48, 3)}, ValueError, r"int or \(height, width\).*\(64, 48, 3\)"),
        ({"image_size": "64"}, ValueError, r"int or \(height, width\)"),
        ({"image_size": None}, ValueError, r"int or \(height, width\)"),
        ({"image_size": (64, 47.5)}, ValueError, r"int or \(height, width\)"),
        ({"image_size": float("nan")}, ValueError, r"int or \(height, width\)"),
        ({"image_size": 4}, ValueError, "at least 8"),
        ({"objects": None}, TypeError, "objects must be a name, a path, a dict or a list"),
        ({"objects": ["box", 3]}, TypeError, "objects must be a name, a path, a dict or a list"),
        ({"objects": []}, ValueError, "at least one object"),
    ],
)
def test_bad_arguments_are_refused(kwargs, error, message):
    with pytest.raises(error, match=message):
        GraspTupleEnv(**kwargs)


def test_image_size_takes_height_then_width(make_env):
    obs, _ = make_env(robot="gripper", image_size=(40, 56)).reset(seed=0)
    assert obs.shape == (40, 56, 4)


def test_bad_scene_is_refused(env):
    _, info = env.reset(seed=0)
    with pytest.raises(ValueError, match="keys"):
        env.reset(options={"scene": {"object": "box"}})
    bad = dict(info["scene"], object="teapot")
    with pytest.raises(ValueError, match="teapot"):
        env.reset(options={"scene": bad})
    with pytest.raises(ValueError, match="option"):
        env.reset(options={"scenery": info["scene"]})
    for options in ("scene", [("scene", info["scene"])]):
        with pytest.raises(TypeError, match="reset options must be a dict"):
            env.reset(options=options)
    for field, value, error, message in [
        ("position", ["a", 0.0, 0.1], TypeError, "scene position: expected a sequence of 3 numbers"),
        ("position", [0.7, 0.0], ValueError, "scene position: expected 3 finite numbers"),
        ("orientation", [0.0, 0.0, 0.0, 2.0], ValueError, "unit quaternion.*norm 2"),
        ("object", 5, ValueError, "scene object 5 is not among"),
    ]:
        with pytest.raises(error, match=message):
            env.reset(options={"scene": dict(info["scene"], **{field: value})})


def moved(scene: dict, dx: float = 0.0, dy: float = 0.0, dz: float = 0.0) -> dict:
    x, y, z = scene["position"]
    return dict(scene, position=[x + dx, y + dy, z + dz])


def test_replayed_scene_must_rest_on_the_table_in_view(env):
    obs, info = env.reset(seed=0)
    scene = info["scene"]
    for bad, message in [
        (moved(scene, dz=0.01), r"floats 10\.0 mm above the table"),
        (moved(scene, dz=0.25), r"floats 250\.0 mm above the table"),
        (moved(scene, dz=-0.006), r"sinks 6\.0 mm into the table"),
        (moved(scene, dz=-1.13), r"centre 1\d{3}\.\d mm below the table top"),
        (moved(scene, dx=1.0), r"outside the camera's view of the table \(x in \[0\.4\d\d, 0\.9\d\d\]"),
        (moved(scene, dy=-0.5), "outside the camera's view"),
    ]:
        with pytest.raises(ValueError, match=message):
            env.reset(options={"scene": bad})
        with pytest.raises(RuntimeError, match="reset"):  # a refused scene leaves nothing to grasp
            env.step(np.zeros(3, dtype=np.float32))
    # Within the tolerance (2 mm) the scene is accepted, and the exact one replays exactly.
    env.reset(options={"scene": moved(scene, dz=0.0015)})
    np.testing.assert_array_equal(env.reset(options={"scene": scene})[0], obs)


def test_step_before_reset_and_after_close():
    environment = GraspTupleEnv(robot="gripper", image_size=32)
    with pytest.raises(RuntimeError, match="reset"):
        environment.step(np.zeros(3, dtype=np.float32))
    environment.reset(seed=0)
    environment.step(np.zeros(3, dtype=np.float32))
    with pytest.raises(RuntimeError, match="reset"):
        environment.step(np.zeros(3, dtype=np.float32))
    environment.close()
    environment.close()
    with pytest.raises(RuntimeError, match=r"closed; reset\(\) reopens it"):
        environment.render()
    with pytest.raises(RuntimeError, match="reset"):
        environment.step(np.zeros(3, dtype=np.float32))
    # A reset reopens it with a physics server of its own: it behaves as a new env.
    fresh = GraspTupleEnv(robot="gripper", image_size=32)
    np.testing.assert_array_equal(environment.reset(seed=3)[0], fresh.reset(seed=3)[0])
    assert environment.sim.client.client_id != fresh.sim.client.client_id
    environment.close()
    fresh.close()


def test_metadata_is_per_class_and_not_mutated():
    before = dict(GraspTupleEnv.metadata)
    environment = GraspTupleEnv(robot="gripper", image_size=32, render_mode="rgb_array")
    environment.reset(seed=0)
    frame = environment.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8 and frame.std() > 5
    assert GraspTupleEnv.metadata == before and environment.metadata is GraspTupleEnv.metadata
    assert set(before["render_modes"]) == {"human", "rgb_array", "rgb_array_list"}
    environment.close()


def test_reset_leaves_every_object_resting_on_the_table():
    environment = GraspTupleEnv(robot="gripper", image_size=32)
    client = environment.sim.client
    seen = set()
    for seed in range(60):
        _, info = environment.reset(seed=seed)
        seen.add(info["object"])
        pose = environment.object_frame_pose()
        points = world_vertices(environment.objects[environment.object_names.index(info["object"])], pose[:3], pose[3:])
        assert points[:, 2].min() > -0.002, f"{info['object']} sinks into the table (seed {seed})"
        assert points[:, 2].min() < 0.002, f"{info['object']} floats above the table (seed {seed})"
        table_low, table_high = client.getAABB(environment.sim.table)
        assert np.all(points[:, :2] > np.array(table_low[:2])) and np.all(points[:, :2] < np.array(table_high[:2]))
        # ... and it lies inside the camera's view.
        pixels, _ = environment.camera.world_to_pixel(points)
        assert np.all(pixels >= 0) and np.all(pixels[:, 0] <= 32) and np.all(pixels[:, 1] <= 32), info["object"]
        linear, angular = client.getBaseVelocity(environment.object_body)
        assert np.abs(linear).max() < 0.01 and np.abs(angular).max() < 0.1
    assert len(seen) >= 9
    environment.close()


@pytest.mark.slow
def test_sb3_ppo_cnn_policy_trains_on_the_env(make_env):
    """PPO("CnnPolicy", env) needs no extra kwargs: the uint8 observation is an image to SB3."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.preprocessing import is_image_space

    environment = make_env(robot="gripper")
    assert is_image_space(environment.observation_space)
    PPO("CnnPolicy", environment)  # the defaults build (n_steps=2048 would make the test slow to train)
    model = PPO("CnnPolicy", environment, n_steps=128, batch_size=32, n_epochs=1, seed=0)
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(total_timesteps=256)
    assert model.num_timesteps == 256
    changed = sum(not np.array_equal(b.numpy(), p.detach().numpy()) for b, p in zip(before, model.policy.parameters()))
    assert changed > 0, "PPO's update must change the policy"


@pytest.mark.parametrize("robot", ["gripper", "ur10"])
@pytest.mark.parametrize("asset, mass", [("example_block.obj", 0.3), ("example_mallet.urdf", None)])
def test_user_objects_load_rest_and_can_be_grasped(make_env, asset, mass, robot):
    from grasp_env.collection.policies import PrincipalAxisPolicy
    from grasp_env.objects import object_key
    from grasp_env.sim.world import asset_path

    entry = (
        {"path": str(asset_path(asset)), "name": "mine"}
        if mass is None
        else {"path": str(asset_path(asset)), "name": "mine", "mass": mass}
    )
    environment = make_env(objects=[entry], robot=robot)
    policy = PrincipalAxisPolicy()
    rng = np.random.default_rng(0)
    wins = 0
    for seed in range(3):
        obs, info = environment.reset(seed=seed)
        assert info["object"] == object_key(entry) and info["object"].startswith("mine@")  # name@content hash
        assert info["mask"].sum() > 20
        if mass is not None:
            assert environment.unwrapped.sim.client.getDynamicsInfo(environment.unwrapped.object_body, -1)[
                0
            ] == pytest.approx(mass)
        wins += environment.step(policy(obs, info, rng))[1]
    assert wins == 3, "a centred grasp across the minor axis lifts the user's object"
    environment.close()


# -- settling: a scene is stored only at rest, and a replay of it starts at rest ----------------------


def write_random_meshes(directory, count: int, seed: int) -> list[dict]:
    """User objects that tend to rock and topple: star-shaped icosahedra with random radii, stretched
    along one axis and turned at random in the file's frame (the env drops them in that frame, on their
    lowest point), with random masses; closed meshes, so the mass is spread over their volume and the
    centre of mass lies off the footprint's centre."""
    rng = np.random.default_rng(seed)
    t = (1 + 5**0.5) / 2
    vertices = np.array(
        [
            [-1, t, 0],
            [1, t, 0],
            [-1, -t, 0],
            [1, -t, 0],
            [0, -1, t],
            [0, 1, t],
            [0, -1, -t],
            [0, 1, -t],
            [t, 0, -1],
            [t, 0, 1],
            [-t, 0, -1],
            [-t, 0, 1],
        ],
        dtype=float,
    )
    vertices /= np.linalg.norm(vertices, axis=1, keepdims=True)
    faces = [
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ]
    entries = []
    for index in range(count):
        v = vertices * rng.uniform(0.6, 1.4, (len(vertices), 1))
        v *= [rng.uniform(0.03, 0.06), rng.uniform(0.012, 0.025), rng.uniform(0.01, 0.025)]
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        angle = rng.uniform(0, np.pi)
        v = v @ (np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k).T
        path = directory / f"rock{index}.obj"
        path.write_text(
            "".join(f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in v)
            + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in faces)
        )
        entries.append({"path": str(path), "mass": float(rng.uniform(0.05, 0.5)), "name": f"rock{index}"})
    return entries


def motion_over_a_second(environment: GraspTupleEnv) -> tuple[float, float]:
    """How far (m) and how much (deg) the current object moves over the next simulated second."""
    from grasp_env.sim.transforms import quaternion_angle

    sim, body = environment.sim, environment.object_body
    position, orientation = sim.base_pose(body)
    sim.step(round(1.0 / sim.time_step))
    new_position, new_orientation = sim.base_pose(body)
    return float(np.linalg.norm(np.subtract(new_position, position))), float(
        np.degrees(quaternion_angle(new_orientation, orientation))
    )


def test_random_meshes_come_to_rest_and_their_replays_start_at_rest(tmp_path):
    from grasp_env.envs.scenes import REPLAY_STILL_STEPS

    environment = GraspTupleEnv(objects=write_random_meshes(tmp_path, 8, seed=0), robot="gripper", image_size=32)
    for seed in range(12):
        _, info = environment.reset(seed=seed)
        settle = info["settle"]
        assert settle["at_rest"] and settle["drops"] >= 1 and settle["steps"] >= REPLAY_STILL_STEPS, settle
        drift, turn = motion_over_a_second(environment)
        assert drift < 1e-3 and turn < 1.0, f"{info['object']} (seed {seed}) moved {drift * 1e3:.2f} mm, {turn:.2f} deg"
        _, replay_info = environment.reset(options={"scene": info["scene"]})
        assert replay_info["settle"] == {"steps": 0, "drops": 0, "at_rest": True}  # this env settled it
        drift, turn = motion_over_a_second(environment)
        assert drift < 1e-3 and turn < 1.0, f"replayed {info['object']} (seed {seed}) moved {drift * 1e3:.2f} mm"
    environment.close()


def test_a_drop_still_moving_at_the_cap_is_dropped_again_at_a_new_pose():
    from grasp_env.sim.world import Settling

    def scene_and_settle(fail_first: bool) -> tuple[dict, dict]:
        environment = GraspTupleEnv(objects="box", robot="gripper", image_size=32)
        settle = environment.sim.settle
        calls = []

        def first_drop_never_rests(body, max_steps, still_steps, *rest, **options):
            calls.append(max_steps)
            if fail_first and len(calls) == 1:
                return Settling(max_steps, False)  # as if it were still moving at the cap
            return settle(body, max_steps, still_steps, *rest, **options)

        environment.sim.settle = first_drop_never_rests
        _, info = environment.reset(seed=3)
        environment.close()
        return info["scene"], info["settle"]

    scene, settle = scene_and_settle(fail_first=False)
    redrawn, redrawn_settle = scene_and_settle(fail_first=True)
    assert settle["drops"] == 1 and redrawn_settle["drops"] == 2 and redrawn_settle["at_rest"]
    assert np.linalg.norm(np.subtract(redrawn["position"], scene["position"])[:2]) > 1e-3, "a new pose is drawn"
    assert scene_and_settle(fail_first=True)[0] == redrawn, "the redrawn pose comes from the seeded rng"


def test_an_object_that_never_rests_is_refused(monkeypatch):
    import grasp_env.envs.scenes as env_module

    monkeypatch.setattr(env_module, "SETTLE_MAX_STEPS", env_module.REPLAY_CHECK_STEPS)  # too short to accept a pose
    environment = GraspTupleEnv(objects="box", robot="gripper", image_size=32)
    with pytest.raises(RuntimeError, match=r"'box' did not come to rest in 5 drops"):
        environment.reset(seed=0)
    environment.close()


def test_a_replayed_scene_is_checked_for_rest_without_changing_the_trial():
    from grasp_env.envs.scenes import REPLAY_CHECK_STEPS, REPLAY_STILL_STEPS

    sampler = GraspTupleEnv(objects="box", robot="gripper", image_size=48)
    obs, info = sampler.reset(seed=4)
    rows, cols = np.nonzero(info["mask"])
    action = np.array([2 * (cols.mean() + 0.5) / 48 - 1, 2 * (rows.mean() + 0.5) / 48 - 1, 0.3], dtype=np.float32)
    trial = sampler.step(action)

    fresh = GraspTupleEnv(objects="box", robot="gripper", image_size=48)
    for expected_steps in (REPLAY_STILL_STEPS, 0):  # checked on the first replay, remembered after
        replay_obs, replay_info = fresh.reset(options={"scene": info["scene"]})
        assert replay_info["settle"] == {"steps": expected_steps, "drops": 0, "at_rest": True}
        np.testing.assert_array_equal(replay_obs, obs)
        again = fresh.step(action)
        assert again[1] == trial[1] and again[4]["lift_height"] == trial[4]["lift_height"]

    # The box stood on one edge, 30 degrees from its face, touching the table: it falls, and the replay says so.
    from grasp_env.sim.transforms import matrix_to_quaternion, quaternion_to_matrix

    tilt = np.array([np.sin(np.radians(15)), 0.0, 0.0, np.cos(np.radians(15))])
    tilted = matrix_to_quaternion(quaternion_to_matrix(tilt) @ quaternion_to_matrix(info["scene"]["orientation"]))
    position = np.array(info["scene"]["position"]) + [0.0, 0.0, 0.05]
    fresh.sim.reset_base(fresh.object_body, position, tilted)
    position[2] -= fresh.sim.distance_to_table(fresh.object_body)  # down onto the table
    scene = dict(info["scene"], orientation=tilted.tolist(), position=position.tolist())
    _, moving = fresh.reset(options={"scene": scene})
    assert moving["settle"] == {"steps": REPLAY_CHECK_STEPS, "drops": 0, "at_rest": False}
    sampler.close()
    fresh.close()


def test_replays_of_a_scene_render_it_once_and_hand_out_copies():
    environment = GraspTupleEnv(objects="box", robot="gripper", image_size=32)
    obs, info = environment.reset(seed=1)
    expected_obs, expected_depth = obs.copy(), info["depth"].copy()
    obs[:] = 0  # what the caller does with its arrays must not reach the next replay
    info["depth"][:] = 0
    renders = []
    render = environment.sim.render
    environment.sim.render = lambda *args, **kwargs: renders.append(1) or render(*args, **kwargs)
    for _ in range(3):
        replay_obs, replay_info = environment.reset(options={"scene": info["scene"]})
        np.testing.assert_array_equal(replay_obs, expected_obs)
        np.testing.assert_array_equal(replay_info["depth"], expected_depth)
        environment.step(environment.action_space.sample())
    assert renders == [], "the images of the scene rendered last are reused"
    environment.reset(seed=2)
    assert renders == [1], "a new scene is rendered"
    environment.close()
