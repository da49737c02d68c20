/* One sensor compiled: hil/sensors/channel.py (SensorChannel.read) operation for operation,
 * so that it gives the same readings bit for bit (tests/hil/test_compiled_loop.py). The
 * Python class stays the definition; change both or neither. Units: those of the signal. */
#ifndef SENSOR_CHANNEL_H
#define SENSOR_CHANNEL_H

#include <stdint.h>

typedef struct {
    int32_t active;        /* 0: the true value passes (a perfect sensor) */
    int32_t has_filter, has_range, has_resolution, has_dropout, dropout_zero, has_drop_end;
    int32_t started;
    double h, noise_sigma, walk_sigma, bias, bias_drift, jitter_s, resolution, range;
    double b0, b1, b2, a1, a2;           /* the anti-alias biquad (a0 = 1) */
    double drop_at, drop_for;            /* the dropout: from drop_at [s] for drop_for [s] */
    double walk, z1, z2, last_filtered, last_reading;
    int64_t saturated;                   /* readings beyond the range */
    const double *normals;               /* the channel's standard normal deviates, in order */
    int64_t n_normals, i_normal;         /* how many there are, the next one */
} hil_sensor;

/* The reading at t [s] of a sensor whose true input is x; a sensor out of deviates reads
 * NaN (the caller gives enough). */
double hil_sensor_read(hil_sensor *s, double true_value, double t);

/* Entry i of the struct layout (NULL past the end), for the ctypes side. */
const char *hil_sensor_layout(int64_t i, int64_t *value);

#endif
