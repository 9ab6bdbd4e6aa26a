#include "collide.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "errors.h"

enum { MAX_CONTACTS = 64 };

typedef struct Contact {
    int64_t partner;
    double dv[3];
} Contact;

void collider_init(Collider *c, const Scene *s, double largest_diameter)
{
    memset(c, 0, sizeof *c);
    c->model = s->collision_model;
    c->search = s->collision_search;
    c->restitution = s->collision_restitution;
    c->stiffness = s->contact_stiffness;
    double log_e = log(fmax(s->collision_restitution, 1e-12));
    c->damping_ratio = -log_e / sqrt(M_PI * M_PI + log_e * log_e);
    c->dt = s->dt;
    for (int k = 0; k < 3; k++) c->length[k] = s->domain_size[k];
    c->periodic_x = true;
    c->skin = s->collision_skin > 0 ? s->collision_skin : 0.3 * largest_diameter;
    c->reach = largest_diameter + c->skin; /* the cell size */
}

void collider_free(Collider *c)
{
    free(c->cell_start);
    free(c->cell_of);
    free(c->sorted);
    free(c->dvx);
    free(c->dvy);
    free(c->dvz);
    free(c->list);
    free(c->list_start);
    free(c->x_built);
    free(c->y_built);
    free(c->z_built);
}

double soft_contact_time(const Collider *c, double smallest_mass)
{
    if (c->model != COLLIDE_SOFT) return INFINITY;
    double reduced = 0.5 * smallest_mass; /* two of the lightest grains */
    double z = c->damping_ratio;
    return M_PI / sqrt(c->stiffness / reduced * (1.0 - z * z));
}


/* Velocity change of grain a from its contact with grain b, or 0 when they do not touch.
 * The pair is always evaluated lower id first, so a and b get exactly opposite impulses. */
static inline int pair_kick(const Collider *c, const Grains *g, size_t a, size_t b, double dv[3],
                            double *overlap)
{
    /* quick rejection from a's side (symmetric in a and b, so both sides agree) */
    double qx = g->x[b] - g->x[a], qy = g->y[b] - g->y[a], qz = g->z[b] - g->z[a];
    if (c->periodic_x) qx = nearest_image(qx, c->length[0]);
    qy = nearest_image(qy, c->length[1]);
    double qreach = g->radius[a] + g->radius[b];
    if (qx * qx + qy * qy + qz * qz >= qreach * qreach) return 0;
    size_t lo = g->id[a] < g->id[b] ? a : b, hi = lo == a ? b : a;
    double dx = g->x[hi] - g->x[lo], dy = g->y[hi] - g->y[lo], dz = g->z[hi] - g->z[lo];
    if (c->periodic_x) dx = nearest_image(dx, c->length[0]);
    dy = nearest_image(dy, c->length[1]);
    double reach = g->radius[lo] + g->radius[hi];
    double dist2 = dx * dx + dy * dy + dz * dz;
    if (dist2 >= reach * reach || dist2 == 0.0) return 0;
    double dist = sqrt(dist2);
    double nx = dx / dist, ny = dy / dist, nz = dz / dist; /* unit normal from lo to hi */
    double vn = (g->vx[lo] - g->vx[hi]) * nx + (g->vy[lo] - g->vy[hi]) * ny +
                (g->vz[lo] - g->vz[hi]) * nz; /* > 0: approaching */
    double m_lo = g->mass[lo], m_hi = g->mass[hi], reduced = m_lo * m_hi / (m_lo + m_hi);
    *overlap = reach - dist;
    double impulse = 0.0;
    if (c->model == COLLIDE_HARD) {
        if (vn > 0.0) impulse = (1.0 + c->restitution) * reduced * vn;
    } else { /* soft: spring k * overlap plus a dashpot that gives the restitution */
        double force = c->stiffness * (reach - dist) +
                       2.0 * c->damping_ratio * sqrt(c->stiffness * reduced) * vn;
        if (force > 0.0) impulse = force * c->dt;
    }
    double sign = a == lo ? -1.0 / m_lo : 1.0 / m_hi;
    dv[0] = sign * impulse * nx, dv[1] = sign * impulse * ny, dv[2] = sign * impulse * nz;
    return 1;
}

/* The cell of grain i, clamped to the grid: a grain outside it (below the bed, or a skin out
 * of its slab) joins the nearest edge cell, which keeps true neighbours in adjacent cells. */
static inline void cell_of_grain(const Collider *c, const Grains *g, size_t i, double x_lo,
                                 long at[3])
{
    const double pos[3] = {g->x[i] - x_lo, g->y[i], g->z[i]};
    for (int k = 0; k < 3; k++) {
        long n = (long)floor(pos[k] / c->cell_size[k]);
        at[k] = n < 0 ? 0 : n >= c->ncell[k] ? c->ncell[k] - 1 : n;
    }
}

static void build_cells(Collider *c, const Grains *g, double x_lo, double x_hi)
{
    double span[3] = {x_hi - x_lo, c->length[1], c->length[2]};
    long total = 1;
    for (int k = 0; k < 3; k++) {
        c->ncell[k] = (long)floor(span[k] / c->reach);
        if (c->ncell[k] < 1) c->ncell[k] = 1;
    }
    /* a sparse scene needs no more cells than a few per grain */
    long limit = 8 * (long)g->n + 4096;
    for (;;) {
        total = c->ncell[0] * c->ncell[1] * c->ncell[2];
        if (total <= limit) break;
        int k = c->ncell[0] >= c->ncell[1] && c->ncell[0] >= c->ncell[2] ? 0
                : c->ncell[1] >= c->ncell[2]                            ? 1 : 2;
        c->ncell[k] = (c->ncell[k] + 1) / 2;
    }
    for (int k = 0; k < 3; k++) c->cell_size[k] = span[k] / (double)c->ncell[k];
    c->origin_x = x_lo;
    if ((size_t)total + 1 > c->cells_capacity) {
        free(c->cell_start);
        c->cells_capacity = (size_t)total + 1;
        c->cell_start = malloc(c->cells_capacity * sizeof *c->cell_start);
    }
    if (g->n > c->grains_capacity) {
        c->grains_capacity = g->capacity > g->n ? g->capacity : g->n;
        free(c->cell_of);
        free(c->sorted);
        c->cell_of = malloc(c->grains_capacity * sizeof *c->cell_of);
        c->sorted = malloc(c->grains_capacity * sizeof *c->sorted);
    }
    if (!c->cell_start || !c->cell_of || !c->sorted) die(EXIT_INTERNAL, "out of memory for cells");
    memset(c->cell_start, 0, ((size_t)total + 1) * sizeof *c->cell_start);
    for (size_t i = 0; i < g->n; i++) {
        long at[3];
        cell_of_grain(c, g, i, x_lo, at);
        long cell = (at[2] * c->ncell[1] + at[1]) * c->ncell[0] + at[0];
        c->cell_of[i] = cell;
        c->cell_start[cell + 1]++;
    }
    for (long k = 0; k < total; k++) c->cell_start[k + 1] += c->cell_start[k];
    /* counting sort; cell_of is reused as each cell's fill pointer afterwards */
    for (size_t i = 0; i < g->n; i++) c->sorted[c->cell_start[c->cell_of[i]]++] = i;
    for (long k = total; k > 0; k--) c->cell_start[k] = c->cell_start[k - 1];
    c->cell_start[0] = 0;
}

/* The neighbour cell offsets along one axis, each cell visited once even in short periodic
 * axes. Returns how many. */
static int axis_offsets(long n, long at, bool periodic, long out[3])
{
    int k = 0;
    if (periodic) {
        if (n == 1) out[k++] = 0;
        else if (n == 2) out[k++] = at, out[k++] = 1 - at;
        else out[k++] = (at + n - 1) % n, out[k++] = at, out[k++] = (at + 1) % n;
        return k;
    }
    for (long d = -1; d <= 1; d++)
        if (at + d >= 0 && at + d < n) out[k++] = at + d;
    return k;
}

static int by_partner(const void *a, const void *b)
{
    int64_t x = ((const Contact *)a)->partner, y = ((const Contact *)b)->partner;
    return (x > y) - (x < y);
}

static int add_contact(const Collider *c, const Grains *g, size_t i, size_t j, Contact *list,
                       int n, double *max_overlap)
{
    double dv[3], overlap;
    if (!pair_kick(c, g, i, j, dv, &overlap)) return n;
    if (n == MAX_CONTACTS) die(EXIT_INTERNAL, "grain %lld touches more than %d others",
                               (long long)g->id[i], MAX_CONTACTS);
    if (overlap > *max_overlap) *max_overlap = overlap;
    list[n].partner = g->id[j];
    memcpy(list[n].dv, dv, sizeof dv);
    return n + 1;
}

/* The neighbour list: for each grain of [lo, hi), every grain within contact distance plus the
 * skin, found with the cells. Valid until some grain has moved half a skin. */
static void build_list(Collider *c, const Grains *g, size_t lo, size_t hi, double x_lo, double x_hi)
{
    build_cells(c, g, x_lo, x_hi);
    size_t own = hi - lo, used = 0;
    if (own + 1 > c->list_rows) {
        free(c->list_start), free(c->x_built), free(c->y_built), free(c->z_built);
        c->list_rows = own + 1;
        c->list_start = malloc(c->list_rows * sizeof *c->list_start);
        c->x_built = malloc(c->list_rows * sizeof(double));
        c->y_built = malloc(c->list_rows * sizeof(double));
        c->z_built = malloc(c->list_rows * sizeof(double));
        if (!c->list_start || !c->x_built || !c->y_built || !c->z_built)
            die(EXIT_INTERNAL, "out of memory for the neighbour list");
    }
    for (size_t i = lo; i < hi; i++) {
        c->list_start[i - lo] = used;
        c->x_built[i - lo] = g->x[i], c->y_built[i - lo] = g->y[i], c->z_built[i - lo] = g->z[i];
        long at[3], off[3][3];
        int count[3];
        cell_of_grain(c, g, i, x_lo, at);
        count[0] = axis_offsets(c->ncell[0], at[0], c->periodic_x, off[0]);
        count[1] = axis_offsets(c->ncell[1], at[1], true, off[1]);
        count[2] = axis_offsets(c->ncell[2], at[2], false, off[2]);
        for (int a = 0; a < count[2]; a++)
            for (int b = 0; b < count[1]; b++)
                for (int k = 0; k < count[0]; k++) {
                    long cell = (off[2][a] * c->ncell[1] + off[1][b]) * c->ncell[0] + off[0][k];
                    for (long p = c->cell_start[cell]; p < c->cell_start[cell + 1]; p++) {
                        size_t j = c->sorted[p];
                        if (j == i) continue;
                        double dx = g->x[j] - g->x[i], dy = nearest_image(g->y[j] - g->y[i], c->length[1]);
                        double dz = g->z[j] - g->z[i];
                        if (c->periodic_x) dx = nearest_image(dx, c->length[0]);
                        double range = g->radius[i] + g->radius[j] + c->skin;
                        if (dx * dx + dy * dy + dz * dz >= range * range) continue;
                        if (used == c->list_capacity) {
                            c->list_capacity = 2 * c->list_capacity + 1024;
                            c->list = realloc(c->list, c->list_capacity * sizeof *c->list);
                            if (!c->list) die(EXIT_INTERNAL, "out of memory for the neighbour list");
                        }
                        c->list[used++] = j;
                    }
                }
    }
    c->list_start[own] = used;
    c->list_lo = lo, c->list_hi = hi;
    c->list_valid = true;
    c->rebuilds++;
}

void collide_grains(Collider *c, Grains *g, size_t lo, size_t hi, double x_lo, double x_hi)
{
    if (c->model == COLLIDE_NONE || g->n < 2) return;
    if (g->capacity > c->dv_capacity) {
        free(c->dvx);
        free(c->dvy);
        free(c->dvz);
        size_t cap = g->capacity;
        c->dvx = malloc(cap * sizeof(double));
        c->dvy = malloc(cap * sizeof(double));
        c->dvz = malloc(cap * sizeof(double));
        if (!c->dvx || !c->dvy || !c->dvz) die(EXIT_INTERNAL, "out of memory for collisions");
        c->dv_capacity = cap;
    }
    const bool cells = c->search == SEARCH_CELLS;
    if (cells && (!c->list_valid || c->list_lo != lo || c->list_hi != hi))
        build_list(c, g, lo, hi, x_lo, x_hi);
    long contacts = 0;
    double max_overlap = 0.0;
    for (size_t i = lo; i < hi; i++) {
        Contact list[MAX_CONTACTS];
        int n = 0;
        if (cells) {
            for (size_t p = c->list_start[i - lo]; p < c->list_start[i - lo + 1]; p++)
                n = add_contact(c, g, i, c->list[p], list, n, &max_overlap);
        } else { /* all pairs: the lesson's loop */
            for (size_t j = 0; j < g->n; j++)
                if (j != i) n = add_contact(c, g, i, j, list, n, &max_overlap);
        }
        if (n > 1) qsort(list, (size_t)n, sizeof list[0], by_partner);
        double sx = 0.0, sy = 0.0, sz = 0.0;
        for (int k = 0; k < n; k++) sx += list[k].dv[0], sy += list[k].dv[1], sz += list[k].dv[2];
        c->dvx[i] = sx, c->dvy[i] = sy, c->dvz[i] = sz;
        contacts += n;
    }
    for (size_t i = lo; i < hi; i++) g->vx[i] += c->dvx[i], g->vy[i] += c->dvy[i], g->vz[i] += c->dvz[i];
    c->contacts_total += contacts;
    if (max_overlap > c->max_overlap_seen) c->max_overlap_seen = max_overlap;
}

void collider_sort_grains(Collider *c, Grains *g, double x_lo, double x_hi)
{
    c->list_valid = false;
    if (c->model == COLLIDE_NONE || c->search != SEARCH_CELLS) return;
    g->n = g->n_own; /* halo copies, if any, are refreshed afterwards */
    build_cells(c, g, x_lo, x_hi);
    grains_reorder(g, c->sorted, g->n);
}
