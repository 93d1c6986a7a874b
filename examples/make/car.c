/* Mean and covariance of the Dubins car's position after 50 steps, from the exact moment propagator that
   treeringc generates (dubins.h, dubins.c) in central coordinates (the default): the state holds the means
   mean(x) and the central moments C[x^2] = E[(x - E x)^2], ..., so the covariance is read, not subtracted.
   Moments are looked up by name, so the program does not depend on the order TreeRing gives the basis. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "dubins.h"

#define STEPS 50

static size_t moment(const char *name)
{
    for (size_t k = 0; k < DUBINS_N_MOMENTS; ++k) {
        if (strcmp(dubins_moment_names[k], name) == 0) {
            return k;
        }
    }
    fprintf(stderr, "car: the generated basis has no moment %s\n", name);
    exit(EXIT_FAILURE);
}

int main(void)
{
    /* Start at rest at the origin, speed 1, heading 0 (a point: no initial uncertainty). */
    const double start[DUBINS_N_STATES] = {0.0, 0.0, 1.0, 0.0};
    double m[DUBINS_N_MOMENTS];
    dubins_initial_moments(start, m);
    for (int t = 0; t < STEPS; ++t) {
        dubins_step(m, NULL, m);
    }
    printf("mean after %d steps: %.12g %.12g\n", STEPS, m[moment("mean(x)")], m[moment("mean(y)")]);
    printf("covariance: %.12g %.12g %.12g\n", m[moment("C[x^2]")], m[moment("C[x*y]")], m[moment("C[y^2]")]);
    return 0;
}
