/* ----------------------------------------------------------------------
   flexchain: linear spring-dashpot normal contact with damping ratios
   (PFC3D-style linear contact model, eqs. 9-10 of docs/model.md).

     F_n = k_n*delta_n - 2*beta_n*sqrt(m*k_n)*v_n        (v_n < 0: approach)

   m is the average mass (m_i+m_j)/2 by default ("average mass of the
   particles at the contact"), m_i*m_j/(m_i+m_j) with "effectiveMass on"
   (PFC3D), and for a wall or a frozen partner (fix freeze) the mass of the
   free particle. The total normal force is
   clamped at 0 (never attractive) unless "limitForce off".

   The model hands the tangential model k_t and the absolute tangential
   dashpot 2*beta_t*sqrt(m*k_t) through sidata.kt / sidata.gammat.

   Properties (fix property/global ... peratomtypepair):
     kn, kt                                    N/m, kn > 0, kt >= 0
     dampingRatioNormal, dampingRatioTangential  dimensionless, in [0,1]
   See docs/contact-models.md.
------------------------------------------------------------------------- */

#ifdef NORMAL_MODEL
NORMAL_MODEL(HOOKE_RATIO,hooke/ratio,21)
#else
#ifndef NORMAL_MODEL_HOOKE_RATIO_H_
#define NORMAL_MODEL_HOOKE_RATIO_H_
#include "contact_models.h"
#include "normal_model_base.h"
#include "contact_property_checks.h"
#include "atom.h"
#include "fix.h"
#include "force.h"
#include "modify.h"
#include <cmath>

namespace MODEL_PARAMS
{
  // A stiffness per type pair in [lo, DBL_MAX], with the unit handling of hooke/stiffness
  // (nktv2p is 1 in units si).
  inline MatrixProperty* createHookeRatioStiffness(PropertyRegistry & registry, const char * name,
      const char * caller, double lo, const char * range)
  {
    MatrixProperty * k = createCheckedPerTypePairProperty(registry, name, caller, lo, DBL_MAX, range);
    const int max_type = registry.max_type();
    for (int i = 1; i <= max_type; i++)
      for (int j = 1; j <= max_type; j++)
        k->data[i][j] /= registry.getLAMMPS()->force->nktv2p;
    return k;
  }

  inline MatrixProperty* createHookeRatioKn(PropertyRegistry & registry, const char * caller, bool)
  {
    return createHookeRatioStiffness(registry, "kn", caller, DBL_MIN, "kn > 0 (N/m)");
  }

  inline MatrixProperty* createHookeRatioKt(PropertyRegistry & registry, const char * caller, bool)
  {
    return createHookeRatioStiffness(registry, "kt", caller, 0.0, "kt >= 0 (N/m)");
  }

  // 2*beta*sqrt(k): the dashpot coefficient per sqrt(mass), so that a contact needs one sqrt(m).
  inline MatrixProperty* createDashpotPerSqrtMass(PropertyRegistry & registry, const char * caller,
      MatrixProperty * stiffness, const char * ratio_name)
  {
    MatrixProperty * coeff = createCheckedPerTypePairProperty(registry, ratio_name, caller, 0.0, 1.0, "[0, 1] (dimensionless)");
    const int max_type = registry.max_type();
    for (int i = 1; i <= max_type; i++)
      for (int j = 1; j <= max_type; j++)
        coeff->data[i][j] = 2.0*coeff->data[i][j]*sqrt(stiffness->data[i][j]);
    delete stiffness;
    return coeff;
  }

  inline MatrixProperty* createHookeRatioDashpotN(PropertyRegistry & registry, const char * caller, bool)
  {
    return createDashpotPerSqrtMass(registry, caller, createHookeRatioKn(registry, caller, true), "dampingRatioNormal");
  }

  inline MatrixProperty* createHookeRatioDashpotT(PropertyRegistry & registry, const char * caller, bool)
  {
    return createDashpotPerSqrtMass(registry, caller, createHookeRatioKt(registry, caller, true), "dampingRatioTangential");
  }
}

namespace LIGGGHTS {
namespace ContactModels
{
  template<>
  class NormalModel<HOOKE_RATIO> : public NormalModelBase
  {
  public:
    NormalModel(LAMMPS * lmp, IContactHistorySetup * hsetup, class ContactModelBase * c) :
      NormalModelBase(lmp, hsetup, c),
      k_n(NULL),
      k_t(NULL),
      dashpot_n(NULL),
      dashpot_t(NULL),
      limitForce(true),
      effectiveMass(false),
      freeze_group_bit(0),
      last_m(0.0),
      last_sqrt_m(0.0)
    {
    }

    void registerSettings(Settings & settings)
    {
      settings.registerOnOff("limitForce", limitForce, true);
      settings.registerOnOff("effectiveMass", effectiveMass, false);
    }

    inline void postSettings(IContactHistorySetup *, ContactModelBase *) {}

    void connectToProperties(PropertyRegistry & registry)
    {
      registry.registerProperty("hookeRatioKn", &MODEL_PARAMS::createHookeRatioKn);
      registry.registerProperty("hookeRatioKt", &MODEL_PARAMS::createHookeRatioKt);
      registry.registerProperty("hookeRatioDashpotN", &MODEL_PARAMS::createHookeRatioDashpotN);
      registry.registerProperty("hookeRatioDashpotT", &MODEL_PARAMS::createHookeRatioDashpotT);
      registry.connect("hookeRatioKn", k_n, "model hooke/ratio");
      registry.connect("hookeRatioKt", k_t, "model hooke/ratio");
      registry.connect("hookeRatioDashpotN", dashpot_n, "model hooke/ratio");
      registry.connect("hookeRatioDashpotT", dashpot_t, "model hooke/ratio");

      if (force->cg_active())
        error->cg(FLERR, "model hooke/ratio");

      // the beads of `fix freeze`, found as pair gran finds them (PairGran::init_style)
      Fix * freeze = modify->find_fix_style_strict("freeze", 0);
      freeze_group_bit = freeze ? freeze->groupbit : 0;
    }

    inline double stressStrainExponent()
    {
      return 1.;
    }

    inline void surfacesIntersect(SurfacesIntersectData & sidata, ForceData & i_forces, ForceData & j_forces)
    {
      if (sidata.contact_flags)
        *sidata.contact_flags |= CONTACT_NORMAL_MODEL;
      const int itype = sidata.itype;
      const int jtype = sidata.jtype;

      // sidata.meff is m_i for a wall (fix_wall_gran_base.h), the other particle's mass if one
      // partner is frozen, else m_i*m_j/(m_i+m_j) (pair_gran_base.h). The average mass applies
      // only to two free particles.
      const double m = (effectiveMass || sidata.is_wall || frozen(sidata)) ?
        sidata.meff : 0.5*(sidata.mi + sidata.mj);

      const double kn = k_n[itype][jtype];
      const double kt = k_t[itype][jtype];
      // beads of one size and density share m: reuse the last square root
      if (m != last_m)
      {
        last_m = m;
        last_sqrt_m = sqrt(m);
      }
      const double sqrt_m = last_sqrt_m;
      const double gamman = dashpot_n[itype][jtype]*sqrt_m;

      double Fn = kn*sidata.deltan - gamman*sidata.vn;
      if (limitForce && Fn < 0.0)
        Fn = 0.0;

      sidata.Fn = Fn;
      sidata.kn = kn;
      sidata.kt = kt;
      sidata.gamman = gamman;
      sidata.gammat = dashpot_t[itype][jtype]*sqrt_m;

      if (sidata.is_wall)
      {
        const double Fn_ = Fn*sidata.area_ratio;
        i_forces.delta_F[0] += Fn_*sidata.en[0];
        i_forces.delta_F[1] += Fn_*sidata.en[1];
        i_forces.delta_F[2] += Fn_*sidata.en[2];
      }
      else
      {
        i_forces.delta_F[0] += Fn*sidata.en[0];
        i_forces.delta_F[1] += Fn*sidata.en[1];
        i_forces.delta_F[2] += Fn*sidata.en[2];
        j_forces.delta_F[0] -= Fn*sidata.en[0];
        j_forces.delta_F[1] -= Fn*sidata.en[1];
        j_forces.delta_F[2] -= Fn*sidata.en[2];
      }
    }

    void surfacesClose(SurfacesCloseData & scdata, ForceData&, ForceData&)
    {
      if (scdata.contact_flags)
        *scdata.contact_flags &= ~CONTACT_NORMAL_MODEL;
    }

    void beginPass(SurfacesIntersectData&, ForceData&, ForceData&) {}
    void endPass(SurfacesIntersectData&, ForceData&, ForceData&) {}

  protected:
    // whether a partner of a particle pair belongs to the group of `fix freeze`
    inline bool frozen(const SurfacesIntersectData & sidata) const
    {
      return freeze_group_bit && ((atom->mask[sidata.i] | atom->mask[sidata.j]) & freeze_group_bit);
    }

    double ** k_n;
    double ** k_t;
    double ** dashpot_n;   // 2*dampingRatioNormal*sqrt(kn), per type pair
    double ** dashpot_t;   // 2*dampingRatioTangential*sqrt(kt)
    bool limitForce;
    bool effectiveMass;
    int freeze_group_bit;  // 0 without fix freeze
    double last_m;
    double last_sqrt_m;
  };
}
}
#endif // NORMAL_MODEL_HOOKE_RATIO_H_
#endif
