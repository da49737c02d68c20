/* The layout table of a C helper: its struct sizes, field offsets and enum values by name,
 * which native_lib.read_layout reads and native_lib.check_layout compares with the ctypes
 * structures when the library loads. load_library puts this directory on every helper's
 * include path.
 *
 *     static const native_layout_entry LAYOUT[] = {LAYOUT_SIZE(my_struct),
 *         LAYOUT_AT(my_struct, field), LAYOUT_ENUM(MY_VALUE)};
 *     NATIVE_LAYOUT_FUNCTION(my_layout, LAYOUT)
 */
#ifndef NATIVE_LAYOUT_H
#define NATIVE_LAYOUT_H

#include <stddef.h>
#include <stdint.h>

typedef struct {
    const char *name;
    int64_t value;
} native_layout_entry;

#define LAYOUT_SIZE(T) {"sizeof " #T, (int64_t)sizeof(T)}
#define LAYOUT_AT(T, f) {#T "." #f, (int64_t)offsetof(T, f)}
#define LAYOUT_ENUM(E) {#E, (int64_t)(E)}

/* `const char *function(int64_t i, int64_t *value)`: entry i of `table`, its name (NULL past
 * the end) and its value in *value. */
#define NATIVE_LAYOUT_FUNCTION(function, table)                               \
    const char *function(int64_t i, int64_t *value)                           \
    {                                                                         \
        if (i < 0 || i >= (int64_t)(sizeof table / sizeof table[0])) return NULL; \
        *value = table[i].value;                                              \
        return table[i].name;                                                 \
    }

#endif
