#include "impulses.h"

#include <stdbool.h>
#include <stdlib.h>
#include <string.h>

#include "errors.h"
#include "comm.h"

/* A grain of a cluster while its impulses are resolved. */
typedef struct Body {
    int64_t id;
    double v[3], w[3]; /* m/s, rad/s: as the impulses so far left them */
    double mass, radius;
} Body;

/* A touching pair of a cluster: bodies a (lower id) and b. */
typedef struct Link {
    int64_t id_lo, id_hi;
    int32_t a, b;
    double n[3];
} Link;

/* A gathered pair: ids, normal, then each grain's v, w, mass, radius (see gather_clusters). */
enum { RECORD = 2 + 3 + 2 * 8 };

struct Impulses {
    /* slots: the grains of this step's pairs; slot_of[grain] (-1: none), and per slot the
     * grain, its union-find parent and its number of contacts */
    int32_t *slot_of;
    size_t slot_of_capacity;
    uint32_t *grain;
    int32_t *parent, *contacts;
    bool *foreign;     /* per root: the cluster holds a grain not advanced here */
    size_t slots, slots_capacity;
    Body *body;
    Link *link;
    size_t links, links_capacity, bodies_capacity;
    Kick *kick;
    size_t kicks, kicks_capacity;
    double *send, *recv; /* the gathered clusters' records */
    size_t sent, send_capacity, recv_capacity;
    int64_t *mine;       /* ids (and grains, beside them) of this rank's grains in them */
    size_t mine_count, mine_capacity;
    long cluster_pairs;  /* see impulses_cluster_pairs */
};

long impulses_cluster_pairs(const Impulses *im) { return im->cluster_pairs; }

static void *grow(void *p, size_t *capacity, size_t need, size_t size)
{
    if (need <= *capacity) return p;
    *capacity = 2 * need + 64;
    p = realloc(p, *capacity * size);
    if (!p) die(EXIT_INTERNAL, "out of memory for the collisions");
    return p;
}

Impulses *impulses_new(void)
{
    Impulses *im = calloc(1, sizeof *im);
    if (!im) die(EXIT_INTERNAL, "out of memory for the collisions");
    return im;
}

void impulses_free(Impulses *im)
{
    if (!im) return;
    free(im->slot_of), free(im->grain), free(im->parent), free(im->contacts), free(im->foreign);
    free(im->body), free(im->link), free(im->kick), free(im->send), free(im->recv), free(im->mine);
    free(im);
}

static int32_t slot_for(Impulses *im, uint32_t grain)
{
    if (im->slot_of[grain] >= 0) return im->slot_of[grain];
    if (im->slots == im->slots_capacity) {
        size_t cap = im->slots_capacity;
        im->grain = grow(im->grain, &cap, im->slots + 1, sizeof *im->grain);
        cap = im->slots_capacity;
        im->parent = grow(im->parent, &cap, im->slots + 1, sizeof *im->parent);
        cap = im->slots_capacity;
        im->contacts = grow(im->contacts, &cap, im->slots + 1, sizeof *im->contacts);
        im->foreign = grow(im->foreign, &im->slots_capacity, im->slots + 1, sizeof *im->foreign);
    }
    const int32_t s = (int32_t)im->slots++;
    im->grain[s] = grain, im->parent[s] = s, im->contacts[s] = 0, im->foreign[s] = false;
    im->slot_of[grain] = s;
    return s;
}

static int32_t root_of(Impulses *im, int32_t s)
{
    while (im->parent[s] != s) s = im->parent[s] = im->parent[im->parent[s]];
    return s;
}

static Kick *new_kick(Impulses *im, uint32_t grain, int64_t partner)
{
    im->kick = grow(im->kick, &im->kicks_capacity, im->kicks + 1, sizeof *im->kick);
    Kick *k = &im->kick[im->kicks++];
    *k = (Kick){.grain = grain, .partner = partner};
    return k;
}

/* A pair that touches nothing else: its impulse from the state at the start of the step. */
static void lone_pair(Impulses *im, const ContactLaw *law, const Grains *g, const Touch *p,
                      size_t lo, size_t hi)
{
    const size_t a = p->lo, b = p->hi, mask = g->constants_mask;
    const double va[3] = {g->vx[a], g->vy[a], g->vz[a]}, vb[3] = {g->vx[b], g->vy[b], g->vz[b]};
    const double wa[3] = {g->wx[a], g->wy[a], g->wz[a]}, wb[3] = {g->wx[b], g->wy[b], g->wz[b]};
    const double ma = g->mass[a & mask], mb = g->mass[b & mask];
    const double ra = g->radius[a & mask], rb = g->radius[b & mask];
    double u[3], jn, jt, t[3];
    contact_velocity(law, p->n, va, vb, wa, wb, ra, rb, u);
    if (!hard_impulse(law, p->n, u, ma * mb / (ma + mb), &jn, &jt, t)) return;
    if (a >= lo && a < hi) {
        Kick *k = new_kick(im, (uint32_t)a, g->id[b]);
        impulse_response(-1.0, ma, ra, p->n, jn, jt, t, k->dv, k->dw);
    }
    if (b >= lo && b < hi) {
        Kick *k = new_kick(im, (uint32_t)b, g->id[a]);
        impulse_response(1.0, mb, rb, p->n, jn, jt, t, k->dv, k->dw);
    }
}

static int by_ids(const void *pa, const void *pb)
{
    const Link *a = pa, *b = pb;
    if (a->id_lo != b->id_lo) return a->id_lo < b->id_lo ? -1 : 1;
    return (a->id_hi > b->id_hi) - (a->id_hi < b->id_hi);
}

/* The sequential impulses of links[0..n) (sorted by ids) on their bodies. */
static void sweep(const ContactLaw *law, const Link *links, size_t n, Body *body)
{
    for (int s = 0; s < IMPULSE_SWEEPS; s++) {
        bool any = false;
        for (size_t k = 0; k < n; k++) {
            const Link *l = &links[k];
            Body *A = &body[l->a], *B = &body[l->b];
            double u[3], jn, jt, t[3];
            contact_velocity(law, l->n, A->v, B->v, A->w, B->w, A->radius, B->radius, u);
            if (!hard_impulse(law, l->n, u, A->mass * B->mass / (A->mass + B->mass), &jn, &jt, t))
                continue;
            double dv[3], dw[3];
            impulse_response(-1.0, A->mass, A->radius, l->n, jn, jt, t, dv, dw);
            for (int d = 0; d < 3; d++) A->v[d] += dv[d], A->w[d] += dw[d];
            impulse_response(1.0, B->mass, B->radius, l->n, jn, jt, t, dv, dw);
            for (int d = 0; d < 3; d++) B->v[d] += dv[d], B->w[d] += dw[d];
            any = true;
        }
        if (!any) break;
    }
}

static Body body_of(const Grains *g, size_t i)
{
    const size_t mask = g->constants_mask;
    return (Body){g->id[i], {g->vx[i], g->vy[i], g->vz[i]}, {g->wx[i], g->wy[i], g->wz[i]},
                  g->mass[i & mask], g->radius[i & mask]};
}

/* Grain i's kick: what the cluster's impulses left of body b, less its state at the start. */
static void cluster_kick(Impulses *im, const Grains *g, size_t i, const Body *b)
{
    Kick *k = new_kick(im, (uint32_t)i, -1);
    const double v[3] = {g->vx[i], g->vy[i], g->vz[i]}, w[3] = {g->wx[i], g->wy[i], g->wz[i]};
    for (int d = 0; d < 3; d++) k->dv[d] = b->v[d] - v[d], k->dw[d] = b->w[d] - w[d];
}

/* Appends pair p (of a cluster that reaches beyond the grains advanced here) to the records
 * sent to every rank. */
static void send_pair(Impulses *im, const Grains *g, const Touch *p)
{
    im->send = grow(im->send, &im->send_capacity, im->sent + RECORD, sizeof *im->send);
    double *r = im->send + im->sent;
    im->sent += RECORD;
    r[0] = (double)g->id[p->lo], r[1] = (double)g->id[p->hi];
    for (int d = 0; d < 3; d++) r[2 + d] = p->n[d];
    const uint32_t two[2] = {p->lo, p->hi};
    for (int k = 0; k < 2; k++) {
        const Body b = body_of(g, two[k]);
        double *q = r + 5 + 8 * k;
        for (int d = 0; d < 3; d++) q[d] = b.v[d], q[3 + d] = b.w[d];
        q[6] = b.mass, q[7] = b.radius;
    }
}

static int by_record_ids(const void *pa, const void *pb)
{
    const double *a = *(const double *const *)pa, *b = *(const double *const *)pb;
    if (a[0] != b[0]) return a[0] < b[0] ? -1 : 1;
    if (a[1] != b[1]) return a[1] < b[1] ? -1 : 1;
    return (a > b) - (a < b); /* the same pair from two ranks: the first in rank order */
}

static int by_id(const void *pa, const void *pb)
{
    const int64_t a = *(const int64_t *)pa, b = *(const int64_t *)pb;
    return (a > b) - (a < b);
}

/* The clusters that reach beyond the grains advanced here, from every rank: each pair once,
 * each grain once, resolved alike on every rank; kicks for this rank's grains (im->mine). */
static void gather_clusters(Impulses *im, const ContactLaw *law, const Grains *g)
{
    const size_t total = comm_allgather_doubles(im->send, im->sent, &im->recv, &im->recv_capacity);
    const size_t records = total / RECORD;
    if (records == 0) return;
    double **order = malloc(records * sizeof *order);
    int64_t *ids = malloc(2 * records * sizeof *ids);
    if (!order || !ids) die(EXIT_INTERNAL, "out of memory for the collisions");
    for (size_t k = 0; k < records; k++) order[k] = im->recv + RECORD * k;
    qsort(order, records, sizeof *order, by_record_ids);
    size_t unique = 0;
    for (size_t k = 0; k < records; k++)
        if (unique == 0 || order[k][0] != order[unique - 1][0] || order[k][1] != order[unique - 1][1])
            order[unique++] = order[k];
    for (size_t k = 0; k < unique; k++)
        ids[2 * k] = (int64_t)order[k][0], ids[2 * k + 1] = (int64_t)order[k][1];
    qsort(ids, 2 * unique, sizeof *ids, by_id);
    size_t bodies = 0;
    for (size_t k = 0; k < 2 * unique; k++)
        if (bodies == 0 || ids[k] != ids[bodies - 1]) ids[bodies++] = ids[k];
    im->body = grow(im->body, &im->bodies_capacity, bodies, sizeof *im->body);
    im->link = grow(im->link, &im->links_capacity, unique, sizeof *im->link);
    for (size_t k = 0; k < bodies; k++) im->body[k].id = -1;
    for (size_t k = 0; k < unique; k++) {
        const double *r = order[k];
        Link *l = &im->link[k];
        l->id_lo = (int64_t)r[0], l->id_hi = (int64_t)r[1];
        const int64_t *at_lo = bsearch(&l->id_lo, ids, bodies, sizeof *ids, by_id);
        const int64_t *at_hi = bsearch(&l->id_hi, ids, bodies, sizeof *ids, by_id);
        l->a = (int32_t)(at_lo - ids), l->b = (int32_t)(at_hi - ids);
        for (int d = 0; d < 3; d++) l->n[d] = r[2 + d];
        const int32_t two[2] = {l->a, l->b};
        for (int j = 0; j < 2; j++) {
            Body *b = &im->body[two[j]];
            if (b->id >= 0) continue; /* the first record that names it */
            const double *q = r + 5 + 8 * j;
            *b = (Body){ids[two[j]], {q[0], q[1], q[2]}, {q[3], q[4], q[5]}, q[6], q[7]};
        }
    }
    sweep(law, im->link, unique, im->body);
    for (size_t k = 0; k < im->mine_count; k++) {
        const int64_t *at = bsearch(&im->mine[2 * k], ids, bodies, sizeof *ids, by_id);
        if (at) cluster_kick(im, g, (size_t)im->mine[2 * k + 1], &im->body[at - ids]);
    }
    free(order);
    free(ids);
}

const Kick *impulses_resolve(Impulses *im, const ContactLaw *law, const Grains *g,
                             const Touch *t, size_t n, size_t lo, size_t hi, size_t *count)
{
    const bool several = comm_size() > 1;
    im->kicks = 0, im->sent = 0, im->mine_count = 0;
    if (n == 0 && !several) {
        *count = 0;
        return im->kick;
    }
    if (g->n > im->slot_of_capacity) {
        free(im->slot_of);
        im->slot_of_capacity = g->capacity > g->n ? g->capacity : g->n;
        im->slot_of = malloc(im->slot_of_capacity * sizeof *im->slot_of);
        if (!im->slot_of) die(EXIT_INTERNAL, "out of memory for the collisions");
        for (size_t i = 0; i < im->slot_of_capacity; i++) im->slot_of[i] = -1;
    }
    /* the clusters: grains joined by touching pairs (union-find over slots) */
    im->slots = 0;
    for (size_t k = 0; k < n; k++) {
        const int32_t a = slot_for(im, t[k].lo), b = slot_for(im, t[k].hi);
        im->contacts[a]++, im->contacts[b]++;
        const int32_t ra = root_of(im, a), rb = root_of(im, b);
        if (ra != rb) im->parent[ra > rb ? ra : rb] = ra < rb ? ra : rb;
    }
    for (size_t s = 0; s < im->slots; s++)
        if (im->grain[s] < lo || im->grain[s] >= hi) im->foreign[root_of(im, (int32_t)s)] = true;
    /* lone pairs at once; the rest to this rank's clusters or to those sent to every rank */
    im->links = 0;
    for (size_t k = 0; k < n; k++) {
        const int32_t a = im->slot_of[t[k].lo], b = im->slot_of[t[k].hi];
        const bool foreign = im->foreign[root_of(im, a)];
        const bool lone = im->contacts[a] == 1 && im->contacts[b] == 1;
        im->cluster_pairs += !lone && t[k].lo >= lo && t[k].lo < hi;
        if (foreign && several) send_pair(im, g, &t[k]);
        else if (lone) lone_pair(im, law, g, &t[k], lo, hi);
        else {
            im->link = grow(im->link, &im->links_capacity, im->links + 1, sizeof *im->link);
            im->link[im->links++] = (Link){g->id[t[k].lo], g->id[t[k].hi], a, b,
                                           {t[k].n[0], t[k].n[1], t[k].n[2]}};
        }
    }
    if (im->links > 0) {
        im->body = grow(im->body, &im->bodies_capacity, im->slots, sizeof *im->body);
        for (size_t s = 0; s < im->slots; s++) im->body[s] = body_of(g, im->grain[s]);
        qsort(im->link, im->links, sizeof *im->link, by_ids);
        sweep(law, im->link, im->links, im->body);
    }
    /* grains of this rank's clusters: their kicks; grains of the clusters sent: remembered */
    for (size_t s = 0; s < im->slots; s++) {
        const size_t i = im->grain[s];
        if (i < lo || i >= hi) continue;
        if (im->foreign[root_of(im, (int32_t)s)] && several) {
            im->mine = grow(im->mine, &im->mine_capacity, 2 * (im->mine_count + 1), sizeof *im->mine);
            im->mine[2 * im->mine_count] = g->id[i], im->mine[2 * im->mine_count + 1] = (int64_t)i;
            im->mine_count++;
        }
    }
    if (im->links > 0) {
        /* a grain in a cluster of this rank: every slot whose root holds a link */
        for (size_t k = 0; k < im->links; k++) {
            const Link *l = &im->link[k];
            const int32_t two[2] = {l->a, l->b};
            for (int j = 0; j < 2; j++) {
                const size_t i = im->grain[two[j]];
                if (i < lo || i >= hi || im->slot_of[i] < 0) continue;
                cluster_kick(im, g, i, &im->body[two[j]]);
                im->slot_of[i] = -1; /* once per grain */
            }
        }
    }
    if (several) gather_clusters(im, law, g);
    for (size_t s = 0; s < im->slots; s++) im->slot_of[im->grain[s]] = -1;
    *count = im->kicks;
    return im->kick;
}
