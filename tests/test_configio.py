"""wmlabel.configio (settings dicts ↔ dataclasses), wmlabel.log (the warnings channel), wmlabel.progress."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import pytest

from wmlabel.annotate import AnnotateConfig
from wmlabel.annotate.config import settings_of
from wmlabel.configio import config_from_dict, config_to_dict
from wmlabel.errors import InputError
from wmlabel.log import WeightlessWarning, warn
from wmlabel.progress import progress_bar, track
from wmlabel.scene.infer import InferConfig


@dataclass
class _Inner:
    gain: float = 1.0
    names: tuple[str, ...] = ("a",)


@dataclass
class _Outer:
    rate_hz: float = 50.0
    inner: _Inner = field(default_factory=_Inner)
    limits: tuple[float, float] | None = None

    def __post_init__(self):
        if self.rate_hz <= 0:
            raise ValueError(f"rate_hz must be positive, got {self.rate_hz}")


def test_nested_tables_and_tuples_round_trip():
    cfg = config_from_dict(_Outer, {"rate_hz": 30, "inner": {"names": ["x", "y"]}, "limits": [0.0, 1.0]})
    assert cfg == _Outer(rate_hz=30, inner=_Inner(names=("x", "y")), limits=(0.0, 1.0))
    d = config_to_dict(cfg)
    assert d == {"rate_hz": 30, "inner": {"gain": 1.0, "names": ["x", "y"]}, "limits": [0.0, 1.0]}
    assert config_from_dict(_Outer, d) == cfg


def test_unknown_keys_are_refused_with_file_and_key(tmp_path):
    path = tmp_path / "cfg.toml"
    with pytest.raises(InputError) as e:
        config_from_dict(_Outer, {"rate_hz": 30, "inner": {"gian": 2.0}}, path=path, where="stages.x")
    msg = str(e.value)
    assert msg.startswith(f"{path}: ") and "'gian'" in msg and "[stages.x.inner]" in msg and "\n" not in msg
    with pytest.raises(InputError, match="rate_hz must be positive"):
        config_from_dict(_Outer, {"rate_hz": -1}, path=path)


def test_annotate_and_infer_settings_refuse_unknown_keys():
    with pytest.raises(InputError, match="unknown key 'contact_distance'"):
        AnnotateConfig.from_dict({"contact_distance": 0.02})
    with pytest.raises(InputError, match="unknown key 'no_such_setting'"):
        InferConfig.from_dict({"no_such_setting": 1})
    cfg = AnnotateConfig(root_contact_bodies=("pelvis",))
    params = {**cfg.to_dict(), "friction_coefficient_used": 1.0}  # as a labels file stores them
    assert AnnotateConfig.from_dict(settings_of(params)) == cfg
    assert InferConfig.from_dict(InferConfig().to_dict()) == InferConfig()


def test_one_warning_category_shown_as_one_line():
    with pytest.warns(WeightlessWarning, match="joints dropped"):
        warn("joints dropped")
    shown = warnings.formatwarning("joints dropped", WeightlessWarning, "x.py", 3)
    assert shown == "warning: joints dropped\n"
    assert "UserWarning" in warnings.formatwarning("other", UserWarning, "x.py", 3)  # others keep Python's format


def test_progress_yields_everything_and_counts(capsys):
    assert list(track(range(5), description="x")) == list(range(5))
    done = []
    with progress_bar(3, "work") as advance:
        for i in range(3):
            done.append(i)
            advance()
    assert done == [0, 1, 2]
    assert capsys.readouterr().out == ""  # never on stdout


def test_scene_dicts_refuse_unknown_keys_and_round_trip():
    from wmlabel.scene import Scene, preset

    scene = preset("bed", incline_deg=30.0)
    assert Scene.from_dict(scene.to_dict()).to_dict() == scene.to_dict()
    with pytest.raises(InputError, match="unknown key 'frction' in \\[scene\\]"):
        Scene.from_dict({**scene.to_dict(), "frction": 0.5})
    bad_box = {**scene.to_dict()["boxes"][0], "colour": "red"}
    with pytest.raises(InputError, match="unknown key 'colour' in \\[boxes.0\\]"):
        Scene.from_dict({"boxes": [bad_box]})
