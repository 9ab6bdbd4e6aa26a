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
    c->cells_hold = SIZE_MAX;
}

void collider_free(Collider *c)
{
    free(c->cell_start);
    free(c->cell_of);
    free(c->sorted);
    free(c->kick_grain);
    free(c->kick);
    free(c->list);
    free(c->list_owner);
    free(c->gap);
    free(c->list_start);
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
    const size_t mask = g->constants_mask;
    double qreach = g->radius[a & mask] + g->radius[b & mask];
    if (qx * qx + qy * qy + qz * qz >= qreach * qreach) return 0;
    size_t lo = g->id[a] < g->id[b] ? a : b, hi = lo == a ? b : a;
    double dx = g->x[hi] - g->x[lo], dy = g->y[hi] - g->y[lo], dz = g->z[hi] - g->z[lo];
    if (c->periodic_x) dx = nearest_image(dx, c->length[0]);
    dy = nearest_image(dy, c->length[1]);
    double reach = g->radius[lo & mask] + g->radius[hi & mask];
    double dist2 = dx * dx + dy * dy + dz * dz;
    if (dist2 >= reach * reach || dist2 == 0.0) return 0;
    double dist = sqrt(dist2);
    double nx = dx / dist, ny = dy / dist, nz = dz / dist; /* unit normal from lo to hi */
    double vn = (g->vx[lo] - g->vx[hi]) * nx + (g->vy[lo] - g->vy[hi]) * ny +
                (g->vz[lo] - g->vz[hi]) * nz; /* > 0: approaching */
    double m_lo = g->mass[lo & mask], m_hi = g->mass[hi & mask], reduced = m_lo * m_hi / (m_lo + m_hi);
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

static inline long cell_index(const Collider *c, long ax, long ay, long az)
{
    return ax * c->stride[0] + ay * c->stride[1] + az * c->stride[2];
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
    /* strides: the axis with the fewest cells varies fastest, the one with the most slowest */
    int order[3] = {0, 1, 2};
    for (int a = 0; a < 2; a++)
        for (int b = a + 1; b < 3; b++)
            if (c->ncell[order[b]] < c->ncell[order[a]]) {
                int t = order[a];
                order[a] = order[b], order[b] = t;
            }
    c->stride[order[0]] = 1;
    c->stride[order[1]] = c->ncell[order[0]];
    c->stride[order[2]] = c->ncell[order[0]] * c->ncell[order[1]];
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
        long cell = cell_index(c, at[0], at[1], at[2]);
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
        else out[k++] = at == 0 ? n - 1 : at - 1, out[k++] = at, out[k++] = at == n - 1 ? 0 : at + 1;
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

/* Adds to grain i's list every grain among sorted[p_begin..p_end) within contact distance plus
 * the skin. */
static void list_candidates(Collider *c, const Grains *g, size_t i, long p_begin, long p_end,
                            size_t *used)
{
    const size_t mask = g->constants_mask;
    const double xi = g->x[i], yi = g->y[i], zi = g->z[i], ri = g->radius[i & mask] + c->skin;
    for (long p = p_begin; p < p_end; p++) {
        size_t j = c->sorted[p];
        double dx = g->x[j] - xi, dy = nearest_image(g->y[j] - yi, c->length[1]), dz = g->z[j] - zi;
        if (c->periodic_x) dx = nearest_image(dx, c->length[0]);
        double range = ri + g->radius[j & mask];
        if (dx * dx + dy * dy + dz * dz >= range * range || j == i) continue;
        if (*used == c->list_capacity) {
            c->list_capacity = 2 * c->list_capacity + 1024;
            c->list = realloc(c->list, c->list_capacity * sizeof *c->list);
            c->list_owner = realloc(c->list_owner, c->list_capacity * sizeof *c->list_owner);
            if (!c->list || !c->list_owner) die(EXIT_INTERNAL, "out of memory for the neighbour list");
        }
        c->list_owner[*used] = (uint32_t)i;
        c->list[(*used)++] = (uint32_t)j;
    }
}

/* The neighbour list: for each grain of [lo, hi), every grain within contact distance plus the
 * skin, found with the cells. Valid until some grain has moved half a skin. Along the axis that
 * varies fastest, neighbouring cells are neighbours in memory, so their grains are scanned as one
 * run where the offsets do not wrap round. */
static void build_list(Collider *c, const Grains *g, size_t lo, size_t hi, double x_lo, double x_hi)
{
    /* right after collider_sort_grains the cells still hold every grain (unless halo copies
     * were added since) */
    if (c->cells_hold != g->n || c->origin_x != x_lo) build_cells(c, g, x_lo, x_hi);
    c->cells_hold = SIZE_MAX;
    size_t own = hi - lo, used = 0;
    if (own + 1 > c->list_rows) {
        free(c->list_start);
        c->list_rows = own + 1;
        c->list_start = malloc(c->list_rows * sizeof *c->list_start);
        if (!c->list_start) die(EXIT_INTERNAL, "out of memory for the neighbour list");
    }
    const bool periodic[3] = {c->periodic_x, true, false};
    const int fast = c->stride[0] == 1 ? 0 : c->stride[1] == 1 ? 1 : 2;
    const int mid = (fast + 1) % 3, slow = (fast + 2) % 3;
    for (size_t i = lo; i < hi; i++) {
        c->list_start[i - lo] = used;
        long at[3], off[3][3];
        int count[3];
        cell_of_grain(c, g, i, x_lo, at);
        for (int k = 0; k < 3; k++) count[k] = axis_offsets(c->ncell[k], at[k], periodic[k], off[k]);
        bool run = true; /* the fast axis' offsets are consecutive */
        for (int k = 1; k < count[fast]; k++) run = run && off[fast][k] == off[fast][k - 1] + 1;
        for (int a = 0; a < count[slow]; a++)
            for (int b = 0; b < count[mid]; b++) {
                const long base = off[slow][a] * c->stride[slow] + off[mid][b] * c->stride[mid];
                if (run) {
                    list_candidates(c, g, i, c->cell_start[base + off[fast][0]],
                                    c->cell_start[base + off[fast][count[fast] - 1] + 1], &used);
                    continue;
                }
                for (int k = 0; k < count[fast]; k++) {
                    const long cell = base + off[fast][k];
                    list_candidates(c, g, i, c->cell_start[cell], c->cell_start[cell + 1], &used);
                }
            }
    }
    c->list_start[own] = used;
    /* the span: the farthest apart two listed partners that are both advanced here lie */
    size_t span = 0;
    for (size_t p = 0; p < used; p++) {
        const size_t i = c->list_owner[p], j = c->list[p];
        if (j >= lo && j < hi && (j > i ? j - i : i - j) > span) span = j > i ? j - i : i - j;
    }
    c->list_lo = lo, c->list_hi = hi;
    c->span = span;
    c->list_valid = true;
    c->rebuilds++;
}

void collider_begin_step(Collider *c, const Grains *g, size_t lo, size_t hi, double x_lo,
                         double x_hi)
{
    if (c->search == SEARCH_CELLS) {
        if (!c->list_valid || c->list_lo != lo || c->list_hi != hi) build_list(c, g, lo, hi, x_lo, x_hi);
    } else c->span = hi - lo; /* all pairs: every grain is a partner of every other */
    c->kicks = c->kicks_applied = 0;
}

static void add_kick(Collider *c, size_t i, const double kick[3])
{
    if (c->kicks == c->kicks_capacity) {
        c->kicks_capacity = 2 * c->kicks_capacity + 256;
        c->kick_grain = realloc(c->kick_grain, c->kicks_capacity * sizeof *c->kick_grain);
        c->kick = realloc(c->kick, c->kicks_capacity * sizeof *c->kick);
        if (!c->kick_grain || !c->kick) die(EXIT_INTERNAL, "out of memory for collisions");
    }
    c->kick_grain[c->kicks] = i;
    memcpy(c->kick[c->kicks++], kick, 3 * sizeof(double));
}

enum { GAP_BATCH = 2048 }; /* neighbour-list entries checked per vector pass */

/* Kick of grain i from the touching partners given (all pairs: every other grain), summed in
 * partner-id order. Returns the number of contacts. */
static int grain_kick(const Collider *c, const Grains *g, size_t i, const uint32_t *partners,
                      size_t count, double kick[3], double *max_overlap)
{
    Contact list[MAX_CONTACTS];
    int n = 0;
    if (partners)
        for (size_t k = 0; k < count; k++) n = add_contact(c, g, i, partners[k], list, n, max_overlap);
    else /* all pairs: the lesson's loop */
        for (size_t j = 0; j < g->n; j++)
            if (j != i) n = add_contact(c, g, i, j, list, n, max_overlap);
    if (n > 1) qsort(list, (size_t)n, sizeof list[0], by_partner);
    kick[0] = kick[1] = kick[2] = 0.0;
    for (int k = 0; k < n; k++)
        kick[0] += list[k].dv[0], kick[1] += list[k].dv[1], kick[2] += list[k].dv[2];
    return n;
}

/* gap[p - p0] for the list entries p0..p1-1: squared centre distance minus squared contact
 * distance, negative for touching pairs. One pass of vector code over the flat list (compiled
 * twice: for alike grains the contact distance is one number). */
static inline __attribute__((always_inline)) void
gaps(const Collider *c, const Grains *g, size_t p0, size_t p1, const bool alike)
{
    const uint32_t *restrict owner = c->list_owner, *restrict partner = c->list;
    const double *restrict X = g->x, *restrict Y = g->y, *restrict Z = g->z, *restrict R = g->radius;
    double *restrict gap = c->gap;
    const double lx = c->length[0], ly = c->length[1], reach_alike = 2.0 * R[0];
    const bool periodic_x = c->periodic_x;
    for (size_t p = p0; p < p1; p++) {
        const uint32_t i = owner[p], j = partner[p];
        double dx = X[j] - X[i], dy = nearest_image(Y[j] - Y[i], ly), dz = Z[j] - Z[i];
        dx = periodic_x ? nearest_image(dx, lx) : dx;
        double reach = alike ? reach_alike : R[i] + R[j];
        gap[p - p0] = dx * dx + dy * dy + dz * dz - reach * reach;
    }
}

static void list_gaps(const Collider *c, const Grains *g, size_t p0, size_t p1)
{
    if (g->constants_mask == 0) gaps(c, g, p0, p1, true);
    else gaps(c, g, p0, p1, false);
}

void collide_range(Collider *c, const Grains *g, size_t from, size_t to)
{
    const size_t lo = c->list_lo;
    long contacts = 0;
    double max_overlap = 0.0, kick[3];
    if (c->search != SEARCH_CELLS) {
        for (size_t i = from; i < to; i++) {
            int n = grain_kick(c, g, i, NULL, 0, kick, &max_overlap);
            if (n > 0) add_kick(c, i, kick);
            contacts += n;
        }
    } else {
        /* touching pairs are rare: find them with the vector pass, then work out the kicks of
         * the grains that have one from all their listed partners */
        if (!c->gap && !(c->gap = malloc(GAP_BATCH * sizeof *c->gap)))
            die(EXIT_INTERNAL, "out of memory for collisions");
        const size_t first = c->list_start[from - lo], last = c->list_start[to - lo];
        size_t done_owner = SIZE_MAX;
        for (size_t p0 = first; p0 < last; p0 += GAP_BATCH) {
            const size_t p1 = last - p0 > GAP_BATCH ? p0 + GAP_BATCH : last;
            list_gaps(c, g, p0, p1);
            for (size_t p = p0; p < p1; p++) {
                const size_t i = c->list_owner[p];
                if (!(c->gap[p - p0] < 0.0) || i == done_owner) continue;
                const size_t start = c->list_start[i - lo], end = c->list_start[i - lo + 1];
                int n = grain_kick(c, g, i, c->list + start, end - start, kick, &max_overlap);
                if (n > 0) add_kick(c, i, kick);
                contacts += n;
                done_owner = i;
            }
        }
    }
    c->contacts_total += contacts;
    if (max_overlap > c->max_overlap_seen) c->max_overlap_seen = max_overlap;
}

void collider_apply_kicks(Collider *c, Grains *g, size_t start, size_t end)
{
    size_t k = c->kicks_applied;
    for (; k < c->kicks && c->kick_grain[k] < end; k++) {
        const size_t i = c->kick_grain[k];
        if (i < start) continue;
        g->vx[i] += c->kick[k][0], g->vy[i] += c->kick[k][1], g->vz[i] += c->kick[k][2];
    }
    c->kicks_applied = k;
}

void collider_sort_grains(Collider *c, Grains *g, double x_lo, double x_hi)
{
    c->list_valid = false;
    if (c->model == COLLIDE_NONE || c->search != SEARCH_CELLS) return;
    g->n = g->n_own; /* halo copies, if any, are refreshed afterwards */
    build_cells(c, g, x_lo, x_hi);
    grains_reorder(g, c->sorted, g->n);
    for (size_t p = 0; p < g->n; p++) c->sorted[p] = p; /* the cells now list grains in order */
    c->cells_hold = g->n;
}
