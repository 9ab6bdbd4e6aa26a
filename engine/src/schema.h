/* schema.h: the parameter table printed: sedsim --help and --schema. */
#ifndef SEDSIM_SCHEMA_H
#define SEDSIM_SCHEMA_H

#include <stdio.h>

/* Every key with its default, what is allowed and its help, for people. */
void params_print_help(FILE *out);
/* The table as JSON Schema (draft 2020-12), each key with its unit (x-unit). */
void params_print_schema(FILE *out);

#endif
