#include "diag.h"

#include <stdarg.h>

void diag_add(Diag *d, const char *key, const char *fmt, ...)
{
    if (d->count >= DIAG_MAX) return;
    char text[400];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    snprintf(d->msg[d->count++], sizeof d->msg[0], "error: %s: %s", key, text);
}

void diag_print(const Diag *d, FILE *out)
{
    for (int i = 0; i < d->count; i++) fprintf(out, "%s\n", d->msg[i]);
}
