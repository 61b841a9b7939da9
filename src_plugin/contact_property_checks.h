/* ----------------------------------------------------------------------
   flexchain: per-type-pair contact properties with a range check whose error
   names the model, the property, the type pair and the valid range.
   Used by normal_model_hooke_ratio.h and rolling_model_linear.h.
------------------------------------------------------------------------- */

#ifndef CONTACT_PROPERTY_CHECKS_H_
#define CONTACT_PROPERTY_CHECKS_H_
#include "global_properties.h"
#include "property_registry.h"
#include "error.h"
#include <cfloat>
#include <cstdio>

namespace MODEL_PARAMS
{
  // A per-type-pair property whose every value must lie in [lo, hi]; the error names the
  // property, the offending type pair and the valid range.
  inline MatrixProperty* createCheckedPerTypePairProperty(PropertyRegistry & registry,
      const char * name, const char * caller, double lo, double hi, const char * range)
  {
    LAMMPS * lmp = registry.getLAMMPS();
    MatrixProperty * matrix = createPerTypePairProperty(registry, name, caller);
    const int max_type = registry.max_type();
    for (int i = 1; i <= max_type; i++)
      for (int j = 1; j <= max_type; j++)
      {
        const double value = matrix->data[i][j];
        if (!(value >= lo && value <= hi))
        {
          char msg[512];
          snprintf(msg, sizeof(msg), "%s: fix property/global %s has %g for atom types %d %d; "
                   "the valid range is %s", caller, name, value, i, j, range);
          lmp->error->all(FLERR, msg);
        }
      }
    return matrix;
  }
}

#endif // CONTACT_PROPERTY_CHECKS_H_
