/* diag.h: collected error messages about a scene, one per bad field.
 *
 * Every message names the key, the value, the allowed range and the unit, so that the command
 * line, the job service and the page can show it as it is. Printed as lines
 *     error: <key>: <text>
 * on stderr (the service splits them at the first ": " after "error: "). */
#ifndef SEDSIM_DIAG_H
#define SEDSIM_DIAG_H

#include <stdio.h>

#define DIAG_MAX 64

typedef struct Diag {
    int count;
    char msg[DIAG_MAX][512];
} Diag;

/* Adds one message about `key` ("-" when it concerns no single key). */
void diag_add(Diag *d, const char *key, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
void diag_print(const Diag *d, FILE *out);

#endif
