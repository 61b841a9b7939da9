/* ----------------------------------------------------------------------
   flexchain: LIGGGHTS 3.8 plugin for flexible granular chains.
   GNU General Public License, version 2 or later (as LIGGGHTS).

   angle_style chain/flex (see angle_chain_flex.h and docs/chain-flex.md)

   Triplet (i1, i2, i3), i2 the centre, is the model's (x1, x0, x2):
     r1 = x1 - x0, r2 = x2 - x0                                  eqs. 16-17
     theta = angle(r1, r2)                                       eq. 18
     theta >= theta0: free bending, no force
     theta <  theta0: df = k_theta*(theta0 - theta)              eqs. 21-22
       f1 =  df*|r2|/(|r1|+|r2|) * u1   on i1                    eq. 23
       f3 =  df*|r1|/(|r1|+|r2|) * u2   on i3                    eq. 24
       f2 = -(f1 + f3)                  on i2                    eq. 25
   u1, u2: unit vectors in the plane of r1, r2, perpendicular to r1 and r2,
   pointing AWAY from the other branch (they open the angle; eqs. 19-20 as
   printed point the other way):
     u1 = (cos(theta) e1 - e2)/sin(theta),  u2 = (cos(theta) e2 - e1)/sin(theta)
   Both moments about x0 have the magnitude df*|r1||r2|/(|r1|+|r2|) and
   opposite directions, so the net force and the net moment vanish.
------------------------------------------------------------------------- */

#include <cmath>
#include <stdlib.h>
#include <string.h>
#include "angle_chain_flex.h"
#include "atom.h"
#include "neighbor.h"
#include "domain.h"
#include "comm.h"
#include "force.h"
#include "update.h"
#include "math_const.h"
#include "memory.h"
#include "error.h"
#include "chain_timestep.h"

using namespace LAMMPS_NS;
using namespace MathConst;
using ChainTimestep::DT_FRACTION;   // of sqrt(m_min/k_eff), see check_timestep()

// A triplet with theta below this sine on the folded side (outer beads on top of
// each other) has no bending plane: the direction of u1, u2 would be rounding noise.
static const double SIN_FOLDED = 1.0e-6;
// The cheap free-bending test in compute() decides only this far from cos(theta0).
static const double COS_MARGIN = 1.0e-10;
static const char *SYNTAX = "angle_coeff N k_theta theta0 [damping beta]";

// Below this tan(theta0 - theta) compute() sums atan's series (to t^7: the rest is < 2e-17
// relative) instead of calling atan2.
static const double TAN_SERIES = 0.01;

/* ----------------------------------------------------------------------
   |r1 x r2|, accurate at every angle (the Lagrange identity is not near 0 and 180 deg)
------------------------------------------------------------------------- */

static inline double cross_length(const double *del1, const double *del2)
{
  const double cx = del1[1]*del2[2] - del1[2]*del2[1];
  const double cy = del1[2]*del2[0] - del1[0]*del2[2];
  const double cz = del1[0]*del2[1] - del1[1]*del2[0];
  return sqrt(cx*cx + cy*cy + cz*cz);
}

/* ----------------------------------------------------------------------
   branch vectors r1, r2 of angle a (eqs. 16-17), |r1|^2, |r2|^2, |r1||r2|; returns r1.r2
------------------------------------------------------------------------- */

static inline double branches(double **x, const int *a, double *del1, double *del2,
                              double &rsq1, double &rsq2, double &rr)
{
  for (int k = 0; k < 3; k++) {
    del1[k] = x[a[0]][k] - x[a[1]][k];
    del2[k] = x[a[2]][k] - x[a[1]][k];
  }
  rsq1 = del1[0]*del1[0] + del1[1]*del1[1] + del1[2]*del1[2];
  rsq2 = del2[0]*del2[0] + del2[1]*del2[1] + del2[2]*del2[2];
  rr = sqrt(rsq1*rsq2);
  return del1[0]*del2[0] + del1[1]*del2[1] + del1[2]*del2[2];
}

// Folded triplet (or a zero-length branch): no bending plane. The straight side
// (theta -> 180 deg, only reached with theta0 = 180) needs no such guard: there
// df/sin(theta) -> k_theta while |g1|, |g2| -> 0, so the force goes to 0.
static inline bool folded(double rr, double dot, double cross)
{
  return dot >= 0.0 && cross <= SIN_FOLDED*rr;
}

/* ---------------------------------------------------------------------- */

AngleChainFlex::AngleChainFlex(LAMMPS *lmp) : Angle(lmp)
{
  k_theta = theta0 = cos_theta0 = sin_theta0 = theta0_deg = damping = NULL;
  check_pending = 0;
  bent = NULL;
  maxbent = 0;
  nfolded = 0;
  nfolded_since = 0;
}

/* ---------------------------------------------------------------------- */

AngleChainFlex::~AngleChainFlex()
{
  if (allocated) {
    memory->destroy(setflag);
    memory->destroy(k_theta);
    memory->destroy(theta0);
    memory->destroy(cos_theta0);
    memory->destroy(sin_theta0);
    memory->destroy(theta0_deg);
    memory->destroy(damping);
  }
  memory->destroy(bent);
}

/* ----------------------------------------------------------------------
   eq. 21 without atan2 where it is not needed: with dot = r1.r2, cross =
   |r1 x r2| and rr = |r1||r2|, rr*sin(theta0 - theta) and rr*cos(theta0 - theta)
   are y and xx below. Returns false when theta >= theta0 (free bending), else
   sets dtheta = theta0 - theta > 0: atan(y/xx) by its series when y/xx is small
   (the angles at the stop in a heap), else theta0 - atan2(cross,dot).
------------------------------------------------------------------------- */

inline bool AngleChainFlex::closing(int type, double dot, double cross, double rr,
                                    double &dtheta) const
{
  const double y = sin_theta0[type]*dot - cos_theta0[type]*cross;
  if (y <= 0.0 && rr > 0.0) return false;   // (a zero-length branch goes on to the folded test)
  const double xx = cos_theta0[type]*dot + sin_theta0[type]*cross;
  if (y < TAN_SERIES*xx) {
    const double t = y/xx, t2 = t*t;
    dtheta = t*(1.0 - t2*(1.0/3.0 - t2*(1.0/5.0 - t2*(1.0/7.0))));
  } else dtheta = theta0[type] - atan2(cross,dot);
  return true;
}

/* ----------------------------------------------------------------------
   compute(): find the angles that may be closing (a first pass without a
   branch), then give each that is below theta0 its forces (eqs. 21-25)
------------------------------------------------------------------------- */

void AngleChainFlex::compute(int eflag, int vflag)
{
  if (eflag || vflag) ev_setup(eflag,vflag);
  else evflag = 0;

  if (check_pending) check_timestep();

  const int nbent = find_bent();
  for (int m = 0; m < nbent; m++) stop(bent[m],eflag);

  report_folded();
}

/* ----------------------------------------------------------------------
   Free bending (theta >= theta0, i.e. cos(theta) <= cos(theta0)), the common
   case in a heap, decided with one sqrt, in a pass without a branch: whether
   an angle is free is random along the list, and a branch on it was
   mispredicted for 45% of the angles. The margin leaves the triplets within
   ~1e-10 of the switch (and nearly straight ones, where cos is flat) to the
   exact test in closing(). Fills bent[] with the other angles' indices in
   anglelist; returns their number.
------------------------------------------------------------------------- */

int AngleChainFlex::find_bent()
{
  double **x = atom->x;
  int **anglelist = neighbor->anglelist;
  const int nanglelist = neighbor->nanglelist;

  if (nanglelist > maxbent) {
    maxbent = nanglelist;
    memory->destroy(bent);
    memory->create(bent,maxbent,"angle:bent");
  }
  int nbent = 0;
  for (int n = 0; n < nanglelist; n++) {
    double del1[3],del2[3],rsq1,rsq2,rr;
    const double dot = branches(x,anglelist[n],del1,del2,rsq1,rsq2,rr);
    bent[nbent] = n;
    // (>=, so that a zero-length branch reaches the folded count in stop())
    nbent += (dot >= (cos_theta0[anglelist[n][3]] - COS_MARGIN)*rr);
  }
  return nbent;
}

/* ----------------------------------------------------------------------
   the stop's forces on angle n of anglelist, if it is closing (eqs. 21-25)
------------------------------------------------------------------------- */

void AngleChainFlex::stop(int n, int eflag)
{
  double **x = atom->x;
  const int *a = neighbor->anglelist[n];
  const int type = a[3];
  double del1[3],del2[3],rsq1,rsq2,rr;
  const double dot = branches(x,a,del1,del2,rsq1,rsq2,rr);

  const double cross = cross_length(del1,del2);
  double dtheta;                                                // eq. 21
  if (!closing(type,dot,cross,rr,dtheta)) return;
  if (folded(rr,dot,cross)) {
    nfolded++;
    return;
  }
  double df = k_theta[type]*dtheta;                             // eq. 22

  const double r1 = sqrt(rsq1), r2 = sqrt(rsq2);
  const double ir1 = 1.0/r1, ir2 = 1.0/r2;
  double g1[3],g2[3];
  opening_directions(del1,del2,ir1,ir2,g1,g2);
  const double lever = rr/(r1+r2);

  if (damping[type] > 0.0) {
    df -= dashpot(a,type,g1,g2,ir1,ir2,rr/cross,lever);
    if (df < 0.0) df = 0.0;   // a stop only pushes the angle open
  }

  // eqs. 23-24, with df/sin(theta) = df*rr/cross
  const double scale = df*lever/cross;
  double f1[3],f3[3];
  for (int k = 0; k < 3; k++) {
    f1[k] = scale*r2*g1[k];
    f3[k] = scale*r1*g2[k];
  }
  apply(a,f1,f3);

  if (evflag) {
    const double eangle = eflag ? 0.5*k_theta[type]*dtheta*dtheta*lever : 0.0;
    ev_tally(a[0],a[1],a[2],atom->nlocal,force->newton_bond,eangle,f1,f3,
             del1[0],del1[1],del1[2],del2[0],del2[1],del2[2]);
  }
}

/* ----------------------------------------------------------------------
   g = sin(theta)*u: the opening directions of eqs. 19-20 (sign corrected),
   still scaled by sin(theta), as g1 = cos(theta) e1 - e2 = w e1 - (e1 + e2)
   with w = 1 + cos(theta) = |e1 + e2|^2/2: near 180 deg g1 - g2 = w (e1 - e2)
   then carries no rounding of cos(theta) ~ -1, and the two moments cancel to
   round-off
------------------------------------------------------------------------- */

inline void AngleChainFlex::opening_directions(const double *del1, const double *del2,
                                               double ir1, double ir2,
                                               double *g1, double *g2) const
{
  double e1[3],e2[3],es[3];
  for (int k = 0; k < 3; k++) {
    e1[k] = del1[k]*ir1;
    e2[k] = del2[k]*ir2;
    es[k] = e1[k] + e2[k];
  }
  const double w = 0.5*(es[0]*es[0] + es[1]*es[1] + es[2]*es[2]);
  for (int k = 0; k < 3; k++) {
    g1[k] = w*e1[k] - es[k];
    g2[k] = w*e2[k] - es[k];
  }
}

/* ----------------------------------------------------------------------
   the optional dashpot (not in the model of docs/model.md): with
   dtheta/dt = u1.(v1 - v0)/|r1| + u2.(v2 - v0)/|r2|, a dashpot on the
   generalised coordinate lever*theta with the triplet's mean mass; returns
   the force it takes off df. rr_cross = |r1||r2|/|r1 x r2| = 1/sin(theta).
------------------------------------------------------------------------- */

inline double AngleChainFlex::dashpot(const int *a, int type, const double *g1,
                                      const double *g2, double ir1, double ir2,
                                      double rr_cross, double lever) const
{
  double **v = atom->v;
  const int i1 = a[0], i2 = a[1], i3 = a[2];
  double rate = 0.0;
  for (int k = 0; k < 3; k++)
    rate += g1[k]*(v[i1][k] - v[i2][k])*ir1 + g2[k]*(v[i3][k] - v[i2][k])*ir2;
  rate *= rr_cross;
  const double mass = (bead_mass(i1) + bead_mass(i2) + bead_mass(i3))/3.0;
  return 2.0*damping[type]*sqrt(mass*k_theta[type]*lever)*rate;
}

/* ----------------------------------------------------------------------
   f1 on the outer bead a[0], f3 on a[2], -(f1 + f3) on the centre (eq. 25);
   with newton_bond off only to owned atoms
------------------------------------------------------------------------- */

inline void AngleChainFlex::apply(const int *a, const double *f1, const double *f3)
{
  double **f = atom->f;
  const int nlocal = atom->nlocal;
  const int newton_bond = force->newton_bond;
  if (newton_bond || a[0] < nlocal) {
    f[a[0]][0] += f1[0];
    f[a[0]][1] += f1[1];
    f[a[0]][2] += f1[2];
  }
  if (newton_bond || a[1] < nlocal) {
    f[a[1]][0] -= f1[0] + f3[0];
    f[a[1]][1] -= f1[1] + f3[1];
    f[a[1]][2] -= f1[2] + f3[2];
  }
  if (newton_bond || a[2] < nlocal) {
    f[a[2]][0] += f3[0];
    f[a[2]][1] += f3[1];
    f[a[2]][2] += f3[2];
  }
}

/* ----------------------------------------------------------------------
   sum the skipped folded triplets over all ranks and warn on rank 0.
   Collective, but only at neighbour-list builds and at the last step of a
   run (the same steps on every rank), so that there is no per-step reduction.
------------------------------------------------------------------------- */

void AngleChainFlex::report_folded()
{
  if (neighbor->ago != 0 && update->ntimestep != update->laststep) return;

  bigint total = 0;
  MPI_Allreduce(&nfolded,&total,1,MPI_LMP_BIGINT,MPI_SUM,world);
  if (total > 0 && comm->me == 0) {
    char str[256];
    sprintf(str,"angle chain/flex: skipped " BIGINT_FORMAT " folded triplet evaluation(s) "
            "(theta ~ 0, no bending plane, no force) in steps " BIGINT_FORMAT " to "
            BIGINT_FORMAT ": the chain has passed through itself",
            total,nfolded_since,update->ntimestep);
    error->warning(FLERR,str);
  }
  nfolded = 0;
  nfolded_since = update->ntimestep + 1;
}

/* ----------------------------------------------------------------------
   time-step check at setup. A straight symmetric triplet of equal beads
   (mass m, link length L) bends with I = m L^2/6 against the moment
   stiffness k_theta*L/2, so omega^2 = 3 k_theta/(m L), i.e. k_eff = 3 k_theta/L.
   Bent triplets are slower (2.43 instead of 3 at 140 deg). Conservatively
   m = the lightest bead of the triplet, L = its shortest branch or contact
   distance R_i + R_centre.
------------------------------------------------------------------------- */

void AngleChainFlex::check_timestep()
{
  check_pending = 0;

  double **x = atom->x;
  double *radius = atom->radius;
  int **anglelist = neighbor->anglelist;
  int nanglelist = neighbor->nanglelist;

  // the largest k_eff/m_min over my angles, and the triplet it belongs to
  double worst[2] = {0.0,0.0};   // {k_eff/m_min, k_eff}
  for (int n = 0; n < nanglelist; n++) {
    const int i1 = anglelist[n][0];
    const int i2 = anglelist[n][1];
    const int i3 = anglelist[n][2];
    double del1[3],del2[3],rsq1,rsq2,rr;
    branches(x,anglelist[n],del1,del2,rsq1,rsq2,rr);
    double r1 = sqrt(rsq1);
    double r2 = sqrt(rsq2);
    if (radius) {
      r1 = MIN(r1,radius[i1] + radius[i2]);
      r2 = MIN(r2,radius[i3] + radius[i2]);
    }
    const double length = MIN(r1,r2);
    if (length <= 0.0) continue;
    const double mass = MIN(bead_mass(i1),MIN(bead_mass(i2),bead_mass(i3)));
    const double k_eff = 3.0*k_theta[anglelist[n][3]]/length;
    if (k_eff/mass > worst[0]) {
      worst[0] = k_eff/mass;
      worst[1] = k_eff;
    }
  }

  struct { double value; int rank; } mine = {worst[0],comm->me}, all;
  MPI_Allreduce(&mine,&all,1,MPI_DOUBLE_INT,MPI_MAXLOC,world);
  if (all.value <= 0.0) return;
  MPI_Bcast(&worst[1],1,MPI_DOUBLE,all.rank,world);

  const double t_angle = 1.0/sqrt(all.value);
  if (update->dt > DT_FRACTION*t_angle && comm->me == 0) {
    char str[512];
    sprintf(str,"angle chain/flex: time step %g s is %.3g x sqrt(m_min/k_eff) = %g s "
            "(k_eff = 3*k_theta/L = %g N/m); keep dt below %g x that, %g s "
            "(see docs/chain-flex.md)",
            update->dt,update->dt/t_angle,t_angle,worst[1],DT_FRACTION,DT_FRACTION*t_angle);
    error->warning(FLERR,str);
  }
}

/* ---------------------------------------------------------------------- */

double AngleChainFlex::memory_usage()
{
  return Angle::memory_usage() + maxbent*sizeof(int);
}

/* ---------------------------------------------------------------------- */

double AngleChainFlex::bead_mass(int i) const
{
  return atom->rmass ? atom->rmass[i] : atom->mass[atom->type[i]];
}

/* ---------------------------------------------------------------------- */

void AngleChainFlex::allocate()
{
  allocated = 1;
  int n = atom->nangletypes;

  memory->create(k_theta,n+1,"angle:k_theta");
  memory->create(theta0,n+1,"angle:theta0");
  memory->create(cos_theta0,n+1,"angle:cos_theta0");
  memory->create(sin_theta0,n+1,"angle:sin_theta0");
  memory->create(theta0_deg,n+1,"angle:theta0_deg");
  memory->create(damping,n+1,"angle:damping");

  memory->create(setflag,n+1,"angle:setflag");
  for (int i = 1; i <= n; i++) setflag[i] = 0;
}

/* ----------------------------------------------------------------------
   one coefficient: a finite number, or an error naming the argument
------------------------------------------------------------------------- */

static double parse_coeff(Error *error, const char *name, const char *str)
{
  char *end;
  const double value = strtod(str,&end);
  if (end == str || *end != '\0' || !std::isfinite(value)) {
    char msg[256];
    snprintf(msg,sizeof(msg),"angle_coeff chain/flex: %s = '%s' is not a finite number "
             "(syntax: %s)",name,str,SYNTAX);
    error->all(FLERR,msg);
  }
  return value;
}

static void out_of_range(Error *error, const char *name, double value, const char *range)
{
  char msg[256];
  snprintf(msg,sizeof(msg),"angle_coeff chain/flex: %s = %g is out of range: %s",
           name,value,range);
  error->all(FLERR,msg);
}

/* ----------------------------------------------------------------------
   angle_coeff N k_theta theta0 [damping beta]   (also Angle Coeffs lines)
------------------------------------------------------------------------- */

void AngleChainFlex::coeff(int narg, char **arg)
{
  if (narg != 3 && narg != 5) {
    char msg[256];
    snprintf(msg,sizeof(msg),"angle_coeff chain/flex: expected 2 or 4 values after the "
             "angle type, got %d (syntax: %s)",narg-1,SYNTAX);
    error->all(FLERR,msg);
  }
  if (!allocated) allocate();

  int ilo,ihi;
  force->bounds(arg[0],atom->nangletypes,ilo,ihi);

  const double k_one = parse_coeff(error,"k_theta",arg[1]);
  if (!(k_one > 0.0)) out_of_range(error,"k_theta",k_one,"it must be > 0 (N/rad)");
  const double theta0_one = parse_coeff(error,"theta0",arg[2]);
  if (!(theta0_one > 0.0 && theta0_one <= 180.0))
    out_of_range(error,"theta0",theta0_one,"it must be in (0, 180] degrees");

  double damping_one = 0.0;
  if (narg == 5) {
    if (strcmp(arg[3],"damping") != 0) {
      char msg[256];
      snprintf(msg,sizeof(msg),"angle_coeff chain/flex: unknown keyword '%s', expected "
               "'damping' (syntax: %s)",arg[3],SYNTAX);
      error->all(FLERR,msg);
    }
    damping_one = parse_coeff(error,"damping",arg[4]);
    if (!(damping_one >= 0.0))
      out_of_range(error,"damping",damping_one,"it must be >= 0 (a damping ratio)");
  }

  int count = 0;
  for (int i = ilo; i <= ihi; i++) {
    k_theta[i] = k_one;
    theta0_deg[i] = theta0_one;
    theta0[i] = theta0_one*MY_PI/180.0;
    cos_theta0[i] = cos(theta0[i]);
    sin_theta0[i] = sin(theta0[i]);
    damping[i] = damping_one;
    setflag[i] = 1;
    count++;
  }

  if (count == 0) {
    char msg[256];
    snprintf(msg,sizeof(msg),"angle_coeff chain/flex: angle type '%s' is out of range "
             "1 to %d",arg[0],atom->nangletypes);
    error->all(FLERR,msg);
  }
}

/* ---------------------------------------------------------------------- */

void AngleChainFlex::init_style()
{
  for (int i = 1; i <= atom->nangletypes; i++)
    if (damping[i] > 0.0 && comm->ghost_velocity == 0)
      error->all(FLERR,"angle_style chain/flex damping requires ghost velocities: "
                 "use 'communicate single vel yes'");
  check_pending = 1;
}

/* ---------------------------------------------------------------------- */

double AngleChainFlex::equilibrium_angle(int i)
{
  return theta0[i];
}

/* ----------------------------------------------------------------------
   proc 0 writes coeffs to the restart file (theta0 in degrees, as given)
------------------------------------------------------------------------- */

void AngleChainFlex::write_restart(FILE *fp)
{
  fwrite(&k_theta[1],sizeof(double),atom->nangletypes,fp);
  fwrite(&theta0_deg[1],sizeof(double),atom->nangletypes,fp);
  fwrite(&damping[1],sizeof(double),atom->nangletypes,fp);
}

/* ----------------------------------------------------------------------
   proc 0 reads coeffs from the restart file, bcasts them
------------------------------------------------------------------------- */

void AngleChainFlex::read_restart(FILE *fp)
{
  allocate();

  const int n = atom->nangletypes;
  if (comm->me == 0) {
    if (fread(&k_theta[1],sizeof(double),n,fp) != (size_t) n ||
        fread(&theta0_deg[1],sizeof(double),n,fp) != (size_t) n ||
        fread(&damping[1],sizeof(double),n,fp) != (size_t) n)
      error->one(FLERR,"angle_style chain/flex: restart file ends inside the angle coeffs");
  }
  MPI_Bcast(&k_theta[1],n,MPI_DOUBLE,0,world);
  MPI_Bcast(&theta0_deg[1],n,MPI_DOUBLE,0,world);
  MPI_Bcast(&damping[1],n,MPI_DOUBLE,0,world);

  for (int i = 1; i <= n; i++) {
    theta0[i] = theta0_deg[i]*MY_PI/180.0;
    cos_theta0[i] = cos(theta0[i]);
    sin_theta0[i] = sin(theta0[i]);
    setflag[i] = 1;
  }
}

/* ----------------------------------------------------------------------
   proc 0 writes the Angle Coeffs section, in angle_coeff's syntax
------------------------------------------------------------------------- */

static void write_exact(FILE *fp, double value)
{
  // the shortest %g form that reads back as the same double (0.8, not 0.80000000000000004)
  char buf[32];
  for (int digits = 15; digits <= 17; digits++) {
    snprintf(buf,sizeof(buf),"%.*g",digits,value);
    if (strtod(buf,NULL) == value) break;
  }
  fprintf(fp," %s",buf);
}

void AngleChainFlex::write_data(FILE *fp)
{
  for (int i = 1; i <= atom->nangletypes; i++) {
    fprintf(fp,"%d",i);
    write_exact(fp,k_theta[i]);
    write_exact(fp,theta0_deg[i]);
    fprintf(fp," damping");
    write_exact(fp,damping[i]);
    fprintf(fp,"\n");
  }
}

/* ----------------------------------------------------------------------
   energy of one angle: the penalty energy at fixed link lengths
------------------------------------------------------------------------- */

double AngleChainFlex::single(int type, int i1, int i2, int i3)
{
  double **x = atom->x;

  double del1[3],del2[3];
  for (int k = 0; k < 3; k++) {
    del1[k] = x[i1][k] - x[i2][k];
    del2[k] = x[i3][k] - x[i2][k];
  }
  domain->minimum_image(del1);
  domain->minimum_image(del2);

  const double rsq1 = del1[0]*del1[0] + del1[1]*del1[1] + del1[2]*del1[2];
  const double rsq2 = del2[0]*del2[0] + del2[1]*del2[1] + del2[2]*del2[2];
  const double dot = del1[0]*del2[0] + del1[1]*del2[1] + del1[2]*del2[2];
  const double rr = sqrt(rsq1*rsq2);
  const double cross = cross_length(del1,del2);
  double dtheta;
  if (!closing(type,dot,cross,rr,dtheta) || folded(rr,dot,cross)) return 0.0;
  return 0.5*k_theta[type]*dtheta*dtheta*rr/(sqrt(rsq1) + sqrt(rsq2));
}
