/* ----------------------------------------------------------------------
   flexchain: LIGGGHTS 3.8 plugin for flexible granular chains.
   GNU General Public License, version 2 or later (as LIGGGHTS).

   angle_style chain/flex: the flex-angle stop of the chain's links
   (eqs. 16-25 of docs/model.md, with the direction of eqs. 19-20 corrected so
   that the forces open the angle). See docs/chain-flex.md.
------------------------------------------------------------------------- */

#ifdef ANGLE_CLASS

AngleStyle(chain/flex,AngleChainFlex)

#else

#ifndef LMP_ANGLE_CHAIN_FLEX_H
#define LMP_ANGLE_CHAIN_FLEX_H

#include <stdio.h>
#include "angle.h"

namespace LAMMPS_NS {

class AngleChainFlex : public Angle {
 public:
  AngleChainFlex(class LAMMPS *);
  virtual ~AngleChainFlex();
  virtual void compute(int, int);
  void coeff(int, char **);
  void init_style();
  double equilibrium_angle(int);
  void write_restart(FILE *);
  void read_restart(FILE *);
  void write_data(FILE *);
  double single(int, int, int, int);
  double memory_usage();

 protected:
  double *k_theta;      // force per radian of closing beyond theta0 (N/rad)
  double *theta0;       // flex angle (rad), for compute()
  double *cos_theta0;   // its cosine, for the cheap free-bending test
  double *sin_theta0;   // and sine, for theta0 - theta without atan2
  double *theta0_deg;   // the same as given (degrees), for restart and data files
  double *damping;      // dashpot ratio beta (dimensionless), 0 = the model

  int *bent;            // compute(): the angles not clearly free, by their index in anglelist
  int maxbent;
  int check_pending;    // the time-step check runs in the first compute() after init
  bigint nfolded;       // folded triplets skipped since the last report, this rank
  bigint nfolded_since; // first step of that interval

  void report_folded();

  int find_bent();
  void stop(int n, int eflag);
  inline bool closing(int type, double dot, double cross, double rr, double &dtheta) const;
  inline void opening_directions(const double *del1, const double *del2, double ir1,
                                 double ir2, double *g1, double *g2) const;
  inline double dashpot(const int *a, int type, const double *g1, const double *g2,
                        double ir1, double ir2, double rr_cross, double lever) const;
  inline void apply(const int *a, const double *f1, const double *f3);
  void allocate();
  void check_timestep();
  double bead_mass(int) const;
};

}

#endif
#endif

/* ERROR/WARNING messages:

E: angle_coeff chain/flex: ...

Wrong number of arguments, a value that is not a number, or a value outside
its range. The message names the argument and its valid range.

E: angle_style chain/flex: restart file ends inside the angle coeffs

The restart file is truncated or was not written by this style.

E: angle_style chain/flex damping requires ghost velocities

An angle with damping > 0 needs the velocities of ghost atoms. Add
'communicate single vel yes' before the simulation box is created.

W: angle chain/flex: skipped N folded triplet evaluation(s) ...

A triplet with theta ~ 0 (outer beads on top of each other) has no defined
bending plane. It gets no force. This means the chain has passed through
itself: the time step or the contact stiffness is wrong. Summed over all
ranks at each neighbour-list build and at the last step of a run.

W: angle chain/flex: time step ... of sqrt(m_min/k_eff)

The bending stop is stiff enough that the time step may be unstable.

*/
