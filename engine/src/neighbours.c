#include "neighbours.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "collision_kernels.h"
#include "errors.h"

/* Compiled generically and, on x86-64, again for each vector extension (collision_kernels.h): a
 * variant's object holds only the list's build and its look at the due entries. */

enum {
    RUN_COPY = 4,      /* candidates of a run copied without a loop (most runs hold fewer) */
    LIST_BATCH = 256,  /* grains whose candidates are taken together when the list is built */
    DUE_BUCKETS = 256  /* see neighbours.h */
};

/* A neighbour-list entry: grain `owner` and grain `partner`, and the value of the bound on the
 * moves from which they may touch (see neighbours.h). */
typedef struct ListEntry {
    double check_at; /* m */
    uint32_t owner, partner;
} ListEntry;

/* The entries of one bucket. */
struct DueBucket {
    ListEntry *entry;
    size_t count, capacity;
};

/* The bound on any grain's move since the regroup (less the drift each step shares, see
 * collider_moved) beyond which the grains are regrouped and the list rebuilt (m): half the
 * skin, so that no pair beyond contact plus the skin at the build can have closed the gap. */
static double regroup_bound(const NeighbourList *nl)
{
    return 0.5 * nl->skin;
}

/* The cell of grain i, clamped to the grid: a grain outside it (below the bed, or a skin out
 * of its slab) joins the nearest edge cell, which keeps true neighbours in adjacent cells. */
static inline void cell_of_grain(const NeighbourList *nl, const Grains *g, size_t i, double x_lo,
                                 long at[3])
{
    const double pos[3] = {g->x[i] - x_lo, g->y[i], g->z[i]};
    for (int k = 0; k < 3; k++) {
        long n = (long)floor(pos[k] * nl->cells_per_length[k]);
        at[k] = n < 0 ? 0 : n >= nl->ncell[k] ? nl->ncell[k] - 1 : n;
    }
}

static inline long cell_index(const NeighbourList *nl, long ax, long ay, long az)
{
    return ax * nl->stride[0] + ay * nl->stride[1] + az * nl->stride[2];
}

/* A counting sort of grains first..last-1 into the cells of the grid (set up by build_cells):
 * cell k's grains are order[start[k]] .. order[start[k + 1] - 1], in the order they are stored.
 * cell_of: scratch for last - first cell numbers. */
static void sort_into_cells(const NeighbourList *nl, const Grains *g, size_t first, size_t last,
                            uint32_t *start, long *cell_of, size_t *order)
{
    const long total = nl->ncell[0] * nl->ncell[1] * nl->ncell[2];
    memset(start, 0, ((size_t)total + 1) * sizeof *start);
    for (size_t k = 0; k < last - first; k++) {
        long at[3];
        cell_of_grain(nl, g, first + k, nl->origin_x, at);
        cell_of[k] = cell_index(nl, at[0], at[1], at[2]);
        start[cell_of[k] + 1]++;
    }
    for (long k = 0; k < total; k++) start[k + 1] += start[k];
    /* each cell's start is its fill pointer while the grains go in, and moves back after */
    for (size_t k = 0; k < last - first; k++) order[start[cell_of[k]]++] = first + k;
    for (long k = total; k > 0; k--) start[k] = start[k - 1];
    start[0] = 0;
}

static void build_cells(NeighbourList *nl, const Grains *g, double x_lo, double x_hi)
{
    double span[3] = {x_hi - x_lo, nl->length[1], nl->length[2]};
    /* a sparse scene needs no more cells than a few per grain; counted in doubles, since a
     * huge box of tiny grains has more cells along an axis than a long can multiply */
    const double limit = 8.0 * (double)g->n + 4096.0;
    for (int k = 0; k < 3; k++) {
        const double along = floor(span[k] / nl->reach);
        nl->ncell[k] = along < 1.0 ? 1 : along > limit ? (long)limit : (long)along;
    }
    for (;;) {
        if ((double)nl->ncell[0] * (double)nl->ncell[1] * (double)nl->ncell[2] <= limit) break;
        int k = nl->ncell[0] >= nl->ncell[1] && nl->ncell[0] >= nl->ncell[2] ? 0
                : nl->ncell[1] >= nl->ncell[2]                            ? 1 : 2;
        nl->ncell[k] = (nl->ncell[k] + 1) / 2;
    }
    /* per length, so that finding a grain's cell takes a product, not a quotient */
    for (int k = 0; k < 3; k++) nl->cells_per_length[k] = (double)nl->ncell[k] / span[k];
    /* strides: the axis with the fewest cells varies fastest, the one with the most slowest;
     * but x slowest in a slab of domain mode on several ranks, so that the grains the
     * neighbours need each step (those near the slab's ends) lie together at the ends of the
     * arrays, not scattered through them */
    int order[3] = {0, 1, 2};
    const int sorted_axes = nl->periodic_x ? 3 : 2;
    if (!nl->periodic_x) order[0] = 2, order[2] = 0;
    for (int a = 0; a < sorted_axes - 1; a++)
        for (int b = a + 1; b < sorted_axes; b++)
            if (nl->ncell[order[b]] < nl->ncell[order[a]]) {
                int t = order[a];
                order[a] = order[b], order[b] = t;
            }
    nl->stride[order[0]] = 1;
    nl->stride[order[1]] = nl->ncell[order[0]];
    nl->stride[order[2]] = nl->ncell[order[0]] * nl->ncell[order[1]];
    nl->fast = order[0];
    nl->mid = (nl->fast + 1) % 3, nl->slow = (nl->fast + 2) % 3;
    for (int a = -1, r = 0, f = 0; a <= 1; a++)
        for (int b = -1; b <= 1; b++, r++) {
            nl->row_offset[r] = a * nl->stride[nl->slow] + b * nl->stride[nl->mid];
            if (nl->row_offset[r] >= 0 && f < 5) nl->forward_offset[f++] = nl->row_offset[r];
        }
    const long total = nl->ncell[0] * nl->ncell[1] * nl->ncell[2];
    nl->origin_x = x_lo;
    if ((size_t)total + 1 > nl->cells_capacity) {
        free(nl->cell_start);
        nl->cells_capacity = (size_t)total + 1;
        nl->cell_start = malloc(nl->cells_capacity * sizeof *nl->cell_start);
    }
    if (g->n > nl->grains_capacity || !nl->sorted) { /* a rank whose slab is empty holds none */
        nl->grains_capacity = g->capacity > g->n ? g->capacity : g->n;
        if (nl->grains_capacity == 0) nl->grains_capacity = 1;
        free(nl->cell_of);
        free(nl->sorted);
        nl->cell_of = malloc(nl->grains_capacity * sizeof *nl->cell_of);
        /* RUN_COPY more: append_run reads that far past a run's end */
        nl->sorted = malloc((nl->grains_capacity + RUN_COPY) * sizeof *nl->sorted);
    }
    if (!nl->cell_start || !nl->cell_of || !nl->sorted) die(EXIT_INTERNAL, "out of memory for cells");
    sort_into_cells(nl, g, 0, g->n, nl->cell_start, nl->cell_of, nl->sorted);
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

/* The squared distance (m^2) between grains i and j, through the periodic sides. */
static inline __attribute__((always_inline)) double
distance2(const double *restrict X, const double *restrict Y, const double *restrict Z,
          size_t i, size_t j, double lx, double ly, bool periodic_x)
{
    double dx = X[j] - X[i], dy = nearest_image(Y[j] - Y[i], ly), dz = Z[j] - Z[i];
    dx = periodic_x ? nearest_image(dx, lx) : dx;
    return dx * dx + dy * dy + dz * dz;
}

/* For the pairs p of [0, n) (grain owner[p] with grain partner[p]): with `squared`, their
 * squared centre distance; else their gap, the squared distance minus the squared contact
 * distance, negative for touching pairs. One pass of vector code (compiled for each use: for
 * alike grains the contact distance is one number). The arrays come in as restrict
 * parameters: that is the promise the compiler needs before it gathers from the grains' arrays
 * while storing into out. */
static inline __attribute__((always_inline)) void
gaps(size_t n, const uint32_t *restrict owner, const uint32_t *restrict partner,
     const double *restrict X, const double *restrict Y, const double *restrict Z,
     const double *restrict R, double *restrict out, double lx, double ly, bool periodic_x,
     const bool alike, const bool squared)
{
    const double reach_alike = 2.0 * R[0];
#pragma omp simd
    for (size_t p = 0; p < n; p++) {
        const uint32_t i = owner[p], j = partner[p];
        const double reach = alike ? reach_alike : R[i] + R[j];
        const double d2 = distance2(X, Y, Z, i, j, lx, ly, periodic_x);
        out[p] = squared ? d2 : d2 - reach * reach;
    }
}

static void list_gaps(const NeighbourList *nl, const Grains *g, const uint32_t *owner,
                      const uint32_t *partner, size_t n, double *out, bool squared)
{
    const double lx = nl->length[0], ly = nl->length[1];
    const double *X = g->x, *Y = g->y, *Z = g->z, *R = g->radius;
    const bool alike = g->constants_mask == 0, px = nl->periodic_x;
    if (squared) gaps(n, owner, partner, X, Y, Z, R, out, lx, ly, px, true, true);
    else if (alike) gaps(n, owner, partner, X, Y, Z, R, out, lx, ly, px, true, false);
    else gaps(n, owner, partner, X, Y, Z, R, out, lx, ly, px, false, false);
}

/* The next check_at of the pairs p of [0, n) (grain owner[p] with grain partner[p]), in place
 * of their gaps (squared distance minus squared contact distance) now: half the distance beyond
 * contact on top of the moves so far (`moved`), less a margin for rounding; a touching pair is
 * due again at the next step. One pass of vector code for alike grains (one contact distance),
 * the square roots taken four at a time. */
static inline __attribute__((always_inline)) void
checks(size_t n, const uint32_t *restrict owner, const uint32_t *restrict partner,
       const double *restrict R, size_t mask, double *restrict gap, double moved, double margin,
       const bool alike)
{
    const double reach_alike = 2.0 * R[0];
    for (size_t p = 0; p < n; p++) {
        const double reach = alike ? reach_alike : R[owner[p] & mask] + R[partner[p] & mask];
        const double d2 = gap[p] + reach * reach; /* compared, not fmax: GCC calls libm for that */
        const double apart = sqrt(d2 > 0.0 ? d2 : 0.0) - reach;
        gap[p] = moved + 0.5 * apart - margin;
    }
}

static void next_checks(const NeighbourList *nl, const Grains *g, const uint32_t *owner,
                        const uint32_t *partner, size_t n, double *gap)
{
    const size_t mask = g->constants_mask;
    const double margin = 1e-6 * nl->skin;
    if (mask == 0) checks(n, owner, partner, g->radius, mask, gap, nl->moved, margin, true);
    else checks(n, owner, partner, g->radius, mask, gap, nl->moved, margin, false);
}

/* Makes room for `more` candidates after the first `used` (see neighbours_build). */
static void candidates_reserve(NeighbourList *nl, size_t used, size_t more)
{
    if (used + more <= nl->candidates_capacity) return;
    nl->candidates_capacity = 2 * (used + more) + 1024;
    nl->candidate_owner = realloc(nl->candidate_owner,
                                 nl->candidates_capacity * sizeof *nl->candidate_owner);
    nl->candidate = realloc(nl->candidate, nl->candidates_capacity * sizeof *nl->candidate);
    nl->candidate_distance2 = realloc(nl->candidate_distance2,
                                     nl->candidates_capacity * sizeof *nl->candidate_distance2);
    if (!nl->candidate_owner || !nl->candidate || !nl->candidate_distance2)
        die(EXIT_INTERNAL, "out of memory for the neighbour list");
}

/* Appends grain i and each grain of sorted[p_begin..p_end) as candidates from place q on;
 * returns the new count. Runs are short (a cell holds a grain or less in a sparse scene), and
 * a loop over so few is mostly mispredicted exits, so RUN_COPY are written whatever the run's
 * length and the count moves on by that length; longer runs take the loop. The caller leaves
 * room for RUN_COPY more than the run (and sorted[] holds RUN_COPY more than the grains). */
static inline __attribute__((always_inline)) size_t
append_run(NeighbourList *nl, const size_t *order, size_t i, long p_begin, long p_end, size_t q,
           bool in_order)
{
    const long length = p_end - p_begin;
    if (length <= 0) return q;
    uint32_t *restrict owner = nl->candidate_owner + q, *restrict partner = nl->candidate + q;
    const size_t *restrict sorted = order + p_begin;
    if (length <= RUN_COPY) {
        for (int k = 0; k < RUN_COPY; k++) {
            owner[k] = (uint32_t)i;
            partner[k] = (uint32_t)(in_order ? (size_t)(p_begin + k) : sorted[k]);
        }
    } else
        for (long k = 0; k < length; k++) {
            owner[k] = (uint32_t)i;
            partner[k] = (uint32_t)(in_order ? (size_t)(p_begin + k) : sorted[k]);
        }
    return q + (size_t)length;
}

/* The candidates of grain i in sorted[p_begin..p_end): when the cells list the grains in the
 * order they are stored (`in_order`), sorted[p] = p, and the ones i's half of the list never
 * keeps (lo <= j <= i) are not even taken. */
static inline __attribute__((always_inline)) size_t
append_candidates(NeighbourList *nl, size_t i, long p_begin, long p_end, size_t q, size_t lo,
                  bool in_order)
{
    if (!in_order) return append_run(nl, nl->sorted, i, p_begin, p_end, q, false);
    const long below = p_end < (long)lo ? p_end : (long)lo, above = (long)i + 1;
    q = append_run(nl, nl->sorted, i, p_begin, below, q, true);
    return append_run(nl, nl->sorted, i, p_begin > above ? p_begin : above, p_end, q, true);
}

/* The runs of sorted[] (given by `start`, the first of each cell's grains in it: cell_start, or
 * halo_start for halo_sorted[]) that hold the grains of the cells around cell `at` (itself included),
 * begin[r] .. end[r] - 1; returns how many, and in *grains how many grains they hold (summed
 * here as the runs are found: summed after, by a vector loop, the reads would wait on the
 * stores just made). Along the axis that varies fastest, neighbouring cells are neighbours in
 * memory, so each row of three is one run where the offsets do not wrap round. Cells below
 * index skip_below are left out (-1: none). */
/* The runs of the rows of cells around `centre` along the fast axis, each cut to the cells
 * from..to about its middle (-1..1 away from the fast axis' ends), in the order of the general
 * case of neighbour_runs; with `forward`, only the rows that do not lie before the centre's
 * (those the general case keeps when it skips the cells below the centre: with at least three
 * cells along slow and mid, which these cases have, a row before it ends before it). */
static inline __attribute__((always_inline)) int
row_runs(const NeighbourList *nl, const uint32_t *start, long centre, long from, long to,
         bool forward, long begin[27], long end[27], size_t *grains)
{
    const long *offset = forward ? nl->forward_offset : nl->row_offset;
    const int rows = forward ? 5 : 9;
    size_t held = 0;
    for (int r = 0; r < rows; r++) {
        const long row = centre + offset[r];
        begin[r] = start[row + from];
        end[r] = start[row + to + 1];
        held += (size_t)(end[r] - begin[r]);
    }
    *grains = held;
    return rows;
}

/* The runs of sorted[] (given by `start`, the first of each cell's grains in it: cell_start, or
 * halo_start for halo_sorted[]) that hold the grains of the cells around cell `at` (itself
 * included), begin[r] .. end[r] - 1; returns how many, and in *grains how many grains they
 * hold (summed here as the runs are found: summed after, by a vector loop, the reads would
 * wait on the stores just made). Along the axis that varies fastest, neighbouring cells are
 * neighbours in memory, so each row of three is one run where the offsets do not wrap round.
 * With `forward`, the cells before `at` (lower index) are left out. */
static int neighbour_runs(const NeighbourList *nl, const uint32_t *start, const long at[3],
                          bool forward, long begin[27], long end[27], size_t *grains)
{
    const bool periodic[3] = {nl->periodic_x, true, false};
    const int fast = nl->fast, mid = nl->mid, slow = nl->slow;
    /* no neighbour cell across a side: the runs without the offsets */
    const long centre = cell_index(nl, at[0], at[1], at[2]), last = nl->ncell[fast] - 1;
    const bool across_mid_slow = at[slow] > 0 && at[slow] < nl->ncell[slow] - 1 && at[mid] > 0 &&
                                 at[mid] < nl->ncell[mid] - 1;
    if (across_mid_slow && at[fast] > 0 && at[fast] < last)
        return row_runs(nl, start, centre, -1, 1, forward, begin, end, grains);
    /* nor across one of the other two axes, at the fast axis' end where it is not periodic (the
     * bed and the lid, where grains gather): the rows cut there */
    if (!periodic[fast] && across_mid_slow)
        return row_runs(nl, start, centre, at[fast] > 0 ? -1 : 0, at[fast] < last ? 1 : 0,
                        forward, begin, end, grains);
    const long skip_below = forward ? centre : -1;
    int runs = 0;
    size_t held = 0;
    long off[3][3];
    int count[3];
    for (int k = 0; k < 3; k++) count[k] = axis_offsets(nl->ncell[k], at[k], periodic[k], off[k]);
    bool row = true; /* the fast axis' offsets are consecutive */
    for (int k = 1; k < count[fast]; k++) row = row && off[fast][k] == off[fast][k - 1] + 1;
    for (int a = 0; a < count[slow]; a++)
        for (int b = 0; b < count[mid]; b++) {
            const long base = off[slow][a] * nl->stride[slow] + off[mid][b] * nl->stride[mid];
            if (row) {
                const long first = base + off[fast][0], last = base + off[fast][count[fast] - 1];
                if (last < skip_below) continue;
                begin[runs] = start[first];
                end[runs] = start[last + 1];
                held += (size_t)(end[runs] - begin[runs]);
                runs++;
                continue;
            }
            for (int k = 0; k < count[fast]; k++) {
                const long cell = base + off[fast][k];
                if (cell < skip_below) continue;
                begin[runs] = start[cell];
                end[runs] = start[cell + 1];
                held += (size_t)(end[runs] - begin[runs]);
                runs++;
            }
        }
    *grains = held;
    return runs;
}

/* The halo copies first..n-1 by cell, in the cells of the own grains (which the sort left in
 * order): halo_sorted[] lists them cell after cell, halo_start[k] where cell k's begin. */
static void build_halo_cells(NeighbourList *nl, const Grains *g, size_t first)
{
    const long total = nl->ncell[0] * nl->ncell[1] * nl->ncell[2];
    const size_t halo = g->n - first;
    if ((size_t)total + 1 > nl->halo_cells_capacity) {
        free(nl->halo_start);
        nl->halo_cells_capacity = (size_t)total + 1;
        nl->halo_start = malloc(nl->halo_cells_capacity * sizeof *nl->halo_start);
    }
    if (halo + RUN_COPY > nl->halo_capacity) {
        free(nl->halo_sorted);
        free(nl->halo_cell);
        nl->halo_capacity = 2 * halo + RUN_COPY;
        nl->halo_sorted = malloc(nl->halo_capacity * sizeof *nl->halo_sorted);
        nl->halo_cell = malloc(nl->halo_capacity * sizeof *nl->halo_cell);
    }
    if (!nl->halo_start || !nl->halo_sorted || !nl->halo_cell)
        die(EXIT_INTERNAL, "out of memory for the halo's cells");
    sort_into_cells(nl, g, first, g->n, nl->halo_start, nl->halo_cell, nl->halo_sorted);
}

/* Whether a halo copy lies in the layers of cells at[0] - 1 .. at[0] + 1 along x, where the
 * runs of the cell at[] may find one: x varies slowest (domain mode on several ranks), so each
 * layer is one stretch of halo_start. The copies lie at the slab's ends: most cells have none
 * near, and their runs through the halo's cells are not looked for. */
static __attribute__((noinline)) bool halo_near(const NeighbourList *nl, const long at[3])
{
    const long layer = nl->stride[0];
    if (layer * nl->ncell[0] != nl->ncell[0] * nl->ncell[1] * nl->ncell[2]) return true;
    const long first = at[0] > 0 ? at[0] - 1 : 0, last = at[0] + 2 < nl->ncell[0] ? at[0] + 2 : nl->ncell[0];
    return nl->halo_start[last * layer] > nl->halo_start[first * layer];
}

/* The candidates' fate (see neighbours_build): each candidate q within contact distance plus the skin
 * of its grain, and in that grain's half of the list (partner after it, or not advanced here),
 * is kept, moved to the front of the candidate arrays with its gap (squared distance less
 * squared contact distance). No branches: every candidate is written, and the count moves on
 * for those kept (the tests are hard to predict). Compiled for alike grains (one contact
 * distance, read once) and for any, and for candidates taken from their grain's half alone
 * (`half`: the grains stored in cell order, see append_candidates), which skip that test.
 * Returns how many are kept. */
static inline __attribute__((always_inline)) size_t
kept_near(size_t n, uint32_t *restrict owner, uint32_t *restrict partner, double *restrict d2,
          const double *restrict R, size_t mask, double skin, size_t lo, size_t hi,
          const bool alike, const bool half)
{
    const double reach_alike = R[0] + R[0], range_alike = (R[0] + skin) + R[0];
    size_t kept = 0;
    for (size_t q = 0; q < n; q++) {
        const size_t i = owner[q], j = partner[q];
        const double reach = alike ? reach_alike : R[i & mask] + R[j & mask];
        const double range = alike ? range_alike : (R[i & mask] + skin) + R[j & mask];
        const bool near = d2[q] < range * range;
        const double gap = d2[q] - reach * reach;
        owner[kept] = (uint32_t)i, partner[kept] = (uint32_t)j, d2[kept] = gap;
        kept += half ? near : near & ((j > i) | (j < lo) | (j >= hi));
    }
    return kept;
}

static size_t keep_near(NeighbourList *nl, const Grains *g, size_t n, size_t lo, size_t hi,
                        bool half)
{
    uint32_t *owner = nl->candidate_owner, *partner = nl->candidate;
    double *d2 = nl->candidate_distance2;
    const size_t mask = g->constants_mask;
    const double *R = g->radius, skin = nl->skin;
    if (mask == 0 && half) return kept_near(n, owner, partner, d2, R, mask, skin, lo, hi, true, true);
    if (mask == 0) return kept_near(n, owner, partner, d2, R, mask, skin, lo, hi, true, false);
    return kept_near(n, owner, partner, d2, R, mask, skin, lo, hi, false, false);
}

/* The bucket of a value of the bound on the moves: an entry's check_at, or `moved` itself. One
 * product for both, and rounding keeps order, so an entry due (check_at <= moved) is never in
 * a bucket above moved's; every entry of a bucket below moved's is due. */
static inline size_t bucket_of(const NeighbourList *nl, double at)
{
    const double b = at * nl->buckets_per_length;
    return b > 0.0 ? b < (double)(DUE_BUCKETS - 1) ? (size_t)b : DUE_BUCKETS - 1 : 0;
}

static __attribute__((noinline)) void bucket_grow(struct DueBucket *k)
{
    k->capacity = 2 * k->capacity + 64;
    k->entry = realloc(k->entry, k->capacity * sizeof *k->entry);
    if (!k->entry) die(EXIT_INTERNAL, "out of memory for the neighbour list");
}

/* Files the entries of pairs p < n (owner[p], partner[p], check_at[p]) each under the bucket of
 * its check_at (see neighbours.h), or under none if it is due only beyond the regroup bound. */
static void file_entries(NeighbourList *nl, const uint32_t *owner, const uint32_t *partner,
                         const double *check_at, size_t n)
{
    const double bound = regroup_bound(nl);
    for (size_t p = 0; p < n; p++) {
        if (!(check_at[p] <= bound)) continue;
        struct DueBucket *k = &nl->bucket[bucket_of(nl, check_at[p])];
        if (k->count == k->capacity) bucket_grow(k);
        k->entry[k->count++] = (ListEntry){check_at[p], owner[p], partner[p]};
    }
}

/* The neighbour list of the grains of [lo, hi), found with the cells: every pair within contact
 * distance plus the skin, listed once, at the grain of lower index; a partner outside [lo, hi)
 * (a halo copy, or a grain another rank advances) is listed at the grain inside. Valid until
 * some grain has moved half a skin. The grains are taken in batches: the batch's candidates
 * (every grain in the cells around each grain) are listed first, their gaps found by one vector
 * pass, and those near enough kept, with the next check of each (see neighbours.h). */
void KERNEL_FN(neighbours_build)(NeighbourList *nl, const Grains *g, size_t lo, size_t hi,
                                  double x_lo, double x_hi)
{
    /* right after collider_sort_grains the cells still hold every grain, in order; in domain
     * mode on several ranks the halo copies came after the sort, and the cells still hold the
     * own grains in order (`own_in_order`): the halo copies get cells of their own */
    const bool in_order = nl->cells_hold == g->n && nl->origin_x == x_lo;
    const bool own_in_order = !in_order && lo == 0 && nl->cells_hold == hi && hi < g->n &&
                              nl->origin_x == x_lo;
    if (own_in_order) build_halo_cells(nl, g, hi);
    else if (!in_order) build_cells(nl, g, x_lo, x_hi);
    nl->cells_hold = SIZE_MAX;
    for (size_t b = 0; b < DUE_BUCKETS; b++) nl->bucket[b].count = 0;
    long last_cell = -1, begin[27], end[27], halo_begin[27], halo_end[27];
    int runs = 0, halo_runs = 0;
    /* grains stored in cell order, all advanced here from index 0 on: a cell below the grain's
     * own holds only grains before it, which its half of the list never keeps */
    const bool ordered = in_order || own_in_order, skip_earlier = ordered && lo == 0;
    size_t most = 0, halo_most = 0; /* candidates in the runs: the room a grain may need */
    for (size_t b0 = lo; b0 < hi; b0 += LIST_BATCH) {
        const size_t b1 = hi - b0 > LIST_BATCH ? b0 + LIST_BATCH : hi;
        size_t q = 0;
        for (size_t i = b0; i < b1; i++) {
            long at[3];
            cell_of_grain(nl, g, i, x_lo, at);
            const long cell = cell_index(nl, at[0], at[1], at[2]);
            if (cell != last_cell) { /* the grains of one cell share their runs */
                runs = neighbour_runs(nl, nl->cell_start, at, skip_earlier, begin, end, &most);
                if (own_in_order) {
                    halo_runs = 0, halo_most = 0;
                    if (halo_near(nl, at))
                        halo_runs = neighbour_runs(nl, nl->halo_start, at, false, halo_begin,
                                                   halo_end, &halo_most);
                }
                last_cell = cell;
            }
            candidates_reserve(nl, q, most + halo_most + 2 * (size_t)(runs + halo_runs) * RUN_COPY);
            if (skip_earlier) /* the runs' grains after i alone (append_candidates with lo 0) */
                for (int r = 0; r < runs; r++)
                    q = append_run(nl, nl->sorted, i, begin[r] > (long)i + 1 ? begin[r] : (long)i + 1,
                                   end[r], q, true);
            else
                for (int r = 0; r < runs; r++)
                    q = append_candidates(nl, i, begin[r], end[r], q, lo, ordered);
            for (int r = 0; r < halo_runs; r++) /* every halo copy is after the own grains */
                q = append_run(nl, nl->halo_sorted, i, halo_begin[r], halo_end[r], q, false);
        }
        list_gaps(nl, g, nl->candidate_owner, nl->candidate, q, nl->candidate_distance2, true);
        const size_t kept = keep_near(nl, g, q, lo, hi, ordered);
        /* the entries' next checks, from their gaps, and their buckets */
        next_checks(nl, g, nl->candidate_owner, nl->candidate, kept, nl->candidate_distance2);
        file_entries(nl, nl->candidate_owner, nl->candidate, nl->candidate_distance2, kept);
    }
    nl->list_lo = lo, nl->list_hi = hi;
    nl->list_valid = true;
    nl->rebuilds++;
}

#ifndef KERNEL_VARIANT
void neighbours_init(NeighbourList *nl, const double length[3], double skin,
                     double largest_diameter)
{
    memset(nl, 0, sizeof *nl);
    for (int k = 0; k < 3; k++) nl->length[k] = length[k];
    nl->periodic_x = true;
    /* the default skin: the cheapest of those tried on the bench scene
     * (bench/results/engine_notes.md) */
    nl->skin = skin > 0 ? skin : 0.4 * largest_diameter;
    nl->reach = largest_diameter + nl->skin; /* the cell size */
    nl->cells_hold = SIZE_MAX;
    nl->bucket = calloc(DUE_BUCKETS, sizeof *nl->bucket);
    nl->buckets_per_length = DUE_BUCKETS / regroup_bound(nl);
    if (!nl->bucket) die(EXIT_INTERNAL, "out of memory for the neighbour list");
}

void neighbours_free(NeighbourList *nl)
{
    free(nl->cell_start);
    free(nl->cell_of);
    free(nl->sorted);
    free(nl->gap);
    free(nl->due_owner);
    free(nl->due_partner);
    free(nl->halo_start);
    free(nl->halo_sorted);
    free(nl->halo_cell);
    for (size_t b = 0; nl->bucket && b < DUE_BUCKETS; b++) free(nl->bucket[b].entry);
    free(nl->bucket);
    free(nl->candidate_owner);
    free(nl->candidate);
    free(nl->candidate_distance2);
    free(nl->touch_owner);
    free(nl->touch_partner);
}

void neighbours_prepare(NeighbourList *nl, const Grains *g, size_t lo, size_t hi, double x_lo,
                        double x_hi)
{
    if (!nl->list_valid || nl->list_lo != lo || nl->list_hi != hi)
        collide_kernels()->build(nl, g, lo, hi, x_lo, x_hi);
}

size_t neighbours_touching(NeighbourList *nl, const Grains *g)
{
    return collide_kernels()->touching(nl, g);
}
#endif

/* Makes room for n due entries, and as many touching pairs. */
static void due_reserve(NeighbourList *nl, size_t n)
{
    if (n > nl->due_capacity) {
        nl->due_capacity = 2 * n + 1024;
        nl->due_owner = realloc(nl->due_owner, nl->due_capacity * sizeof *nl->due_owner);
        nl->due_partner = realloc(nl->due_partner, nl->due_capacity * sizeof *nl->due_partner);
        nl->gap = realloc(nl->gap, nl->due_capacity * sizeof *nl->gap);
        if (!nl->due_owner || !nl->due_partner || !nl->gap)
            die(EXIT_INTERNAL, "out of memory for collisions");
    }
    if (n > nl->touching_capacity) {
        nl->touching_capacity = 2 * n + 256;
        nl->touch_owner = realloc(nl->touch_owner, nl->touching_capacity * sizeof *nl->touch_owner);
        nl->touch_partner = realloc(nl->touch_partner, nl->touching_capacity * sizeof *nl->touch_partner);
        if (!nl->touch_owner || !nl->touch_partner) die(EXIT_INTERNAL, "out of memory for collisions");
    }
}

/* The entries due are taken out of the buckets up to `moved`'s (those below it whole, its own
 * sifted), their gaps found with one vector pass, and each given its next check and filed
 * again; the touching ones are listed, with no branch (the test is hard to predict). The due
 * entries, and so the result, are those a pass over the whole list would find (see
 * bucket_of). */
size_t KERNEL_FN(neighbours_touching)(NeighbourList *nl, const Grains *g)
{
    const double moved = nl->moved;
    const size_t last = bucket_of(nl, moved);
    size_t most = 0, due = 0;
    for (size_t b = 0; b <= last; b++) most += nl->bucket[b].count;
    due_reserve(nl, most);
    uint32_t *restrict owner = nl->due_owner, *restrict partner = nl->due_partner;
    for (size_t b = 0; b < last; b++) {
        struct DueBucket *k = &nl->bucket[b];
        for (size_t q = 0; q < k->count; q++)
            owner[due + q] = k->entry[q].owner, partner[due + q] = k->entry[q].partner;
        due += k->count;
        k->count = 0;
    }
    struct DueBucket *k = &nl->bucket[last];
    size_t kept = 0;
    for (size_t q = 0; q < k->count; q++) {
        const ListEntry e = k->entry[q];
        if (e.check_at > moved) k->entry[kept++] = e;
        else owner[due] = e.owner, partner[due] = e.partner, due++;
    }
    k->count = kept;
    double *restrict gap = nl->gap;
    list_gaps(nl, g, owner, partner, due, gap, false);
    uint32_t *restrict touch_owner = nl->touch_owner, *restrict touch_partner = nl->touch_partner;
    size_t touching = 0;
    for (size_t q = 0; q < due; q++) {
        touch_owner[touching] = owner[q], touch_partner[touching] = partner[q];
        touching += gap[q] < 0.0;
    }
    next_checks(nl, g, owner, partner, due, gap);
    file_entries(nl, owner, partner, gap, due);
    nl->touching = touching;
    return touching;
}

#ifndef KERNEL_VARIANT
void neighbours_mark_partners(const NeighbourList *nl, size_t first, size_t n,
                              unsigned char *listed)
{
    if (n > first) memset(listed, 0, n - first);
    for (size_t b = 0; b < DUE_BUCKETS; b++)
        for (size_t q = 0; q < nl->bucket[b].count; q++) {
            const size_t j = nl->bucket[b].entry[q].partner;
            if (j >= first && j < n) listed[j - first] = 1;
        }
}

bool neighbours_moved(NeighbourList *nl, double farthest_move)
{
    nl->moved += farthest_move;
    return nl->moved > regroup_bound(nl);
}

void neighbours_regroup(NeighbourList *nl, Grains *g, double x_lo, double x_hi, bool sort)
{
    nl->list_valid = false;
    nl->moved = 0.0;
    if (!sort) return;
    g->n = g->n_own; /* halo copies, if any, are refreshed afterwards */
    build_cells(nl, g, x_lo, x_hi);
    grains_reorder(g, nl->sorted, g->n);
    for (size_t p = 0; p < g->n; p++) nl->sorted[p] = p; /* the cells now list grains in order */
    nl->cells_hold = g->n;
}
#endif
