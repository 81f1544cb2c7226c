"""The strategies by name, built from a sequence config's ``continual`` section or from the older ``ewc`` and
``replay`` sections."""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from typing import Any

from learners.continual.ewc import EWC
from learners.continual.lwf import LwF
from learners.continual.mas import MAS
from learners.continual.packnet import PackNet
from learners.continual.replay import ExperienceReplay
from learners.continual.si import SI
from learners.continual.strategy import Composite, Naive, Strategy


def offline_ewc(lambda_reg: float = 1000.0) -> Strategy:
    """Offline EWC: one Fisher and anchor per task."""
    return EWC(lambda_reg, online=False)


def replay_ewc(
    buffer_size: int = 100, per_batch: int = 2, seed: int = 0, lambda_reg: float = 1000.0, gamma: float = 1.0
) -> Strategy:
    """Experience replay with online EWC (the replay + regularisation method)."""
    return Composite([ExperienceReplay(buffer_size, per_batch, seed), EWC(lambda_reg, gamma)], name="replay_ewc")


#: name -> factory taking the strategy's hyper-parameters as keyword arguments.
STRATEGIES: dict[str, Callable[..., Strategy]] = {
    "naive": Naive,
    "ewc": EWC,
    "ewc_offline": offline_ewc,
    "si": SI,
    "mas": MAS,
    "lwf": LwF,
    "replay": ExperienceReplay,
    "replay_ewc": replay_ewc,
    "packnet": PackNet,
}


#: The continual method chosen on validation seeds for the best preset's strategies A and B, and the default of
#: teaching a checkpoint new objects (the figures that chose it: configs/benchmark/continual.yaml).
CHOSEN_STRATEGY: dict[str, Any] = {"strategy": "replay", "buffer_size": 300, "per_batch": 4}


#: The strategies that replay earlier tasks' scenes (read from their stores).
REPLAY_STRATEGIES = ("replay", "replay_ewc")


def uses_replay(values: Mapping[str, Any]) -> bool:
    """Whether the ``continual`` section ``values`` replays earlier tasks' scenes."""
    return values.get("strategy") in REPLAY_STRATEGIES


def describe_continual(values: Mapping[str, Any]) -> str:
    """A ``continual`` section in words: ``replay_ewc (buffer_size 300, per_batch 4, lambda_reg 1000)``."""
    params = {k: v for k, v in values.items() if k != "strategy"}
    listed = ", ".join(f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}" for k, v in params.items())
    return f"{values.get('strategy')}" + (f" ({listed})" if listed else "")


def strategy_parameters(name: str) -> list[str]:
    """The hyper-parameters the strategy ``name`` accepts."""
    signature = inspect.signature(STRATEGIES[name])
    return [p for p in signature.parameters if p not in ("prefix", "online")]


def teaching_strategy(name: str | None) -> dict[str, Any] | None:
    """The ``continual`` section a strategy's name on a command line stands for: None, the chosen method
    (:data:`CHOSEN_STRATEGY`); ``checkpoint``: None (a checkpoint's own method); the chosen method's strategy, the
    chosen hyper-parameters; another strategy, its defaults.

    :raises ValueError: an unknown name, naming the known ones."""
    if name is None:
        return dict(CHOSEN_STRATEGY)
    if name == "checkpoint":
        return None
    if name not in STRATEGIES:
        raise ValueError(f"strategy: expected 'checkpoint' or one of {sorted(STRATEGIES)}, got {name!r}")
    return dict(CHOSEN_STRATEGY) if name == CHOSEN_STRATEGY["strategy"] else {"strategy": name}


def build_strategy(values: Mapping[str, Any]) -> Strategy:
    """The strategy of a ``continual`` section: ``{strategy: <name>, <hyper-parameter>: <value>, ...}``.

    :raises ValueError: an unknown strategy or hyper-parameter (naming the valid ones), or a bad value.
    """
    values = dict(values)
    name = values.pop("strategy", None)
    if name not in STRATEGIES:
        raise ValueError(f"continual.strategy must be one of {sorted(STRATEGIES)}, got {name!r}")
    allowed = strategy_parameters(name)
    unknown = sorted(set(values) - set(allowed))
    if unknown:
        raise ValueError(f"continual: strategy {name!r} takes {allowed}, not {unknown}")
    return STRATEGIES[name](**values)


def legacy_strategy(lambda_reg: float, gamma: float, buffer_size: int, per_batch: int, seed: int) -> Strategy:
    """Today's meaning of the ``ewc`` and ``replay`` sections: online EWC (consolidated after every task, even at
    ``lambda_reg`` 0), with experience replay when ``buffer_size`` is positive."""
    ewc = EWC(lambda_reg, gamma)
    if buffer_size == 0:
        return ewc
    return Composite([ExperienceReplay(buffer_size, per_batch, seed), ewc], name="replay_ewc")
