#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "instance.h"
#include "solver.h"

const char *const LOG_CATEGORY_NAMES[CAT_COUNT] = {
    "logEvents", "logStatusWarning", "logStatusError", "logCalls"};

#define MSG_LEN 512

void inst_log(const Instance *inst, IStatus status, LogCat cat, const char *fmt, ...)
{
    char msg[MSG_LEN];
    va_list ap;
    bool debug = (status == IS_OK);

    if (!inst || !inst->sink) return;
    /* warnings and errors always reach the importer; debug messages only on request */
    if (debug && !(inst->logging_on && inst->category_on[cat])) return;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    inst->sink(inst, status, LOG_CATEGORY_NAMES[cat], msg);
}

static void reporter_log(void *ctx, ModelStatus status, const char *category,
                         const char *message)
{
    (void)category;
    inst_log((const Instance *)ctx, (IStatus)status,
             status == MS_OK ? CAT_EVENTS
                             : (status == MS_WARNING ? CAT_STATUS_WARNING : CAT_STATUS_ERROR),
             "%s", message);
}

void report(const Reporter *r, ModelStatus status, const char *fmt, ...)
{
    char msg[MSG_LEN];
    va_list ap;

    if (!r || !r->log) return;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    r->log(r->ctx, status, "", msg);
}

static Reporter reporter_of(Instance *inst)
{
    Reporter r;
    r.ctx = inst;
    r.log = reporter_log;
    return r;
}

Instance *instance_new(const char *name, void *env, const void *callbacks, LogSink sink,
                       bool logging_on)
{
    Instance *inst = calloc(1, sizeof *inst);
    int c;

    if (!inst) return NULL;
    inst->name = malloc(strlen(name ? name : "") + 1);
    inst->model = calloc(1, model_size());
    if (!inst->name || !inst->model) {
        free(inst->name);
        free(inst->model);
        free(inst);
        return NULL;
    }
    strcpy(inst->name, name ? name : "");
    inst->env = env;
    inst->callbacks = callbacks;
    inst->sink = sink;
    inst->logging_on = logging_on;
    for (c = 0; c < CAT_COUNT; c++) inst->category_on[c] = true;
    inst->state = ST_INSTANTIATED;
    model_reset(inst->model);
    return inst;
}

void instance_free(Instance *inst)
{
    if (!inst) return;
    free(inst->model);
    free(inst->name);
    free(inst);
}

static const char *state_name(InstState s)
{
    switch (s) {
    case ST_INSTANTIATED: return "Instantiated";
    case ST_INIT: return "InitializationMode";
    case ST_STEP: return "StepMode";
    case ST_TERMINATED: return "Terminated";
    case ST_ERROR: return "Error";
    case ST_FATAL: return "Fatal";
    }
    return "?";
}

bool inst_allowed(Instance *inst, const char *fn, int mask)
{
    if (!inst) return false;
    if ((int)inst->state & mask) {
        inst_log(inst, IS_OK, CAT_CALLS, "%s", fn);
        return true;
    }
    inst_log(inst, IS_ERROR, CAT_STATUS_ERROR, "%s: Illegal call sequence (instance is in %s)",
             fn, state_name(inst->state));
    return false;
}

/* An error leaves the instance usable only for inspection, reset, set state and free. */
static IStatus fail(Instance *inst)
{
    inst->state = ST_ERROR;
    return IS_ERROR;
}

IStatus inst_set_debug_logging(Instance *inst, bool on, size_t n, const char *const cats[])
{
    size_t i;
    int c;

    inst->logging_on = on;
    if (n == 0) {
        for (c = 0; c < CAT_COUNT; c++) inst->category_on[c] = on;
        return IS_OK;
    }
    for (c = 0; c < CAT_COUNT; c++) inst->category_on[c] = false;
    for (i = 0; i < n; i++) {
        bool found = false;
        for (c = 0; c < CAT_COUNT; c++) {
            if (cats[i] && strcmp(cats[i], LOG_CATEGORY_NAMES[c]) == 0) {
                inst->category_on[c] = on;
                found = true;
            }
        }
        if (!found) {
            inst_log(inst, IS_ERROR, CAT_STATUS_ERROR, "SetDebugLogging: unknown category '%s'",
                     cats[i] ? cats[i] : "(null)");
            return IS_ERROR;
        }
    }
    return IS_OK;
}

IStatus inst_enter_init(Instance *inst, double start_time)
{
    inst->start_time = start_time;
    inst->time = start_time;
    inst->state = ST_INIT;
    return IS_OK;
}

IStatus inst_exit_init(Instance *inst)
{
    Reporter r = reporter_of(inst);

    if (model_initialize(inst->model, &r) != MS_OK) return fail(inst);
    model_states_changed(inst->model);
    inst->state = ST_STEP;
    inst_log(inst, IS_OK, CAT_EVENTS, "initialized at t = %g s", inst->time);
    return IS_OK;
}

IStatus inst_terminate(Instance *inst)
{
    inst->state = ST_TERMINATED;
    return IS_OK;
}

IStatus inst_reset(Instance *inst)
{
    model_reset(inst->model);
    inst->time = inst->start_time = 0.0;
    inst->state = ST_INSTANTIATED;
    return IS_OK;
}

static const VarInfo *lookup(Instance *inst, const char *fn, unsigned vr, VarType type)
{
    const VarInfo *v;

    if (vr >= MODEL_N_VARS) {
        inst_log(inst, IS_ERROR, CAT_STATUS_ERROR, "%s: unknown value reference %u", fn, vr);
        return NULL;
    }
    v = &MODEL_VARS[vr];
    if (v->type != type) {
        inst_log(inst, IS_ERROR, CAT_STATUS_ERROR, "%s: variable '%s' (vr %u) has another type",
                 fn, v->name, vr);
        return NULL;
    }
    return v;
}

static bool settable(Instance *inst, const char *fn, const VarInfo *v)
{
    if (v->causality == CAUS_OUTPUT || v->causality == CAUS_INDEPENDENT) {
        inst_log(inst, IS_ERROR, CAT_STATUS_ERROR, "%s: variable '%s' cannot be set", fn,
                 v->name);
        return false;
    }
    if (v->causality == CAUS_PARAMETER && v->variability == VAR_FIXED &&
        !(inst->state & (ST_INSTANTIATED | ST_INIT))) {
        inst_log(inst, IS_ERROR, CAT_STATUS_ERROR,
                 "%s: fixed parameter '%s' can only be set before the end of initialization",
                 fn, v->name);
        return false;
    }
    return true;
}

IStatus inst_get_real(Instance *inst, const char *fn, const unsigned vr[], size_t n,
                      double values[])
{
    size_t i;
    for (i = 0; i < n; i++) {
        const VarInfo *v = lookup(inst, fn, vr[i], VT_REAL);
        if (!v) return fail(inst);
        if (v->causality == CAUS_INDEPENDENT)
            values[i] = inst->time;
        else if (model_get_real(inst->model, vr[i], &values[i]) != MS_OK)
            return fail(inst);
    }
    return IS_OK;
}

IStatus inst_get_integer(Instance *inst, const char *fn, const unsigned vr[], size_t n,
                         int values[])
{
    size_t i;
    for (i = 0; i < n; i++) {
        if (!lookup(inst, fn, vr[i], VT_INTEGER)) return fail(inst);
        if (model_get_integer(inst->model, vr[i], &values[i]) != MS_OK) return fail(inst);
    }
    return IS_OK;
}

IStatus inst_set_real(Instance *inst, const char *fn, const unsigned vr[], size_t n,
                      const double values[])
{
    Reporter r = reporter_of(inst);
    size_t i;
    for (i = 0; i < n; i++) {
        const VarInfo *v = lookup(inst, fn, vr[i], VT_REAL);
        if (!v || !settable(inst, fn, v)) return fail(inst);
        if (model_set_real(inst->model, vr[i], values[i], &r) != MS_OK) return fail(inst);
    }
    return IS_OK;
}

IStatus inst_set_integer(Instance *inst, const char *fn, const unsigned vr[], size_t n,
                         const int values[])
{
    Reporter r = reporter_of(inst);
    size_t i;
    for (i = 0; i < n; i++) {
        const VarInfo *v = lookup(inst, fn, vr[i], VT_INTEGER);
        if (!v || !settable(inst, fn, v)) return fail(inst);
        if (model_set_integer(inst->model, vr[i], values[i], &r) != MS_OK) return fail(inst);
    }
    return IS_OK;
}

IStatus inst_do_step(Instance *inst, double tc, double h)
{
    double *x;
    int i, n;

    if (!(h > 0.0) || !isfinite(h)) {
        inst_log(inst, IS_ERROR, CAT_STATUS_ERROR,
                 "DoStep: communication step size must be > 0 (got %g s)", h);
        return fail(inst);
    }
    if (fabs(tc - inst->time) > 1e-9 * fmax(1.0, fabs(inst->time))) {
        inst_log(inst, IS_ERROR, CAT_STATUS_ERROR,
                 "DoStep: currentCommunicationPoint %.17g s does not match the model time "
                 "%.17g s", tc, inst->time);
        return fail(inst);
    }
    solver_advance(inst->model, h, model_step_size(inst->model));
    x = model_states(inst->model);
    n = model_n_states(inst->model);
    for (i = 0; i < n; i++) {
        if (!isfinite(x[i])) {
            inst_log(inst, IS_ERROR, CAT_STATUS_ERROR,
                     "DoStep: state %d became non-finite at t = %g s (reduce h_int?)", i, tc);
            return fail(inst);
        }
    }
    inst->time = tc + h;  /* from the importer's communication point, not accumulated */
    return IS_OK;
}

#define STATE_MAGIC 0x464d5553u  /* "SUMF": snapshot of this instance type */

typedef struct {
    uint32_t magic;
    uint32_t size;
    int state;
    double start_time;
    double time;
    unsigned char model[];
} Snapshot;

size_t inst_state_size(void)
{
    return sizeof(Snapshot) + model_size();
}

void *inst_get_state(Instance *inst, void *reuse)
{
    Snapshot *s = reuse ? reuse : malloc(inst_state_size());
    if (!s) {
        inst_log(inst, IS_ERROR, CAT_STATUS_ERROR, "GetFMUState: out of memory");
        return NULL;
    }
    s->magic = STATE_MAGIC;
    s->size = (uint32_t)inst_state_size();
    s->state = (int)inst->state;
    s->start_time = inst->start_time;
    s->time = inst->time;
    memcpy(s->model, inst->model, model_size());
    return s;
}

IStatus inst_set_state(Instance *inst, const void *state)
{
    const Snapshot *s = state;
    if (!s || s->magic != STATE_MAGIC || s->size != inst_state_size()) {
        inst_log(inst, IS_ERROR, CAT_STATUS_ERROR, "SetFMUState: not a state of this model");
        return IS_ERROR;
    }
    inst->state = (InstState)s->state;
    inst->start_time = s->start_time;
    inst->time = s->time;
    memcpy(inst->model, s->model, model_size());
    model_states_changed(inst->model);
    return IS_OK;
}

IStatus inst_serialize(Instance *inst, const void *state, char *buf, size_t size)
{
    if (!state || size != inst_state_size()) {
        inst_log(inst, IS_ERROR, CAT_STATUS_ERROR, "SerializeFMUState: wrong buffer size");
        return IS_ERROR;
    }
    memcpy(buf, state, size);
    return IS_OK;
}

IStatus inst_deserialize(Instance *inst, const char *buf, size_t size, void **state)
{
    Snapshot *s;
    if (size != inst_state_size()) {
        inst_log(inst, IS_ERROR, CAT_STATUS_ERROR,
                 "DeserializeFMUState: %zu bytes, expected %zu", size, inst_state_size());
        return IS_ERROR;
    }
    s = *state ? *state : malloc(size);
    if (!s) return IS_ERROR;
    memcpy(s, buf, size);
    if (s->magic != STATE_MAGIC) {
        if (!*state) free(s);
        inst_log(inst, IS_ERROR, CAT_STATUS_ERROR, "DeserializeFMUState: not a state of this "
                 "model");
        return IS_ERROR;
    }
    *state = s;
    return IS_OK;
}

IStatus inst_unsupported(Instance *inst, const char *fn)
{
    inst_log(inst, IS_ERROR, CAT_STATUS_ERROR, "%s is not supported by this FMU", fn);
    return IS_ERROR;
}
