"""Parameter tables: checks that name the value, ranges in words, the Markdown table."""

import pytest

from l2f_core.params import Kind, ParamSpec, ParamTable, validate_values

RATE = ParamSpec("rate_hz", Kind.FLOAT, 10.0, "cycle rate", "Hz", low=0.0, low_open=True,
                 finite=True)  # fmt: skip
WAIT = ParamSpec("wait_s", Kind.FLOAT, 1.0, "wait", "s", low=0.0, finite=True)
MODE = ParamSpec("mode", Kind.STRING, "a", "mode", choices=("a", "b"), dynamic=True)
COUNT = ParamSpec("count", Kind.INT, 0, "count", low=0)


@pytest.mark.parametrize(
    ("spec", "value", "problem"),
    [
        (RATE, float("inf"), "must be finite and > 0, got inf"),
        (RATE, 0.0, "must be finite and > 0, got 0.0"),
        (RATE, "fast", "must be a number, got 'fast'"),
        (WAIT, -1.0, "must be >= 0, got -1.0"),
        (WAIT, float("nan"), "must be >= 0, got nan"),
        (WAIT, float("inf"), "must be >= 0, got inf"),
        (MODE, "c", "must be one of a, b, got 'c'"),
        (COUNT, True, "must be an integer >= 0, got True"),
        (COUNT, -2, "must be >= 0, got -2"),
    ],
)
def test_a_refused_value_is_named_with_the_requirement(spec, value, problem):
    assert spec.problem(value) == problem
    with pytest.raises(ValueError, match=f"^parameter {spec.name} {problem}"):
        spec.validate(value, f"parameter {spec.name}")


def test_valid_values_pass_and_an_int_for_a_float_becomes_a_float():
    assert RATE.validate(5, "x") == 5.0 and isinstance(RATE.validate(5, "x"), float)
    assert WAIT.problem(0.0) == "" and MODE.problem("b") == "" and COUNT.problem(3) == ""


def test_a_table_refuses_a_bad_row_and_unknown_names():
    with pytest.raises(ValueError, match="default must be finite and > 0, got 0.0"):
        ParamSpec("r", Kind.FLOAT, 0.0, "r", low=0.0, low_open=True, finite=True)
    with pytest.raises(ValueError, match="parameter rate_hz twice"):
        ParamTable("n", "node", (RATE, RATE))
    with pytest.raises(ValueError, match="must name an earlier parameter"):
        ParamTable("n", "node", (ParamSpec("p", Kind.INT, 1, "p", default_from="q"),))
    table = ParamTable("n", "A node.", (RATE, WAIT, MODE, COUNT))
    assert validate_values(table, {"rate_hz": 2}) == {"rate_hz": 2.0}
    with pytest.raises(ValueError, match="parameter speed: not a parameter of n"):
        validate_values(table, {"speed": 1.0})
    lines = table.markdown().splitlines()
    assert lines[0] == "## `n`"
    assert "| `wait_s` | float | `1.0` | s | finite, >= 0 | no | wait |" in lines
    assert '| `mode` | string | `"a"` |  | one of a, b | yes | mode |' in lines
