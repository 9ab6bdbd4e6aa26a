/* output.h: what a run leaves in its output folder.
 *   particles.h5  /particles/{id,diameter,density}; /frames/{time,step}; /frames/position and
 *                 /frames/velocity shaped (frames, N, 3), positions unwrapped (continuous across
 *                 the periodic x and y boundaries); /frames/angular_velocity (rad/s) likewise
 *                 when the grains turn (Grains.spinning); root attributes "scene" (the resolved scene
 *                 as JSON) and "physics" (what was switched on). Each frame is flushed as it is
 *                 written, so a killed run keeps what it wrote.
 *   csv/trajectory.K.csv  one file per frame when output.csv is on (ParaView reads the series)
 *   timing.json   written at the end (run.c) */
#ifndef SEDSIM_OUTPUT_H
#define SEDSIM_OUTPUT_H

#include "diag.h"
#include "grains.h"
#include "scene.h"

typedef struct Output Output;

/* Checks that `dir` can take a new run: it may not exist yet or be empty of runs. Returns 0, or
 * adds a message naming the folder. Changes nothing on disk. */
int output_dir_free(const char *dir, Diag *d);

/* Creates the folder and the files. On failure prints why and returns NULL (exit code 4). */
Output *output_open(const char *dir, const Scene *s, const char *scene_json,
                    const char *physics_json, const Grains *g);
/* Adds one frame (written with its batch); returns 0, or -1 after printing why (a failed
 * write of an earlier batch is returned here too). */
int output_frame(Output *o, const Grains *g, long step, double t);
/* Writes and flushes the batch once its first frame has waited output.flush_interval (that
 * time counted as output); one look at the clock otherwise. Returns 0 or -1 as output_frame. */
int output_poll(Output *o);
/* Writes and flushes the frames kept in memory: after it the file holds every frame so far.
 * Returns 0 or -1 as output_frame. */
int output_flush(Output *o);
/* Writes what is kept, closes the file; returns 0 or -1 (after printing why). */
int output_close(Output *o);
/* Writes a text file (timing.json) into the folder; returns 0 or -1. */
int output_write_text(const char *dir, const char *name, const char *text);

#endif
