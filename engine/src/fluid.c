#include "fluid.h"

void fluid_init(Fluid *f, const Scene *s)
{
    f->profile = s->profile;
    f->speed = s->velocity;
    f->ustar_kappa = s->shear_velocity / VON_KARMAN;
    f->z0 = s->roughness / 30.0;
    f->log_z0 = log(f->z0);
    f->depth = s->depth;
    f->exponent = s->power_exponent;
    f->rows = s->table_rows;
    f->table_z = s->table_z;
    f->table_u = s->table_u;
}
