"""``rubbersheet compile``'s library side (api.precompile): every built-in
entry point has a target, and a target compiled once is not compiled again."""

import pytest

from rubbersheet.api import precompile
from rubbersheet.engine import builtin
from rubbersheet.spacetime import cached


def test_every_entry_point_has_a_target():
    covered = {d.__name__ for target in precompile.TARGETS for d in target.dispatchers()}
    entry_points = {f.__name__ for pair in builtin.ENTRY_POINTS.values() for f in pair} | {"observe_samples"}
    integrators = {name for name, f in vars(cached).items() if name.endswith(("_integrate", "_monitor"))
                   and getattr(f, "__module__", None) == cached.__name__}
    assert covered == entry_points | integrators


def test_a_compiled_target_is_not_compiled_again():
    calls = []
    first = precompile.compile_engines(["dop853_membrane"], progress=lambda *a: calls.append(a))
    second = precompile.compile_engines(["dop853_membrane"])
    assert [entry.name for entry in first] == ["dop853_membrane"] and first[0].seconds > 0
    assert calls == [(0, 1, "dop853_membrane"), (1, 1, "")]
    assert second[0].compiled is False and second[0].seconds < 1.0


def test_an_unknown_target_is_named_with_the_allowed_ones():
    with pytest.raises(ValueError, match=r"unknown target 'dop853'; allowed: dop853_membrane, "):
        precompile.compile_engines(["dop853"])


def test_the_api_offers_it():
    import rubbersheet as rs

    assert rs.compile_engines is precompile.compile_engines
