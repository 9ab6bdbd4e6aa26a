/* profile_table.c: fluid.table, the flow profile u(z) given as [z, u] pairs or a CSV file. */
#include "profile_table.h"

#include <cJSON.h>
#include <ctype.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

/* Appends one sample of the fluid table; returns -1 (after a message) when it breaks the rules. */
static int table_push(const ParamSpec *s, Scene *scene, double z, double u, int row, Diag *d)
{
    if (!isfinite(z) || !isfinite(u) || z < 0 || fabs(u) > 20) {
        diag_add(d, s->key, "row %d: z = %g m, u = %g m/s: allowed z from 0 m up and u in -20 to "
                 "20 m/s, finite", row, z, u);
        return -1;
    }
    int n = scene->table_rows;
    if (n > 0 && !(z > scene->table_z[n - 1])) {
        diag_add(d, s->key, "row %d: z = %g m does not increase (the row before has %g m); "
                 "allowed: z strictly increasing", row, z, scene->table_z[n - 1]);
        return -1;
    }
    if (n % 256 == 0) {
        scene->table_z = realloc(scene->table_z, sizeof(double) * (size_t)(n + 256));
        scene->table_u = realloc(scene->table_u, sizeof(double) * (size_t)(n + 256));
    }
    scene->table_z[n] = z, scene->table_u[n] = u;
    scene->table_rows = n + 1;
    return 0;
}

/* The names a CSV header may give the speed column: ours, OpenFOAM's line sampling, common exports
 * (compared without case). */
static const char *const speed_columns[] = {"u", "u_x", "ux", "u_0", "u:0"};

/* Which CSV columns hold z and u, from the header's names: a column named z and one with a speed
 * name. Returns -1 (after a message naming the columns found) when the header names neither. */
static int table_columns(const ParamSpec *s, const char *name, char *header, int *zc, int *uc,
                         Diag *d)
{
    *zc = *uc = -1;
    char found[256] = "";
    int col = 0;
    for (char *tok = strtok(header, ", \t\r\n"); tok; tok = strtok(NULL, ", \t\r\n"), col++) {
        char low[32];
        snprintf(low, sizeof low, "%s", tok);
        for (char *p = low; *p; p++) *p = (char)tolower((unsigned char)*p);
        if (!strcmp(low, "z") && *zc < 0) *zc = col;
        for (size_t k = 0; k < sizeof speed_columns / sizeof *speed_columns; k++)
            if (!strcmp(low, speed_columns[k]) && *uc < 0) *uc = col;
        size_t used = strlen(found);
        snprintf(found + used, sizeof found - used, "%s%s", used ? ", " : "", tok);
    }
    if (*zc >= 0 && *uc >= 0) return 0;
    diag_add(d, s->key, "'%s' has columns %s; allowed: a column z (m) and a speed column named "
             "u, u_x, Ux, U_0 or U:0 (m/s), or no header (then z and u are the first two)", name,
             found);
    return -1;
}

void profile_table_read(const ParamSpec *s, const cJSON *v, Scene *scene, const char *scene_dir,
                        Diag *d)
{
    free(scene->table_z), free(scene->table_u);
    scene->table_z = scene->table_u = NULL;
    scene->table_rows = 0;
    if (cJSON_IsArray(v)) {
        int row = 0;
        for (const cJSON *r = v->child; r; r = r->next, row++) {
            const cJSON *z = cJSON_GetArrayItem(r, 0), *u = cJSON_GetArrayItem(r, 1);
            if (!cJSON_IsArray(r) || cJSON_GetArraySize(r) != 2 || !cJSON_IsNumber(z) ||
                !cJSON_IsNumber(u)) {
                diag_add(d, s->key, "row %d is not a pair [z, u] of numbers (m, m/s)", row);
                return;
            }
            if (table_push(s, scene, z->valuedouble, u->valuedouble, row, d)) return;
        }
        return;
    }
    if (!cJSON_IsString(v)) {
        diag_add(d, s->key, "expected %s", param_type_name(P_TABLE));
        return;
    }
    /* SEDSIM_SANDBOX=1 (set by the job service): only a plain file name in the scene's folder,
     * opened without following a link, and only a regular file (not /dev/zero, not a FIFO) */
    const char *sandbox = getenv("SEDSIM_SANDBOX");
    bool boxed = sandbox && sandbox[0] && strcmp(sandbox, "0") != 0;
    const char *name = v->valuestring;
    if (boxed && (!name[0] || strchr(name, '/') || !strcmp(name, ".") || !strcmp(name, ".."))) {
        diag_add(d, s->key, "'%s': sandboxed (SEDSIM_SANDBOX=1), so allowed only the name of a "
                 "file in the run's folder: no '/', no '..', no absolute path", name);
        return;
    }
    char path[8200];
    if (name[0] != '/' && scene_dir[0]) snprintf(path, sizeof path, "%s/%s", scene_dir, name);
    else snprintf(path, sizeof path, "%s", name);
    FILE *f = NULL;
    if (boxed) {
        int fd = open(path, O_RDONLY | O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC);
        struct stat st;
        if (fd >= 0 && (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode))) {
            close(fd);
            diag_add(d, s->key, "'%s' is not a regular file; allowed: a regular file in the "
                     "run's folder (sandboxed)", name);
            return;
        }
        if (fd >= 0 && !(f = fdopen(fd, "r"))) close(fd);
    } else f = fopen(path, "r");
    if (!f) {
        diag_add(d, s->key, "cannot open '%s': %s", path, strerror(errno));
        return;
    }
    char line[4096];
    int zc = 0, uc = 1, row = 0, lines = 0;
    while (fgets(line, sizeof line, f)) {
        char *p = line;
        while (*p == ' ' || *p == '\t') p++;
        if (*p == '#' || *p == '\n' || *p == '\r' || *p == '\0') continue;
        if (lines++ == 0 && !isdigit((unsigned char)*p) && *p != '-' && *p != '+' && *p != '.') {
            if (table_columns(s, v->valuestring, p, &zc, &uc, d)) break; /* the names line */
            continue;
        }
        double cols[64];
        int n = 0, bad_col = -1;
        char bad_text[32] = "";
        for (char *tok = strtok(p, ", \t\r\n"); tok && n < 64; tok = strtok(NULL, ", \t\r\n")) {
            char *end;
            cols[n++] = strtod(tok, &end);
            if (*end && bad_col < 0) bad_col = n - 1, snprintf(bad_text, sizeof bad_text, "%s", tok);
        }
        if (bad_col == zc || bad_col == uc) {
            diag_add(d, s->key, "'%s' row %d: '%s' is not a number; allowed: numbers, z in m and u "
                     "in m/s", v->valuestring, row, bad_text);
            break;
        }
        if (zc >= n || uc >= n) {
            diag_add(d, s->key, "'%s' row %d has %d columns; allowed: at least %d", v->valuestring,
                     row, n, (zc > uc ? zc : uc) + 1);
            break;
        }
        if (table_push(s, scene, cols[zc], cols[uc], row++, d)) break;
    }
    fclose(f);
}
