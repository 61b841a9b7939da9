"""One identity per case: the presets' time steps follow from their stiffness, the folder name
and case.json come from the same case record, and options that make no case of their own are
refused."""
import pytest

from flexchain_tools.core.errors import UserError
from flexchain_tools.model.heap_case import case_name, case_record, container_radius, make_case
from flexchain_tools.model.presets import (LAB_FULL_BEADS, PRESET_PROTOCOLS, PRESETS,
                                           stable_time_step)


@pytest.mark.parametrize("preset, dt", [("quick", 2.6e-6), ("default", 8.1e-6),
                                        ("paper", 8.1e-7)])
def test_the_presets_time_steps_come_from_the_formula(preset, dt):
    assert PRESETS[preset].dt == stable_time_step(PRESETS[preset].kn) == dt


@pytest.mark.parametrize("protocol", ["lift", "pour", "funnel"])
@pytest.mark.parametrize("preset", sorted(set(PRESETS) - set(PRESET_PROTOCOLS)))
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


def test_the_lab_full_preset_is_the_labs_lift_of_its_mass_in_its_16_mm_cylinder():
    for chain_length in (1, 12, 24):
        case = make_case(None, chain_length, 0.3, "lab-full")
        assert case.protocol == "lift" and case.tube_diameter == 0.016
        assert case.n_beads == LAB_FULL_BEADS - LAB_FULL_BEADS % chain_length
        assert case.preset.lift_speed == 0.001
        # the same case with the preset's values given, and no part of them in its name
        same = make_case("lift", chain_length, 0.3, "lab-full", beads=case.n_beads,
                         tube_diameter=0.016, lift_speed=0.001)
        assert same == case and case_name(same) == f"lift-M{chain_length}-mu0.3-lab-full"
    # 34,000 beads of M = 12 settle about 100 diameters high in the 16 mm tube (about 1.7 m)
    assert 90 < make_case(None, 12, 0.3, "lab-full").aspect_ratio < 120
    # an H/D of its own: the beads follow from it in the preset's tube
    taller = make_case(None, 12, 0.3, "lab-full", aspect_ratio=20)
    assert taller.tube_diameter == 0.016 and 6000 < taller.n_beads < 7500
    with pytest.raises(UserError, match="--preset lab-full is a lift: leave out --protocol pour"):
        make_case("pour", 12, 0.3, "lab-full")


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


# --- the lab's tube: a fixed diameter ---

BEAD_VOLUME = 3.14159265358979 / 6 * 0.002**3     # m^3, a bead of 2 mm


def test_in_a_tube_of_given_diameter_the_beads_follow_from_the_aspect_ratio():
    # chains of 12 settle in a tube of radius 8 mm to phi = 0.503 - 0.263 * d0 / R (heaps.md)
    phi = 0.503 - 0.263 * 0.002 / 0.008
    column = 3.14159265358979 * 0.008**2 * (10 * 0.016)      # H/D 10 in D = 16 mm
    expected = round(column * phi / BEAD_VOLUME / 12) * 12
    case = make_case("lift", 12, 0.3, tube_diameter=0.016, aspect_ratio=10)
    assert case.n_beads == expected == 3360
    assert container_radius(case) == 0.008
    # the case's H/D is that of the whole chains it holds
    assert case.aspect_ratio == pytest.approx(3360 * BEAD_VOLUME / (phi * column / 10))
    assert case_name(case) == "lift-M12-mu0.3-default-N3360-D16mm"
    assert case.bead_mass == pytest.approx(3360 * BEAD_VOLUME * 7850)


def test_in_a_tube_of_given_diameter_the_aspect_ratio_follows_from_the_beads():
    phi = 0.581 - 0.166 * 0.002 / 0.011                     # single beads, D = 22 mm
    case = make_case("lift", 1, 0.3, tube_diameter=0.022, beads=5000)
    height = 5000 * BEAD_VOLUME / (phi * 3.14159265358979 * 0.011**2)
    assert case.aspect_ratio == pytest.approx(height / 0.022)
    assert case.n_beads == 5000 and case_name(case) == "lift-M1-mu0.3-default-N5000-D22mm"
    # the preset's H/D when neither is given
    assert make_case("lift", 1, 0.3, tube_diameter=0.022).aspect_ratio == pytest.approx(1.0,
                                                                                       rel=0.01)


@pytest.mark.parametrize("protocol, options, message", [
    ("lift", {"tube_diameter": 0.016, "beads": 3228, "aspect_ratio": 10},
     "--tube-diameter with both --beads and --aspect-ratio: give one of the two, the other "
     "follows from the tube (the lab fixes the tube and sets the H/D by the mass it pours in)"),
    ("pour", {"tube_diameter": 0.016}, "--tube-diameter sets the lift's tube; the pour has none"),
    ("lift", {"tube_diameter": 0.0099}, "--tube-diameter must lie in [10, 1000] mm (5 bead "
                                        "diameters to 1 m), got 9.9 mm"),
    ("lift", {"tube_diameter": 1.5}, "--tube-diameter must lie in [10, 1000] mm (5 bead "
                                     "diameters to 1 m), got 1500 mm"),
])
def test_a_tube_that_makes_no_case_is_refused(protocol, options, message):
    with pytest.raises(UserError) as error:
        make_case(protocol, 12, 0.3, "default", **options)
    assert str(error.value) == message


def test_the_command_takes_the_tube_in_mm_and_refuses_metres(capsys, tmp_path):
    from flexchain_tools.cli import main
    assert main(["heap", "--protocol", "lift", "--tube-diameter", "0.016", "--prepare-only",
                 "--out", str(tmp_path / "run")]) == 2
    assert capsys.readouterr().err == (
        "flexchain heap: error: --tube-diameter is the tube's inner diameter in mm, got 0.016: "
        "0.016 looks like metres; for a 16 mm tube give --tube-diameter 16\n")
    assert not (tmp_path / "run").exists()
