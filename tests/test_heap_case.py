"""One identity per case: the presets' time steps follow from their stiffness, the folder name
and case.json come from the same case record, and options that make no case of their own are
refused."""
import pytest

from flexchain_tools.core.errors import UserError
from flexchain_tools.model.heap_case import case_name, case_record, make_case
from flexchain_tools.model.presets import PRESETS, stable_time_step


@pytest.mark.parametrize("preset, dt", [("quick", 2.6e-6), ("default", 8.1e-6),
                                        ("paper", 8.1e-7)])
def test_the_presets_time_steps_come_from_the_formula(preset, dt):
    assert PRESETS[preset].dt == stable_time_step(PRESETS[preset].kn) == dt


@pytest.mark.parametrize("protocol", ["lift", "pour", "funnel"])
@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_options_equal_to_the_presets_values_are_the_presets_case(protocol, preset):
    own = make_case(protocol, 12, 0.3, preset)
    p = PRESETS[preset]
    overrides = {"kn": p.kn, "beads": p.beads(12)}
    if protocol == "lift":
        overrides.update(lift_speed=p.lift_speed, aspect_ratio=p.aspect_ratio(12))
    elif protocol == "pour":
        overrides.update(base="rough")
    same = make_case(protocol, 12, 0.3, preset, **overrides)
    assert same == own and case_record(same) == case_record(own)
    assert case_name(same) == case_name(own) == f"{protocol}-M12-mu0.3-{preset}"


def test_every_value_that_differs_from_the_presets_case_is_in_the_name():
    case = make_case("lift", 12, 0.3, "quick", seed=2, beads=1440, lift_speed=0.2, kn=2e5,
                     aspect_ratio=2)
    assert case_name(case, replicas=3) == "lift-M12-mu0.3-quick-N1440-v0.2-ar2-kn200000-seed2-x3"
    flat = make_case("pour", 12, 0.3, "quick", base="flat")
    assert case_name(flat) == "pour-M12-mu0.3-quick-flat"
    funnel = make_case("funnel", 12, 0.3, "default", beads=3228, seed=2)
    assert case_name(funnel) == "funnel-M12-mu0.3-default-N3228-seed2"
    assert case_record(funnel)["protocol"] == "funnel"
    assert case_record(funnel)["base"] is None and case_record(funnel)["aspect_ratio"] is None
    # values that %g would print alike are still told apart
    assert case_name(make_case("lift", 12, 0.3000001, "quick")) != case_name(
        make_case("lift", 12, 0.3, "quick"))


def test_the_presets_beads_are_whole_chains():
    case = make_case("lift", 7, 0.3, "quick")
    assert case.n_beads == 714 == case_record(case)["preset"]["n_beads"]
    assert case_name(make_case("lift", 7, 0.3, "quick", beads=714)) == "lift-M7-mu0.3-quick"


@pytest.mark.parametrize("options, message", [
    ({"beads": 4801}, "--beads 4801 is not a whole number of chains of M = 12: use 4800 or 4812"),
    ({"beads": 13}, "--beads 13 is not a whole number of chains of M = 12: use 12 or 24"),
    ({"beads": 5}, "the case has 5 beads, fewer than one chain of 12"),
    ({"protocol": "pour", "lift_speed": 0.1}, "--lift-speed sets the speed of the lift's tube; "
                                              "the pour has no lift"),
    ({"protocol": "funnel", "lift_speed": 0.1}, "--lift-speed sets the speed of the lift's tube; "
                                                "the funnel rises as the heap grows, at its own "
                                                "pace (docs/heaps.md)"),
    ({"protocol": "funnel", "aspect_ratio": 2.0}, "--aspect-ratio sets the settled column of the "
                                                  "lift protocol; the funnel has none"),
    ({"protocol": "funnel", "base": "rough"}, "--base sets the pour's base; the funnel forms its "
                                              "heap on the plate z = 0 (wall friction only)"),
    ({"protocol": "lift", "base": "flat"}, "--base sets the pour's base; the lift forms its heap "
                                           "on the plate z = 0 (wall friction only)"),
])
def test_options_that_make_no_case_of_their_own_are_refused(options, message):
    protocol = options.pop("protocol", "lift")
    with pytest.raises(UserError) as error:
        make_case(protocol, 12, 0.3, "default", **options)
    assert str(error.value) == message
