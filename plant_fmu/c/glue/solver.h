/* Classical fixed-step Runge-Kutta 4 over a model's continuous states. */
#ifndef SOLVER_H
#define SOLVER_H

#include "model_api.h"

/* Advance the states by `span` seconds in whole steps of `h` plus one shorter last step.
 * The model sees the time since the communication point (inputs with a slope are
 * extrapolated over the step); at the end model_end_step moves them to the step's end.
 * Returns the number of RK4 steps taken. */
long solver_advance(Model *m, double span, double h);

#endif
