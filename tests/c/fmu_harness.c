/* Drives an FMU's C sources (compiled in, with the sanitizers) through FMI 2 or FMI 3
 * (-DFMI_VERSION=2|3): Model Exchange by explicit Euler steps with every getter after
 * each completed step, until the dead-centre event or the end; refused calls (an
 * unknown value reference, a fixed parameter after initialization); reset; then
 * Co-Simulation to the end or the stop. Arguments: the token, the number of value
 * references, the number of states, the number of event indicators, a fixed
 * parameter's value reference, and the value references of the inputs (the first two
 * set to INPUT_VALUE in both runs, the rest left at 0). Prints "ok" and exits 0 when
 * every call answered as expected. */

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAX_VR 4096
#define MAX_X 64
#define MAX_INPUTS 2
#define INPUT_VALUE 0.25

static unsigned input_vr[MAX_INPUTS];
static double input_value[MAX_INPUTS] = {INPUT_VALUE, -INPUT_VALUE};
static size_t n_inputs = 0;

static int failures = 0;

#define CHECK(cond) do { if (!(cond)) { fprintf(stderr, "line %d: %s\n", __LINE__, #cond); ++failures; } } while (0)

#if FMI_VERSION == 2
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env; (void)name; (void)status; (void)category; (void)message;
}

static int run(const char *token, unsigned nvr, size_t nx, size_t nz, unsigned fixed_vr)
{
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2ValueReference vrs[MAX_VR];
    double values[MAX_VR], x[MAX_X], dx[MAX_X], z[4] = {1.0, 1.0, 1.0, 1.0};
    fmi2EventInfo info;
    fmi2Boolean enter, stop = fmi2False, terminated = fmi2False;
    fmi2Component c;
    double t = 0.0, h = 1e-5;
    unsigned i;
    int step;
    for (i = 0; i < nvr; ++i) vrs[i] = i;
    CHECK(fmi2Instantiate("me", fmi2ModelExchange, "{wrong}", "", &cb, fmi2False, fmi2True) == NULL);
    c = fmi2Instantiate("me", fmi2ModelExchange, token, "", &cb, fmi2False, fmi2True);
    CHECK(c != NULL);
    CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK);
    CHECK(fmi2EnterInitializationMode(c) == fmi2OK);
    CHECK(fmi2GetReal(c, vrs, nvr, values) == fmi2OK);
    CHECK(fmi2ExitInitializationMode(c) == fmi2OK);
    CHECK(fmi2NewDiscreteStates(c, &info) == fmi2OK && !info.terminateSimulation);
    CHECK(fmi2EnterContinuousTimeMode(c) == fmi2OK);
    CHECK(fmi2SetReal(c, input_vr, n_inputs, input_value) == fmi2OK);
    for (step = 0; step < 20000 && !stop; ++step) {
        CHECK(fmi2GetContinuousStates(c, x, nx) == fmi2OK);
        CHECK(fmi2GetDerivatives(c, dx, nx) == fmi2OK);
        for (i = 0; i < nx; ++i) x[i] += h * dx[i];
        t += h;
        CHECK(fmi2SetTime(c, t) == fmi2OK);
        CHECK(fmi2SetContinuousStates(c, x, nx) == fmi2OK);
        CHECK(fmi2GetEventIndicators(c, z, nz) == fmi2OK);
        if (nz > 0 && z[0] <= 0.0) {
            break;
        }
        CHECK(fmi2CompletedIntegratorStep(c, fmi2True, &enter, &stop) == fmi2OK);
        CHECK(fmi2GetReal(c, vrs, nvr, values) == fmi2OK);
        for (i = 0; i < nvr; ++i) CHECK(isfinite(values[i]));
    }
    vrs[0] = nvr;
    CHECK(fmi2GetReal(c, vrs, 1, values) == fmi2Error);
    vrs[0] = fixed_vr;
    CHECK(fmi2SetReal(c, vrs, 1, values) == fmi2Error);
    vrs[0] = 0;
    CHECK(fmi2GetFMUstate(c, NULL) == fmi2Error);
    CHECK(fmi2Reset(c) == fmi2OK);
    fmi2FreeInstance(c);

    c = fmi2Instantiate("cs", fmi2CoSimulation, token, "", &cb, fmi2False, fmi2False);
    CHECK(c != NULL);
    CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK);
    CHECK(fmi2EnterInitializationMode(c) == fmi2OK);
    CHECK(fmi2ExitInitializationMode(c) == fmi2OK);
    CHECK(fmi2SetReal(c, input_vr, n_inputs, input_value) == fmi2OK);
    for (step = 0; step < 50; ++step) {
        fmi2Status st = fmi2DoStep(c, 1e-3 * step, 1e-3, fmi2True);
        CHECK(st == fmi2OK || st == fmi2Discard);
        if (st == fmi2Discard) {
            CHECK(fmi2GetBooleanStatus(c, fmi2Terminated, &terminated) == fmi2OK && terminated);
            CHECK(fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &t) == fmi2OK && t <= 1e-3 * (step + 1));
            break;
        }
        CHECK(fmi2GetReal(c, vrs, nvr, values) == fmi2OK);
    }
    CHECK(fmi2Terminate(c) == fmi2OK);
    fmi2FreeInstance(c);
    return failures;
}

#else
#include "fmi3Functions.h"

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    (void)env; (void)status; (void)category; (void)message;
}

static int run(const char *token, unsigned nvr, size_t nx, size_t nz, unsigned fixed_vr)
{
    fmi3ValueReference vrs[MAX_VR];
    double values[MAX_VR], x[MAX_X], dx[MAX_X], z[4] = {1.0, 1.0, 1.0, 1.0}, last = 0.0, next;
    fmi3Boolean enter, stop = fmi3False, a, b, d, e, f, g;
    fmi3Instance c;
    double t = 0.0, h = 1e-5;
    unsigned i;
    int step;
    size_t n;
    for (i = 0; i < nvr; ++i) vrs[i] = i;
    CHECK(fmi3InstantiateModelExchange("me", "{wrong}", "", fmi3False, fmi3True, NULL, logger) == NULL);
    c = fmi3InstantiateModelExchange("me", token, "", fmi3False, fmi3True, NULL, logger);
    CHECK(c != NULL);
    CHECK(fmi3GetNumberOfContinuousStates(c, &n) == fmi3OK && n == nx);
    CHECK(fmi3GetNumberOfEventIndicators(c, &n) == fmi3OK && n == nz);
    CHECK(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) == fmi3OK);
    CHECK(fmi3GetFloat64(c, vrs, nvr, values, nvr) == fmi3OK);
    CHECK(fmi3ExitInitializationMode(c) == fmi3OK);
    CHECK(fmi3UpdateDiscreteStates(c, &a, &b, &d, &e, &f, &next) == fmi3OK && !b);
    CHECK(fmi3EnterContinuousTimeMode(c) == fmi3OK);
    CHECK(fmi3SetFloat64(c, input_vr, n_inputs, input_value, n_inputs) == fmi3OK);
    for (step = 0; step < 20000 && !stop; ++step) {
        CHECK(fmi3GetContinuousStates(c, x, nx) == fmi3OK);
        CHECK(fmi3GetContinuousStateDerivatives(c, dx, nx) == fmi3OK);
        for (i = 0; i < nx; ++i) x[i] += h * dx[i];
        t += h;
        CHECK(fmi3SetTime(c, t) == fmi3OK);
        CHECK(fmi3SetContinuousStates(c, x, nx) == fmi3OK);
        CHECK(fmi3GetEventIndicators(c, z, nz) == fmi3OK);
        if (nz > 0 && z[0] <= 0.0) {
            break;
        }
        CHECK(fmi3CompletedIntegratorStep(c, fmi3True, &enter, &stop) == fmi3OK);
        CHECK(fmi3GetFloat64(c, vrs, nvr, values, nvr) == fmi3OK);
        for (i = 0; i < nvr; ++i) CHECK(isfinite(values[i]));
    }
    vrs[0] = nvr;
    CHECK(fmi3GetFloat64(c, vrs, 1, values, 1) == fmi3Error);
    vrs[0] = fixed_vr;
    CHECK(fmi3SetFloat64(c, vrs, 1, values, 1) == fmi3Error);
    vrs[0] = 0;
    CHECK(fmi3GetInt32(c, vrs, 0, NULL, 0) == fmi3OK);
    CHECK(fmi3Reset(c) == fmi3OK);
    fmi3FreeInstance(c);

    c = fmi3InstantiateCoSimulation("cs", token, "", fmi3False, fmi3False, fmi3False, fmi3True, NULL, 0, NULL,
                                    logger, NULL);
    CHECK(c != NULL);
    CHECK(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) == fmi3OK);
    CHECK(fmi3ExitInitializationMode(c) == fmi3OK);
    CHECK(fmi3SetFloat64(c, input_vr, n_inputs, input_value, n_inputs) == fmi3OK);
    for (step = 0; step < 50; ++step) {
        CHECK(fmi3DoStep(c, 1e-3 * step, 1e-3, fmi3True, &a, &stop, &g, &last) == fmi3OK);
        if (stop) {
            CHECK(g && last <= 1e-3 * (step + 1));
            break;
        }
        CHECK(fmi3GetFloat64(c, vrs, nvr, values, nvr) == fmi3OK);
    }
    CHECK(fmi3Terminate(c) == fmi3OK);
    fmi3FreeInstance(c);
    return failures;
}
#endif

int main(int argc, char **argv)
{
    int k;
    if (argc < 6) {
        fprintf(stderr, "usage: %s TOKEN NVR NX NZ FIXED_VR [INPUT_VR...]\n", argv[0]);
        return 2;
    }
    for (k = 6; k < argc && n_inputs < MAX_INPUTS; ++k) {
        input_vr[n_inputs++] = (unsigned)atoi(argv[k]);
    }
    if (run(argv[1], (unsigned)atoi(argv[2]), (size_t)atoi(argv[3]), (size_t)atoi(argv[4]),
            (unsigned)atoi(argv[5])) != 0) {
        return 1;
    }
    printf("ok\n");
    return 0;
}
