"""The link and the flex stop as Lepton energies: the links of the bench case `lammps-lepton`.

A LAMMPS user of this model writes the link as a tether (`bond_style lepton`) and the flex stop
as a lock (`angle_style lepton`): energies that are ~0 over the free range and rise steeply
beyond it, switched on smoothly. These are ours (the source's group publishes none):

  tether     E(g) = k_nt2/2 (w sp((g - l0)/w - n))^2 + k_c/2 (w sp(-g/w - n))^2,  g = r - d0
  flex lock  E(t) = K/2 (w_t sp(-t/w_t - n))^2,                          t = theta - theta0

sp(u) = log(1 + e^u), the softplus: a smooth max(u, 0), so that far beyond the switch each term
is the model's spring, 0.5 k x^2, and far inside it vanishes; its pull never changes sign (a
quadratic times a logistic step would push the wrong way just inside the switch). It is written
as max(u, 0) + log(1 + exp(-|u|)), which cannot overflow however far a link stretches.
- w = SWITCH_WIDTH * l0 and w_t = SWITCH_WIDTH * (180 deg - theta0): 10 nm and 4e-4 deg for the
  model. The bench runs this case on the packing settled with the model, whose contacts overlap
  by a fraction of a nanometre: a link or angle that carries a bead's weight must rest close to
  where the model puts it, or the packing starts to move. At this width it rests within 44 nm
  (0.002 deg) of it, and the packing stays as much at rest as in the table case (measured:
  docs/lammps-mapping.md); a width of 1e-3 set it sagging. At the settled bed's speeds the
  switch is still crossed in about ten steps.
- n = SWITCH_OFFSET: the switch's centre lies n widths outside the free range, so that at gap 0,
  at gap l0 and at theta0 the force is only k w log(1 + e^-n)/(1 + e^n): 6e-8 N on a link, far
  below the model's soft pull k_nt1 l0 = 1e-5 N. The tether engages beyond l0, the lock below
  theta0.
- K = k_theta L_ref, the constant moment stiffness of the table case (lammps_case.flex_stiffness).
- k_nt1 is left out: the model's soft pull is at most k_nt1 l0 = 1e-5 N.
How their forces differ from the model's: docs/lammps-mapping.md, "The lepton case".

Each expression names its parameters in Lepton's `; name=value` definitions. LAMMPS reads it as
one word, so it holds no whitespace; `r` is the bond's r - r0 with r0 = d0, `theta` the angle's
theta - theta0 in radians.
"""
import math

from flexchain_tools.core.errors import UserError

SWITCH_WIDTH = 1e-5    # the switch's width, per free range (l0; 180 deg - theta0)
SWITCH_OFFSET = 6.0    # widths between the free range's end and the switch's centre


def _softplus(u: str) -> str:
    """log(1 + e^u) in a form that stays finite for any u (Lepton has no softplus)."""
    return f"(max({u},0)+log(1+exp(-abs({u}))))"


def _definitions(**values) -> str:
    return "".join(f";{name}={float(value)!r}" for name, value in values.items())


TETHER = (f"0.5*k_lock*(w*{_softplus('a')})^2+0.5*k_c*(w*{_softplus('b')})^2"
          ";a=(r-l0)/w-n;b=-r/w-n")
FLEX_LOCK = f"0.5*K*(w*{_softplus('a')})^2;a=-theta/w-n"


def link_switch_width(model: dict) -> float:
    """w (m): the width of the tether's switches at gap l0 and at contact."""
    if not model["l0"] > 0:
        raise UserError(f"the lepton tether switches over a fraction of the free range l0; it "
                        f"needs l0 > 0, got l0 = {model['l0']}")
    return SWITCH_WIDTH * model["l0"]


def flex_switch_width(model: dict) -> float:
    """w_t (rad): the width of the flex lock's switch at theta0."""
    if not 0 < model["theta0"] < 180:
        raise UserError(f"the lepton flex lock switches over a fraction of the free range "
                        f"180 deg - theta0; it needs theta0 in (0, 180) degrees, got "
                        f"{model['theta0']}")
    return SWITCH_WIDTH * math.radians(180.0 - model["theta0"])


def tether_expression(model: dict) -> str:
    """The bond_style lepton energy of a link, in the gap r (m)."""
    return TETHER + _definitions(k_lock=model["k_nt2"], k_c=model["k_c"], l0=model["l0"],
                                 w=link_switch_width(model), n=SWITCH_OFFSET)


def flex_lock_expression(model: dict, k_moment: float) -> str:
    """The angle_style lepton energy of a triplet, in theta - theta0 (rad), for the moment
    stiffness k_moment (N m/rad)."""
    return FLEX_LOCK + _definitions(K=k_moment, w=flex_switch_width(model), n=SWITCH_OFFSET)


def lepton_variables(model: dict, k_moment: float) -> dict:
    """The variables of inputs/bench/lammps_links_lepton.in."""
    return {"link_r0": model["d0"], "tether": tether_expression(model),
            "flex_theta0": model["theta0"], "flex_lock": flex_lock_expression(model, k_moment)}
