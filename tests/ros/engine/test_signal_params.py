"""Parameters of the activation dynamics (and the EMG chain): parsed, refused with the allowed values."""

from __future__ import annotations

import pytest

from muscle_ros.ros.errors import ParameterError
from muscle_ros.ros.engine.group_params import parse_group
from muscle_ros.ros.engine.params import parse_params
from muscle_ros.signals import ActivationKind


def test_activation_parameters_parse_and_bad_values_name_the_allowed_ones():
    p = parse_params({"activation_dynamics": "first_order", "activation_time_constant": 0.015,
                      "deactivation_time_constant": 0.05, "activation_shape_factor": -2.0})
    ap = p.activation_params()
    assert ap.kind is ActivationKind.FIRST_ORDER and ap.dynamic
    assert (ap.activation_time_constant, ap.deactivation_time_constant, ap.shape_factor) == (0.015, 0.05, -2.0)
    assert not parse_params({}).activation_params().dynamic                    # default: none
    for raw, needle in (({"activation_dynamics": "second_order"}, "none, first_order"),
                        ({"activation_time_constant": 0.0}, "time constant > 0 s"),
                        ({"deactivation_time_constant": 50.0}, "at most 10 s"),
                        ({"activation_shape_factor": 30.0}, r"\[-20, 20\]")):
        with pytest.raises(ParameterError, match=needle):
            parse_params(raw)


def test_activation_dynamics_is_per_muscle_in_a_group():
    g = parse_group({"muscles": ["a", "b"], "a.activation_dynamics": "first_order", "activation_time_constant": 0.02})
    a, b = (s.params.activation_params() for s in g.muscles)
    assert a.dynamic and not b.dynamic and a.activation_time_constant == b.activation_time_constant == 0.02
    with pytest.raises(ParameterError, match="b.activation_dynamics"):
        parse_group({"muscles": ["a", "b"], "b.activation_dynamics": "fast"})
