"""heap's defaults follow the calibration of the chain length's group: single beads get the mu
and the lab case they were calibrated on (the lift at D = 16 mm, H/D 4, 5 mm/s, mu = 0.272, as
docs/validation/lab-calibration-M1 ran it), chains theirs (the lab's funnel, 3,360 beads fed 240
at a time, mu = 0.111, as docs/validation/lab-calibration-M12 ran it); every given option
overrides its part. Other commands keep mu = 0.3."""
import json
from pathlib import Path

import pandas as pd
import pytest

from flexchain_tools.cli import build_parser, main
from flexchain_tools.commands.heap import case_from_args, describe_case, with_calibrated_defaults
from flexchain_tools.core.errors import UserError
from flexchain_tools.model.heap_case import make_case

VALIDATION = Path(__file__).resolve().parents[1] / "docs" / "validation"
STUDY = VALIDATION / "lab-calibration-M1"
CHAINS_STUDY = VALIDATION / "lab-calibration-M12"


def heap_case(*options):
    args = build_parser().parse_args(["heap", *map(str, options)])
    return case_from_args(with_calibrated_defaults(args))


def test_single_beads_default_to_the_lift_they_were_calibrated_on():
    calibration = json.loads((STUDY / "calibration.json").read_text())
    rows = pd.read_csv(STUDY / "results.csv")
    case = heap_case("-M", 1)
    assert case.mu == round(calibration["mu"], 3) == 0.272
    study = rows[(rows["row"] == "replica") & (rows["mu"].round(3) == case.mu)]
    assert len(study) == 4
    for field, value in [("protocol", case.protocol), ("preset", case.preset.name),
                         ("chain_length", case.chain_length), ("n_beads", case.n_beads),
                         ("lift_speed", case.preset.lift_speed), ("kn", case.preset.kn),
                         ("tube_diameter_m", case.tube_diameter)]:
        assert (study[field] == value).all(), field
    assert case == make_case("lift", 1, 0.272, "default", lift_speed=0.005, aspect_ratio=4.0,
                             tube_diameter=0.016)


@pytest.mark.parametrize("options, changed", [
    (["--mu", 0.3], {"mu": 0.3}),
    (["--lift-speed", 0.01], {"lift_speed": 0.01}),
    (["--aspect-ratio", 8], {"aspect_ratio": 8.0}),
    (["--tube-diameter", 22], {"tube_diameter": 0.022}),
])
def test_each_given_option_overrides_its_part_of_the_calibrated_case(options, changed):
    values = dict(protocol="lift", chain_length=1, mu=0.272, preset="default",
                  lift_speed=0.005, aspect_ratio=4.0, tube_diameter=0.016)
    values.update(changed)
    assert heap_case("-M", 1, *options) == make_case(**values)


def test_given_beads_set_the_h_d_in_the_calibrated_tube_or_with_an_h_d_the_tube():
    in_tube = heap_case("-M", 1, "--beads", 3000)
    assert (in_tube.tube_diameter, in_tube.n_beads) == (0.016, 3000)
    assert in_tube.aspect_ratio > 4
    sized = heap_case("-M", 1, "--beads", 3000, "--aspect-ratio", 2)
    assert sized == make_case("lift", 1, 0.272, "default", beads=3000, aspect_ratio=2.0,
                              lift_speed=0.005)


@pytest.mark.parametrize("options, protocol", [(["--protocol", "pour"], "pour"),
                                               (["--base", "flat"], "pour"),
                                               (["--protocol", "funnel"], "funnel")])
def test_another_method_keeps_the_single_beads_mu(options, protocol):
    case = heap_case("-M", 1, *options)
    assert (case.protocol, case.mu, case.tube_diameter) == (protocol, 0.272, None)


def test_other_presets_keep_their_method_but_take_the_calibrated_mu():
    case = heap_case("-M", 1, "--preset", "quick")
    assert case == make_case(None, 1, 0.272, "quick")


def test_chains_of_12_default_to_the_fed_funnel_they_were_calibrated_on():
    calibration = json.loads((CHAINS_STUDY / "calibration.json").read_text())
    rows = pd.read_csv(CHAINS_STUDY / "results.csv")
    study = rows[rows["row"] == "replica"]
    case = heap_case()
    assert calibration["chain_lengths"] == [12] and calibration["target_angles_deg"] == [41.0]
    assert case.mu == round(calibration["mu"], 3) == 0.111
    assert study["mu"].min() < case.mu < study["mu"].max()
    for field, value in [("protocol", case.protocol), ("preset", case.preset.name),
                         ("chain_length", case.chain_length), ("n_beads", case.n_beads),
                         ("feed_beads", case.feed_beads), ("kn", case.preset.kn)]:
        assert (study[field] == value).all(), field
    assert case == make_case("funnel", 12, 0.111, "default", beads=3360, feed_beads=240)


@pytest.mark.parametrize("m, beads, feed", [(4, 3360, 240), (24, 3360, 240), (2, 3360, 240),
                                            (7, 3360, 238), (48, 3360, 240), (100, 3400, 200)])
def test_other_chains_take_the_same_funnel_in_the_nearest_whole_chains(m, beads, feed):
    assert heap_case("-M", m) == make_case("funnel", m, 0.111, "default", beads=beads,
                                           feed_beads=feed)


def test_a_given_fill_or_portion_overrides_the_calibrated_ones():
    assert heap_case("--beads", 96) == make_case("funnel", 12, 0.111, "default", beads=96,
                                                 feed_beads=96)
    assert heap_case("--feed-beads", 480) == make_case("funnel", 12, 0.111, "default",
                                                       beads=3360, feed_beads=480)
    assert heap_case("--mu", 0.3) == make_case("funnel", 12, 0.3, "default", beads=3360,
                                               feed_beads=240)


@pytest.mark.parametrize("options, refused, protocol", [
    (["-M", 12, "--aspect-ratio", 4], "--aspect-ratio", "lift"),
    (["-M", 4, "--lift-speed", 0.01], "--lift-speed", "lift"),
    (["-M", 24, "--tube-diameter", 16], "--tube-diameter", "lift"),
    (["-M", 1, "--feed-beads", 240], "--feed-beads", "funnel"),
])
def test_an_option_of_the_other_method_is_refused_with_the_protocol_to_give(options, refused,
                                                                            protocol):
    with pytest.raises(UserError) as error:
        heap_case(*options)
    assert f"takes no {refused}; give --protocol {protocol} for it" in str(error.value)
    given = heap_case(*options, "--protocol", protocol)
    assert (given.protocol, given.mu) == (protocol, 0.272 if options[1] == 1 else 0.111)


@pytest.mark.parametrize("options, protocol", [(["--protocol", "pour"], "pour"),
                                               (["--base", "flat"], "pour"),
                                               (["--protocol", "lift"], "lift"),
                                               (["--preset", "quick"], None)])
def test_another_method_or_preset_keeps_the_chains_mu(options, protocol):
    assert heap_case("-M", 12, *options) == make_case(
        protocol, 12, 0.111, "quick" if "quick" in options else "default",
        base="flat" if "flat" in options else None)


def test_sweeps_keep_mu_0_3():
    args = build_parser().parse_args(["sweep", "-M", "1", "--out", "x"])
    assert args.mu == [0.3] and args.protocol is None


def test_the_printed_case_names_method_tube_mass_and_mu():
    assert describe_case(heap_case("-M", 1), 2) == (
        "case: cylinder lift, D = 16.0 mm, aiming at H/D 4, lifted at 5 mm/s; 1657 beads "
        "(54.5 g) of M = 1; mu = 0.272 (calibrated for single beads to the lab's 33 deg, "
        "docs/validation/lab-calibration-M1); k_n = 1e4 N/m; seed 1; 2 rank(s)")
    assert describe_case(heap_case("-M", 1, "--mu", 0.3, "--kn", 3e4), 1).endswith(
        "mu = 0.3 (not the calibrated 0.272 of single beads); k_n = 30000 N/m; seed 1; "
        "1 rank(s)")
    assert describe_case(heap_case(), 2) == (
        "case: the lab's funnel, a 15 mm mouth 2 cm above the heap, fed 240 beads at a time; "
        "3360 beads (110.5 g) of M = 12; mu = 0.111 (calibrated for chains to the lab's 41 deg, "
        "docs/validation/lab-calibration-M12); k_n = 1e4 N/m; seed 1; 2 rank(s)")
    assert describe_case(heap_case("-M", 24), 2).endswith(
        "3360 beads (110.5 g) of M = 24; mu = 0.111 (the chains' mu, calibrated on M = 12 to the "
        "lab's 41 deg, docs/validation/lab-calibration-M12); k_n = 1e4 N/m; seed 1; 2 rank(s)")


def test_prepare_only_prints_the_case_and_writes_the_calibrated_lift(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["heap", "-M", "1", "--prepare-only", "--out", str(out)]) == 0
    assert capsys.readouterr().out.startswith("case: cylinder lift, D = 16.0 mm")
    record = json.loads((out / "case.json").read_text())["case"]
    assert (record["protocol"], record["mu"], record["tube_diameter"]) == ("lift", 0.272, 0.016)
