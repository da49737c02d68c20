/* A generic FMU instance: life cycle, state machine, logging, variable access and the
 * co-simulation step. Shared by the FMI 2.0 and FMI 3.0 front ends; knows nothing of the
 * model behind model_api.h. */
#ifndef INSTANCE_H
#define INSTANCE_H

#include <stdbool.h>

#include "model_api.h"

typedef enum {
    ST_INSTANTIATED = 1 << 0,
    ST_INIT = 1 << 1,
    ST_STEP = 1 << 2,
    ST_TERMINATED = 1 << 3,
    ST_ERROR = 1 << 4,
    ST_FATAL = 1 << 5
} InstState;

#define ST_ANY (ST_INSTANTIATED | ST_INIT | ST_STEP | ST_TERMINATED | ST_ERROR)

/* Log categories, declared in the model description in this order. */
typedef enum { CAT_EVENTS, CAT_STATUS_WARNING, CAT_STATUS_ERROR, CAT_CALLS, CAT_COUNT } LogCat;
extern const char *const LOG_CATEGORY_NAMES[CAT_COUNT];

/* status values mirror fmi2Status / fmi3Status for OK, Warning, Discard, Error, Fatal */
typedef enum { IS_OK = 0, IS_WARNING = 1, IS_DISCARD = 2, IS_ERROR = 3, IS_FATAL = 4 } IStatus;

typedef struct Instance Instance;
typedef void (*LogSink)(const Instance *inst, IStatus status, const char *category,
                        const char *message);

struct Instance {
    char *name;
    void *env;            /* importer's environment pointer (component / instance env) */
    const void *callbacks; /* FMI 2 callback struct, unused by FMI 3 */
    LogSink sink;
    bool logging_on;
    bool category_on[CAT_COUNT];
    InstState state;
    double start_time;
    double time;
    Model *model;
};

Instance *instance_new(const char *name, void *env, const void *callbacks, LogSink sink,
                       bool logging_on);
void instance_free(Instance *inst);

void inst_log(const Instance *inst, IStatus status, LogCat cat, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));

/* Reject a call outside the allowed states ("Illegal call sequence"). */
bool inst_allowed(Instance *inst, const char *fn, int mask);
IStatus inst_set_debug_logging(Instance *inst, bool on, size_t n, const char *const cats[]);

IStatus inst_enter_init(Instance *inst, double start_time);
IStatus inst_exit_init(Instance *inst);
IStatus inst_terminate(Instance *inst);
IStatus inst_reset(Instance *inst);

IStatus inst_get_real(Instance *inst, const char *fn, const unsigned vr[], size_t n,
                      double values[]);
IStatus inst_set_real(Instance *inst, const char *fn, const unsigned vr[], size_t n,
                      const double values[]);
IStatus inst_get_integer(Instance *inst, const char *fn, const unsigned vr[], size_t n,
                         int values[]);
IStatus inst_set_integer(Instance *inst, const char *fn, const unsigned vr[], size_t n,
                         const int values[]);

IStatus inst_do_step(Instance *inst, double tc, double h);

/* FMU state: a copy of the instance's time, state and model. */
void *inst_get_state(Instance *inst, void *reuse);
IStatus inst_set_state(Instance *inst, const void *state);
size_t inst_state_size(void);
IStatus inst_serialize(Instance *inst, const void *state, char *buf, size_t size);
IStatus inst_deserialize(Instance *inst, const char *buf, size_t size, void **state);

IStatus inst_unsupported(Instance *inst, const char *fn);

#endif
