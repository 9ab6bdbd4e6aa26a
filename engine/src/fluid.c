#include "fluid.h"

void fluid_init(Fluid *f, const Scene *s)
{
    f->profile = s->profile;
    f->speed = s->velocity;
    f->ustar_kappa = s->shear_velocity / VON_KARMAN;
    f->z0 = s->roughness / 30.0;
    /* by the force loop's own logarithms, so that u(z0) is exactly 0 in either precision */
    f->log_z0 = fast_log(f->z0);
    f->log_z0_single = fast_log_single((float)f->z0);
    f->depth = s->depth;
    f->exponent = s->power_exponent;
    f->rows = s->table_rows;
    f->table_z = s->table_z;
    f->table_u = s->table_u;
}
