import math

import pytest

from flexjoint import InvalidParameterError, JointParams, UnknownOptionError


def test_paper_values_and_frequency():
    p = JointParams.paper()
    assert (p.K, p.J_m, p.J_l, p.Mgl) == (120.0, 10.0, 8.0, 10.0)
    assert p.omega == pytest.approx(math.sqrt(120.0 / 8.0), rel=1e-15)


@pytest.mark.parametrize("field", ["K", "J_m", "J_l"])
@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_rejects_bad_values_naming_field(field, bad):
    kw = JointParams.paper().to_dict()
    kw[field] = bad
    with pytest.raises(InvalidParameterError, match=field):
        JointParams(**kw)


def test_negative_gravity_rejected_and_zero_allowed():
    with pytest.raises(InvalidParameterError, match="Mgl"):
        JointParams.paper().replace(Mgl=-1.0)
    assert JointParams.paper().replace(Mgl=0.0).Mgl == 0.0


def test_unknown_key_suggests_close_match():
    with pytest.raises(UnknownOptionError, match="did you mean 'J_l'"):
        JointParams.from_dict({"K": 1, "J_m": 1, "J_ll": 1, "Mgl": 0})


@pytest.mark.parametrize(
    ("factory", "bad", "suggestion"),
    [
        ("JointParams", {"K": 1, "J_m": 1, "J_l": 1, "Mgll": 0}, "Mgl"),
        ("FixedTimeNTSMC", {"alpa": 0.5}, "alpha"),
        ("FiniteTimeNTSMC", {"kapa1": 3.0}, "kappa1"),
        ("Disturbance", {"step_amp": 1.0}, "step_amplitude"),
    ],
)
def test_unknown_constructor_keyword_is_named_with_a_suggestion(factory, bad, suggestion):
    import flexjoint as fj

    with pytest.raises(fj.UnknownKeywordError, match=f"did you mean '{suggestion}'") as info:
        getattr(fj, factory)(**bad)
    # still a TypeError, as Python's own unknown-keyword error is
    assert isinstance(info.value, TypeError)
