"""wcmps.schema, the one mechanism that checks both the scene's tables and the DEM's [dem]
table: an integer's wrong type says "an integer", a number-or-word key takes its own word, and
a rule beyond the range (a prime seed) is checked after it, each a one-line SceneError naming
the key and the valid range."""

import pytest

from wcmps.errors import SceneError
from wcmps.schema import Key, Rule, check_table, check_value

EVEN = Rule(lambda number: number % 2 == 0, "an even number", "pairs only")


@pytest.mark.parametrize("value, message", [
    ("four", "t.count = 'four' must be an integer in [2, 10]"),
    (True, "t.count = True must be an integer in [2, 10]"),
    (4.5, "t.count = 4.5 must be an integer in [2, 10]"),
    (12, "t.count = 12 is out of range [2, 10]"),
    (5, "t.count = 5 must be an even number in [2, 10] (pairs only)"),
])
def test_an_integer_with_a_rule_is_typed_ranged_then_ruled(value, message):
    with pytest.raises(SceneError) as caught:
        check_value("t.count", Key("int", 2, low=2, high=10, rule=EVEN), value)
    assert str(caught.value) == message


def test_a_rule_passes_what_it_holds_for_and_the_value_comes_back_an_int():
    assert check_value("t.count", Key("int", 2, low=2, high=10, rule=EVEN), 6.0) == 6
    assert isinstance(check_value("t.count", Key("int", 2, low=2, high=10, rule=EVEN), 6.0), int)


def test_a_number_or_word_key_takes_its_word_and_names_it_when_refused():
    density = Key("float_or_word", "match", low=1.0, high=10.0, unit="kg", word="match")
    assert check_value("t.density", density, "match") == "match"
    assert check_value("t.density", density, 3) == 3.0
    with pytest.raises(SceneError) as caught:
        check_value("t.density", density, "auto")
    assert str(caught.value) == "t.density = 'auto' must be \"match\" or a number in [1, 10] kg"
    auto = Key("float_or_word", "auto", low=0.0, low_open=True)  # the word is "auto" unless given
    assert check_table("t", {}, {"speed": auto}) == {"speed": "auto"}
    with pytest.raises(SceneError, match=r"^t.speed = 'match' must be \"auto\" or a number in \(0, inf\)$"):
        check_value("t.speed", auto, "match")
