"""The --grid grammar and the product: against --set's own parser and counting invariants."""

import itertools

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from smaexp.errors import UsageError
from smaexp.spec.overrides import parse_override
from smaexp.sweep.grid import expand, parse_axis, parse_grid, seed_list, split_values

TOKEN = st.text(alphabet=st.characters(blacklist_characters=",[]{}'\"\\", blacklist_categories=("Cs", "Cc")),
                min_size=1, max_size=6).filter(lambda s: s.strip() == s and s)


@given(st.lists(TOKEN, min_size=1, max_size=6))
@settings(max_examples=60, deadline=None)
def test_plain_values_split_at_every_comma(tokens):
    assert split_values(",".join(tokens)) == tokens


@pytest.mark.parametrize("text, values", [
    ("4,8,16", ["4", "8", "16"]),
    ("null,[0.5,16.5]", ["null", "[0.5,16.5]"]),                 # a list's commas stay inside
    ("{a: 1, b: 2},{a: 3}", ["{a: 1, b: 2}", "{a: 3}"]),
    ("'a,b',c", ["'a,b'", "c"]),                                  # quoted comma
    ('"x,y"', ['"x,y"']),
    (r"a\,b,c", ["a,b", "c"]),                                     # escaped comma
    ("[[1,2],[3]],[]", ["[[1,2],[3]]", "[]"]),
])
def test_split_keeps_brackets_and_quotes_whole(text, values):
    assert split_values(text) == values


@pytest.mark.parametrize("text", ["1,,2", "1,", ",1", "[1,2", "1]", "'a,b", "{a: 1"])
def test_split_rejects_malformed_values(text):
    with pytest.raises(ValueError):
        split_values(text)


@pytest.mark.parametrize("item", ["controller.kp=4,8.0,1e-3", "controller.bounds=eq29,nonnegative,none",
                                  "controller.adapt_range_mm=null,[0.5,16.5]", "outputs.pace=null,2",
                                  "controller.adapt=true,false", "name='a,b',c"])
def test_values_parse_exactly_as_set_does(item):
    a = parse_axis(item)
    for i, text in enumerate(a.texts):
        path, value = parse_override(a.override(i))  # the --set parser is the oracle
        assert path == a.path and value == a.values[i] and type(value) is type(a.values[i])


@pytest.mark.parametrize("item, words", [
    ("controller.kp", "KEY=V1,V2"), ("controller.kp=1,,2", "empty value"),
    ("controller.kp=1,1", "twice"), ("=1,2", "bad key path"), ("a..b[x]=1", "bad key path")])
def test_bad_items_name_the_item(item, words):
    with pytest.raises(UsageError) as e:
        parse_axis(item)
    assert e.value.key == f"--grid {item}" and words in str(e.value)


def test_a_key_given_twice_or_also_by_set_is_an_error():
    with pytest.raises(UsageError, match="also given by --grid controller.kp=1"):
        parse_grid(["controller.kp=1,2", "controller.kp=3"])
    with pytest.raises(UsageError, match="also given by --set controller.ki=2"):
        parse_grid(["controller.ki=1,3"], fixed=["controller.ki=2"])


@given(st.lists(st.integers(1, 4), min_size=0, max_size=3), st.integers(1, 3))
@settings(max_examples=30, deadline=None)
def test_product_has_every_combination_once_seeds_innermost(sizes, n_seeds):
    axes = parse_grid([f"k{j}=" + ",".join(str(v) for v in range(n)) for j, n in enumerate(sizes)])
    seeds = seed_list(7, n_seeds)
    pts = expand(axes, seeds, fixed=["duration=2"])
    n = 1
    for s in sizes:
        n *= s
    assert len(pts) == n * n_seeds
    assert [p.index for p in pts] == list(range(len(pts)))
    combos = [(p.choice, p.seed) for p in pts]
    assert len(set(combos)) == len(combos)
    assert set(combos) == set(itertools.product(itertools.product(*(range(s) for s in sizes)), seeds))
    for k, p in enumerate(pts):
        assert p.seed == seeds[k % n_seeds]                       # seeds vary fastest
        assert p.overrides[0] == "duration=2"                     # fixed --set items first
        assert p.overrides[-1] == f"seed={p.seed}"
        assert list(p.overrides[1:-1]) == [a.override(i) for a, i in zip(axes, p.choice)]


def test_seeds_start_at_the_specs_own_seed():
    assert seed_list(1, 3) == [1, 2, 3]
    with pytest.raises(UsageError):
        seed_list(1, 0)


def test_a_bad_set_key_is_named_by_its_option():
    with pytest.raises(UsageError) as err:
        parse_grid(["controller.kp=1,2"], fixed=["controller[=2"])
    assert err.value.key == "--set controller[=2" and "bad key path" in str(err.value)
