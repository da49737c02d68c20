/* The contract between the generic FMI glue and one model.
 *
 * The glue (instance.c, fmi2_api.c, fmi3_api.c) knows nothing of the physics; a model
 * (models/<name>/model.c) knows nothing of FMI. The variable table MODEL_VARS and the
 * value-reference enum are generated from plant_fmu/variables.py (model_vars.h/.c). */
#ifndef MODEL_API_H
#define MODEL_API_H

#include <stddef.h>

typedef enum { VT_REAL, VT_INTEGER } VarType;
typedef enum { CAUS_INDEPENDENT, CAUS_PARAMETER, CAUS_INPUT, CAUS_OUTPUT } Causality;
typedef enum { VAR_FIXED, VAR_TUNABLE, VAR_DISCRETE, VAR_CONTINUOUS } Variability;

typedef struct {
    const char *name;
    VarType type;
    Causality causality;
    Variability variability;
} VarInfo;

extern const VarInfo MODEL_VARS[];   /* indexed by value reference */
extern const size_t MODEL_N_VARS;

typedef enum { MS_OK = 0, MS_WARNING = 1, MS_ERROR = 3 } ModelStatus;

/* How a model reports a problem; the glue routes it to the importer's logger. */
typedef struct {
    void *ctx;
    void (*log)(void *ctx, ModelStatus status, const char *category, const char *message);
} Reporter;

void report(const Reporter *r, ModelStatus status, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

#define MODEL_MAX_STATES 16

/* A model is plain data (no pointers), so the glue copies it for get/set FMU state. */
typedef struct Model Model;

size_t model_size(void);
/* Parameters and inputs to their start values, states to zero. */
void model_reset(Model *m);
/* Setters check the value itself (range, finiteness) and report what is wrong. */
ModelStatus model_set_real(Model *m, unsigned vr, double value, const Reporter *r);
ModelStatus model_set_integer(Model *m, unsigned vr, int value, const Reporter *r);
ModelStatus model_get_real(Model *m, unsigned vr, double *value);
ModelStatus model_get_integer(Model *m, unsigned vr, int *value);
/* Cross-checks of the parameters and the initial state, at the end of initialization. */
ModelStatus model_initialize(Model *m, const Reporter *r);
/* Continuous states: count, storage inside the model, derivatives at `t` seconds after the
 * communication point (inputs with a declared slope, e.g. the road's zr_rate, are
 * extrapolated to that time), internal step (s). */
int model_n_states(const Model *m);
double *model_states(Model *m);
void model_derivatives(const Model *m, double t, const double *x, double *dx);
double model_step_size(const Model *m);
/* Called once the states reached the end of a communication step of `span` seconds:
 * inputs with a slope move to their value at the step's end, so that the outputs read
 * after the step are those of that time. */
void model_end_step(Model *m, double span);
/* Called after the states changed (outputs are recomputed lazily). */
void model_states_changed(Model *m);

#endif
