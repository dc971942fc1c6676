/* hzd-ndob's controller component for C and C++: the HZD controller u_n and the hybrid NDOB,
 * u = u_n - Pi_d dhat, called every control period with the measured state.
 *
 * Link: -lhzd_ndob_c (target/release/libhzd_ndob_c.so from `cargo build --release -p hzd-ndob-capi`).
 * Coordinates: q, qd in the fixed labelling (the model's coordinates with the first leg in
 * stance, whichever leg is in stance now), N entries; torques: the N-1 motors, same labelling.
 * No call allocates on success; a failing call returns a code and keeps the message for
 * hzd_controller_last_error. No call unwinds into C. See docs/runtime.md.
 *
 * Threads: a controller is NOT thread-safe. Call the functions on one controller from one
 * thread at a time (or guard it with your own mutex); different controllers may be used from
 * different threads at once, as they share nothing. */
#ifndef HZD_NDOB_H
#define HZD_NDOB_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Return codes. */
enum {
    HZD_OK = 0,
    HZD_ERR_NULL = 1,          /* a NULL pointer where one is needed */
    HZD_ERR_SIZE = 2,          /* an array of the wrong length */
    HZD_ERR_NOT_FINITE = 3,    /* NaN or infinity in the state or the time, or in the torques
                                  a state beyond the model's floating-point range gives */
    HZD_ERR_TIME = 4,          /* the time did not increase */
    HZD_ERR_SWITCH_BEHIND = 5, /* a touch-down of a swing foot behind the stance foot */
    HZD_ERR_OTHER = 6          /* anything else (the message says what) */
};

typedef struct hzd_controller hzd_controller;

/* A controller for `model` and `gait` (built-in names, e.g. "rabbit", or file paths) with
 * `options` as TOML text ("" or NULL: the defaults; keys: eps_c, saturate, observer, eps,
 * jump, discretization, impact, hold_max_time, hold_foot_speed, hold_unload_force, switch,
 * switch_height, switch_min_phase, initial_stance, labelling; `observer` and `jump` take the
 * names scenario files take; by default the torques are clamped to the model's limits and the
 * estimate is held through each impact: saturate = true, impact = "hold"; a torque computed
 * beyond 100 x the model's limit is refused with HZD_ERR_OTHER). NULL on error, with the message written
 * to `err` (NUL-terminated, truncated to `err_len`; `err` may be NULL). */
hzd_controller *hzd_controller_new(const char *model, const char *gait, const char *options,
                                   char *err, size_t err_len);

/* N, the number of joints (the state has N entries, the torques N - 1). */
size_t hzd_controller_nq(const hzd_controller *c);

/* One control sample at time t: q, qd (n = N entries each); touchdown nonzero when the swing
 * foot has just touched down; foot_speed, normal_force: 2 entries (first, second leg) or NULL;
 * writes the m = N - 1 torques to u. */
int hzd_controller_step(hzd_controller *c, double t, const double *q, const double *qd,
                        size_t n, int touchdown, const double *foot_speed,
                        const double *normal_force, double *u, size_t m);

/* What the last call did: stance (0 first leg, 1 second), switched, holding, theta, s, and
 * dhat (n = N entries); any output pointer may be NULL. */
int hzd_controller_status(const hzd_controller *c, int *stance, int *switched, int *holding,
                          double *theta, double *s, double *dhat, size_t n);

/* Start afresh (dhat = 0) with leg `stance` (0 or 1) in stance. */
int hzd_controller_reset(hzd_controller *c, int stance);

/* The message of the last failing call on c ("" if none); valid until the next call on c. */
const char *hzd_controller_last_error(const hzd_controller *c);

/* Free a controller (NULL is ignored). */
void hzd_controller_free(hzd_controller *c);

#ifdef __cplusplus
}
#endif

#endif
