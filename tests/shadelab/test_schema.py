"""shadelab.schema: one message format, naming the field, for every spec (here the ones technique
parameters use beside numbers and strings: OneOf, Nullable)."""

import pytest

from shadelab.errors import ConfigError
from shadelab.schema import Ctx, Integer, Nullable, OneOf, String, Vector


def _fails(spec, value, field="knob"):
    with pytest.raises(ConfigError) as exc:
        spec.check(value, Ctx(field))
    return exc.value


def test_one_of_matches_within_a_kind():
    spec = OneOf((12, 42, 162))
    assert spec.check(42, Ctx("views")) == 42 and spec.check(42.0, Ctx("views")) == 42
    for bad in (43, "42", True, [42], None):
        err = _fails(spec, bad, "views")
        assert err.field == "views" and "expected one of: 12, 42, 162" in err.message
    assert OneOf((None, "auto")).check(None, Ctx("x")) is None
    assert _fails(OneOf((True,)), 1).message.startswith("unknown value 1;")


def test_one_of_speaks_as_string_choices_do():
    a = _fails(OneOf(("a", "b")), "c").message
    b = _fails(String(("a", "b")), "c").message
    assert a == b == "unknown value 'c'; expected one of: a, b"


def test_nullable_accepts_null_or_its_item():
    spec = Nullable(Integer(ge=1, le=4))
    assert spec.check(None, Ctx("resolution")) is None and spec.check(3, Ctx("resolution")) == 3
    err = _fails(spec, 9, "resolution")
    assert err.field == "resolution" and err.message == "expected an integer >= 1 and <= 4, got 9"
    assert spec.describe() == "null or an integer >= 1 and <= 4"


def test_a_vector_of_integers_names_the_element():
    spec = Vector(2, Integer(ge=2))
    assert spec.check([64, 32], Ctx("grid")) == (64, 32)
    assert _fails(spec, [64, 1], "grid").field == "grid[1]"
    assert _fails(spec, [64], "grid").field == "grid"
