/* ----------------------------------------------------------------------
   flexchain: bond_style chain/link, the link of a flexible granular chain
   (eq. 15 of docs/model.md). LIGGGHTS 3.8 plugin, GPL v2 or later.
   See docs/chain-link.md for the model, units and checks.
------------------------------------------------------------------------- */

#include <cmath>
#include <stdlib.h>
#include <string.h>
#include "bond_chain_link.h"
#include "atom.h"
#include "neighbor.h"
#include "domain.h"
#include "comm.h"
#include "force.h"
#include "update.h"
#include "modify.h"
#include "fix_property_global.h"
#include "memory.h"
#include "error.h"
#include "chain_timestep.h"

using namespace LAMMPS_NS;
using ChainTimestep::DT_FRACTION;   // of sqrt(m_eff/k), m_eff = m_min/2 (two lightest beads)
// a link stretched beyond l0 + STRETCH_WARN*d (d = R_i + R_j) means dt or k_nt2 is wrong
static const double STRETCH_WARN = 0.25;

static const char SYNTAX[] =
  "expected 'bond_coeff N k_nt1 k_nt2 l0 k_c [damping beta]' (N/m N/m m N/m)";

/* ---------------------------------------------------------------------- */

BondChainLink::BondChainLink(LAMMPS *lmp) : Bond(lmp),
  k_nt1(NULL), k_nt2(NULL), l0(NULL), k_c(NULL), beta(NULL),
  radius_max(0.0), stretch_warned(0) {}

/* ---------------------------------------------------------------------- */

BondChainLink::~BondChainLink()
{
  if (allocated) {
    memory->destroy(setflag);
    memory->destroy(k_nt1);
    memory->destroy(k_nt2);
    memory->destroy(l0);
    memory->destroy(k_c);
    memory->destroy(beta);
  }
}

/* ----------------------------------------------------------------------
   eq. 15 integrated: force magnitude along the line of centres (> 0 pushes
   the beads apart) from the gap split into its touching, soft and locked
   parts gc = min(g,0), gs = min(max(g,0),l0), gl = max(g,l0) - l0: without
   a branch on the (in a packing, random) branch of each link
------------------------------------------------------------------------- */

inline double BondChainLink::elastic(int type, double g, double &gc, double &gs,
                                     double &gl) const
{
  gc = MIN(g,0.0);
  gs = MIN(MAX(g,0.0),l0[type]);
  gl = MAX(g,l0[type]) - l0[type];
  return -(k_c[type]*gc + k_nt1[type]*gs + k_nt2[type]*gl);
}

// the energy of those parts (E(0) = 0, -dE/dr = the force)
inline double BondChainLink::energy(int type, double gc, double gs, double gl) const
{
  return 0.5*(k_c[type]*gc*gc + k_nt1[type]*gs*gs + k_nt2[type]*gl*gl) + k_nt1[type]*l0[type]*gl;
}

// stiffness of the active branch, for the dashpot
inline double BondChainLink::stiffness(int type, double g) const
{
  return (g <= 0.0) ? k_c[type] : ((g <= l0[type]) ? k_nt1[type] : k_nt2[type]);
}

/* ----------------------------------------------------------------------
   dashpot 2*beta*sqrt(m_avg*k_branch) on the rate of change of the centre
   distance, m_avg = (m_i+m_j)/2 as in the model's contact model; > 0 pushes apart
------------------------------------------------------------------------- */

inline double BondChainLink::dashpot(int type, double k_branch, int i, int j,
                                     double delx, double dely, double delz, double r) const
{
  double **v = atom->v;
  const double *rmass = atom->rmass;
  const double rdot = ((v[i][0]-v[j][0])*delx + (v[i][1]-v[j][1])*dely +
                       (v[i][2]-v[j][2])*delz) / r;
  const double c = 2.0*beta[type]*sqrt(0.5*(rmass[i]+rmass[j])*k_branch);
  return -c*rdot;
}

/* ---------------------------------------------------------------------- */

void BondChainLink::compute(int eflag, int vflag)
{
  int i1,i2,n,type;
  double delx,dely,delz,rsq,r,d,g,gc,gs,gl,fr,fbond;

  if (eflag || vflag) ev_setup(eflag,vflag);
  else evflag = 0;

  double **x = atom->x;
  double **f = atom->f;
  double *radius = atom->radius;
  int **bondlist = neighbor->bondlist;
  int nbondlist = neighbor->nbondlist;
  int nlocal = atom->nlocal;
  int newton_bond = force->newton_bond;

  for (n = 0; n < nbondlist; n++) {
    i1 = bondlist[n][0];
    i2 = bondlist[n][1];
    type = bondlist[n][2];

    delx = x[i1][0] - x[i2][0];
    dely = x[i1][1] - x[i2][1];
    delz = x[i1][2] - x[i2][2];
    rsq = delx*delx + dely*dely + delz*delz;
    r = sqrt(rsq);
    d = radius[i1] + radius[i2];
    g = r - d;

    fr = elastic(type,g,gc,gs,gl);
    if (beta[type] > 0.0 && r > 0.0)
      fr += dashpot(type,stiffness(type,g),i1,i2,delx,dely,delz,r);
    fbond = (r > 0.0) ? fr/r : 0.0;

    if (g > l0[type] + STRETCH_WARN*d && !stretch_warned)
      warn_stretch(i1,i2,g,l0[type] + STRETCH_WARN*d);

    if (newton_bond || i1 < nlocal) {
      f[i1][0] += delx*fbond;
      f[i1][1] += dely*fbond;
      f[i1][2] += delz*fbond;
    }

    if (newton_bond || i2 < nlocal) {
      f[i2][0] -= delx*fbond;
      f[i2][1] -= dely*fbond;
      f[i2][2] -= delz*fbond;
    }

    if (evflag) ev_tally(i1,i2,nlocal,newton_bond,energy(type,gc,gs,gl),fbond,delx,dely,delz);
  }
}

/* ---------------------------------------------------------------------- */

void BondChainLink::warn_stretch(int i, int j, double g, double glim)
{
  char str[512];
  sprintf(str,"Bond style chain/link: link %d-%d has gap %g m > l0 + %g*d = %g m at step "
          BIGINT_FORMAT ": the time step is too large or k_nt2 too small "
          "(warned once per run and processor)",
          atom->tag[i],atom->tag[j],g,STRETCH_WARN,glim,update->ntimestep);
  error->warning(FLERR,str,0);
  stretch_warned = 1;
}

/* ---------------------------------------------------------------------- */

void BondChainLink::allocate()
{
  allocated = 1;
  int n = atom->nbondtypes;

  memory->create(k_nt1,n+1,"bond:k_nt1");
  memory->create(k_nt2,n+1,"bond:k_nt2");
  memory->create(l0,n+1,"bond:l0");
  memory->create(k_c,n+1,"bond:k_c");
  memory->create(beta,n+1,"bond:beta");

  memory->create(setflag,n+1,"bond:setflag");
  for (int i = 1; i <= n; i++) setflag[i] = 0;
}

/* ----------------------------------------------------------------------
   bond_coeff N k_nt1 k_nt2 l0 k_c [damping beta]
------------------------------------------------------------------------- */

void BondChainLink::coeff(int narg, char **arg)
{
  char str[512];
  if (narg != 5 && narg != 7) {
    sprintf(str,"Illegal bond_coeff command for bond style chain/link: %d arguments, %s",
            narg,SYNTAX);
    error->all(FLERR,str);
  }
  if (narg == 7 && strcmp(arg[5],"damping") != 0) {
    sprintf(str,"Illegal bond_coeff command for bond style chain/link: unknown keyword '%s', %s",
            arg[5],SYNTAX);
    error->all(FLERR,str);
  }
  if (!allocated) allocate();

  int ilo,ihi;
  force->bounds(arg[0],atom->nbondtypes,ilo,ihi);

  const double k_nt1_one = force->numeric(FLERR,arg[1]);
  const double k_nt2_one = force->numeric(FLERR,arg[2]);
  const double l0_one = force->numeric(FLERR,arg[3]);
  const double k_c_one = force->numeric(FLERR,arg[4]);
  const double beta_one = (narg == 7) ? force->numeric(FLERR,arg[6]) : 0.0;

  if (k_nt1_one < 0.0)
    error->all(FLERR,"Illegal bond_coeff command for bond style chain/link: "
               "k_nt1 must be >= 0 N/m (0 is a free link)");
  if (k_nt2_one <= 0.0)
    error->all(FLERR,"Illegal bond_coeff command for bond style chain/link: k_nt2 must be > 0 N/m");
  if (l0_one < 0.0)
    error->all(FLERR,"Illegal bond_coeff command for bond style chain/link: l0 must be >= 0 m");
  if (k_c_one <= 0.0)
    error->all(FLERR,"Illegal bond_coeff command for bond style chain/link: k_c must be > 0 N/m");
  if (beta_one < 0.0)
    error->all(FLERR,"Illegal bond_coeff command for bond style chain/link: "
               "damping beta must be >= 0");

  int count = 0;
  for (int i = ilo; i <= ihi; i++) {
    k_nt1[i] = k_nt1_one;
    k_nt2[i] = k_nt2_one;
    l0[i] = l0_one;
    k_c[i] = k_c_one;
    beta[i] = beta_one;
    setflag[i] = 1;
    count++;
  }

  if (count == 0)
    error->all(FLERR,"Illegal bond_coeff command for bond style chain/link: no bond type in range");
}

/* ----------------------------------------------------------------------
   preconditions, ghost cutoff and time-step check, once per run
------------------------------------------------------------------------- */

void BondChainLink::init_style()
{
  if (!atom->radius_flag || !atom->rmass_flag)
    error->all(FLERR,"Bond style chain/link requires per-atom radius and mass: "
               "use e.g. 'atom_style hybrid granular molecular'");

  int damped = 0;
  for (int i = 1; i <= atom->nbondtypes; i++) if (beta[i] > 0.0) damped = 1;
  if (damped && !comm->ghost_velocity)
    error->all(FLERR,"Bond style chain/link with damping beta > 0 requires ghost velocities: "
               "use 'communicate single vel yes'");

  // the granular neighbour builds (patch 0003) drop weight-0 special pairs: linked beads
  // must be dropped so that they feel only the link, never a frictional contact
  if (force->special_lj[1] != 0.0 || force->special_coul[1] != 0.0)
    error->all(FLERR,"Bond style chain/link requires special_bonds weight 0 for linked beads "
               "(no frictional contact between them): use 'special_bonds lj/coul 0 1 1'");
  if (comm->me == 0 &&
      (force->special_lj[2] == 0.0 || force->special_lj[3] == 0.0))
    error->warning(FLERR,"Bond style chain/link: special_bonds weight 0 for 1-3 or 1-4 neighbours "
                   "removes the contacts between beads i and i+2 or i+3; "
                   "'special_bonds lj/coul 0 1 1' keeps them");

  stretch_warned = 0;
  check_ghost_cutoff();
  check_timestep();
}

/* ----------------------------------------------------------------------
   every linked partner of an owned bead must be a ghost when the bond list
   is built. LIGGGHTS builds the ghosts (comm->borders) and then the bond and
   angle lists at each reneighbouring, from the same positions; a partner
   then stays a ghost until the next one, however far it moves. So only the
   links at reneighbouring steps count, and for them a centre distance up to
   r_link = 2*R_max + l0 + STRETCH_WARN*2*R_max (the stretch warning) is
   covered: an owned bead is inside its subdomain, so its partner is at most
   r_link beyond the boundary in each dimension, and with the granular comm
   optimisation (comm.cpp, Comm::decide in comm_I.h) LIGGGHTS sends bead j
   when it is within cut/2 + skin/2 + R_j of the subdomain. That is
   cut >= 2*(r_link - R_min) - skin; cut >= r_link for a triclinic box (no
   optimisation). Two links when angles need them (newton_bond off).
   'communicate multi' ignores cutghostuser: there the stock "Bond atoms
   missing" error is the check
------------------------------------------------------------------------- */

void BondChainLink::check_ghost_cutoff()
{
  double *radius = atom->radius;
  double rlo = 1.0e300, rhi = 0.0;
  for (int i = 0; i < atom->nlocal; i++) {
    rlo = MIN(rlo,radius[i]);
    rhi = MAX(rhi,radius[i]);
  }
  MPI_Allreduce(&rhi,&radius_max,1,MPI_DOUBLE,MPI_MAX,world);
  double radius_min;
  MPI_Allreduce(&rlo,&radius_min,1,MPI_DOUBLE,MPI_MIN,world);
  if (radius_max <= 0.0) return;   // no beads yet

  double l0max = 0.0;
  for (int i = 1; i <= atom->nbondtypes; i++) l0max = MAX(l0max,l0[i]);
  const double r_link = 2.0*radius_max + l0max + STRETCH_WARN*2.0*radius_max;
  // With newton_bond off an angle is computed on every rank that owns one of its three beads,
  // so its two end beads, two links apart, must be ghosts of each other.
  const int links_spanned = (atom->nangles > 0 && !force->newton_bond) ? 2 : 1;
  const double r_cover = links_spanned*r_link;
  const double cut = domain->triclinic ? r_cover : 2.0*(r_cover - radius_min) - neighbor->skin;

  if (comm->cutghostuser < cut) {
    if (comm->me == 0) {
      char str[512];
      sprintf(str,"Bond style chain/link: communication cutoff raised from %g to %g m so that "
              "ghosts cover %d link(s) of up to %g m (2*R_max + l0 + %g*d)",
              comm->cutghostuser,cut,links_spanned,r_link,STRETCH_WARN);
      if (screen) fprintf(screen,"%s\n",str);
      if (logfile) fprintf(logfile,"%s\n",str);
    }
    comm->cutghostuser = cut;
  }
}

/* ----------------------------------------------------------------------
   warn when dt > DT_FRACTION*sqrt(m_eff/k) for the link's stiff branches and
   the contact stiffness kn, m_eff = m_min/2 (two of the lightest beads)
------------------------------------------------------------------------- */

void BondChainLink::check_timestep()
{
  double mlo = 1.0e300, m_min;
  for (int i = 0; i < atom->nlocal; i++) mlo = MIN(mlo,atom->rmass[i]);
  MPI_Allreduce(&mlo,&m_min,1,MPI_DOUBLE,MPI_MIN,world);
  if (comm->me != 0 || m_min >= 1.0e300) return;

  double kmax_c = 0.0, kmax_nt2 = 0.0, kmax_n = 0.0;
  for (int i = 1; i <= atom->nbondtypes; i++) {
    kmax_c = MAX(kmax_c,k_c[i]);
    kmax_nt2 = MAX(kmax_nt2,k_nt2[i]);
  }
  const int nt = atom->ntypes;
  FixPropertyGlobal *kn = static_cast<FixPropertyGlobal*>(
    modify->find_fix_property("kn","property/global","peratomtypepair",nt,nt,
                              "bond chain/link",false));
  if (kn)
    for (int i = 0; i < nt; i++)
      for (int j = 0; j < nt; j++) kmax_n = MAX(kmax_n,kn->compute_array(i,j));

  const char *name[3] = {"k_c", "k_nt2", "kn (property/global)"};
  const double k[3] = {kmax_c, kmax_nt2, kmax_n};
  const double dt = update->dt;
  for (int m = 0; m < 3; m++) {
    if (k[m] <= 0.0) continue;
    const double dtmax = DT_FRACTION*sqrt(0.5*m_min/k[m]);
    if (dt > dtmax) {
      char str[512];
      sprintf(str,"Bond style chain/link: time step %g s exceeds %g*sqrt(m_eff/k) = %g s for "
              "%s = %g N/m (m_eff = m_min/2 = %g kg): reduce the time step or the stiffness",
              dt,DT_FRACTION,dtmax,name[m],k[m],0.5*m_min);
      error->warning(FLERR,str);
    }
  }
}

/* ----------------------------------------------------------------------
   zero-force centre distance of a loaded link (touching beads, g = 0)
------------------------------------------------------------------------- */

double BondChainLink::equilibrium_distance(int /*i*/)
{
  return 2.0*radius_max;
}

/* ---------------------------------------------------------------------- */

void BondChainLink::write_restart(FILE *fp)
{
  const int n = atom->nbondtypes;
  fwrite(&k_nt1[1],sizeof(double),n,fp);
  fwrite(&k_nt2[1],sizeof(double),n,fp);
  fwrite(&l0[1],sizeof(double),n,fp);
  fwrite(&k_c[1],sizeof(double),n,fp);
  fwrite(&beta[1],sizeof(double),n,fp);
}

/* ---------------------------------------------------------------------- */

void BondChainLink::read_restart(FILE *fp)
{
  allocate();
  const int n = atom->nbondtypes;

  if (comm->me == 0) {
    size_t nread = fread(&k_nt1[1],sizeof(double),n,fp);
    nread += fread(&k_nt2[1],sizeof(double),n,fp);
    nread += fread(&l0[1],sizeof(double),n,fp);
    nread += fread(&k_c[1],sizeof(double),n,fp);
    nread += fread(&beta[1],sizeof(double),n,fp);
    if (nread != 5*(size_t)n)
      error->one(FLERR,"Bond style chain/link: restart file ends inside its coefficients");
  }
  MPI_Bcast(&k_nt1[1],n,MPI_DOUBLE,0,world);
  MPI_Bcast(&k_nt2[1],n,MPI_DOUBLE,0,world);
  MPI_Bcast(&l0[1],n,MPI_DOUBLE,0,world);
  MPI_Bcast(&k_c[1],n,MPI_DOUBLE,0,world);
  MPI_Bcast(&beta[1],n,MPI_DOUBLE,0,world);

  for (int i = 1; i <= n; i++) setflag[i] = 1;
}

/* ----------------------------------------------------------------------
   the same syntax as bond_coeff, with full precision so a data file round-trips
------------------------------------------------------------------------- */

void BondChainLink::write_data(FILE *fp)
{
  for (int i = 1; i <= atom->nbondtypes; i++)
    fprintf(fp,"%d %.17g %.17g %.17g %.17g damping %.17g\n",
            i,k_nt1[i],k_nt2[i],l0[i],k_c[i],beta[i]);
}

/* ---------------------------------------------------------------------- */

double BondChainLink::single(int type, double rsq, int i, int j, double &fforce)
{
  const double r = sqrt(rsq);
  const double g = r - (atom->radius[i] + atom->radius[j]);
  double gc,gs,gl;
  double fr = elastic(type,g,gc,gs,gl);
  if (beta[type] > 0.0 && r > 0.0) {   // init_style ensured ghost velocities
    double **x = atom->x;
    double delx = x[i][0]-x[j][0], dely = x[i][1]-x[j][1], delz = x[i][2]-x[j][2];
    domain->minimum_image(delx,dely,delz);   // the caller's rsq is of the closest image
    fr += dashpot(type,stiffness(type,g),i,j,delx,dely,delz,r);
  }
  fforce = (r > 0.0) ? fr/r : 0.0;
  return energy(type,gc,gs,gl);
}
