/* parallel.c: the only file that talks to MPI. */
#include "parallel.h"

#include <mpi.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "errors.h"

static int rank_, size_;
static double *pack_send, *pack_recv;
static int *recv_counts, *recv_displs;

void par_init(int *argc, char ***argv)
{
    MPI_Init(argc, argv);
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &size_);
}

void par_finalize(void)
{
    free(pack_send);
    free(pack_recv);
    free(recv_counts);
    free(recv_displs);
    MPI_Finalize();
}

int par_rank(void) { return rank_; }
int par_size(void) { return size_; }

void par_share(size_t n, int rank, size_t *lo, size_t *hi)
{
    *lo = n * (size_t)rank / (size_t)size_;
    *hi = n * (size_t)(rank + 1) / (size_t)size_;
}

enum { PACKED = 8 }; /* x y z vx vy vz image_x image_y, as doubles (images are exact) */

void par_allgather_state(Grains *g)
{
    if (size_ == 1) return;
    if (!pack_send) {
        pack_send = malloc(sizeof(double) * PACKED * (g->n / (size_t)size_ + 1));
        pack_recv = malloc(sizeof(double) * PACKED * g->n);
        recv_counts = malloc(sizeof(int) * (size_t)size_);
        recv_displs = malloc(sizeof(int) * (size_t)size_);
        if (!pack_send || !pack_recv || !recv_counts || !recv_displs)
            die(EXIT_INTERNAL, "out of memory for the exchange buffers");
        for (int r = 0; r < size_; r++) {
            size_t lo, hi;
            par_share(g->n, r, &lo, &hi);
            recv_counts[r] = (int)((hi - lo) * PACKED);
            recv_displs[r] = (int)(lo * PACKED);
        }
    }
    size_t lo, hi;
    par_share(g->n, rank_, &lo, &hi);
    double *p = pack_send;
    for (size_t i = lo; i < hi; i++, p += PACKED) {
        p[0] = g->x[i], p[1] = g->y[i], p[2] = g->z[i];
        p[3] = g->vx[i], p[4] = g->vy[i], p[5] = g->vz[i];
        p[6] = g->image_x[i], p[7] = g->image_y[i];
    }
    MPI_Allgatherv(pack_send, (int)((hi - lo) * PACKED), MPI_DOUBLE, pack_recv, recv_counts,
                   recv_displs, MPI_DOUBLE, MPI_COMM_WORLD);
    p = pack_recv;
    for (size_t i = 0; i < g->n; i++, p += PACKED) {
        g->x[i] = p[0], g->y[i] = p[1], g->z[i] = p[2];
        g->vx[i] = p[3], g->vy[i] = p[4], g->vz[i] = p[5];
        g->image_x[i] = (int32_t)p[6], g->image_y[i] = (int32_t)p[7];
    }
}

void par_barrier(void)
{
    if (size_ > 1) MPI_Barrier(MPI_COMM_WORLD);
}

long par_min_long(long v)
{
    if (size_ == 1) return v;
    long out;
    MPI_Allreduce(&v, &out, 1, MPI_LONG, MPI_MIN, MPI_COMM_WORLD);
    return out;
}

int par_bcast_int(int v)
{
    MPI_Bcast(&v, 1, MPI_INT, 0, MPI_COMM_WORLD);
    return v;
}

void par_gather_doubles(const double *mine, int n, double *all)
{
    MPI_Gather(mine, n, MPI_DOUBLE, all, n, MPI_DOUBLE, 0, MPI_COMM_WORLD);
}

_Noreturn void par_abort(int code)
{
    fflush(stdout);
    fflush(stderr);
    if (size_ > 1) MPI_Abort(MPI_COMM_WORLD, code);
    MPI_Finalize();
    exit(code);
}

_Noreturn void die(int code, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "sedsim: ");
    vfprintf(stderr, fmt, ap);
    fprintf(stderr, "\n");
    va_end(ap);
    par_abort(code);
}
