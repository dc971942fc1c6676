/* Links hzd-ndob's C ABI and drives RABBIT's controller: reads the orbit's start (q0, qd0, 5
 * numbers each) from argv, steps 200 times at 1 kHz along q0 + qd0 t, prints each call's
 * torques, then exercises the errors; then the same steps with the generalized-momentum
 * observer, the extended-state observer and the Kalman filter. Run by capi/tests/link_from_c.rs. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "hzd_ndob.h"

int main(int argc, char **argv) {
    if (argc != 11) return 90;
    double q0[5], qd0[5];
    for (int i = 0; i < 5; i++) {
        q0[i] = atof(argv[1 + i]);
        qd0[i] = atof(argv[6 + i]);
    }
    char err[256];
    hzd_controller *bad = hzd_controller_new("rabbit", "rabbit", "epss = 1", err, sizeof err);
    if (bad != NULL) return 91;
    printf("options error: %s\n", err);
    hzd_controller *c = hzd_controller_new("rabbit", "rabbit", "observer = \"hybrid\"\neps = 0.1",
                                           err, sizeof err);
    if (c == NULL) {
        printf("new failed: %s\n", err);
        return 92;
    }
    if (hzd_controller_nq(c) != 5) return 93;
    double q[5], u[4], dhat[5];
    for (int k = 0; k < 200; k++) {
        double t = k * 1e-3;
        for (int i = 0; i < 5; i++) q[i] = q0[i] + qd0[i] * t;
        int rc = hzd_controller_step(c, t, q, qd0, 5, 0, NULL, NULL, u, 4);
        if (rc != HZD_OK) {
            printf("step %d failed (%d): %s\n", k, rc, hzd_controller_last_error(c));
            return 94;
        }
        printf("u %.17g %.17g %.17g %.17g\n", u[0], u[1], u[2], u[3]);
    }
    int stance, switched, holding;
    double theta, s;
    if (hzd_controller_status(c, &stance, &switched, &holding, &theta, &s, dhat, 5) != HZD_OK)
        return 95;
    printf("status %d %d %d %.17g %.17g\n", stance, switched, holding, theta, s);
    q[2] = NAN;
    int rc = hzd_controller_step(c, 1.0, q, qd0, 5, 0, NULL, NULL, u, 4);
    printf("nan %d %s\n", rc, hzd_controller_last_error(c));
    rc = hzd_controller_step(c, 1.0, q0, qd0, 4, 0, NULL, NULL, u, 4);
    printf("size %d %s\n", rc, hzd_controller_last_error(c));
    rc = hzd_controller_step(c, 1.0, q0, qd0, 5, 1, NULL, NULL, u, 4);
    printf("behind %d %s\n", rc, hzd_controller_last_error(c));
    rc = hzd_controller_step(NULL, 1.0, q0, qd0, 5, 0, NULL, NULL, u, 4);
    printf("null %d\n", rc);
    hzd_controller_free(c);
    hzd_controller_free(NULL);
    /* The generalized-momentum, extended-state, Kalman and extended Kalman observers, by name
     * (rows "m ", "e ", "k ", "x "). */
    const char *others[4] = {"observer = \"momentum\"\neps = 0.1\nreset = true",
                             "observer = \"eso\"\neps = 0.1\nat_impact = \"hold\"",
                             "observer = \"kalman\"\neps = 0.1\nprior = 10.0",
                             "observer = \"ekf\"\neps = 0.1\nqd_noise = 1e-3"};
    const char tags[4] = {'m', 'e', 'k', 'x'};
    for (int o = 0; o < 4; o++) {
        hzd_controller *mc = hzd_controller_new("rabbit", "rabbit", others[o], err, sizeof err);
        if (mc == NULL) {
            printf("%c new failed: %s\n", tags[o], err);
            return 96;
        }
        for (int k = 0; k < 200; k++) {
            double t = k * 1e-3;
            for (int i = 0; i < 5; i++) q[i] = q0[i] + qd0[i] * t;
            if (hzd_controller_step(mc, t, q, qd0, 5, 0, NULL, NULL, u, 4) != HZD_OK) return 97;
            printf("%c %.17g %.17g %.17g %.17g\n", tags[o], u[0], u[1], u[2], u[3]);
        }
        hzd_controller_free(mc);
    }
    return 0;
}
