/*
 * plant-trace [NAME=VALUE]...: the C plant (pendubot_fmu/c/sim/plant.c) stepped at 5 ms with the DAC
 * codes read from stdin (one integer per line, -2048 .. 2047, i.e. code * 5 V / 2048);
 * prints after every step "phi phid psi psid GetA GetB" (%.17g). Used by
 * tests/test_firmware.py to check the C plant against pendubot_fmu/plant.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "plant.h"

int main(int argc, char **argv)
{
    eq21_params p;
    eq21_state x = {0.0, 0.0, 0.0, 0.0};
    long code;
    int i;
    eq21_default_params(&p);
    for (i = 1; i < argc; i++) {
        char name[64];
        const char *eq = strchr(argv[i], '=');
        char *end;
        double v;
        if (!eq || (size_t)(eq - argv[i]) >= sizeof name) {
            fprintf(stderr, "plant-trace: expected NAME=VALUE, got %s\n", argv[i]);
            return 2;
        }
        memcpy(name, argv[i], (size_t)(eq - argv[i]));
        name[eq - argv[i]] = '\0';
        v = strtod(eq + 1, &end);
        if (*end || end == eq + 1 || eq21_set(&p, &x, name, v) != 0) {
            fprintf(stderr, "plant-trace: bad parameter %s\n", argv[i]);
            return 2;
        }
    }
    while (scanf("%ld", &code) == 1) {
        int32_t a, b;
        if (code < -2048 || code > 2047) {
            fprintf(stderr, "plant-trace: DAC code %ld outside -2048 .. 2047\n", code);
            return 2;
        }
        eq21_step(&p, &x, (double)code * 5.0 / 2048, 0.0, 0.005);
        plant_encoder_counts(&x, 14, &a, &b);
        printf("%.17g %.17g %.17g %.17g %ld %ld\n", x.phi, x.phid, x.psi, x.psid, (long)a, (long)b);
    }
    return 0;
}
