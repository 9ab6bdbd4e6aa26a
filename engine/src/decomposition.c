#include "decomposition.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "comm.h"
#include "errors.h"

/* ---- one grain's record in a message: the fields grains.h's table marks for it ---- */

static inline bool travels(unsigned flags, unsigned kind, bool spinning)
{
    return (flags & kind) && (!(flags & GF_SPIN) || spinning || kind == GF_MIGRANT);
}

/* doubles per grain in a message of this kind */
static size_t record_length(unsigned kind, bool spinning)
{
    size_t k = 0;
#define COUNT(type, name, flags) k += travels(flags, kind, spinning);
    GRAIN_FIELDS(COUNT)
#undef COUNT
    return k;
}

/* where the field at `offset` in Grains sits in a record of this kind */
static size_t slot_of(unsigned kind, bool spinning, size_t offset)
{
    size_t k = 0;
#define SLOT(type, name, flags)                                                                  \
    if (offsetof(Grains, name) == offset) return k;                                              \
    k += travels(flags, kind, spinning);
    GRAIN_FIELDS(SLOT)
#undef SLOT
    die(EXIT_INTERNAL, "no grain field at offset %zu", offset);
}

static inline __attribute__((always_inline)) void pack(const Grains *g, size_t i, unsigned kind,
                                                       double *p)
{
    const bool spinning = g->spinning;
    size_t k = 0;
#define PACK(type, name, flags)                                                                  \
    if (travels(flags, kind, spinning)) p[k++] = (double)g->name[i];
    GRAIN_FIELDS(PACK)
#undef PACK
}

static inline __attribute__((always_inline)) void unpack(Grains *g, size_t i, unsigned kind,
                                                         const double *p)
{
    const bool spinning = g->spinning;
    size_t k = 0;
#define UNPACK(type, name, flags)                                                                \
    if (travels(flags, kind, spinning)) g->name[i] = (type)p[k++];
    GRAIN_FIELDS(UNPACK)
#undef UNPACK
}

/* one remembered contact in a message: partner, step, stretch */
enum { ENTRY = 5 };

static void pack_entry(const ContactMemory *m, double *p)
{
    p[0] = (double)m->partner, p[1] = (double)m->step;
    p[2] = m->shear[0], p[3] = m->shear[1], p[4] = m->shear[2];
}

static ContactMemory unpack_entry(const double *p)
{
    return (ContactMemory){(int64_t)p[0], (int64_t)p[1], {p[2], p[3], p[4]}};
}

/* a migrant's contact memory, when the grains keep one: every entry */
enum { MEMORY = ENTRY * CONTACT_MEMORY };

static void pack_memory(const Grains *g, size_t i, double *p)
{
    const ContactMemory *m = g->memory + CONTACT_MEMORY * i;
    for (int k = 0; k < CONTACT_MEMORY; k++, p += ENTRY) pack_entry(&m[k], p);
}

static void unpack_memory(Grains *g, size_t i, const double *p)
{
    ContactMemory *m = g->memory + CONTACT_MEMORY * i;
    for (int k = 0; k < CONTACT_MEMORY; k++, p += ENTRY) m[k] = unpack_entry(p);
}

/* ---- buffers ---- */

typedef struct Buffer {
    double *data;
    size_t count, capacity; /* in doubles */
} Buffer;

static Buffer to_left, to_right, received, state_send, state_recv;

/* Makes room for n more doubles at the end of b and returns where they go. */
static double *buffer_grow(Buffer *b, size_t n)
{
    if (b->count + n > b->capacity) {
        b->capacity = 2 * (b->count + n) + 1024;
        b->data = realloc(b->data, b->capacity * sizeof(double));
        if (!b->data) die(EXIT_INTERNAL, "out of memory for the exchange buffers");
    }
    double *at = b->data + b->count;
    b->count += n;
    return at;
}

/* The halo's make-up from the last decomp_exchange_halo: which own grains went left and right
 * (their indices; the halo is refreshed in place until grains are moved or reordered), and how
 * many copies came from each side. */
static size_t *halo_left, *halo_right, n_halo_left, n_halo_right, halo_capacity;
static size_t halo_from_left, halo_from_right;
/* The halo slots a refresh writes, in the order the neighbours send them (from the left, then
 * from the right): every copy after decomp_exchange_halo, those the neighbour list names after
 * decomp_trim_halo; and whether the halo is as the exchange left it (untrimmed). */
static size_t *refresh_slot, n_refresh_left, n_refresh_right, refresh_capacity;
static bool halo_whole;
static bool refresh_in_flight;
static size_t *share_counts; /* replicated mode: grains per rank */
static unsigned char *halo_marks; /* decomp_halo_marks' room */
static size_t halo_marks_capacity;

/* p, or a new array of at least n items of `size` bytes in its place (its contents not kept)
 * when *capacity holds fewer. */
static void *room_for(void *p, size_t *capacity, size_t n, size_t size)
{
    if (n <= *capacity) return p;
    free(p);
    *capacity = 2 * n;
    p = malloc(*capacity * size);
    if (!p) die(EXIT_INTERNAL, "out of memory for the halo lists");
    return p;
}

void decomp_free(void)
{
    free(halo_left);
    free(halo_right);
    free(refresh_slot);
    free(share_counts);
    free(halo_marks);
    refresh_slot = NULL, refresh_capacity = 0;
    halo_marks = NULL, halo_marks_capacity = 0;
    Buffer *all[] = {&to_left, &to_right, &received, &state_send, &state_recv};
    for (size_t k = 0; k < sizeof all / sizeof all[0]; k++) free(all[k]->data), *all[k] = (Buffer){0};
}

/* Sends to_left and to_right (records of `per` doubles) to the neighbours and receives theirs
 * into `received`, from the left first: from_left and from_right records, or as many as the
 * neighbours announce (known false). Completed by comm_shift_wait. */
static void shift_start(size_t per, bool known, size_t *from_left, size_t *from_right)
{
    const size_t n_left = to_left.count / per, n_right = to_right.count / per;
    if (!known) comm_shift_counts(n_left, n_right, from_left, from_right);
    received.count = 0;
    buffer_grow(&received, per * (*from_left + *from_right));
    comm_shift_start(per * sizeof(double), to_left.data, n_left, to_right.data, n_right,
                     received.data, *from_left, *from_right);
}

static void shift_wait(void)
{
    comm_shift_wait();
    to_left.count = to_right.count = 0;
}

/* ---- replicated mode ---- */

void decomp_share(size_t n, int rank, size_t *lo, size_t *hi)
{
    *lo = n * (size_t)rank / (size_t)comm_size();
    *hi = n * (size_t)(rank + 1) / (size_t)comm_size();
}

void decomp_allgather_state(Grains *g)
{
    const int size = comm_size();
    if (size == 1) return;
    const size_t per = record_length(GF_STATE, g->spinning);
    size_t lo, hi;
    if (!share_counts) {
        share_counts = malloc((size_t)size * sizeof *share_counts);
        if (!share_counts) die(EXIT_INTERNAL, "out of memory for the exchange buffers");
    }
    for (int r = 0; r < size; r++) {
        decomp_share(g->n, r, &lo, &hi);
        share_counts[r] = hi - lo;
    }
    decomp_share(g->n, comm_rank(), &lo, &hi);
    state_send.count = state_recv.count = 0;
    double *p = buffer_grow(&state_send, per * (hi - lo));
    for (size_t i = lo; i < hi; i++, p += per) pack(g, i, GF_STATE, p);
    buffer_grow(&state_recv, per * g->n);
    comm_allgather_known(per * sizeof(double), state_send.data, hi - lo, state_recv.data, share_counts);
    p = state_recv.data;
    for (size_t i = 0; i < g->n; i++, p += per) unpack(g, i, GF_STATE, p);
}

void decomp_allgather_memory(Grains *g, int64_t step)
{
    if (comm_size() == 1 || !g->memory) return;
    size_t lo, hi;
    decomp_share(g->n, comm_rank(), &lo, &hi);
    /* records of the share's live contacts: the grain's index (the same on every rank), then
     * the entry */
    enum { RECORD = 1 + ENTRY };
    state_send.count = 0;
    for (size_t i = lo; i < hi; i++) {
        const ContactMemory *m = g->memory + CONTACT_MEMORY * i;
        for (int k = 0; k < CONTACT_MEMORY; k++) {
            if (m[k].step != step) continue;
            double *p = buffer_grow(&state_send, RECORD);
            p[0] = (double)i;
            pack_entry(&m[k], p + 1);
        }
    }
    const size_t total =
        comm_allgather_doubles(state_send.data, state_send.count, &state_recv.data, &state_recv.capacity);
    /* the grains of the other shares remember what their ranks kept, and nothing else */
    grains_forget_contacts(g, 0, lo);
    grains_forget_contacts(g, hi, g->n);
    for (size_t q = 0; q < total; q += RECORD) {
        const double *p = state_recv.data + q;
        const size_t i = (size_t)p[0];
        if (i >= lo && i < hi) continue;
        ContactMemory *m = g->memory + CONTACT_MEMORY * i;
        int k = 0;
        while (m[k].step >= 0) k++; /* the sender held at most CONTACT_MEMORY for it */
        m[k] = unpack_entry(p + 1);
    }
}

/* ---- domain mode ---- */

size_t decomp_migrate(Grains *g, const Slab *slab)
{
    g->n = g->n_own; /* halo copies are stale now */
    const int size = comm_size(), rank = comm_rank();
    if (size == 1) return g->n_own;
    double width = slab->length_x / size;
    int left = (rank + size - 1) % size, right = (rank + 1) % size;
    const size_t per = record_length(GF_MIGRANT, g->spinning) + (g->memory ? MEMORY : 0);
    for (size_t i = 0; i < g->n_own;) {
        /* between migrations a grain may stray outside the box: wrap it now */
        wrap_periodic(&g->x[i], &g->image_x[i], slab->length_x);
        double x = g->x[i];
        if (x >= slab->lo && x < slab->hi) {
            i++;
            continue;
        }
        int owner = (int)floor(x / width);
        owner = owner < 0 ? 0 : owner >= size ? size - 1 : owner;
        Buffer *to = owner == right ? &to_right : owner == left ? &to_left : NULL;
        if (!to)
            die(EXIT_INTERNAL, "grain %lld jumped more than one slab in a step (x = %g m)",
                (long long)g->id[i], x);
        double *p = buffer_grow(to, per);
        pack(g, i, GF_MIGRANT, p);
        if (g->memory) pack_memory(g, i, p + per - MEMORY);
        grains_copy(g, i, --g->n_own); /* fill the hole with the last own grain */
    }
    size_t from_left, from_right;
    shift_start(per, false, &from_left, &from_right);
    shift_wait();
    size_t first_new = g->n_own, arrivals = from_left + from_right;
    grains_reserve(g, g->n_own + arrivals);
    for (size_t k = 0; k < arrivals; k++) {
        const double *p = received.data + per * k;
        if (g->memory) unpack_memory(g, g->n_own, p + per - MEMORY);
        unpack(g, g->n_own++, GF_MIGRANT, p);
    }
    g->n = g->n_own;
    return first_new;
}

static void remember(size_t **list, size_t *n, size_t i)
{
    if (*n == halo_capacity || !*list) {
        halo_capacity = 2 * halo_capacity + 1024;
        halo_left = realloc(halo_left, halo_capacity * sizeof *halo_left);
        halo_right = realloc(halo_right, halo_capacity * sizeof *halo_right);
        if (!halo_left || !halo_right) die(EXIT_INTERNAL, "out of memory for the halo lists");
    }
    (*list)[(*n)++] = i;
}

/* The shift of x that a copy sent to the left (side 0) or right (side 1) gets: across the
 * periodic boundary from the first and the last slab, else none. */
static double side_shift(const Slab *slab, int side)
{
    const int rank = comm_rank(), size = comm_size();
    if (side == 0) return rank == 0 ? slab->length_x : 0.0;
    return rank == size - 1 ? -slab->length_x : 0.0;
}

void decomp_exchange_halo(Grains *g, const Slab *slab)
{
    g->n = g->n_own;
    if (comm_size() == 1) return;
    n_halo_left = n_halo_right = 0;
    const size_t per = record_length(GF_HALO, g->spinning);
    const size_t at_x = slot_of(GF_HALO, g->spinning, offsetof(Grains, x));
    const bool first = comm_rank() == 0, last = comm_rank() == comm_size() - 1;
    for (size_t i = 0; i < g->n_own; i++) {
        const double x = g->x[i];
        if (x < slab->lo + slab->halo) {
            double *p = buffer_grow(&to_left, per);
            pack(g, i, GF_HALO, p);
            p[at_x] = x + (first ? slab->length_x : 0.0); /* rank 0's left is across the boundary */
            remember(&halo_left, &n_halo_left, i);
        }
        if (x >= slab->hi - slab->halo) {
            double *p = buffer_grow(&to_right, per);
            pack(g, i, GF_HALO, p);
            p[at_x] = x - (last ? slab->length_x : 0.0);
            remember(&halo_right, &n_halo_right, i);
        }
    }
    shift_start(per, false, &halo_from_left, &halo_from_right);
    shift_wait();
    size_t copies = halo_from_left + halo_from_right;
    grains_reserve(g, g->n_own + copies);
    for (size_t k = 0; k < copies; k++) unpack(g, g->n++, GF_HALO, received.data + per * k);
    refresh_slot = room_for(refresh_slot, &refresh_capacity, copies, sizeof *refresh_slot);
    for (size_t k = 0; k < copies; k++) refresh_slot[k] = g->n_own + k;
    n_refresh_left = halo_from_left, n_refresh_right = halo_from_right;
    halo_whole = true;
}

/* Keeps the refresh's places p of [from, to) whose halo slot is listed, compacted to the front
 * from `kept` on, each p - from sent to the neighbour in b. Returns the new kept. */
static size_t keep_listed(const Grains *g, const unsigned char *listed, size_t from, size_t to,
                          size_t kept, Buffer *b)
{
    for (size_t p = from; p < to; p++) {
        if (!listed[refresh_slot[p] - g->n_own]) continue;
        *buffer_grow(b, 1) = (double)(p - from);
        refresh_slot[kept++] = refresh_slot[p];
    }
    return kept;
}

/* The places of `list` that the neighbour asked for (ascending), in received.data[0..n), kept
 * at the front of it. */
static void keep_asked(size_t *list, const double *asked, size_t n)
{
    for (size_t k = 0; k < n; k++) list[k] = list[(size_t)asked[k]];
}

unsigned char *decomp_halo_marks(const Grains *g)
{
    const size_t n = g->n > g->n_own ? g->n - g->n_own : 1;
    halo_marks = room_for(halo_marks, &halo_marks_capacity, n, 1);
    return halo_marks;
}

void decomp_trim_halo(const Grains *g, const unsigned char *listed)
{
    if (comm_size() == 1) return;
    if (!halo_whole) die(EXIT_INTERNAL, "the halo was trimmed before it was exchanged again");
    halo_whole = false;
    const size_t left = keep_listed(g, listed, 0, n_refresh_left, 0, &to_left);
    const size_t all = keep_listed(g, listed, n_refresh_left, n_refresh_left + n_refresh_right,
                                   left, &to_right);
    n_refresh_left = left, n_refresh_right = all - left;
    /* what the neighbours ask for: places in the copies sent to them */
    size_t asked_left, asked_right;
    shift_start(1, false, &asked_left, &asked_right);
    shift_wait();
    keep_asked(halo_left, received.data, asked_left);
    keep_asked(halo_right, received.data + asked_left, asked_right);
    n_halo_left = asked_left, n_halo_right = asked_right;
}

void decomp_refresh_halo_start(const Grains *g, const Slab *slab)
{
    if (comm_size() == 1) return;
    const size_t per = record_length(GF_REFRESH, g->spinning);
    const size_t at_x = slot_of(GF_REFRESH, g->spinning, offsetof(Grains, x));
    for (int side = 0; side < 2; side++) {
        const size_t *list = side ? halo_right : halo_left;
        const size_t n = side ? n_halo_right : n_halo_left;
        const double shift = side_shift(slab, side);
        double *p = buffer_grow(side ? &to_right : &to_left, per * n);
        for (size_t k = 0; k < n; k++, p += per) {
            pack(g, list[k], GF_REFRESH, p);
            p[at_x] = g->x[list[k]] + shift;
        }
    }
    size_t from_left = n_refresh_left, from_right = n_refresh_right;
    shift_start(per, true, &from_left, &from_right);
    refresh_in_flight = true;
}

void decomp_refresh_halo_finish(Grains *g, bool keep)
{
    if (!refresh_in_flight) return;
    shift_wait();
    refresh_in_flight = false;
    if (!keep) return;
    const size_t per = record_length(GF_REFRESH, g->spinning);
    size_t copies = received.count / per;
    if (copies != n_refresh_left + n_refresh_right)
        die(EXIT_INTERNAL, "halo of %zu grains refreshed with %zu", n_refresh_left + n_refresh_right,
            copies);
    for (size_t k = 0; k < copies; k++) unpack(g, refresh_slot[k], GF_REFRESH, received.data + per * k);
}

void decomp_gather_grains(const Grains *g, Grains *all)
{
    const size_t per = record_length(GF_MIGRANT, g->spinning);
    Buffer mine = {0};
    double *p = buffer_grow(&mine, per * g->n_own + 1);
    for (size_t i = 0; i < g->n_own; i++, p += per) pack(g, i, GF_MIGRANT, p);
    void *gathered;
    size_t n = comm_gather_to_root(per * sizeof(double), mine.data, g->n_own, &gathered);
    free(mine.data);
    if (comm_rank() != 0) return;
    const double *data = gathered;
    if (n != all->n)
        die(EXIT_INTERNAL, "grain count changed: %zu grains on the ranks, %zu in the scene", n,
            all->n);
    all->spinning = g->spinning;
    const size_t at_id = slot_of(GF_MIGRANT, g->spinning, offsetof(Grains, id));
    for (size_t i = 0; i < all->n; i++) all->id[i] = -1;
    for (size_t k = 0; k < n; k++) {
        int64_t id = (int64_t)data[per * k + at_id];
        if (id < 0 || (size_t)id >= all->n || all->id[id] != -1)
            die(EXIT_INTERNAL, "grain id %lld lost or duplicated between ranks", (long long)id);
        unpack(all, (size_t)id, GF_MIGRANT, data + per * k);
    }
    free(gathered);
}
