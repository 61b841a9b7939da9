"""`calibrate`: the bracketing and refinement of mu on stub responses (monotone, noisy, curved,
out of reach, several chain lengths), and the command on the sweep machinery with fake heaps."""
import json
import math
from dataclasses import asdict

import numpy as np
import pandas as pd
import pytest

from flexchain_tools.cli import main
from flexchain_tools.core.errors import UserError
from flexchain_tools.studies import replicas
from flexchain_tools.studies.calibrate import (Estimate, calibrate, heap_line,
                                               least_squares_mu, plot_calibration)
from study_fakes import FakeHeaps


def stub(response, sem=0.5, noise=0.0, seed=0, chain_lengths=(1,)):
    """evaluate(mu): the angle response(m, mu) + Gaussian noise of `noise` deg, with the
    standard error `sem`, for each chain length; counts its calls."""
    rng = np.random.default_rng(seed)

    def evaluate(mu):
        evaluate.calls.append(mu)
        return [Estimate(m, response(m, mu) + noise * rng.standard_normal(), sem, 3, 3)
                for m in chain_lengths]
    evaluate.calls = []
    return evaluate


def linear(m, mu):
    return 20.0 + 30.0 * mu


def heaps_of(result, index=0):
    """(mu, angle) of single heaps that reproduce each evaluation of the result's line: as many
    as its piles, with its mean and its SD exactly."""
    mus, angles = [], []
    for evaluation in result["evaluations"]:
        if evaluation["mu"] not in result["line_mus"]:
            continue
        e = evaluation["chain_lengths"][index]
        pattern = np.arange(e["n_piles"]) - (e["n_piles"] - 1) / 2
        pattern /= pattern.std(ddof=1)
        sd = e["sem_deg"] * math.sqrt(e["n_piles"])
        mus += [evaluation["mu"]] * e["n_piles"]
        angles += list(e["mean_deg"] + sd * pattern)
    return np.array(mus), np.array(angles)


def line_mu(mus, angles, target):
    """mu where the least-squares line through the heaps meets `target`, and its standard error
    (the line's at that mu over the slope), by numpy's fit and its covariance."""
    (slope, intercept), cov = np.polyfit(mus, angles, 1, cov=True)
    mu = (target - intercept) / slope
    line_sem = math.sqrt(cov[1, 1] + mu**2 * cov[0, 0] + 2 * mu * cov[0, 1])
    return mu, line_sem / abs(slope)


def test_a_linear_response_is_solved_with_its_uncertainty_from_the_line_through_its_heaps():
    evaluate = stub(linear)
    result = calibrate(evaluate, [1], [26.0])
    assert result["status"] == "converged"
    assert result["mu"] == pytest.approx(0.2, abs=1e-3)             # (26 - 20) / 30
    # the line runs through all three evaluations' 9 heaps: the bracket's ends and the point
    # that converged
    assert result["line_mus"] == [e["mu"] for e in result["evaluations"]]
    mu, uncertainty = line_mu(*heaps_of(result), 26.0)
    assert result["mu"] == pytest.approx(mu, rel=1e-9)
    assert result["mu_uncertainty"] == pytest.approx(uncertainty, rel=1e-9)
    assert result["lines"]["1"]["n_heaps"] == 9
    assert result["lines"]["1"]["slope_deg"] == pytest.approx(30.0)
    assert evaluate.calls[:2] == [0.05, 1.0] and result["n_evaluations"] == 3
    assert result["n_runs"] == 3 * 3
    assert [e["mu"] for e in result["evaluations"]] == sorted(evaluate.calls)


def test_a_curved_response_converges_within_the_uncertainty():
    def curved(m, mu):
        return 20.0 + 25.0 * (1.0 - math.exp(-3.0 * mu))
    evaluate = stub(curved, sem=0.3)
    result = calibrate(evaluate, [1], [40.0])
    exact = -math.log(1.0 - 20.0 / 25.0) / 3.0                      # 0.536
    assert result["status"] in ("converged", "resolution")
    final = [e for e in result["evaluations"] if e["mu"] == pytest.approx(result["mu"], abs=0.02)]
    assert final, result
    assert abs(curved(1, result["mu"]) - 40.0) <= 2 * 0.3
    assert result["mu"] == pytest.approx(exact, abs=0.02)
    assert len(evaluate.calls) <= 10


@pytest.mark.parametrize("seed", range(5))
def test_a_noisy_response_lands_within_a_few_uncertainties(seed):
    evaluate = stub(linear, sem=0.5, noise=0.5, seed=seed)
    result = calibrate(evaluate, [1], [35.0])
    assert result["status"] in ("converged", "resolution")
    assert abs(result["mu"] - 0.5) <= 4 * result["mu_uncertainty"] + 0.01
    assert len(evaluate.calls) <= 10


@pytest.mark.parametrize("target, words", [(80.0, "20.0 to 50.0 deg"), (12.0, "21.5 to 50.0")])
def test_a_target_out_of_reach_is_said_with_the_reachable_range(target, words):
    evaluate = stub(linear)
    result = calibrate(evaluate, [1], [target], mu_range=(0.0, 1.0) if target > 50 else
                       (0.05, 1.0))
    assert result["status"] == "out of reach" and result["mu"] is None
    assert words in result["message"] and f"target {target:g}" in result["message"]
    assert len(evaluate.calls) == 2


def test_several_chain_lengths_share_one_mu_by_weighted_least_squares():
    offsets = {4: 30.0, 12: 34.0, 24: 36.0}
    sems = {4: 0.4, 12: 0.8, 24: 1.6}

    def evaluate(mu):
        return [Estimate(m, offsets[m] + 20.0 * mu, sems[m], 3, 3) for m in (4, 12, 24)]
    targets = [38.0, 44.0, 47.0]            # exact mu: 0.4, 0.5, 0.55
    result = calibrate(evaluate, [4, 12, 24], targets)
    # the weighted least-squares mu, computed directly: minimise sum w (a + 20 mu - t)^2 with w
    # one over the square of each length's own mu uncertainty times the slope
    own = [line_mu(*heaps_of(result, i), t) for i, t in enumerate(targets)]
    w = np.array([1 / (20.0 * uncertainty) ** 2 for _, uncertainty in own])
    exact = np.array([mu for mu, _ in own])
    assert exact == pytest.approx([0.4, 0.5, 0.55])
    expected = float(w @ exact / w.sum())
    assert result["status"] in ("converged", "resolution")
    assert result["mu"] == pytest.approx(expected, abs=1e-6)
    assert result["mu_uncertainty"] == pytest.approx(1 / math.sqrt((w * 400).sum()), rel=1e-6)
    residuals = result["residuals_at_mu_deg"]
    assert residuals["4"] == pytest.approx(offsets[4] + 20 * expected - 38.0)


def test_each_evaluation_takes_its_uncertainty_from_the_sd_pooled_over_all():
    """Replicas that happen to agree at one mu do not make its mean look exact: the standard
    error of every evaluation is the SD pooled over the evaluations of its chain length (by
    degrees of freedom) over the root of its pile count, updated as evaluations come in."""
    sds = {0.05: 6.0, 1.0: 4.0}

    def evaluate(mu):
        n = 4 if mu in sds else 6
        return [Estimate(12, 20.0 + 30.0 * mu, sds.get(mu, 0.5) / math.sqrt(n), n, n)]
    result = calibrate(evaluate, [12], [35.5])
    n = {e["mu"]: e["chain_lengths"][0]["n_piles"] for e in result["evaluations"]}
    sd = {e["mu"]: e["chain_lengths"][0]["sem_deg"] * math.sqrt(n[e["mu"]])
          for e in result["evaluations"]}
    pooled = math.sqrt(sum((n[mu] - 1) * sd[mu] ** 2 for mu in n) / sum(k - 1 for k in n.values()))
    assert result["pooled_sd_deg"]["12"] == pytest.approx(pooled)
    assert len(n) >= 3 and pooled > 2.0
    for e in result["evaluations"]:
        assert e["uncertainty_deg"] == pytest.approx(pooled / math.sqrt(n[e["mu"]]))
    # the inner evaluation's own SD, 0.5 deg, would have put 35.5 outside its 0.2 deg; the
    # pooled one holds it within
    assert result["status"] == "converged"


def test_the_line_counts_the_heaps_scatter_about_it_not_only_within_each_evaluation():
    """Means that bend away from the line widen its residual SD, and so mu's uncertainty,
    beyond the replicas' own scatter: the line is that of single heaps (numpy's fit over heaps
    with each evaluation's count, mean and SD gives the same)."""
    def points(means):
        return [{"mu": mu, "estimates": [Estimate(12, mean, 1.0 / math.sqrt(4), 4, 4)]}
                for mu, mean in zip((0.1, 0.12, 0.16), means)]
    straight = points((38.0, 40.0, 44.0))
    bent = points((38.0, 43.0, 44.0))
    for evaluations, scatter in ((straight, 1.0), (bent, None)):
        mu, uncertainty, _, (line,) = least_squares_mu(evaluations, [41.0])
        result = {"line_mus": [0.1, 0.12, 0.16],
                  "evaluations": [{"mu": p["mu"], "chain_lengths": [asdict(p["estimates"][0])]}
                                  for p in evaluations]}
        assert (mu, uncertainty) == pytest.approx(line_mu(*heaps_of(result), 41.0), rel=1e-9)
        assert line.n_heaps == 12
        if scatter:                      # on the line: only the replicas' SD, 9 of 10 dof
            assert line.residual_sd_deg == pytest.approx(math.sqrt(9 / 10) * scatter)
    assert heap_line(bent, 0).residual_sd_deg > 1.5 * heap_line(straight, 0).residual_sd_deg


def test_an_end_without_piles_moves_halfway_in_until_its_heaps_are_piles():
    """Free beads at low mu spread into a layer, which has no angle: the lower end moves to the
    middle of the range, where the heaps are piles, and the calibration goes on from there."""
    def evaluate(mu):
        if mu < 0.2:
            return [Estimate(1, None, None, 0, 3)]
        return [Estimate(1, 20.0 + 30.0 * mu, 0.5, 3, 3)]
    result = calibrate(evaluate, [1], [35.0], (0.05, 1.0))
    assert result["status"] == "converged" and result["mu"] == pytest.approx(0.5, abs=1e-3)
    # 0.525 gave 35.75 deg, above the target as 1.0 did: the target lies between the layer at
    # 0.05 and 0.525, and the middle of that gap (29 deg) brackets it with 1.0
    tried = [e["mu"] for e in result["evaluations"]]
    assert tried[:2] == [0.05, 0.288] and {0.525, 1.0} <= set(tried)
    layer = result["evaluations"][0]["chain_lengths"][0]
    assert layer["mean_deg"] is None and layer["n_piles"] == 0


def test_a_target_beyond_the_piles_that_the_range_gives_is_out_of_reach():
    def evaluate(mu):          # piles of 40 deg below mu = 0.5, no piles above
        piles = 3 if mu < 0.5 else 1
        return [Estimate(24, 40.0, 0.5 if piles > 1 else None, piles, 3)]
    result = calibrate(evaluate, [24], [45.0])
    assert result["status"] == "out of reach"
    assert "(of [0.05, 1]; beyond, the heaps were no piles): the angles reach M = 24: 40.0 to " \
           "40.0 deg (target 45)" in result["message"]
    # the piles' end closed in on the onset of the columns at 0.5
    piles = [e["mu"] for e in result["evaluations"] if e["chain_lengths"][0]["sem_deg"]]
    assert 0.49 < max(piles) < 0.5


def test_an_angle_that_peaks_inside_the_range_is_said_to():
    """The lift's angle of free beads at 40 mm/s rises with mu up to about 0.5 and falls beyond
    (at mu = 1 the tube's wall friction carries the column up): a target near the peak lies
    on neither side of both ends."""
    measured = {0.05: None, 0.169: None, 0.288: 19.3, 0.5: 34.6, 0.525: 34.2, 1.0: 17.1}

    def evaluate(mu):
        angle = measured.get(mu, 34.6 - 300 * (mu - 0.5) ** 2 if mu > 0.2 else None)
        return [Estimate(1, angle, 0.8 if angle else None, 3 if angle else 0, 3)]
    result = calibrate(evaluate, [1], [36.0])
    assert result["status"] == "out of reach"
    assert "the angle of M = 1 is not monotonic in mu: it peaks at 34.2 deg at mu = 0.525" in \
        result["message"] and result["message"].endswith("choose a --mu-range on one side of it")


def test_heaps_that_are_no_piles_stop_the_calibration_plainly():
    def evaluate(mu):
        return [Estimate(24, 41.0, None, 1, 3)]
    result = calibrate(evaluate, [24], [45.0], max_evaluations=4)
    assert result["status"] == "no pile" and result["n_evaluations"] == 4
    assert "M = 24 gave 1 pile(s) in 3 replicas" in result["message"]
    assert result["pooled_sd_deg"] == {"24": None} and result["lines"] == {}


def test_the_plot_draws_evaluations_without_a_standard_error(tmp_path):
    """A single pile has a mean but no SD; with no evaluation of two piles there is no pooled
    SD either: the plot still draws the means."""
    result = calibrate(lambda mu: [Estimate(24, 41.0, None, 1, 3)], [24], [45.0],
                       max_evaluations=2)
    plot_calibration(result, tmp_path / "calibration.png")
    assert (tmp_path / "calibration.png").read_bytes().startswith(b"\x89PNG")


def test_a_falling_response_is_bracketed_too():
    evaluate = stub(lambda m, mu: 50.0 - 30.0 * mu)
    result = calibrate(evaluate, [1], [35.0])
    assert result["status"] == "converged" and result["mu"] == pytest.approx(0.5, abs=1e-3)


# --- the command, on the sweep and replica machinery -------------------------------------------

def heap_angle(case):
    """The fake heaps' angle: linear in mu, with a spread of 1 deg over the seeds."""
    return {"regime": "pile", "angle": 20.0 + 30.0 * case.mu + (case.seed - 2) * 1.0}


def test_the_command_calibrates_through_sweep_cases_and_resumes(tmp_path, monkeypatch, capsys):
    fake = FakeHeaps(heap_angle)
    monkeypatch.setattr(replicas, "run_heap", fake)
    out = tmp_path / "cal"
    command = ["calibrate", "--preset", "quick", "--chain-length", "1", "--target-angle", "26",
               "--out", str(out)]
    assert main(command) == 0
    printed = capsys.readouterr().out
    calibration = json.loads((out / "calibration.json").read_text())
    assert calibration["status"] == "converged"
    assert calibration["mu"] == pytest.approx(0.2, abs=0.01)
    assert calibration["replicas"] == 3 and calibration["n_runs"] == 3 * len(
        calibration["evaluations"])
    assert f"mu = {calibration['mu']:.4g} +- " in printed
    # each evaluation is a sweep case with 3 replicas in the calibration folder
    results = pd.read_csv(out / "results.csv")
    aggregates = results[results["row"] == "aggregate"]
    assert sorted(aggregates["mu"]) == sorted(e["mu"] for e in calibration["evaluations"])
    assert aggregates["angle_sem_deg"].tolist() == pytest.approx(
        [1 / math.sqrt(3)] * len(aggregates))
    assert (out / "calibration.png").read_bytes().startswith(b"\x89PNG")
    assert (out / "command.txt").read_text().startswith("scripts/flexchain calibrate --preset")
    # a second call finds every replica complete and gives the same result
    runs = len(fake.calls)
    fake.calls.clear()
    assert main(command) == 0
    assert all((run_dir / "summary.json").is_file() for _, run_dir, _ in fake.calls)
    assert len(fake.calls) == runs
    assert json.loads((out / "calibration.json").read_text()) == calibration


def test_a_round_trip_records_the_known_mu_and_whether_it_was_recovered(tmp_path, monkeypatch,
                                                                        capsys):
    monkeypatch.setattr(replicas, "run_heap", FakeHeaps(heap_angle))
    # the fake heaps' mean angle over seeds 1-3 at mu = 0.5 is 20 + 30 x 0.5 = 35 deg
    for known, recovered in ((0.5, True), (0.3, False)):
        out = tmp_path / f"round-trip-{known}"
        assert main(["calibrate", "--preset", "quick", "--chain-length", "1", "--target-angle",
                     "35", "--known-mu", str(known), "--out", str(out)]) == 0
        calibration = json.loads((out / "calibration.json").read_text())
        assert calibration["mu"] == pytest.approx(0.5, abs=calibration["mu_uncertainty"])
        assert calibration["known_mu"] == known
        assert calibration["known_mu_recovered"] is recovered
        assert ("recovers" if recovered else "misses") in capsys.readouterr().out


def test_a_heap_that_fails_stops_the_calibration_with_its_error(tmp_path, monkeypatch,
                                                               capsys):
    class FailingHeaps(FakeHeaps):
        def __call__(self, case, run_dir, **options):
            if case.mu == 1.0 and case.seed == 2:
                raise UserError("LIGGGHTS stopped: ERROR: Lost atoms (a test failure)")
            return super().__call__(case, run_dir, **options)

    monkeypatch.setattr(replicas, "run_heap", FailingHeaps(heap_angle))
    out = tmp_path / "cal"
    assert main(["calibrate", "--preset", "quick", "--chain-length", "1", "--target-angle", "26",
                 "--out", str(out)]) == 2
    error = capsys.readouterr().err
    assert "at mu = 1, 1 heap(s) failed (seed 2: " in error
    assert "the calibration stops; the same command continues it once the cause is fixed" in error
    results = pd.read_csv(out / "results.csv")
    assert (results["regime"] == "failed").sum() == 1


@pytest.mark.parametrize("options, message", [
    (["--target-angle", "26", "--known-mu", "1.5"],
     "--known-mu must lie in the --mu-range [0.05, 1], got 1.5"),
    (["--target-angle", "26", "--replicas", "1"],
     "--replicas must be an integer >= 2 (a calibration needs a standard error), got 1"),
    (["--target-angle", "abc"], "--target-angle must be angles in degrees between 0 and 90"),
    (["--target-angle", "95"], "got '95'"),
    (["--target-angle", "nan"], "got 'nan'"),
    (["--target-angle", "26", "30"], "needs one angle per --chain-length: got 2 for 1"),
    (["--target-angle", "26", "--mu-range", "0.5", "0.1"], "--mu-range must satisfy"),
    (["--target-angle", "26", "--max-evaluations", "1"], "--max-evaluations must be at least 2"),
])
def test_bad_calibrate_options_are_clear_errors(tmp_path, monkeypatch, capsys, options, message):
    fake = FakeHeaps(heap_angle)
    monkeypatch.setattr(replicas, "run_heap", fake)
    out = tmp_path / "cal"
    assert main(["calibrate", "--preset", "quick", "--chain-length", "1", "--out", str(out),
                 *options]) == 2
    error = capsys.readouterr().err
    assert error.startswith("flexchain calibrate: error: ") and message in error
    assert fake.calls == [] and not out.exists()
