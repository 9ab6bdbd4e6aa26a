/* comm.h: everything sedsim asks of MPI, over plain buffers. comm.c is the only file that
 * includes mpi.h; it knows nothing of grains (decomposition.c packs them). A message is a run
 * of records of `record` bytes each, counted in records, so that no count nears INT_MAX. */
#ifndef SEDSIM_COMM_H
#define SEDSIM_COMM_H

#include <stdbool.h>
#include <stddef.h>

void comm_init(int *argc, char ***argv);
void comm_finalize(void);
/* This process's rank; before MPI starts (--help, --check) the rank mpirun gave it. */
int comm_rank(void);
int comm_size(void);

/* The exchange with the two neighbours on the ring of ranks (left: rank - 1, right: rank + 1,
 * both periodic). comm_shift_counts tells each neighbour how many records it will get and
 * returns how many come from each; comm_shift_start sends to_left and to_right and receives
 * from_left records from the left into `into`, then from_right from the right after them;
 * comm_shift_wait completes it (other messages may pass in between). */
void comm_shift_counts(size_t to_left, size_t to_right, size_t *from_left, size_t *from_right);
void comm_shift_start(size_t record, const void *to_left, size_t n_left, const void *to_right,
                      size_t n_right, void *into, size_t from_left, size_t from_right);
void comm_shift_wait(void);

/* Every rank's n records, in rank order, into all (counts[r] from rank r, known beforehand);
 * counted as a gather of the grains' state in the traffic. */
void comm_allgather_known(size_t record, const void *mine, size_t n, void *all,
                          const size_t *counts);
/* Every rank's n records to rank 0, in rank order, into a buffer it allocates there (*all;
 * NULL elsewhere; the caller frees it). Returns how many on rank 0, 0 elsewhere. */
size_t comm_gather_to_root(size_t record, const void *mine, size_t n, void **all);
/* Every rank's n doubles, in rank order, on every rank: into *all (grown as needed, *capacity
 * doubles; the caller frees it). Returns how many in all. */
size_t comm_allgather_doubles(const double *mine, size_t n, double **all, size_t *capacity);
/* n doubles from every rank to rank 0 (all: n * size values, rank-major; NULL elsewhere). */
void comm_gather_doubles(const double *mine, int n, double *all);
/* The largest value of each of the n doubles over all ranks, in place. */
void comm_max_doubles(double *v, int n);
/* Rank 0's value of v, on every rank. */
int comm_bcast_int(int v);

/* What this rank has sent since MPI started: point-to-point messages and their bytes (the
 * domain mode's halos and migrations, with their counts), all-gathers and the bytes they brought
 * from the other ranks (replicated mode), and reductions (the step's checks). The scaling
 * model of sedlab/scaling.py is fitted on them. */
typedef struct CommTraffic {
    double messages, message_bytes, gathers, gathered_bytes, reductions;
} CommTraffic;
const CommTraffic *comm_traffic(void);

/* Ends every rank at once with an exit code (after a message printed by the caller). die()
 * (errors.h) prints the message and calls it. */
_Noreturn void comm_abort(int code);

#endif
