/* errors.h: exit codes of sedsim (the engine contract) and the one way to stop with a reason.
 * die() prints "sedsim: <reason>" once and brings every MPI rank down (never a hang). */
#ifndef SEDSIM_ERRORS_H
#define SEDSIM_ERRORS_H

enum ExitCode {
    EXIT_DONE = 0,
    EXIT_INTERNAL = 1,
    EXIT_BAD_INPUT = 2,
    EXIT_BLOWUP = 3,
    EXIT_OUTPUT = 4,
};

_Noreturn void die(int code, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

#endif
