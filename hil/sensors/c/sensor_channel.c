/* One sensor compiled; see sensor_channel.h. */
#include "sensor_channel.h"
#include "layout.h"

#include <math.h>

static double next_normal(hil_sensor *s)
{
    return s->i_normal < s->n_normals ? s->normals[s->i_normal++] : NAN;
}

/* SensorChannel._filtered */
static double filtered(hil_sensor *s, double x)
{
    if (!s->has_filter) return x;
    if (!s->started) {
        s->z1 = (s->b1 + s->b2 - s->a1 - s->a2) * x;
        s->z2 = (s->b2 - s->a2) * x;
    }
    const double y = s->b0 * x + s->z1;
    const double z1 = s->b1 * x - s->a1 * y + s->z2;
    s->z2 = s->b2 * x - s->a2 * y;
    s->z1 = z1;
    return y;
}

/* SensorChannel._bias */
static double bias(hil_sensor *s, double t)
{
    if (s->walk_sigma != 0.0) s->walk += s->walk_sigma * next_normal(s);
    return s->bias + s->bias_drift * t + s->walk;
}

/* SensorChannel.read */
double hil_sensor_read(hil_sensor *s, double true_value, double t)
{
    double x = true_value + bias(s, t);
    if (s->noise_sigma != 0.0) x += s->noise_sigma * next_normal(s);
    double y = filtered(s, x);
    const double slope = s->started ? (y - s->last_filtered) / s->h : 0.0;
    s->last_filtered = y;
    s->started = 1;
    if (s->jitter_s != 0.0) y += s->jitter_s * next_normal(s) * slope;
    if (s->has_range && fabs(y) > s->range) {
        y = copysign(s->range, y);
        s->saturated += 1;
    }
    if (s->has_resolution) {
        double steps = nearbyint(y / s->resolution);
        if (steps == 0.0) steps = 0.0;  /* Python's round gives the int 0, never -0 */
        y = steps * s->resolution;
    }
    if (s->has_dropout && t >= s->drop_at && (!s->has_drop_end || t < s->drop_at + s->drop_for))
        return s->dropout_zero ? 0.0 : s->last_reading;
    s->last_reading = y;
    return y;
}

/* The layout hil/sensors/compiled.py checks its ctypes structure against when the library
 * loads: the struct's size and field offsets. */
static const native_layout_entry LAYOUT[] = {
    LAYOUT_SIZE(hil_sensor), LAYOUT_AT(hil_sensor, active),
    LAYOUT_AT(hil_sensor, has_filter), LAYOUT_AT(hil_sensor, has_range),
    LAYOUT_AT(hil_sensor, has_resolution), LAYOUT_AT(hil_sensor, has_dropout),
    LAYOUT_AT(hil_sensor, dropout_zero), LAYOUT_AT(hil_sensor, has_drop_end),
    LAYOUT_AT(hil_sensor, started), LAYOUT_AT(hil_sensor, h),
    LAYOUT_AT(hil_sensor, noise_sigma), LAYOUT_AT(hil_sensor, walk_sigma),
    LAYOUT_AT(hil_sensor, bias), LAYOUT_AT(hil_sensor, bias_drift),
    LAYOUT_AT(hil_sensor, jitter_s), LAYOUT_AT(hil_sensor, resolution),
    LAYOUT_AT(hil_sensor, range), LAYOUT_AT(hil_sensor, b0), LAYOUT_AT(hil_sensor, b1),
    LAYOUT_AT(hil_sensor, b2), LAYOUT_AT(hil_sensor, a1), LAYOUT_AT(hil_sensor, a2),
    LAYOUT_AT(hil_sensor, drop_at), LAYOUT_AT(hil_sensor, drop_for),
    LAYOUT_AT(hil_sensor, walk), LAYOUT_AT(hil_sensor, z1), LAYOUT_AT(hil_sensor, z2),
    LAYOUT_AT(hil_sensor, last_filtered), LAYOUT_AT(hil_sensor, last_reading),
    LAYOUT_AT(hil_sensor, saturated), LAYOUT_AT(hil_sensor, normals),
    LAYOUT_AT(hil_sensor, n_normals), LAYOUT_AT(hil_sensor, i_normal),
};
NATIVE_LAYOUT_FUNCTION(hil_sensor_layout, LAYOUT)
