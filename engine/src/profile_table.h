/* profile_table.h: the reader of fluid.table, u(z) as a list of [z, u] pairs or a CSV file (a
 * header naming z and u, or none: then the first two columns). */
#ifndef SEDSIM_PROFILE_TABLE_H
#define SEDSIM_PROFILE_TABLE_H

#include "params.h"

/* Stores the table v into scene->table_z, table_u, table_rows; a relative file name is taken
 * from scene_dir (the scene file's folder, "" for none). Bad rows, columns or files add a
 * message naming the row, the value, what is allowed and the unit. */
void profile_table_read(const ParamSpec *s, const cJSON *v, Scene *scene, const char *scene_dir,
                        Diag *d);

#endif
