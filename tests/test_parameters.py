import dataclasses

import pytest

from workbench.models.double_pendulum.parameters import (
    PARAMETER_NAMES,
    DoublePendulumParameters,
    load_parameters,
    v2_parameters,
)
from workbench.models.errors import ConfigError, DataFormatError, UnknownSystemError
from workbench.models.systems import actuated_joint


def test_shipped_models_have_spec_values():
    p = load_parameters("model_1.0")
    assert p.m1 == 0.5234602302310271 and p.r2 == 0.25569305436052964
    assert p.I1 == 0.031887199591513114 and p.Ir == 6.287203962819607e-05
    assert (p.b1, p.b2, p.cf1, p.cf2) == (0.001, 0.001, 0.16, 0.12)
    assert p.torque_limit == (10.0, 10.0)
    q = load_parameters("model_1.1")
    assert (q.Ir, q.b1, q.b2, q.cf1, q.cf2) == (0, 0, 0, 0, 0)
    assert dataclasses.replace(p, Ir=0.0, b1=0.0, b2=0.0, cf1=0.0, cf2=0.0) == q


def test_v2_parameters_is_model_1_1_with_6nm_on_the_actuated_joint():
    base = load_parameters("model_1.1")
    assert v2_parameters("acrobot") == base.replace(torque_limit=(0.0, 6.0))
    assert v2_parameters("pendubot", 3.0) == base.replace(torque_limit=(3.0, 0.0))
    assert actuated_joint("acrobot") == 1 and actuated_joint("pendubot") == 0


def test_vector_order():
    p = load_parameters("model_1.0")
    assert list(p.vector()) == [getattr(p, k) for k in PARAMETER_NAMES]


@pytest.mark.parametrize(
    "change", [{"m1": 0.0}, {"l2": -1.0}, {"Ir": -1e-5}, {"g": float("nan")}, {"torque_limit": (1.0, -1.0)}]
)
def test_invalid_parameters_are_rejected(change):
    with pytest.raises(ConfigError):
        load_parameters("model_1.0").replace(**change)


def test_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        load_parameters("model_1.0").m1 = 1.0  # type: ignore[misc]


def test_bad_files(tmp_path):
    with pytest.raises(DataFormatError, match="model_1.0"):
        load_parameters("model_1.O")
    bad = tmp_path / "p.yml"
    bad.write_text("m1: 1.0\n")
    with pytest.raises(DataFormatError, match="missing keys"):
        load_parameters(bad)


def test_unknown_system():
    with pytest.raises(UnknownSystemError, match="acrobot, pendubot"):
        v2_parameters("acrobt")


def test_constructor_requires_keywords():
    with pytest.raises(TypeError):
        DoublePendulumParameters(1.0, 1.0, 1.0, 1.0, 0.5, 0.5, 1.0, 1.0)  # type: ignore[misc]
