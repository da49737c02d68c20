/* Classical fixed-step Runge-Kutta 4 over a model's continuous states. */
#ifndef SOLVER_H
#define SOLVER_H

#include "model_api.h"

/* Advance the states by `span` seconds in whole steps of `h` plus one shorter last step.
 * Autonomous models only (inputs are held over a communication step). Returns the number
 * of RK4 steps taken. */
long solver_advance(Model *m, double span, double h);

#endif
