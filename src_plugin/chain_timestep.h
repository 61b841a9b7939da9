/* ----------------------------------------------------------------------
   flexchain: the time-step rule shared by bond_style chain/link and
   angle_style chain/flex. Both warn when the time step exceeds
   DT_FRACTION*sqrt(m/k) for their stiffest spring, the usual rule for
   linear springs (dt <= 0.2*sqrt(m/k); docs/model.md, "Time step").
------------------------------------------------------------------------- */

#ifndef LMP_CHAIN_TIMESTEP_H
#define LMP_CHAIN_TIMESTEP_H

namespace LAMMPS_NS {
namespace ChainTimestep {

static const double DT_FRACTION = 0.2;

}
}

#endif
