/* grains.h: the grains, one array per field (structure of arrays).
 *
 * Positions are kept inside the periodic box in x and y; image[] counts how often a grain
 * crossed a periodic boundary so that the written trajectory is continuous (unwrapped). The
 * per-grain force constants are derived once from diameter and density (forces.c). */
#ifndef SEDSIM_GRAINS_H
#define SEDSIM_GRAINS_H

#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/* What a soft contact with friction remembers, kept with each of its two grains: the partner's
 * id, the step it was last updated in (a contact not updated in the step before has ended),
 * and the tangential spring's stretch (m), lower id first (see contact.h). A grain's entries
 * in use come first, the empty ones (step -1) after them: a look-up ends at the first empty
 * one, and a reorder moves only the entries in use. */
enum { CONTACT_MEMORY = 16 }; /* contacts a grain remembers at once */
typedef struct ContactMemory {
    int64_t partner, step;
    double shear[3];
} ContactMemory;
#define CONTACT_MEMORY_EMPTY ((ContactMemory){-1, -1, {0.0, 0.0, 0.0}})
static inline bool contact_memory_empty(const ContactMemory *m)
{
    return m->step < 0;
}

/* Every per-grain array: X(type, name, flags), flags saying which messages between ranks
 * carry it (decomposition.c packs them from this table; every value travels as a double, which
 * holds ids and image counts exactly) and whether it is a force constant, derived from
 * diameter and density (forces.c). GF_SPIN fields travel in the state, halo and refresh only
 * when the grains turn (Grains.spinning); a migrant carries every field that is not derived. */
enum GrainFieldFlags {
    GF_STATE = 1,    /* replicated mode: the state every rank gathers after each step */
    GF_HALO = 2,     /* domain mode: a halo copy (what the contacts read) */
    GF_REFRESH = 4,  /* domain mode: a halo copy's refresh between regroups */
    GF_MIGRANT = 8,  /* domain mode: a grain handed to its new owner, and the gather to rank 0 */
    GF_SPIN = 16,
    GF_CONSTANT = 32,
};
#define GF_MOTION (GF_STATE | GF_HALO | GF_REFRESH | GF_MIGRANT)
#define GRAIN_FIELDS(X)                                                                          \
    X(int64_t, id, GF_HALO | GF_MIGRANT)                                                         \
    X(double, x, GF_MOTION) /* m, centre position */                                            \
    X(double, y, GF_MOTION)                                                                      \
    X(double, z, GF_MOTION)                                                                      \
    X(double, vx, GF_MOTION) /* m/s */                                                           \
    X(double, vy, GF_MOTION)                                                                     \
    X(double, vz, GF_MOTION)                                                                     \
    X(double, wx, GF_MOTION | GF_SPIN) /* rad/s, angular velocity */                             \
    X(double, wy, GF_MOTION | GF_SPIN)                                                           \
    X(double, wz, GF_MOTION | GF_SPIN)                                                           \
    X(int32_t, image_x, GF_STATE | GF_MIGRANT) /* periodic images crossed */                     \
    X(int32_t, image_y, GF_STATE | GF_MIGRANT)                                                   \
    X(double, diameter, GF_MIGRANT) /* m */                                                      \
    X(double, density, GF_MIGRANT)  /* kg/m^3 */                                                 \
    /* force constants per grain (see forces.h) */                                               \
    X(double, radius, GF_CONSTANT | GF_HALO) /* m */                                             \
    X(double, mass, GF_CONSTANT | GF_HALO)   /* kg, rho_s V */                                   \
    X(double, stokes_rate, GF_CONSTANT)  /* 1/s: 3 pi mu d / m_eff */                            \
    X(double, quad_rate, GF_CONSTANT)    /* 1/m: (1/2) rho_f (pi/4) d^2 / m_eff, x Cd |u|: 1/s */ \
    X(double, re_per_speed, GF_CONSTANT) /* s/m: rho_f d / mu, times |u| gives Re */             \
    X(double, lift_factor, GF_CONSTANT)  /* 1/m: (1/2) CL rho_f (pi/4) d^2 / m_eff */            \
    X(double, body_az, GF_CONSTANT)      /* m/s^2: (weight + buoyancy) / m_eff along z */        \
    X(double, magnus_factor, GF_CONSTANT) /* (pi/8) rho_f d^3 / m_eff; x omega x u: m/s^2 */     \
    X(double, spin_rate, GF_CONSTANT)     /* 1/s: viscous decay rate of the spin */

typedef struct Grains {
    size_t n;                 /* grains held: this rank's own, then its halo copies */
    size_t n_own;             /* the first n_own are advanced here (domain mode); else n */
    size_t capacity;
    /* i & constants_mask is where grain i's force constants live: SIZE_MAX (every grain its
     * own) in general, 0 when all grains share one diameter and density, so that the force
     * loop reads one cached slot instead of a stream per constant */
    size_t constants_mask;
    /* whether the grains turn: contacts or the bed exert torques (friction), so that wx, wy,
     * wz change; when false they stay zero and are neither exchanged between ranks nor
     * written */
    bool spinning;
    /* CONTACT_MEMORY per grain when contacts keep a history (soft contacts with friction),
     * else NULL; moved with the grains (reorder, copy, migration; replicated mode gathers
     * the shares' before each re-sort), never sent to halo copies */
    ContactMemory *memory;
    ContactMemory *memory_spare; /* grains_reorder's target, kept (every entry empty): the
                                    memory is the largest array, and a fresh one would be paged
                                    in at every regroup */
    void *field_spare; /* grains_reorder's target for an 8-byte field (capacity of them), kept:
                          each field reordered into it takes its place, the field's old array
                          becoming the spare, so that no field is copied back */
#define GRAIN_ARRAY(type, name, flags) type *name;
    GRAIN_FIELDS(GRAIN_ARRAY)
#undef GRAIN_ARRAY
} Grains;

void grains_alloc(Grains *g, size_t n);
/* Makes room for at least `capacity` grains, keeping the first g->n. */
void grains_reserve(Grains *g, size_t capacity);
/* Reorders the own grains 0..n_own-1 into the order they appear in `order` (a list of n
 * indices that may also name halo grains, which are skipped). Halo copies are dropped. */
void grains_reorder(Grains *g, const size_t *order, size_t n);
/* Copies grain `from` over grain `to` (every field). */
void grains_copy(Grains *g, size_t to, size_t from);
void grains_free(Grains *g);
/* Gives the grains their contact memory (every entry empty). */
void grains_enable_memory(Grains *g);
/* Empties the contact memory of grains from..to-1 (if the grains keep one). */
void grains_forget_contacts(Grains *g, size_t from, size_t to);
/* The largest and smallest streamwise velocity (m/s) of grains lo..hi-1 (-inf and +inf for
 * none; a NaN is passed over). */
void grains_vx_range(const Grains *g, size_t lo, size_t hi, double *vx_max, double *vx_min);

/* Unwrapped position component of grain i (continuous across periodic boundaries). */
static inline double grains_unwrapped(double x, int32_t image, double length)
{
    return x + (double)image * length;
}

/* Brings x back into [0, length) and counts the periodic images it crossed. */
static inline void wrap_periodic(double *x, int32_t *image, double length)
{
    if (*x >= length || *x < 0.0) {
        double shift = floor(*x / length);
        *x -= shift * length;
        *image += (int32_t)shift;
    }
}

/* Nearest periodic image of a separation dx along an axis of the given length, for |dx| below
 * 1.5 lengths (positions are kept in the box, or at most a skin outside it). The test is
 * symmetric: dx and -dx map to exactly opposite values. */
static inline double nearest_image(double dx, double length)
{
    return dx > 0.5 * length ? dx - length : dx < -0.5 * length ? dx + length : dx;
}

#endif
