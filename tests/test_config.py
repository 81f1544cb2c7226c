"""The config loader (grasp_env.config): typed dataclasses from YAML and ``key.sub=value`` overrides."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
import yaml

from grasp_env.config import ConfigError, apply_overrides, flag_overrides, load_config, parse_override, to_raw


@dataclass
class Inner:
    rate: float = 0.5
    sizes: tuple[int, ...] = (1, 2)
    pair: tuple[float, float] = (0.9, 0.99)
    label: str | None = None

    def __post_init__(self) -> None:
        if self.rate < 0:
            raise ValueError(f"rate must be >= 0, got {self.rate}")


@dataclass
class Task:
    name: str
    epochs: int | None = None


@dataclass
class Outer:
    name: str = "run"
    steps: int = 10
    flag: bool = False
    mode: bool | str = False
    inner: Inner = field(default_factory=Inner)
    optional_inner: Inner | None = None
    tasks: list[Task] = field(default_factory=list)
    free: dict[str, Any] = field(default_factory=lambda: {"a": 1, "b": 2})
    per_agent: dict[str, dict[str, Any]] = field(default_factory=lambda: {"x": {"n": 1, "m": 2}, "y": {"n": 3}})


def write(tmp_path: Path, values: dict) -> Path:
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(values))
    return path


def test_overrides_parse_yaml_values_and_dotted_keys():
    assert parse_override("inner.rate=0.25") == ("inner.rate", 0.25)
    assert parse_override("tasks=[a, b]") == ("tasks", ["a", "b"])
    assert parse_override("flag=true") == ("flag", True)
    assert parse_override("label=null") == ("label", None)
    assert parse_override("name=a=b") == ("name", "a=b")
    for bad in ("novalue", "=3", "a..b=1", "inner.=2"):
        with pytest.raises(ConfigError, match="KEY=VALUE"):
            parse_override(bad)
    # The override helper of scripts/reproduce.py, now the loader's: nested values set from YAML text.
    values = {"ewc": {"lambda_reg": 1000.0}}
    apply_overrides(dict, values, ["ewc.lambda_reg=10000", "augment=true", "feature_sources.sources=[grasping]"])
    assert values == {"ewc": {"lambda_reg": 10000}, "augment": True, "feature_sources": {"sources": ["grasping"]}}


def test_file_and_overrides_build_nested_typed_dataclasses(tmp_path):
    path = write(tmp_path, {"steps": 3, "inner": {"rate": 1, "sizes": [4, 5, 6]}, "tasks": [{"name": "t0"}]})
    config = load_config(Outer, path, ["inner.pair=[0.5, 0.6]", ("name", "given"), "tasks.0.epochs=7", "mode=dihedral"])
    assert config.steps == 3 and config.name == "given" and config.mode == "dihedral"
    assert isinstance(config.inner, Inner) and config.inner.rate == 1.0 and isinstance(config.inner.rate, float)
    assert config.inner.sizes == (4, 5, 6) and config.inner.pair == (0.5, 0.6)
    assert config.tasks == [Task("t0", 7)]
    assert load_config(Outer) == Outer()


def test_an_override_of_a_section_the_file_leaves_out_starts_from_its_default():
    config = load_config(Outer, values={}, overrides=["free.a=5", "per_agent.x.n=9", "inner.label=hi"])
    assert config.free == {"a": 5, "b": 2}
    assert config.per_agent == {"x": {"n": 9, "m": 2}, "y": {"n": 3}}
    assert config.inner == Inner(label="hi")
    # What the file gives is the base an override changes.
    config = load_config(Outer, values={"per_agent": {"z": {"n": 0}}}, overrides=["per_agent.x.n=9"])
    assert config.per_agent == {"z": {"n": 0}, "x": {"n": 9}}


def test_unknown_keys_are_refused_with_the_key_and_the_valid_ones(tmp_path):
    with pytest.raises(ConfigError, match=r"unknown keys \['stepz'\] in config; expected some of \[.*'steps'"):
        load_config(Outer, write(tmp_path, {"stepz": 3}))
    with pytest.raises(
        ConfigError,
        match=r"unknown keys \['rat'\] in inner; expected some of \['label', 'pair', "
        r"'rate', 'sizes'\]",
    ):
        load_config(Outer, values={"inner": {"rat": 1}})
    with pytest.raises(ConfigError, match=r"override 'inner.rat': unknown key 'rat' in inner; expected one of"):
        load_config(Outer, overrides=["inner.rat=1"])
    with pytest.raises(ConfigError, match=r"unknown keys \['epoch'\] in tasks\[0\]"):
        load_config(Outer, values={"tasks": [{"name": "a", "epoch": 1}]})
    with pytest.raises(ConfigError, match=r"tasks\[0\]: missing required keys \['name'\]"):
        load_config(Outer, values={"tasks": [{"epochs": 1}]})


def test_values_of_the_wrong_type_are_refused_with_where_and_what(tmp_path):
    cases = [
        ({"steps": "ten"}, r"steps: expected an int, got 'ten'"),
        ({"steps": 2.5}, r"steps: expected an int, got 2.5"),
        ({"flag": 1}, r"flag: expected true or false, got 1"),
        ({"steps": True}, r"steps: expected an int, got True"),
        ({"inner": {"rate": "fast"}}, r"inner.rate: expected a number, got 'fast'"),
        ({"inner": {"sizes": [1, "b"]}}, r"inner.sizes\[1\]: expected an int, got 'b'"),
        ({"inner": {"pair": [1.0]}}, r"inner.pair: expected 2 values"),
        ({"inner": 3}, r"inner: expected a mapping of Inner's keys, got 3"),
        ({"inner": None}, r"inner: expected a mapping of Inner's keys, got None"),
        ({"mode": 3}, r"mode: expected true or false or a string, got 3"),
        ({"tasks": {"name": "a"}}, r"tasks: expected a list of a mapping of Task's keys"),
    ]
    for values, message in cases:
        with pytest.raises(ConfigError, match=message):
            load_config(Outer, write(tmp_path, values))
    with pytest.raises(ConfigError, match=r"inner.rate: expected a number, got 'x'"):
        load_config(Outer, overrides=["inner.rate=x"])
    # A dataclass's own check names the section it is in.
    with pytest.raises(ConfigError, match=r"inner: rate must be >= 0, got -1.0"):
        load_config(Outer, overrides=["inner.rate=-1"])
    assert load_config(Outer, values={"optional_inner": None}).optional_inner is None
    assert load_config(Outer, values={"optional_inner": {}}).optional_inner == Inner()


def test_overrides_cannot_reach_into_values_that_are_not_sections():
    with pytest.raises(ConfigError, match=r"optional_inner is null, so it has no 'rate' to set"):
        load_config(Outer, overrides=["optional_inner.rate=1"])
    with pytest.raises(ConfigError, match=r"steps is 10, not a section"):
        load_config(Outer, values={"steps": 10}, overrides=["steps.x=1"])
    with pytest.raises(ConfigError, match=r"tasks is a list of 1; '3' is not one of its indices"):
        load_config(Outer, values={"tasks": [{"name": "a"}]}, overrides=["tasks.3.epochs=1"])


def test_a_config_round_trips_through_raw_data(tmp_path):
    config = load_config(Outer, values={"tasks": [{"name": "a", "epochs": 2}], "inner": {"sizes": [3]}})
    raw = to_raw(config)
    assert raw["inner"]["sizes"] == [3] and raw["tasks"] == [{"name": "a", "epochs": 2}]
    assert load_config(Outer, write(tmp_path, raw)) == config


def test_flag_overrides_map_the_options_given_to_their_keys_in_order():
    import argparse

    args = argparse.Namespace(workers=0, backend=None, steps=3, out=Path("runs/x"), compare=[Path("a"), "b"])
    keys = {
        "steps": "steps",
        "workers": ("data.workers", "evaluation.workers"),
        "backend": "data.backend",
        "out": "output_dir",
        "compare": "compare_with",
    }
    assert flag_overrides(args, keys) == [
        ("steps", 3),
        ("data.workers", 0),
        ("evaluation.workers", 0),
        ("output_dir", "runs/x"),
        ("compare_with", ["a", "b"]),
    ]
    assert flag_overrides({"steps": 3, "backend": None}, ["backend", "steps"]) == [("steps", 3)]
    config = load_config(Outer, None, flag_overrides(argparse.Namespace(steps=7, name=None), ["steps", "name"]))
    assert config.steps == 7
    with pytest.raises(KeyError):
        flag_overrides(argparse.Namespace(), ["steps"])


@pytest.mark.parametrize(
    ("text", "number"), [("1e-4", 1e-4), ("1E-4", 1e-4), ("5e3", 5000.0), (".5", 0.5), ("1_000", 1000.0), ("2", 2.0)]
)
def test_a_float_takes_every_way_of_writing_a_number(tmp_path, text, number):
    # YAML 1.1 reads 1e-4 (no decimal point) as a string; a float field takes what float() reads.
    (tmp_path / "config.yaml").write_text(f"inner: {{rate: {text}}}\n")
    from_file = load_config(Outer, tmp_path / "config.yaml")
    from_override = load_config(Outer, overrides=[f"inner.rate={text}", f"inner.pair=[{text}, {text}]"])
    for rate in (from_file.inner.rate, from_override.inner.rate, *from_override.inner.pair):
        assert rate == number and isinstance(rate, float)


def test_an_int_takes_integers_only():
    assert load_config(Outer, overrides=["steps=1_000"]).steps == 1000
    for text, shown in (("1e3", "'1e3'"), ("1E3", "'1E3'"), ("2.0", "2.0"), ("ten", "'ten'")):
        with pytest.raises(ConfigError, match=rf"^steps: expected an int, got {shown}$"):
            load_config(Outer, overrides=[f"steps={text}"])
