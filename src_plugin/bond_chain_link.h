/* ----------------------------------------------------------------------
   flexchain: link between two beads of a flexible granular chain
   (eq. 15 of docs/model.md). LIGGGHTS 3.8 plugin, GPL v2 or later.

   Gap g = |x_j - x_i| - (R_i + R_j); force along the line of centres:
     g <= 0        repulsion  k_c*(-g)
     0 < g <= l0   attraction k_nt1*g
     g > l0        attraction k_nt1*l0 + k_nt2*(g - l0)
   optional dashpot 2*beta*sqrt(m_avg*k_branch) on the normal relative velocity.
------------------------------------------------------------------------- */

#ifdef BOND_CLASS

BondStyle(chain/link,BondChainLink)

#else

#ifndef LMP_BOND_CHAIN_LINK_H
#define LMP_BOND_CHAIN_LINK_H

#include <stdio.h>
#include "bond.h"

namespace LAMMPS_NS {

class BondChainLink : public Bond {
 public:
  BondChainLink(class LAMMPS *);
  virtual ~BondChainLink();
  virtual void init_style();
  virtual void compute(int, int);
  void coeff(int, char **);
  double equilibrium_distance(int);
  void write_restart(FILE *);
  void read_restart(FILE *);
  void write_data(FILE *);
  double single(int, double, int, int, double &);

 protected:
  double *k_nt1,*k_nt2,*l0,*k_c,*beta;
  double radius_max;       // largest bead radius seen at init, for equilibrium_distance()
  int stretch_warned;      // this proc already warned about an over-stretched link in this run

  void allocate();
  inline double elastic(int type, double g, double &gc, double &gs, double &gl) const;
  inline double energy(int type, double gc, double gs, double gl) const;
  inline double stiffness(int type, double g) const;
  inline double dashpot(int type, double k_branch, int i, int j,
                        double delx, double dely, double delz, double r) const;
  void check_ghost_cutoff();
  void check_timestep();
  void warn_stretch(int i, int j, double g, double glim);
};

}

#endif
#endif
