/* The offline closed loop compiled: ticks of hil/loop/tick.py (PlantLoop.tick) with the
 * in-process link of hil/ecu_link/in_process.py (the ECU's timing of ecu/timing.py, the
 * DBC's scaling of every frame) and the sensors of hil/sensors (sensor_channel.c), for one
 * FMI 2.0 or 3.0 co-simulation plant and its binding (units, roles it lacks).
 *
 * The FMU is called through the function pointers fmpy loaded; the ECU is ecu_core.c.
 * Each tick does what the Python tick does, in the same order and with the same doubles,
 * so the recorded rows are the Python loop's bit for bit (tests/hil/test_compiled_loop.py).
 * SI units throughout.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>

#include "ecu_core.h"
#include "layout.h"
#include "sensor_channel.h"

#include <stdbool.h>

typedef int (*fmi2_set_real_fn)(void *, const unsigned int *, size_t, const double *);
typedef int (*fmi2_get_real_fn)(void *, const unsigned int *, size_t, double *);
typedef int (*fmi2_do_step_fn)(void *, double, double, int);
typedef int (*fmi3_set_float64_fn)(void *, const uint32_t *, size_t, const double *, size_t);
typedef int (*fmi3_get_float64_fn)(void *, const uint32_t *, size_t, double *, size_t);
typedef int (*fmi3_do_step_fn)(void *, double, double, bool, bool *, bool *, bool *, double *);

enum { HIL_N_IN = 4, HIL_MAX_OUT = 16 };
/* What stopped a block of ticks early (hil_loop_stop.call). */
enum { STOP_NONE, STOP_SET_REAL, STOP_DO_STEP, STOP_GET_REAL, STOP_NOT_FINITE,
       STOP_TERMINATE, STOP_EARLY_RETURN, STOP_QUEUE_FULL, STOP_IMPLAUSIBLE };
enum { FMI_WARNING = 1 };  /* fmi2Warning = fmi3Warning: worse ends the run (as fmpy) */

/* One DBC signal's scaling (can_protocol.codec.FrameCodec._raw and _scaled). */
typedef struct {
    double scale, offset, raw_min, raw_max;
    int32_t integer, pad;
} hil_signal;

typedef struct {
    void *component;
    void *set_real, *do_step, *get_real;  /* fmi2SetReal ... or fmi3SetFloat64 ... */
    int32_t fmi_version, pad;
    unsigned int vr_in[HIL_N_IN], vr_out[HIL_MAX_OUT];
    int32_t n_in, n_out, n_roles, n_meas; /* n_meas: ECU_N_MEAS, or ECU_N_MEAS_IDEAL */
    int32_t in_slot[HIL_N_IN];            /* the driven value (zr, zr_rate, current, c_cmd)
                                             of each input the plant takes */
    int32_t role_slot[HIL_MAX_OUT];       /* place in y of each output role, -1: none */
    int32_t identity, with_rate;          /* no unit conversion; the plant takes zr_rate */
    double in_scale[HIL_N_IN], in_offset[HIL_N_IN], out_scale[HIL_MAX_OUT],
        out_offset[HIL_MAX_OUT];          /* bench = scale * fmu + offset */
    int32_t meas_slot[ECU_N_MEAS_IDEAL];  /* place in y of what the ECU reads */
    int32_t with_ecu, with_scaling;       /* 0, 0: a constant command (no ECU) */
    hil_sensor sensor[ECU_N_MEAS];        /* the sensors, in the ECU's measurement order */
    hil_signal frame[ECU_N_MEAS_IDEAL];   /* what the ECU reads, in the Sensors frame (and
                                             the true velocities in SensorsTrueVel) */
    hil_signal command[2];                /* CurrentCommand: current, c_demand */
    double h;
    double limit[ECU_N_MEAS_IDEAL];       /* the largest magnitude the ECU accepts of each
                                             value it reads (ecu.plausibility.SensorLimits) */
} hil_loop;

/* The command a tick applies (hil.ecu_link.command.ActuatorCommand). */
typedef struct {
    double current, c_demand, age_s, failsafe;
} hil_command;

enum { HIL_QUEUE = 64 };

/* The ECU's timing of the in-process link (ecu.timing: CommandQueue, TaskClock), and the
 * command the plant holds. */
typedef struct {
    int32_t own_period, has_latest, standstill, pad;  /* standstill: samples before tick 0 */
    double compute_delay, period, origin;  /* tasks at origin + j period [s] */
    int64_t j;                             /* the next task */
    double latest[ECU_N_MEAS_IDEAL];       /* the newest sample (own period) */
    int32_t head, count;                   /* the commands computed, not yet released */
    double release[HIL_QUEUE];
    hil_command queued[HIL_QUEUE];
    hil_command applied;                   /* what the plant applies */
    double last_valid;                     /* [s] the tick a command last came (watchdog) */
    double accepted[ECU_N_MEAS_IDEAL];     /* the last sample the ECU accepted (its true
                                              velocities replace refused ones) */
    int32_t has_accepted, pad2;
} hil_timing;

typedef struct {
    int32_t call, status;
    int64_t done;                         /* ticks completed by all calls so far */
    double last_time;                     /* FMI 3.0 terminate or early return: its time */
    double y[HIL_MAX_OUT];               /* the outputs of the tick that stopped, if read */
    int64_t saturated[ECU_N_MEAS_IDEAL + 2];  /* the frame signals, then current, c_demand */
    double meas[ECU_N_MEAS_IDEAL];        /* STOP_IMPLAUSIBLE: what the ECU read and refuses */
} hil_loop_stop;

/* FrameCodec.quantize of one signal (strict=False, a finite or infinite value). */
static double quantize(const hil_signal *sig, double value, int64_t *saturated)
{
    double raw = nearbyint((value - sig->offset) / sig->scale);
    if (raw == 0.0) raw = 0.0;  /* Python's round gives the int 0, never -0 */
    if (isinf(raw)) {
        *saturated += 1;
        raw = value > 0 ? sig->raw_max : sig->raw_min;
    } else if (raw < sig->raw_min || raw > sig->raw_max) {
        *saturated += 1;
        raw = raw < sig->raw_min ? sig->raw_min : sig->raw_max;
    }
    return sig->integer ? raw : raw * sig->scale + sig->offset;
}

/* InProcessLink._received: what the ECU reads of the frames, from what the sensors
 * measured (and the true velocities in y, for an ideal ECU). */
static void received(const hil_loop *L, const double *measured, const double *y, double *meas,
                     hil_loop_stop *stop)
{
    for (int i = 0; i < L->n_meas; i++) {
        const double v = i < ECU_N_MEAS ? measured[i] : y[L->meas_slot[i]];
        meas[i] = L->with_scaling ? quantize(&L->frame[i], v, &stop->saturated[i]) : v;
    }
}

/* InProcessLink._compute: one computation started at `at` [s]; its command leaves after
 * the compute delay. 0, or STOP_QUEUE_FULL. */
static int32_t compute(const hil_loop *L, ecu_core *core, hil_timing *T, const double *meas,
                       double at, double dt, hil_loop_stop *stop)
{
    double cmd[ECU_N_CMD];
    ecu_core_step(core, meas, dt, cmd);
    double current = cmd[CMD_CURRENT], c_demand = cmd[CMD_C_DEMAND];
    if (L->with_scaling) {
        int64_t *sat = stop->saturated + ECU_N_MEAS_IDEAL;
        current = quantize(&L->command[0], current, &sat[0]);
        c_demand = quantize(&L->command[1], c_demand, &sat[1]);
    }
    const double release = at + T->compute_delay;
    const hil_command command = {current, c_demand, L->h, 0.0};
    if (T->count > 0) {  /* before tick 0: tick 0 applies all released by then, the last wins */
        const int32_t last = (T->head + T->count - 1) % HIL_QUEUE;
        if (T->standstill && release <= 0.0 && T->release[last] <= 0.0) {
            T->release[last] = release;
            T->queued[last] = command;
            return STOP_NONE;
        }
    }
    if (T->count == HIL_QUEUE) return STOP_QUEUE_FULL;
    const int32_t tail = (T->head + T->count) % HIL_QUEUE;
    T->release[tail] = release;
    T->queued[tail] = command;
    T->count += 1;
    return STOP_NONE;
}

/* InProcessLink._run_tasks: the own-period tasks due by `until` [s], on the newest sample. */
static int32_t run_tasks(const hil_loop *L, ecu_core *core, hil_timing *T, double until,
                         hil_loop_stop *stop)
{
    if (!T->own_period || !T->has_latest) return STOP_NONE;
    double tau;
    while ((tau = T->origin + (double)T->j * T->period) <= until) {
        T->j += 1;
        const int32_t call = compute(L, core, T, T->latest, tau, T->period, stop);
        if (call != STOP_NONE) return call;
    }
    return STOP_NONE;
}

/* InProcessLink.command: the command the tick starting at t [s] applies. */
static int32_t link_command(const hil_loop *L, ecu_core *core, hil_timing *T, double t,
                            hil_loop_stop *stop)
{
    const int32_t call = run_tasks(L, core, T, t, stop);
    while (T->count > 0 && T->release[T->head] <= t) {
        T->applied = T->queued[T->head];
        T->last_valid = t;
        T->head = (T->head + 1) % HIL_QUEUE;
        T->count -= 1;
    }
    return call;
}

/* SensorLimits.implausible: a value the ECU refuses (not finite, or beyond its limit). */
static bool implausible(const hil_loop *L, const double *meas)
{
    for (int i = 0; i < L->n_meas; i++)
        if (!(isfinite(meas[i]) && fabs(meas[i]) <= L->limit[i])) return true;
    return false;
}

/* InProcessLink.send: the sample of time t [s] to the ECU. STOP_IMPLAUSIBLE (nothing done
 * with it, what the ECU read in stop->meas) when the ECU refuses a value: InProcessLink.take
 * does what the ECU does then. */
static int32_t link_send(const hil_loop *L, ecu_core *core, hil_timing *T,
                         const double *measured, const double *y, double t, hil_loop_stop *stop)
{
    double meas[ECU_N_MEAS_IDEAL];
    received(L, measured, y, meas, stop);
    if (implausible(L, meas)) {
        for (int i = 0; i < L->n_meas; i++) stop->meas[i] = meas[i];
        return STOP_IMPLAUSIBLE;
    }
    for (int i = 0; i < L->n_meas; i++) T->accepted[i] = meas[i];
    T->has_accepted = 1;
    if (!T->own_period) return compute(L, core, T, meas, t - L->h, L->h, stop);
    const int32_t call = run_tasks(L, core, T, t - L->h, stop);
    for (int i = 0; i < L->n_meas; i++) T->latest[i] = meas[i];
    T->has_latest = 1;
    return call;
}

/* The standstill before tick 0 (hil.loop.offline: link.send of each reading): n samples,
 * what the sensors measured (n x ECU_N_MEAS) and the plant's outputs (n x n_out, for the
 * true velocities) at times[i] [s]. 0, or STOP_QUEUE_FULL, or STOP_IMPLAUSIBLE at the
 * sample stop->done (not sent). */
int32_t hil_standstill(hil_loop *L, ecu_core *core, hil_timing *T, const double *measured,
                       const double *y, const double *times, int64_t n, hil_loop_stop *stop)
{
    T->standstill = 1;
    int32_t call = STOP_NONE;
    int64_t i = 0;
    for (; i < n; i++) {
        call = link_send(L, core, T, measured + i * ECU_N_MEAS, y + i * L->n_out, times[i],
                         stop);
        if (call != STOP_NONE) break;
    }
    stop->done = i;
    T->standstill = 0;
    return call;
}

/* What stopped a call after n ticks (its status is in stop), counted in stop->done. */
static int64_t stopped(hil_loop_stop *stop, int32_t call, int64_t n)
{
    stop->call = call;
    stop->done += n;
    return n;
}

/* One FMU step: inputs in, doStep(t, h), outputs into y; STOP_NONE or what stopped it
 * (FmuPlant.real_writer, do_step, real_reader). */
static int32_t plant_step(const hil_loop *L, const double *in, double t, double h, double *y,
                          hil_loop_stop *stop)
{
    const size_t n_out = (size_t)L->n_out;
    int status;
    if (L->fmi_version == 2) {
        status = ((fmi2_set_real_fn)L->set_real)(L->component, L->vr_in, (size_t)L->n_in, in);
        if (status > FMI_WARNING) return stop->status = status, STOP_SET_REAL;
        status = ((fmi2_do_step_fn)L->do_step)(L->component, t, h, 1);
        if (status > FMI_WARNING) return stop->status = status, STOP_DO_STEP;
        status = ((fmi2_get_real_fn)L->get_real)(L->component, L->vr_out, n_out, y);
        return status > FMI_WARNING ? (stop->status = status, STOP_GET_REAL) : STOP_NONE;
    }
    bool event = false, terminate = false, early = false;
    const size_t n_in = (size_t)L->n_in;
    status = ((fmi3_set_float64_fn)L->set_real)(L->component, L->vr_in, n_in, in, n_in);
    if (status > FMI_WARNING) return stop->status = status, STOP_SET_REAL;
    status = ((fmi3_do_step_fn)L->do_step)(L->component, t, h, true, &event, &terminate, &early,
                                           &stop->last_time);
    if (status > FMI_WARNING) return stop->status = status, STOP_DO_STEP;
    if (terminate) return STOP_TERMINATE;
    if (early) return STOP_EARLY_RETURN;
    status = ((fmi3_get_float64_fn)L->get_real)(L->component, L->vr_out, n_out, y, n_out);
    return status > FMI_WARNING ? (stop->status = status, STOP_GET_REAL) : STOP_NONE;
}

/* PlantLoop.tick: the driven values (zr, zr_rate, current, c_cmd) of the inputs the plant
 * takes, in its units unless the binding is the identity. */
static void plant_inputs(const hil_loop *L, const double driven[HIL_N_IN], double *in)
{
    for (int i = 0; i < L->n_in; i++) {
        const double v = driven[L->in_slot[i]];
        in[i] = L->identity ? v : (v - L->in_offset[i]) / L->in_scale[i];
    }
}

/* PlantLoop._read: the outputs y in the bench's units; 0, or STOP_NOT_FINITE. */
static int32_t plant_outputs(const hil_loop *L, double *y, hil_loop_stop *stop)
{
    for (int i = 0; i < L->n_out; i++) {
        if (!L->identity) y[i] = L->out_scale[i] * y[i] + L->out_offset[i];
    }
    for (int i = 0; i < L->n_out; i++) {
        if (!isfinite(y[i])) {
            for (int j = 0; j < L->n_out; j++) stop->y[j] = y[j];
            return STOP_NOT_FINITE;
        }
    }
    return STOP_NONE;
}

/* The tick's row (hil.loop.tick.channel_layout). */
static void record(const hil_loop *L, double *row, double t_next, double zr_end,
                   const double *y, const hil_command *cmd, const double *measured)
{
    const int n = L->n_roles;
    row[0] = t_next;
    row[1] = zr_end;
    for (int r = 0; r < n; r++) row[2 + r] = L->role_slot[r] >= 0 ? y[L->role_slot[r]] : NAN;
    row[2 + n] = cmd->current;
    row[3 + n] = cmd->c_demand;
    row[4 + n] = cmd->age_s;
    row[5 + n] = cmd->failsafe;
    for (int i = 0; i < ECU_N_MEAS; i++) row[6 + n + i] = measured[i];
}

/* Ticks k0 .. k1-1; road[k] is the road height [m] at the start of tick k (k1 + 1 values
 * needed). Rows go to rows[(k - k0) * n_cols ...]; T is the link's timing and the command
 * the plant holds, in and out.
 * Returns the number of ticks completed (fewer than k1 - k0 when stop->call is set), also
 * added to stop->done; after STOP_IMPLAUSIBLE the last of them is complete but for the ECU's
 * part of its sample (stop->meas). */
int64_t hil_run_ticks(hil_loop *L, ecu_core *core, const double *road, int64_t k0,
                      int64_t k1, double *rows, hil_timing *T, hil_loop_stop *stop)
{
    const double h = L->h;
    const int n_cols = 2 + L->n_roles + 4 + ECU_N_MEAS;
    double in[HIL_N_IN], y[HIL_MAX_OUT], measured[ECU_N_MEAS];
    for (int64_t k = k0; k < k1; k++) {
        const double t = (double)k * h;
        int32_t call = L->with_ecu ? link_command(L, core, T, t, stop) : STOP_NONE;
        if (call != STOP_NONE) return stopped(stop, call, k - k0);
        const hil_command cmd = T->applied;
        const double zr = road[k], zr_end = L->with_rate ? road[k + 1] : zr;
        const double driven[HIL_N_IN] = {zr, L->with_rate ? (zr_end - zr) / h : 0.0,
                                         cmd.current, cmd.c_demand};
        plant_inputs(L, driven, in);
        call = plant_step(L, in, t, h, y, stop);
        if (call == STOP_NONE) call = plant_outputs(L, y, stop);
        if (call != STOP_NONE) return stopped(stop, call, k - k0);
        const double t_next = (double)(k + 1) * h;
        for (int i = 0; i < ECU_N_MEAS; i++) {  /* SensorFrontEnd.measure */
            const double v = y[L->meas_slot[i]];
            measured[i] = L->sensor[i].active ? hil_sensor_read(&L->sensor[i], v, t_next) : v;
        }
        if (L->with_ecu) {
            call = link_send(L, core, T, measured, y, t_next, stop);
            if (call == STOP_IMPLAUSIBLE) {  /* the tick is done but for the ECU's part */
                record(L, rows + (k - k0) * n_cols, t_next, zr_end, y, &cmd, measured);
                return stopped(stop, call, k - k0 + 1);
            }
            if (call != STOP_NONE) return stopped(stop, call, k - k0);
        }
        record(L, rows + (k - k0) * n_cols, t_next, zr_end, y, &cmd, measured);
    }
    stop->done += k1 - k0;
    return k1 - k0;
}

/* The layout hil/loop/compiled.py checks its ctypes structures against when it loads the
 * library (and takes the stop codes from): struct sizes, field offsets, enum values. */
static const native_layout_entry LAYOUT[] = {
    LAYOUT_SIZE(hil_signal), LAYOUT_AT(hil_signal, scale), LAYOUT_AT(hil_signal, offset),
    LAYOUT_AT(hil_signal, raw_min), LAYOUT_AT(hil_signal, raw_max),
    LAYOUT_AT(hil_signal, integer), LAYOUT_AT(hil_signal, pad),
    LAYOUT_SIZE(hil_loop), LAYOUT_AT(hil_loop, component), LAYOUT_AT(hil_loop, set_real),
    LAYOUT_AT(hil_loop, do_step), LAYOUT_AT(hil_loop, get_real),
    LAYOUT_AT(hil_loop, fmi_version), LAYOUT_AT(hil_loop, pad), LAYOUT_AT(hil_loop, vr_in),
    LAYOUT_AT(hil_loop, vr_out), LAYOUT_AT(hil_loop, n_in), LAYOUT_AT(hil_loop, n_out),
    LAYOUT_AT(hil_loop, n_roles), LAYOUT_AT(hil_loop, n_meas), LAYOUT_AT(hil_loop, in_slot),
    LAYOUT_AT(hil_loop, role_slot), LAYOUT_AT(hil_loop, identity),
    LAYOUT_AT(hil_loop, with_rate), LAYOUT_AT(hil_loop, in_scale),
    LAYOUT_AT(hil_loop, in_offset), LAYOUT_AT(hil_loop, out_scale),
    LAYOUT_AT(hil_loop, out_offset), LAYOUT_AT(hil_loop, meas_slot),
    LAYOUT_AT(hil_loop, with_ecu), LAYOUT_AT(hil_loop, with_scaling),
    LAYOUT_AT(hil_loop, sensor), LAYOUT_AT(hil_loop, frame), LAYOUT_AT(hil_loop, command),
    LAYOUT_AT(hil_loop, h), LAYOUT_AT(hil_loop, limit),
    LAYOUT_SIZE(hil_command), LAYOUT_AT(hil_command, current),
    LAYOUT_AT(hil_command, c_demand), LAYOUT_AT(hil_command, age_s),
    LAYOUT_AT(hil_command, failsafe),
    LAYOUT_SIZE(hil_timing), LAYOUT_AT(hil_timing, own_period),
    LAYOUT_AT(hil_timing, has_latest), LAYOUT_AT(hil_timing, standstill),
    LAYOUT_AT(hil_timing, pad), LAYOUT_AT(hil_timing, compute_delay),
    LAYOUT_AT(hil_timing, period), LAYOUT_AT(hil_timing, origin), LAYOUT_AT(hil_timing, j),
    LAYOUT_AT(hil_timing, latest), LAYOUT_AT(hil_timing, head),
    LAYOUT_AT(hil_timing, count), LAYOUT_AT(hil_timing, release),
    LAYOUT_AT(hil_timing, queued), LAYOUT_AT(hil_timing, applied),
    LAYOUT_AT(hil_timing, last_valid), LAYOUT_AT(hil_timing, accepted),
    LAYOUT_AT(hil_timing, has_accepted), LAYOUT_AT(hil_timing, pad2),
    LAYOUT_SIZE(hil_loop_stop), LAYOUT_AT(hil_loop_stop, call),
    LAYOUT_AT(hil_loop_stop, status), LAYOUT_AT(hil_loop_stop, done),
    LAYOUT_AT(hil_loop_stop, last_time), LAYOUT_AT(hil_loop_stop, y),
    LAYOUT_AT(hil_loop_stop, saturated), LAYOUT_AT(hil_loop_stop, meas),
    LAYOUT_ENUM(HIL_N_IN), LAYOUT_ENUM(HIL_MAX_OUT), LAYOUT_ENUM(HIL_QUEUE),
    LAYOUT_ENUM(STOP_NONE), LAYOUT_ENUM(STOP_SET_REAL), LAYOUT_ENUM(STOP_DO_STEP),
    LAYOUT_ENUM(STOP_GET_REAL), LAYOUT_ENUM(STOP_NOT_FINITE), LAYOUT_ENUM(STOP_TERMINATE),
    LAYOUT_ENUM(STOP_EARLY_RETURN), LAYOUT_ENUM(STOP_QUEUE_FULL),
    LAYOUT_ENUM(STOP_IMPLAUSIBLE),
};
NATIVE_LAYOUT_FUNCTION(hil_loop_layout, LAYOUT)
