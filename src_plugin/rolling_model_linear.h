/* ----------------------------------------------------------------------
   flexchain: incremental linear rolling resistance (eqs. 13-14 of
   docs/model.md, PFC3D's rolling resistance linear model).

     dM_r = k_r * (omega_i - omega_j)_t * dt,   k_r = k_t * R_r^2
     |M_r| <= mu_r * R_r * |F_n|
     torque on i: -M_r, on j: +M_r

   R_r = (R_i+R_j)/2 by default (d0/2 in the source), R_i*R_j/(R_i+R_j) with
   "effectiveLever on", R_i for a wall. Eq. 13 as printed, k_s*(d0/2)*dtheta,
   is a force, not a moment; k_t*R_r^2 is the stiffness that makes it one.
   (omega)_t is the part of the relative angular velocity perpendicular to the
   contact normal (no torsion). k_t comes from the normal model (sidata.kt).

   The spring moment is kept per contact in the history. Before each increment
   it is projected onto the current tangent plane and rescaled to its old
   magnitude (as LAMMPS's granular history does): the moment stays perpendicular
   to the normal, keeps its magnitude, and turns with the contact up to an error
   of second order in the normal's rotation per step.

   Property (fix property/global ... peratomtypepair):
     coefficientRollingFriction   dimensionless, >= 0
   See docs/contact-models.md.
------------------------------------------------------------------------- */

#ifdef ROLLING_MODEL
ROLLING_MODEL(ROLLING_LINEAR,linear,21)
#else
#ifndef ROLLING_MODEL_LINEAR_H_
#define ROLLING_MODEL_LINEAR_H_
#include "contact_models.h"
#include "rolling_model_base.h"
#include "contact_property_checks.h"
#include "update.h"
#include <cmath>

namespace MODEL_PARAMS
{
  inline MatrixProperty* createLinearRollingFriction(PropertyRegistry & registry, const char * caller, bool)
  {
    return createCheckedPerTypePairProperty(registry, "coefficientRollingFriction", caller, 0.0, DBL_MAX,
                                            ">= 0 (dimensionless)");
  }
}

namespace LIGGGHTS {
namespace ContactModels
{
  template<>
  class RollingModel<ROLLING_LINEAR> : public RollingModelBase
  {
  public:
    RollingModel(class LAMMPS * lmp, IContactHistorySetup * hsetup, class ContactModelBase * c) :
        RollingModelBase(lmp, hsetup, c),
        coeffRollFrict(NULL),
        effectiveLever(false)
    {
      // "1": the moment changes sign when the contact is seen from j.
      history_offset = hsetup->add_history_value("r_linear_torquex", "1");
      hsetup->add_history_value("r_linear_torquey", "1");
      hsetup->add_history_value("r_linear_torquez", "1");
    }

    void registerSettings(Settings & settings)
    {
      settings.registerOnOff("effectiveLever", effectiveLever, false);
    }

    inline void postSettings(IContactHistorySetup *, ContactModelBase *) {}

    void connectToProperties(PropertyRegistry & registry)
    {
      registry.registerProperty("linearRollingFriction", &MODEL_PARAMS::createLinearRollingFriction);
      registry.connect("linearRollingFriction", coeffRollFrict, "rolling_friction linear");

      if (force->cg_active())
        error->cg(FLERR, "rolling_friction linear");
    }

    void surfacesIntersect(SurfacesIntersectData & sidata, ForceData & i_forces, ForceData & j_forces)
    {
      if (sidata.contact_flags)
        *sidata.contact_flags |= CONTACT_ROLLING_MODEL;

      const double radi = sidata.radi;
      double reff;
      double wr[3];
      const double * const omega_i = sidata.omega_i;
      if (sidata.is_wall)
      {
        reff = radi;
        vectorCopy3D(omega_i, wr);
      }
      else
      {
        const double radj = sidata.radj;
        reff = effectiveLever ? radi*radj/(radi + radj) : 0.5*(radi + radj);
        vectorSubtract3D(omega_i, sidata.omega_j, wr);
      }

      const double * const en = sidata.en;
      double * const history = &sidata.contact_history[history_offset];
      double r_torque[3];
      vectorCopy3D(history, r_torque);

      const bool update_history = sidata.computeflag && sidata.shearupdate;
      if (update_history)
      {
        // follow the rotating contact normal: project, then restore the magnitude
        const double mag2_old = vectorMag3DSquared(r_torque);
        const double rn = vectorDot3D(r_torque, en);
        r_torque[0] -= rn*en[0];
        r_torque[1] -= rn*en[1];
        r_torque[2] -= rn*en[2];
        // the factor sqrt(1/(1 - rn^2/|M|^2)) rounds to 1 when rn^2 < 2^-52*|M|^2 (a slowly
        // turning contact, e.g. a settled packing): skip its division and sqrt then
        const double mag2_new = mag2_old - rn*rn;
        if (rn*rn > 2.2e-16*mag2_old && mag2_new > 0.0)
          vectorScalarMult3D(r_torque, sqrt(mag2_old/mag2_new));

        // rolling (tangential) part of the relative angular velocity
        const double wn = vectorDot3D(wr, en);
        const double kr_dt = sidata.kt*reff*reff*update->dt;
        r_torque[0] += kr_dt*(wr[0] - wn*en[0]);
        r_torque[1] += kr_dt*(wr[1] - wn*en[1]);
        r_torque[2] += kr_dt*(wr[2] - wn*en[2]);
      }

      const double r_torque_max = coeffRollFrict[sidata.itype][sidata.jtype]*reff*fabs(sidata.Fn);
      const double mag2 = vectorMag3DSquared(r_torque);
      if (mag2 > r_torque_max*r_torque_max)
        vectorScalarMult3D(r_torque, r_torque_max/sqrt(mag2));

      if (update_history)
        vectorCopy3D(r_torque, history);

      i_forces.delta_torque[0] -= r_torque[0];
      i_forces.delta_torque[1] -= r_torque[1];
      i_forces.delta_torque[2] -= r_torque[2];
      j_forces.delta_torque[0] += r_torque[0];
      j_forces.delta_torque[1] += r_torque[1];
      j_forces.delta_torque[2] += r_torque[2];
    }

    void surfacesClose(SurfacesCloseData & scdata, ForceData&, ForceData&)
    {
      if (scdata.contact_flags)
        *scdata.contact_flags &= ~CONTACT_ROLLING_MODEL;
      if (!scdata.contact_history)
        return;
      double * const history = &scdata.contact_history[history_offset];
      history[0] = 0.0;
      history[1] = 0.0;
      history[2] = 0.0;
    }

    void beginPass(SurfacesIntersectData&, ForceData&, ForceData&) {}
    void endPass(SurfacesIntersectData&, ForceData&, ForceData&) {}

  private:
    double ** coeffRollFrict;
    int history_offset;
    bool effectiveLever;
  };
}
}
#endif // ROLLING_MODEL_LINEAR_H_
#endif
