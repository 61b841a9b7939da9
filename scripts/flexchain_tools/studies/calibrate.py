"""Calibrating mu = mu_s = mu_r against measured angles of repose (section 5 of the model's
source, docs/model.md).

The angle is measured with replicas at a friction coefficient by an evaluation function,
evaluate(mu) -> [Estimate per chain length], that the command builds on sweep.run_sweep (each
evaluation is one sweep case per chain length, with replicas, in the calibration folder) and a
test replaces by a stub.

For one chain length the residual is r(mu) = mean angle - target, with the standard error s of
the mean over the pile replicas. That s is the SD pooled over every evaluation of the chain
length (the replicas' variances weighted by their degrees of freedom) over sqrt(piles): the SD of
a few replicas is itself uncertain by some 40%, and a single evaluation's small SD must not make
its mean look exact. The pooled SD is recomputed as evaluations come in. For several chain
lengths, one mu serves them all: r is the mean of the residuals weighted by w_i = 1/s_i^2, and
its uncertainty 1/sqrt(sum w_i).
1. Bracket: r at both ends of the range. An end whose heaps are no piles (free beads spread into
   a layer at low mu) moves halfway towards the other end until they are. Both above zero (or
   both below) beyond the uncertainty: the target is out of reach; the reachable angles are
   reported.
2. Refine: regula falsi with the Illinois rule (an end kept twice in a row has its residual
   halved, so that a curved r(mu) does not stall one end) until |r| <= its uncertainty at the
   new point ("converged"), or the bracket's angle change is within twice the uncertainty
   ("resolution": the noise cannot tell the points apart), or max_evaluations.
3. Result: each chain length's angle is fitted by a line a_i + b_i mu through every heap of the
   evaluations in the final bracket (its ends included; ordinary least squares over the single
   heaps, computed from each evaluation's pile count, mean and SD). Its residual SD (within the
   evaluations and about the line) gives the line's standard error V_i at mu. The least-squares
   mu minimises sum w_i (a_i + b_i mu - t_i)^2 with w_i = 1/V_i, and its uncertainty is
   1/sqrt(sum w_i b_i^2) (for one chain length: the line's standard error at mu over its slope).
"""
import math
from dataclasses import asdict, dataclass
from typing import Callable, Optional

import numpy as np

MU_RANGE = (0.05, 1.0)
MAX_EVALUATIONS = 10
MU_DIGITS = 3        # mu is rounded to this many significant digits: folder names, repeats
SD_FLOOR = 1e-3      # deg: replicas that agree exactly (a stub) still get a finite weight


@dataclass(frozen=True)
class Estimate:
    """The angle of one chain length at one mu, over its replicas."""
    chain_length: int
    mean_deg: Optional[float]      # over the pile replicas
    sem_deg: Optional[float]       # standard error of that mean (>= 2 piles)
    n_piles: int
    n_replicas: int

    @property
    def sd_deg(self) -> Optional[float]:
        """The SD of the pile replicas' angles (from the standard error)."""
        return None if self.sem_deg is None else self.sem_deg * math.sqrt(self.n_piles)


def round_mu(mu: float) -> float:
    return float(f"{mu:.{MU_DIGITS}g}")


class Calibration:
    """The state of one calibration: every evaluation, by mu."""

    def __init__(self, evaluate: Callable, chain_lengths, targets):
        self.evaluate = evaluate
        self.chain_lengths = list(chain_lengths)
        self.targets = list(targets)
        self.points = {}

    def at(self, mu) -> dict:
        mu = round_mu(mu)
        if mu not in self.points:
            estimates = list(self.evaluate(mu))
            if [e.chain_length for e in estimates] != self.chain_lengths:
                raise ValueError(f"the evaluation of mu = {mu} gave chain lengths "
                                 f"{[e.chain_length for e in estimates]}, "
                                 f"not {self.chain_lengths}")
            self.points[mu] = {"mu": mu, "estimates": estimates}
            self._update_residuals()
        return self.points[mu]

    def pooled_sd(self, index: int) -> Optional[float]:
        """The angle's SD pooled over the evaluations of chain length number `index` that have
        one (>= 2 piles); None if none has."""
        estimates = [p["estimates"][index] for p in self.points.values()
                     if p["estimates"][index].sem_deg is not None]
        dof = sum(e.n_piles - 1 for e in estimates)
        if not dof:
            return None
        return math.sqrt(sum((e.n_piles - 1) * e.sd_deg**2 for e in estimates) / dof)

    def _update_residuals(self):
        """Every point's residual and its uncertainty, from the SDs pooled so far (in place:
        the points that calibrate() holds see the update)."""
        sds = [self.pooled_sd(i) for i in range(len(self.chain_lengths))]
        for point in self.points.values():
            estimates = point["estimates"]
            if any(e.sem_deg is None for e in estimates):
                point.update(residual_deg=None, uncertainty_deg=None)
                continue
            sems = np.array([max(sd, SD_FLOOR) / math.sqrt(e.n_piles)
                             for sd, e in zip(sds, estimates)])
            weights = 1 / sems**2
            residuals = np.array([e.mean_deg - t for e, t in zip(estimates, self.targets)])
            point.update(residual_deg=float(weights @ residuals / weights.sum()),
                         uncertainty_deg=float(1 / math.sqrt(weights.sum())))


def calibrate(evaluate, chain_lengths, targets, mu_range=MU_RANGE,
              max_evaluations=MAX_EVALUATIONS) -> dict:
    """Find the mu whose angles match `targets` (one per chain length); see the module's doc.
    Returns the result: status, message, mu, mu_uncertainty, ..., and every evaluation."""
    c = Calibration(evaluate, chain_lengths, targets)
    lo, hi = _pile_ends(c, mu_range, max_evaluations)
    for point in (lo, hi):
        unusable = [e for e in point["estimates"] if e.sem_deg is None]
        if unusable:
            e = unusable[0]
            return _result(c, "no pile", f"at mu = {point['mu']:g}, M = {e.chain_length} gave "
                           f"{e.n_piles} pile(s) in {e.n_replicas} replicas, fewer than the 2 "
                           "an uncertainty needs, and no mu between the range's ends that was "
                           "tried did better: choose a --mu-range in which the heaps are piles",
                           None)
    ends = (lo, hi)
    for point in ends:
        if abs(point["residual_deg"]) <= point["uncertainty_deg"]:
            return _result(c, "converged", f"the target lies within the uncertainty at "
                           f"mu = {point['mu']:g}, an end of the range", (lo, hi))
    if (lo["residual_deg"] > 0) == (hi["residual_deg"] > 0):
        reach = "; ".join(
            f"M = {m}: {a.mean_deg:.1f} to {b.mean_deg:.1f} deg (target {t:g})"
            for m, t, a, b in zip(c.chain_lengths, c.targets, lo["estimates"], hi["estimates"]))
        moved = ("" if (lo["mu"], hi["mu"]) == tuple(mu_range) else
                 f" (of [{mu_range[0]:g}, {mu_range[1]:g}]; beyond, the heaps were no piles)")
        return _result(c, "out of reach", f"the target is out of reach for mu in "
                       f"[{lo['mu']:g}, {hi['mu']:g}]{moved}: the angles reach {reach}"
                       + _turning_note(c), None)
    if lo["residual_deg"] > 0:       # the angle falls with mu: keep lo as the negative end
        lo, hi = hi, lo
    r_lo, r_hi, kept = lo["residual_deg"], hi["residual_deg"], None
    while len(c.points) < max_evaluations:
        slope = (r_hi - r_lo) / (hi["mu"] - lo["mu"])
        noise = max(lo["uncertainty_deg"], hi["uncertainty_deg"])
        if abs(hi["residual_deg"] - lo["residual_deg"]) <= 2 * noise:
            return _result(c, "resolution", "the angle changes across the bracket by no more "
                           "than twice its uncertainty: more replicas would narrow it", (lo, hi))
        mu = round_mu(lo["mu"] - r_lo / slope)
        if mu in c.points:
            return _result(c, "resolution", f"the next mu, {mu:g}, was already evaluated at "
                           f"{MU_DIGITS} significant digits", (lo, hi))
        point = c.at(mu)
        if point["residual_deg"] is None:
            e = next(e for e in point["estimates"] if e.sem_deg is None)
            return _result(c, "no pile", f"at mu = {mu:g}, M = {e.chain_length} gave "
                           f"{e.n_piles} pile(s) in {e.n_replicas} replicas", (lo, hi))
        if abs(point["residual_deg"]) <= point["uncertainty_deg"]:
            return _result(c, "converged", f"the target lies within the uncertainty at "
                           f"mu = {mu:g}", (lo, hi, point))
        if point["residual_deg"] < 0:
            lo, r_lo = point, point["residual_deg"]
            r_hi = r_hi / 2 if kept == "hi" else r_hi
            kept = "hi"
        else:
            hi, r_hi = point, point["residual_deg"]
            r_lo = r_lo / 2 if kept == "lo" else r_lo
            kept = "lo"
    return _result(c, "not converged", f"{max_evaluations} evaluations did not bring the "
                   "target within the uncertainty", (lo, hi))


def _turning_note(c: Calibration) -> str:
    """Why a target can be out of reach between ends that reach it: the angle of a chain
    length rises and falls again (or falls and rises) over the evaluations, by more than twice
    the standard errors; empty if it does not."""
    notes = []
    for i, m in enumerate(c.chain_lengths):
        points = sorted(((p["mu"], p["estimates"][i]) for p in c.points.values()
                         if p["estimates"][i].sem_deg is not None), key=lambda point: point[0])
        if len(points) < 3:
            continue
        for pick, word in ((max, "peaks"), (min, "dips")):
            k = points.index(pick(points, key=lambda point: point[1].mean_deg))
            if 0 < k < len(points) - 1:
                middle, sides = points[k][1], (points[0][1], points[-1][1])
                if all(abs(middle.mean_deg - e.mean_deg)
                       > 2 * math.hypot(middle.sem_deg, e.sem_deg) for e in sides):
                    notes.append(f"the angle of M = {m} is not monotonic in mu: it {word} at "
                                 f"{middle.mean_deg:.1f} deg at mu = {points[k][0]:g} "
                                 f"({sides[0].mean_deg:.1f} at {points[0][0]:g}, "
                                 f"{sides[1].mean_deg:.1f} at {points[-1][0]:g})")
    if not notes:
        return ""
    return ("; " + "; ".join(notes) + ": choose a --mu-range on one side of it")


def _has_angle(point) -> bool:
    return all(e.sem_deg is not None for e in point["estimates"])


def _pile_ends(c: Calibration, mu_range, max_evaluations) -> tuple:
    """The bracket's ends: the evaluations at the range's ends, where an end whose heaps give
    no angle (a layer of free beads at low mu, a standing column of chains at high mu) moves
    halfway towards the other. If both ends then lie on the same side of the target, the
    target may lie between a moved end and the last mu beyond it without an angle: that gap is
    halved in turn. Until the ends give angles on both sides, the gap closes to the digits of
    round_mu, or no evaluation is left."""
    ends = {"lo": c.at(mu_range[0]), "hi": c.at(mu_range[1])}
    beyond = {}        # by side: the nearest mu on that side whose heaps gave no angle
    while len(c.points) < max_evaluations:
        lo, hi = ends["lo"], ends["hi"]
        without = [side for side in ("lo", "hi") if not _has_angle(ends[side])]
        if without:
            side = without[0]
            beyond[side] = ends[side]
        elif any(abs(p["residual_deg"]) <= p["uncertainty_deg"] for p in (lo, hi)):
            break
        elif (lo["residual_deg"] > 0) == (hi["residual_deg"] > 0) and beyond:
            side = "lo" if "lo" in beyond else "hi"
        else:
            break
        inner = ends["hi" if side == "lo" else "lo"] if without else ends[side]
        middle = round_mu((beyond[side]["mu"] + inner["mu"]) / 2)
        if middle in c.points:
            break
        point = c.at(middle)
        if _has_angle(point) or not _has_angle(ends[side]):
            ends[side] = point
        if not _has_angle(point):
            beyond[side] = point
    return ends["lo"], ends["hi"]


@dataclass(frozen=True)
class HeapLine:
    """The least-squares line angle = intercept + slope mu through every pile replica of some
    evaluations of one chain length."""
    slope_deg: float
    intercept_deg: float
    residual_sd_deg: float      # of the heaps about the line: their scatter and its lack of fit
    n_heaps: int
    mean_mu: float              # the heaps' mean mu
    spread_mu: float            # sum over the heaps of (mu - mean_mu)^2

    def sem_at(self, mu: float) -> float:
        """The standard error of the line at `mu`."""
        return self.residual_sd_deg * math.sqrt(
            1 / self.n_heaps + (mu - self.mean_mu) ** 2 / self.spread_mu)


def heap_line(points, index: int) -> HeapLine:
    """The line through the heaps of chain length number `index` in `points`, from each
    evaluation's pile count n, mean and SD: ordinary least squares over single heaps needs
    only these (the heaps' residual sum of squares is sum (n - 1) SD^2 within the evaluations
    plus sum n (mean - line)^2 about the line)."""
    estimates = [p["estimates"][index] for p in points]
    mus = np.array([p["mu"] for p in points])
    n = np.array([e.n_piles for e in estimates], dtype=float)
    means = np.array([e.mean_deg for e in estimates])
    sds = np.array([e.sd_deg for e in estimates])
    heaps = n.sum()
    mean_mu, mean_angle = n @ mus / heaps, n @ means / heaps
    spread = n @ (mus - mean_mu) ** 2
    slope = n @ ((mus - mean_mu) * (means - mean_angle)) / spread
    intercept = mean_angle - slope * mean_mu
    squares = (n - 1) @ sds**2 + n @ (means - intercept - slope * mus) ** 2
    residual_sd = max(math.sqrt(squares / (heaps - 2)), SD_FLOOR)
    return HeapLine(float(slope), float(intercept), residual_sd, int(heaps), float(mean_mu),
                    float(spread))


def least_squares_mu(points, targets) -> tuple:
    """(mu, uncertainty, [residual at mu per chain length], [HeapLine per chain length]) from a
    line per chain length through the heaps of `points` (evaluations with estimates, at least
    two values of mu); mu and uncertainty None and no residuals if the slopes are zero or of
    both signs."""
    lines = [heap_line(points, i) for i in range(len(targets))]
    signs = {np.sign(line.slope_deg) for line in lines}
    if len(signs) > 1 or 0 in signs:
        return None, None, [], lines
    numerator = denominator = 0.0
    for line, target in zip(lines, targets):
        own_mu = (target - line.intercept_deg) / line.slope_deg
        weight = 1 / line.sem_at(own_mu) ** 2
        numerator += weight * line.slope_deg * (target - line.intercept_deg)
        denominator += weight * line.slope_deg**2
    mu = numerator / denominator
    residuals = [line.intercept_deg + line.slope_deg * mu - t for line, t in zip(lines, targets)]
    return float(mu), float(1 / math.sqrt(denominator)), residuals, lines


def _result(c: Calibration, status, message, bracket) -> dict:
    mu = uncertainty = None
    residuals, lines, line_mus = [], [], []
    if bracket:
        low, high = min(p["mu"] for p in bracket), max(p["mu"] for p in bracket)
        points = sorted((p for p in c.points.values()
                         if low <= p["mu"] <= high and _has_angle(p)), key=lambda p: p["mu"])
        line_mus = [p["mu"] for p in points]
        mu, uncertainty, residuals, lines = least_squares_mu(points, c.targets)
        if mu is None:
            best = min(points, key=lambda p: abs(p["residual_deg"]))
            mu = best["mu"]
            message += ("; the angles do not change the same way with mu across the bracket, "
                        "so mu is the closest evaluation and has no uncertainty")
    evaluations = [{"mu": p["mu"], "residual_deg": p["residual_deg"],
                    "uncertainty_deg": p["uncertainty_deg"],
                    "chain_lengths": [asdict(e) for e in p["estimates"]]}
                   for p in sorted(c.points.values(), key=lambda p: p["mu"])]
    lengths = list(map(str, c.chain_lengths))
    return {"status": status, "message": message, "mu": mu, "mu_uncertainty": uncertainty,
            "chain_lengths": c.chain_lengths, "target_angles_deg": c.targets,
            "residuals_at_mu_deg": dict(zip(lengths, residuals)),
            "pooled_sd_deg": dict(zip(lengths, (c.pooled_sd(i) for i in range(len(lengths))))),
            "line_mus": line_mus,
            "lines": dict(zip(lengths, (asdict(line) for line in lines))),
            "n_evaluations": len(c.points),
            "n_runs": sum(e.n_replicas for p in c.points.values() for e in p["estimates"]),
            "evaluations": evaluations}


def plot_calibration(calibration: dict, path):
    """calibration.png: the mean angle +- standard error (from the pooled SD) against mu for
    each chain length, the line through the final bracket's heaps, the targets (dashed) and the
    calibrated mu +- its uncertainty (shaded)."""
    from flexchain_tools.measure.figures import new_figure, save_png  # matplotlib when needed

    figure, axes = new_figure()
    for i, (m, target) in enumerate(zip(calibration["chain_lengths"],
                                        calibration["target_angles_deg"])):
        rows = [(e["mu"], e["chain_lengths"][i]) for e in calibration["evaluations"]]
        rows = [(mu, est) for mu, est in rows if est["mean_deg"] is not None]
        # a calibration.json of the former rule has no pooled SD: its own standard errors
        sd = calibration.get("pooled_sd_deg", {}).get(str(m))
        colour = f"C{i}"
        axes.errorbar([mu for mu, _ in rows], [est["mean_deg"] for _, est in rows],
                      yerr=[sd / math.sqrt(est["n_piles"]) if sd else est["sem_deg"] or 0.0
                            for _, est in rows],
                      marker="o", ls="none", capsize=3, color=colour, label=f"M = {m}")
        line = calibration.get("lines", {}).get(str(m))
        if line:
            span = np.array([min(calibration["line_mus"]), max(calibration["line_mus"])])
            axes.plot(span, line["intercept_deg"] + line["slope_deg"] * span, color=colour,
                      lw=1)
        axes.axhline(target, color=colour, ls="--", lw=1)
    if calibration["mu"] is not None:
        axes.axvline(calibration["mu"], color="k", lw=1)
        if calibration["mu_uncertainty"] is not None:
            axes.axvspan(calibration["mu"] - calibration["mu_uncertainty"],
                         calibration["mu"] + calibration["mu_uncertainty"], color="0.85")
    axes.set_xlabel("friction coefficient mu = mu_s = mu_r")
    axes.set_ylabel("angle of repose (deg), mean +- standard error")
    mu = calibration["mu"]
    axes.set_title(f"{calibration['status']}" + (f": mu = {mu:.3g}" if mu is not None else "")
                   + (f" +- {calibration['mu_uncertainty']:.2g}"
                      if calibration["mu_uncertainty"] is not None else ""), fontsize=10)
    axes.legend(fontsize=8)
    figure.tight_layout()
    save_png(figure, path)
