/* fastmath_table.h: written by engine/tools/fastmath_table.py; do not edit. */
#ifndef SEDSIM_FASTMATH_TABLE_H
#define SEDSIM_FASTMATH_TABLE_H
#define FASTMATH_LOG_BITS 9
#define FASTMATH_LOG_INTERVALS (1 << FASTMATH_LOG_BITS)
extern const double fastmath_log_centre[FASTMATH_LOG_INTERVALS];
#define FASTMATH_EXP_BITS 6
#define FASTMATH_EXP_STEPS (1 << FASTMATH_EXP_BITS)
extern const double fastmath_exp2_step[FASTMATH_EXP_STEPS];
#define FASTMATH_DRAG_LOWEST (-200)
#define FASTMATH_DRAG_HIGHEST 19
#define FASTMATH_DRAG_BITS 5
extern const double fastmath_drag_scale[((FASTMATH_DRAG_HIGHEST - FASTMATH_DRAG_LOWEST + 1) << FASTMATH_DRAG_BITS) + 1];
#define FASTMATH_DRAG_DEGREE 6
static const double fastmath_drag_poly[FASTMATH_DRAG_DEGREE + 1] __attribute__((unused)) = {
    0x1.0000000000000p+0, 0x1.5fbe76c8b45b6p-2, -0x1.cdd701d9f544bp-4, 0x1.fe0670b3db39ep-5,
    -0x1.52b86fd0bb2d7p-5, 0x1.ef8b9bb63ff59p-6, -0x1.809787eb38ff5p-6,
};
#endif
