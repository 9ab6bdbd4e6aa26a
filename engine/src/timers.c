#include "timers.h"

double timer_seconds[T_COUNT];
