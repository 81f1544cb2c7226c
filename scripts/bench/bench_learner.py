"""Learner figures: parameter count, training throughput, inference latency, and the paper's whole
schedule on synthetic store files of the paper's size (11 objects x 100 scenes x 10 trials, 128 x 128).

    python scripts/bench/bench_learner.py                   # speed, size and the paper schedule
    python scripts/bench/bench_learner.py --compare-theta   # also: direct vs (cos 2theta, sin 2theta) encoding
    python scripts/bench/bench_learner.py --compare-ewc     # also: forgetting against lambda_reg
    python scripts/bench/bench_learner.py --tiny --compare-theta --compare-ewc   # every figure on a tiny budget

``--tiny`` runs the same code on a budget of seconds (32 x 32 images, 2 scenes per object, 1 epoch per task, a few
steps and scenes per measurement): a check that the program works, not figures.

Run it once; it is not a test. Speed figures depend on the machine and on what else runs on it.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from grasp_env.cli import require_at_least, run_script
from grasp_env.conventions import COMPLEX_OBJECTS, SIMPLE_OBJECTS
from learners.continual.ewc import OnlineEWC
from learners.model.checkpoint import load_checkpoint
from learners.model.data import GraspSceneDataset, make_loader
from learners.model.loss import grasp_loss
from learners.model.network import GraspNet, GraspNetConfig
from learners.synthetic import SyntheticObject, synthetic_scenes, synthetic_success_at, write_synthetic_dataset
from learners.training.sequence_config import SequenceConfig, TrainConfig
from learners.training.train import consolidate, evaluate, run_sequence, train_task

PALETTE = [
    (220, 60, 60),
    (60, 200, 60),
    (60, 60, 220),
    (220, 200, 40),
    (200, 60, 200),
    (40, 200, 200),
    (240, 140, 40),
    (140, 80, 40),
    (250, 250, 250),
    (30, 30, 30),
    (150, 150, 220),
]


@dataclass(frozen=True)
class Budget:
    """The sizes of the measurements: the image side, the speed measurement's steps and calls, the schedule's
    epochs per task (None: the config's), and the scenes and epochs of --compare-theta and --compare-ewc."""

    image_size: int = 128
    speed_warmup: int = 5
    speed_steps: int = 40
    forward_calls: int = 100
    propose_calls: int = 50
    schedule_epochs: int | None = None
    theta_scenes: int = 300
    theta_epochs: int = 15
    held_out_scenes: int = 100
    ewc_scenes: int = 100
    ewc_first_epochs: int = 15
    ewc_epochs: int = 7
    ewc_lambdas: tuple[float, ...] = (0.0, 100.0, 1000.0, 10000.0)


#: --tiny: every code path in seconds.
TINY = Budget(
    image_size=32,
    speed_warmup=1,
    speed_steps=2,
    forward_calls=2,
    propose_calls=2,
    schedule_epochs=1,
    theta_scenes=4,
    theta_epochs=1,
    held_out_scenes=4,
    ewc_scenes=4,
    ewc_first_epochs=1,
    ewc_epochs=1,
    ewc_lambdas=(0.0, 1000.0),
)
#: --tiny: scenes per object of the schedule's synthetic data.
TINY_SCENES_PER_OBJECT = 2


def synthetic_objects() -> list[SyntheticObject]:
    """Eleven synthetic stand-ins named like the paper's objects (different colours, sizes, axes)."""
    rng = np.random.default_rng(0)
    objects = []
    for i, name in enumerate(SIMPLE_OBJECTS + COMPLEX_OBJECTS):
        length = float(rng.uniform(0.3, 0.55))
        width = float(rng.uniform(0.12, 0.25))
        objects.append(
            SyntheticObject(
                name, PALETTE[i], length=length, width=min(width, length), grasp_axis="any" if i % 3 == 2 else "short"
            )
        )
    return objects


def bench_speed(config: GraspNetConfig, budget: Budget, batch: int = 4) -> tuple[float, float, float]:
    """(training images/s on 2 threads, forward ms/image and propose ms/image on 1 thread)."""
    scenes = synthetic_scenes(synthetic_objects()[0], batch, config.image_size[0], 10, seed=0)
    data = GraspSceneDataset([s.sample for s in scenes], config)
    images, targets = next(iter(make_loader(data, batch, shuffle=False)))
    torch.manual_seed(0)
    model = GraspNet(config).train()
    optimiser = torch.optim.Adam(model.parameters(), lr=1e-3)
    torch.set_num_threads(2)

    def step() -> None:
        loss = grasp_loss(model(images), targets, config.theta_encoding)["task"]
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        optimiser.step()

    for _ in range(budget.speed_warmup):
        step()
    start = time.perf_counter()
    for _ in range(budget.speed_steps):
        step()
    train_rate = batch * budget.speed_steps / (time.perf_counter() - start)

    torch.set_num_threads(1)
    model.eval()
    one = images[:1]
    with torch.no_grad():
        for _ in range(min(10, budget.forward_calls)):
            model(one)
        start = time.perf_counter()
        for _ in range(budget.forward_calls):
            model(one)
        forward_ms = (time.perf_counter() - start) * 1e3 / budget.forward_calls
    start = time.perf_counter()
    for _ in range(budget.propose_calls):
        model.propose(one)
    propose_ms = (time.perf_counter() - start) * 1e3 / budget.propose_calls
    torch.set_num_threads(2)
    return train_rate, forward_ms, propose_ms


def bench_schedule(
    config: GraspNetConfig, folder: Path, scenes_per_object: int, trials_per_scene: int, epochs: int | None = None
) -> None:
    """Write the synthetic store files and time the paper's strategy-B schedule through run_sequence (each task
    ``epochs`` epochs; None: the config's)."""
    start = time.perf_counter()
    for i, obj in enumerate(synthetic_objects()):
        write_synthetic_dataset(
            folder / f"{obj.name}.h5", [obj], scenes_per_object, config.image_size[0], trials_per_scene, seed=100 + i
        )
    print(
        f"synthetic data: 11 objects x {scenes_per_object} scenes x {trials_per_scene} trials, "
        f"{config.image_size[0]} x {config.image_size[1]}, written in {time.perf_counter() - start:.1f} s"
    )
    sequence = SequenceConfig.from_yaml(
        Path(__file__).resolve().parents[2] / "configs" / "sequence" / "paper_simple_first.yaml"
    )
    sequence = dataclasses.replace(
        sequence,
        model=config,
        output_dir=str(folder / "run"),
        train=dataclasses.replace(sequence.train, num_threads=2, progress=False, tensorboard=False, device="cpu"),
        data=dataclasses.replace(sequence.data, pattern=str(folder / "{object}.h5")),
    )
    if epochs is not None:
        sequence = dataclasses.replace(
            sequence, tasks=[dataclasses.replace(task, epochs=epochs) for task in sequence.tasks]
        )
    schedule = ", ".join(
        f"{task.name} {task.epochs if task.epochs is not None else sequence.train.epochs}" for task in sequence.tasks
    )
    start = time.perf_counter()
    checkpoint = run_sequence(sequence)
    total = time.perf_counter() - start
    for task in load_checkpoint(checkpoint).history:
        final = task.final or {}
        print(
            f"  {task.name:<18} {task.mode:<10} {task.epochs:>2} epochs {task.train_scenes:>4} scenes "
            f"{task.train_trials:>5} trials {task.seconds:6.1f} s  val loss {final['val_task']:.3f} "
            f"acc {final['val_accuracy']:.3f} auc {final['val_auc']:.3f}"
        )
    print(f"paper schedule (epochs per task: {schedule}; 2 threads): {total:.1f} s = {total / 60:.2f} min")


def compare_theta(config: GraspNetConfig, train_scenes: int, epochs: int, held_out: int = 100) -> None:
    """Train each theta encoding on the same synthetic bars; report offline success@1/@4 on ``held_out``
    held-out scenes under the synthetic grasp rule, and the validation loss terms."""
    bar = synthetic_objects()[0]
    scenes = synthetic_scenes(bar, train_scenes + held_out, config.image_size[0], 10, seed=7)
    print(
        f"theta encoding on synthetic bars ({train_scenes} training scenes x 10 trials, {epochs} epochs, "
        f"{held_out} held-out scenes; grasp succeeds on the bar within 30 deg of its short axis):"
    )
    for encoding in ("cos_sin", "direct"):
        cfg = dataclasses.replace(config, theta_encoding=encoding)
        train = GraspSceneDataset([s.sample for s in scenes[:train_scenes]], cfg)
        val = GraspSceneDataset([s.sample for s in scenes[train_scenes:]], cfg)
        torch.manual_seed(0)
        model = GraspNet(cfg)
        train_task(model, train, None, "baseline", TrainConfig(epochs=epochs, progress=False, tensorboard=False))
        metrics = evaluate(model, val, TrainConfig().loss_weights)
        print(
            f"  {encoding:<8} success@1 {synthetic_success_at(model, scenes[train_scenes:], 1):.2f}  "
            f"success@4 {synthetic_success_at(model, scenes[train_scenes:], 4):.2f}  "
            f"val position {metrics['position']:.3f} confidence {metrics['confidence']:.3f} auc {metrics['auc']:.3f}"
        )


def compare_ewc(
    config: GraspNetConfig,
    scenes_per_task: int,
    epochs: int,
    lambdas: Sequence[float],
    held_out: int = 100,
    first_epochs: int = 15,
) -> None:
    """Baseline on one object (``first_epochs``), then a second object in continual mode for each lambda_reg:
    success@1 on ``held_out`` held-out scenes of both, and the first object's held-out loss increase
    (forgetting)."""
    objects = synthetic_objects()
    first, second = objects[0], objects[2]
    scenes_a = synthetic_scenes(first, scenes_per_task + held_out, config.image_size[0], 10, seed=11)
    scenes_b = synthetic_scenes(second, scenes_per_task + held_out, config.image_size[0], 10, seed=12)
    data = lambda s: GraspSceneDataset([x.sample for x in s], config)
    train_a, val_a, train_b = (
        data(scenes_a[:scenes_per_task]),
        data(scenes_a[scenes_per_task:]),
        data(scenes_b[:scenes_per_task]),
    )
    settings = TrainConfig(epochs=epochs, progress=False, tensorboard=False)
    torch.manual_seed(0)
    model = GraspNet(config)
    train_task(model, train_a, None, "baseline", dataclasses.replace(settings, epochs=first_epochs))
    before = evaluate(model, val_a, settings.loss_weights)["task"]
    print(
        f"EWC on synthetic data: {first.name} (baseline, {first_epochs} epochs) then {second.name} (continual, "
        f"{epochs} epochs)"
    )
    print(f"  after {first.name}: success@1 {first.name} {synthetic_success_at(model, scenes_a[scenes_per_task:]):.2f}")
    for lambda_reg in lambdas:
        learner = copy.deepcopy(model)
        ewc = OnlineEWC(lambda_reg=lambda_reg)
        consolidate(ewc, learner, train_a, settings)
        train_task(learner, train_b, None, "continual", settings, ewc=ewc)
        after = evaluate(learner, val_a, settings.loss_weights)["task"]
        kept = synthetic_success_at(learner, scenes_a[scenes_per_task:])
        learned = synthetic_success_at(learner, scenes_b[scenes_per_task:])
        print(
            f"  lambda_reg {lambda_reg:>8g}: success@1 {first.name} {kept:.2f} {second.name} {learned:.2f}  "
            f"forgetting (val loss increase) {after - before:+.3f}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "--scenes-per-object",
        type=int,
        default=None,
        help=f"of the schedule's synthetic data (default 100; {TINY_SCENES_PER_OBJECT} with --tiny)",
    )
    parser.add_argument("--trials-per-scene", type=int, default=10)
    parser.add_argument("--skip-schedule", action="store_true")
    parser.add_argument("--compare-theta", action="store_true")
    parser.add_argument("--compare-ewc", action="store_true")
    parser.add_argument("--workdir", type=Path, help="where the synthetic stores go (default: a temporary folder)")
    parser.add_argument(
        "--tiny",
        action="store_true",
        help="every measurement on a budget of seconds (32 x 32 images, 1 epoch per task): a check "
        "that the program runs, not figures",
    )
    args = parser.parse_args()
    if args.scenes_per_object is None:
        args.scenes_per_object = TINY_SCENES_PER_OBJECT if args.tiny else 100
    require_at_least(1, scenes_per_object=args.scenes_per_object, trials_per_scene=args.trials_per_scene)
    budget = TINY if args.tiny else Budget()
    torch.set_flush_denormal(True)
    config = GraspNetConfig(image_size=(budget.image_size, budget.image_size))
    model = GraspNet(config)
    count = lambda m: sum(p.numel() for p in m.parameters())
    print(f"GraspNet {config}")
    print(
        f"parameters: {count(model):,} (backbone {count(model.backbone):,}, FCC head {count(model.head):,}); "
        f"Grasping Features {model.backbone.output_shape}"
    )
    train_rate, forward_ms, propose_ms = bench_speed(config, budget)
    print(f"training (forward + backward + Adam, batch 4, 2 threads): {train_rate:.0f} images/s")
    print(
        f"inference (1 thread, batch 1): forward {forward_ms:.2f} ms/image, "
        f"propose (forward + decode + sort) {propose_ms:.2f} ms/image"
    )
    if not args.skip_schedule:
        with tempfile.TemporaryDirectory(dir=args.workdir) as folder:
            bench_schedule(config, Path(folder), args.scenes_per_object, args.trials_per_scene, budget.schedule_epochs)
    if args.compare_theta:
        compare_theta(config, budget.theta_scenes, budget.theta_epochs, budget.held_out_scenes)
    if args.compare_ewc:
        compare_ewc(
            config,
            budget.ewc_scenes,
            budget.ewc_epochs,
            budget.ewc_lambdas,
            budget.held_out_scenes,
            budget.ewc_first_epochs,
        )


if __name__ == "__main__":
    run_script(main)
