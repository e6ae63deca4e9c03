/* C harness for ecam's FMUs: calls the FMU through the FMI 2.0 function types (fmi2Functions.h
 * declares every function with its official type, so the calls are checked by the compiler,
 * and all 34 are taken as typed function pointers, so a missing one fails the link).
 *
 *   harness robust <controller GUID> <vehicle GUID> <resources URI>
 *   harness bench  <controller GUID> <vehicle GUID> <resources URI> <repetitions>
 *   harness states <controller GUID> <vehicle GUID> <resources URI>
 *
 * Built by tests/python/test_fmu.py with `cc -Wall -Wextra -Werror`, linked against the FMU's
 * shared library, with vr.h (value references by name, generated from modelDescription.xml).
 * robust: every illegal call order and bad argument, checking the returned status; prints
 * "ok <n> checks" and exits 0 when every check passed.
 * vr.h names the value references VC_<name> (controller) and VV_<name> (vehicle), dots as _.
 * bench: Case I closed loop (controller + ego vehicle + obstacle vehicle); prints the time of
 * one controller step through the FMU (set inputs, doStep, get outputs).
 * states: FMU states taken from a stepped controller and vehicle and never freed by
 * fmi2FreeFMUstate: fmi2FreeInstance must free them (run under valgrind by test_fmu.py).
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"
#include "vr.h"

static int n_log = 0;
static int n_fail = 0;
static int n_checks = 0;
static int verbose = 0;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category, fmi2String message, ...) {
    char buf[4096];
    va_list ap;
    (void)env;
    va_start(ap, message);
    vsnprintf(buf, sizeof buf, message, ap);
    va_end(ap);
    n_log++;
    if (verbose) fprintf(stderr, "  [%s|%d|%s] %s\n", name ? name : "(null)", (int)status, category ? category : "", buf);
}

static const fmi2CallbackFunctions callbacks = {logger, NULL, NULL, NULL, NULL};
static const fmi2CallbackFunctions no_logger = {NULL, NULL, NULL, NULL, NULL};

#define CHECK(what, got, want)                                                                 \
    do {                                                                                       \
        int g_ = (int)(got), w_ = (int)(want);                                                 \
        n_checks++;                                                                            \
        if (g_ != w_) {                                                                        \
            n_fail++;                                                                          \
            fprintf(stderr, "FAIL %s:%d %s: got %d, want %d\n", __FILE__, __LINE__, what, g_, w_); \
        }                                                                                      \
    } while (0)

#define CHECK_TRUE(what, cond) CHECK(what, !!(cond), 1)

/* all 34, as typed pointers */
struct api {
    fmi2GetTypesPlatformTYPE* getTypesPlatform;
    fmi2GetVersionTYPE* getVersion;
    fmi2SetDebugLoggingTYPE* setDebugLogging;
    fmi2InstantiateTYPE* instantiate;
    fmi2FreeInstanceTYPE* freeInstance;
    fmi2SetupExperimentTYPE* setupExperiment;
    fmi2EnterInitializationModeTYPE* enterInitializationMode;
    fmi2ExitInitializationModeTYPE* exitInitializationMode;
    fmi2TerminateTYPE* terminate;
    fmi2ResetTYPE* reset;
    fmi2GetRealTYPE* getReal;
    fmi2GetIntegerTYPE* getInteger;
    fmi2GetBooleanTYPE* getBoolean;
    fmi2GetStringTYPE* getString;
    fmi2SetRealTYPE* setReal;
    fmi2SetIntegerTYPE* setInteger;
    fmi2SetBooleanTYPE* setBoolean;
    fmi2SetStringTYPE* setString;
    fmi2GetFMUstateTYPE* getFMUstate;
    fmi2SetFMUstateTYPE* setFMUstate;
    fmi2FreeFMUstateTYPE* freeFMUstate;
    fmi2SerializedFMUstateSizeTYPE* serializedFMUstateSize;
    fmi2SerializeFMUstateTYPE* serializeFMUstate;
    fmi2DeSerializeFMUstateTYPE* deSerializeFMUstate;
    fmi2GetDirectionalDerivativeTYPE* getDirectionalDerivative;
    fmi2SetRealInputDerivativesTYPE* setRealInputDerivatives;
    fmi2GetRealOutputDerivativesTYPE* getRealOutputDerivatives;
    fmi2DoStepTYPE* doStep;
    fmi2CancelStepTYPE* cancelStep;
    fmi2GetStatusTYPE* getStatus;
    fmi2GetRealStatusTYPE* getRealStatus;
    fmi2GetIntegerStatusTYPE* getIntegerStatus;
    fmi2GetBooleanStatusTYPE* getBooleanStatus;
    fmi2GetStringStatusTYPE* getStringStatus;
};

static const struct api F = {
    fmi2GetTypesPlatform, fmi2GetVersion, fmi2SetDebugLogging, fmi2Instantiate, fmi2FreeInstance,
    fmi2SetupExperiment, fmi2EnterInitializationMode, fmi2ExitInitializationMode, fmi2Terminate, fmi2Reset,
    fmi2GetReal, fmi2GetInteger, fmi2GetBoolean, fmi2GetString, fmi2SetReal, fmi2SetInteger, fmi2SetBoolean,
    fmi2SetString, fmi2GetFMUstate, fmi2SetFMUstate, fmi2FreeFMUstate, fmi2SerializedFMUstateSize,
    fmi2SerializeFMUstate, fmi2DeSerializeFMUstate, fmi2GetDirectionalDerivative, fmi2SetRealInputDerivatives,
    fmi2GetRealOutputDerivatives, fmi2DoStep, fmi2CancelStep, fmi2GetStatus, fmi2GetRealStatus,
    fmi2GetIntegerStatus, fmi2GetBooleanStatus, fmi2GetStringStatus,
};

static const char *CG, *VG, *RES;

static fmi2Component new_vehicle(void) { return F.instantiate("veh", fmi2CoSimulation, VG, RES, &callbacks, fmi2False, fmi2False); }
static fmi2Component new_controller(void) { return F.instantiate("ctrl", fmi2CoSimulation, CG, RES, &callbacks, fmi2False, fmi2False); }

static fmi2Status init(fmi2Component c) {
    fmi2Status s = F.setupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    if (s != fmi2OK) return s;
    s = F.enterInitializationMode(c);
    if (s != fmi2OK) return s;
    return F.exitInitializationMode(c);
}

/* Case I controller parameters and initial inputs */
static void setup_case_i(fmi2Component c) {
    const fmi2ValueReference sv[] = {VC_road_file};
    const fmi2String road[] = {"highway-3lane/road.toml"};
    const fmi2ValueReference bv[] = {VC_obs0_active};
    const fmi2Boolean on[] = {fmi2True};
    const fmi2ValueReference rv[] = {VC_obs0_r_in, VC_obs0_a_in};
    const fmi2Real ra[] = {-1.5707963267948966, 3.0};
    CHECK("setString road_file", F.setString(c, sv, 1, road), fmi2OK);
    CHECK("setBoolean obs0.active", F.setBoolean(c, bv, 1, on), fmi2OK);
    CHECK("setReal obs0 inputs", F.setReal(c, rv, 2, ra), fmi2OK);
}

static void robust(void) {
    fmi2Component c;
    fmi2Real x[4] = {0};
    fmi2Integer iv[2] = {0};
    fmi2Boolean bv[2] = {0};
    fmi2String sv[2] = {0};
    fmi2Status st;
    const fmi2ValueReference vx[] = {VV_x_X};
    const fmi2ValueReference vu[] = {VV_u_a};
    const fmi2ValueReference bad[] = {999999};
    int logs;

    CHECK_TRUE("types platform", strcmp(F.getTypesPlatform(), fmi2TypesPlatform) == 0);
    CHECK_TRUE("version", strcmp(F.getVersion(), "2.0") == 0);

    /* instantiation */
    logs = n_log;
    CHECK_TRUE("NULL callbacks", F.instantiate("a", fmi2CoSimulation, VG, RES, NULL, 0, 0) == NULL);
    CHECK_TRUE("NULL name", F.instantiate(NULL, fmi2CoSimulation, VG, RES, &callbacks, 0, 0) == NULL);
    CHECK_TRUE("empty name", F.instantiate("", fmi2CoSimulation, VG, RES, &callbacks, 0, 0) == NULL);
    CHECK_TRUE("NULL GUID", F.instantiate("a", fmi2CoSimulation, NULL, RES, &callbacks, 0, 0) == NULL);
    CHECK_TRUE("wrong GUID", F.instantiate("a", fmi2CoSimulation, "{00000000-0000-0000-0000-000000000000}", RES, &callbacks, 0, 0) == NULL);
    CHECK_TRUE("ModelExchange", F.instantiate("a", fmi2ModelExchange, VG, RES, &callbacks, 0, 0) == NULL);
    CHECK_TRUE("bad fmuType", F.instantiate("a", (fmi2Type)7, VG, RES, &callbacks, 0, 0) == NULL);
    CHECK_TRUE("http resources", F.instantiate("a", fmi2CoSimulation, VG, "http://example.invalid/r", &callbacks, 0, 0) == NULL);
    CHECK_TRUE("each failure was logged", n_log - logs >= 7);
    c = F.instantiate("no logger", fmi2CoSimulation, VG, NULL, &no_logger, 0, 0);
    CHECK_TRUE("no logger, NULL resources", c != NULL);
    CHECK("doStep, no logger", F.doStep(c, 0.0, 0.1, fmi2True), fmi2Error);
    F.freeInstance(c);
    c = F.instantiate("%s%s%n%d name", fmi2CoSimulation, CG, RES, &callbacks, fmi2False, fmi2True);
    CHECK_TRUE("name with % signs", c != NULL);
    {
        const fmi2ValueReference r[] = {VC_road_file};
        const fmi2String v[] = {"%s%n%s/nonexistent%d.toml"};
        CHECK("setString road with %", F.setString(c, r, 1, v), fmi2OK);
        CHECK("missing road file", init(c), fmi2Error);
    }
    F.freeInstance(c);

    /* NULL component */
    CHECK("NULL c doStep", F.doStep(NULL, 0, 1, 0), fmi2Error);
    CHECK("NULL c getReal", F.getReal(NULL, vx, 1, x), fmi2Error);
    CHECK("NULL c setReal", F.setReal(NULL, vx, 1, x), fmi2Error);
    CHECK("NULL c setup", F.setupExperiment(NULL, 0, 0, 0, 0, 0), fmi2Error);
    CHECK("NULL c enter", F.enterInitializationMode(NULL), fmi2Error);
    CHECK("NULL c exit", F.exitInitializationMode(NULL), fmi2Error);
    CHECK("NULL c terminate", F.terminate(NULL), fmi2Error);
    CHECK("NULL c reset", F.reset(NULL), fmi2Error);
    CHECK("NULL c cancel", F.cancelStep(NULL), fmi2Error);
    CHECK("NULL c getFMUstate", F.getFMUstate(NULL, NULL), fmi2Error);
    CHECK("NULL c status", F.getStatus(NULL, fmi2DoStepStatus, &st), fmi2Error);
    CHECK("NULL c debug logging", F.setDebugLogging(NULL, fmi2True, 0, NULL), fmi2Error);
    F.freeInstance(NULL);

    /* illegal call sequences (each on a fresh instance: after fmi2Error it is Terminated) */
    c = new_vehicle();
    CHECK("get in Instantiated", F.getReal(c, vx, 1, x), fmi2Error);
    CHECK("reset after error", F.reset(c), fmi2OK);
    CHECK("doStep before init", F.doStep(c, 0.0, 0.1, fmi2True), fmi2Error);
    CHECK("reset", F.reset(c), fmi2OK);
    CHECK("exit init in Instantiated", F.exitInitializationMode(c), fmi2Error);
    CHECK("reset", F.reset(c), fmi2OK);
    CHECK("terminate in Instantiated", F.terminate(c), fmi2Error);
    CHECK("reset", F.reset(c), fmi2OK);
    CHECK("cancelStep (synchronous)", F.cancelStep(c), fmi2Error);
    CHECK("reset", F.reset(c), fmi2OK);
    CHECK("status in Instantiated", F.getBooleanStatus(c, fmi2Terminated, bv), fmi2Error);
    CHECK("reset", F.reset(c), fmi2OK);
    CHECK("setup", F.setupExperiment(c, fmi2False, 0, 0, fmi2False, 0), fmi2OK);
    CHECK("enter", F.enterInitializationMode(c), fmi2OK);
    CHECK("enter twice", F.enterInitializationMode(c), fmi2Error);
    CHECK("doStep after error", F.doStep(c, 0.0, 0.1, fmi2True), fmi2Error);
    CHECK("get in Terminated works", F.getReal(c, vx, 1, x), fmi2OK);
    CHECK("set in Terminated", F.setReal(c, vu, 1, x), fmi2Error);
    CHECK("reset", F.reset(c), fmi2OK);
    CHECK("init after reset", init(c), fmi2OK);
    CHECK("setup after init", F.setupExperiment(c, fmi2False, 0, 0, fmi2False, 0), fmi2Error);
    F.freeInstance(c);

    /* bad arguments */
    c = new_vehicle();
    CHECK("unknown vr set", F.setReal(c, bad, 1, x), fmi2Error);
    F.freeInstance(c);
    c = new_vehicle();
    CHECK("NULL vr with nvr > 0", F.setReal(c, NULL, 1, x), fmi2Error);
    F.freeInstance(c);
    c = new_vehicle();
    CHECK("NULL value with nvr > 0", F.setReal(c, vu, 1, NULL), fmi2Error);
    F.freeInstance(c);
    c = new_vehicle();
    CHECK("nvr = 0 with NULLs", F.setReal(c, NULL, 0, NULL), fmi2OK);
    x[0] = NAN;
    CHECK("NaN input", F.setReal(c, vu, 1, x), fmi2Error);
    F.freeInstance(c);
    c = new_vehicle();
    x[0] = INFINITY;
    CHECK("inf input", F.setReal(c, vu, 1, x), fmi2Error);
    F.freeInstance(c);
    c = new_vehicle();
    x[0] = 1.0;
    CHECK("set an output", F.setReal(c, vx, 1, x), fmi2Error);
    F.freeInstance(c);
    c = new_vehicle();
    CHECK("vr of the wrong type", F.setInteger(c, vx, 1, iv), fmi2Error);
    F.freeInstance(c);
    c = new_vehicle();
    {
        const fmi2ValueReference m[] = {VV_model};
        iv[0] = 5;
        CHECK("model out of range", F.setInteger(c, m, 1, iv), fmi2Error);
    }
    F.freeInstance(c);
    c = new_controller();
    {
        const fmi2ValueReference r[] = {VC_road_file};
        const fmi2String v[] = {NULL};
        CHECK("NULL string", F.setString(c, r, 1, v), fmi2Error);
    }
    F.freeInstance(c);
    c = new_vehicle();
    CHECK("unknown log category", F.setDebugLogging(c, fmi2True, 1, (const fmi2String[]){"nope"}), fmi2Error);
    F.freeInstance(c);
    c = new_vehicle();
    CHECK("log category", F.setDebugLogging(c, fmi2True, 1, (const fmi2String[]){"logAll"}), fmi2OK);
    CHECK("setup stop < start", F.setupExperiment(c, fmi2False, 0, 1.0, fmi2True, 0.5), fmi2Error);
    F.freeInstance(c);

    /* steps */
    c = new_vehicle();
    CHECK("init", init(c), fmi2OK);
    CHECK("step size 0", F.doStep(c, 0.0, 0.0, fmi2True), fmi2Error);
    F.freeInstance(c);
    c = new_vehicle();
    CHECK("init", init(c), fmi2OK);
    CHECK("step size < 0", F.doStep(c, 0.0, -0.1, fmi2True), fmi2Error);
    F.freeInstance(c);
    c = new_vehicle();
    CHECK("init", init(c), fmi2OK);
    CHECK("step NaN", F.doStep(c, 0.0, NAN, fmi2True), fmi2Error);
    F.freeInstance(c);
    c = new_vehicle();
    CHECK("init", init(c), fmi2OK);
    CHECK("step", F.doStep(c, 0.0, 0.1, fmi2True), fmi2OK);
    CHECK("communication point mismatch", F.doStep(c, 0.3, 0.1, fmi2True), fmi2Error);
    F.freeInstance(c);
    c = new_vehicle();
    CHECK("init", init(c), fmi2OK);
    CHECK("step", F.doStep(c, 0.0, 0.1, fmi2True), fmi2OK);
    {
        const fmi2ValueReference p[] = {VV_x0_X};
        CHECK("fixed parameter after init", F.setReal(c, p, 1, x), fmi2Error);
    }
    F.freeInstance(c);
    c = new_vehicle();
    CHECK("init", init(c), fmi2OK);
    CHECK("doStep status: Discard", F.getStatus(c, fmi2DoStepStatus, &st), fmi2Discard);
    CHECK("pending status: Discard", F.getStatus(c, fmi2PendingStatus, &st), fmi2Discard);
    CHECK("integer status: Discard", F.getIntegerStatus(c, fmi2DoStepStatus, iv), fmi2Discard);
    CHECK("string status: Discard", F.getStringStatus(c, fmi2DoStepStatus, sv), fmi2Discard);
    CHECK("terminated status", F.getBooleanStatus(c, fmi2Terminated, bv), fmi2OK);
    CHECK("not terminated", bv[0], fmi2False);
    CHECK("last successful time", F.getRealStatus(c, fmi2LastSuccessfulTime, x), fmi2OK);
    CHECK("directional derivative", F.getDirectionalDerivative(c, vx, 1, vu, 1, x, x), fmi2Error);
    F.freeInstance(c);
    c = new_vehicle();
    CHECK("init", init(c), fmi2OK);
    CHECK("input derivatives", F.setRealInputDerivatives(c, vu, 1, iv, x), fmi2Error);
    F.freeInstance(c);
    c = new_vehicle();
    CHECK("init", init(c), fmi2OK);
    CHECK("output derivatives", F.getRealOutputDerivatives(c, vx, 1, iv, x), fmi2Error);
    F.freeInstance(c);
    c = new_vehicle();
    CHECK("init", init(c), fmi2OK);
    CHECK("terminate", F.terminate(c), fmi2OK);
    CHECK("doStep after terminate", F.doStep(c, 0.0, 0.1, fmi2True), fmi2Error);
    CHECK("terminate twice", F.terminate(c), fmi2Error);
    F.freeInstance(c);

    /* FMU state */
    {
        fmi2FMUstate s = NULL, s2 = NULL;
        size_t n = 0;
        fmi2Byte* buf;
        fmi2Real a[1], b[1];
        const fmi2ValueReference ua[] = {VV_u_a};
        const fmi2Real one[] = {1.0};
        c = new_vehicle();
        CHECK("init", init(c), fmi2OK);
        CHECK("set u.a", F.setReal(c, ua, 1, one), fmi2OK);
        CHECK("step", F.doStep(c, 0.0, 0.1, fmi2True), fmi2OK);
        CHECK("get state NULL", F.getFMUstate(c, NULL), fmi2Error);
        F.freeInstance(c);
        c = new_vehicle();
        CHECK("init", init(c), fmi2OK);
        CHECK("set u.a", F.setReal(c, ua, 1, one), fmi2OK);
        CHECK("step", F.doStep(c, 0.0, 0.1, fmi2True), fmi2OK);
        CHECK("get state", F.getFMUstate(c, &s), fmi2OK);
        CHECK("size", F.serializedFMUstateSize(c, s, &n), fmi2OK);
        buf = malloc(n);
        CHECK("serialize", F.serializeFMUstate(c, s, buf, n), fmi2OK);
        CHECK("serialize: buffer too small", F.serializeFMUstate(c, s, buf, n - 1), fmi2Error);
        F.freeInstance(c);
        c = new_vehicle();
        CHECK("init", init(c), fmi2OK);
        CHECK("step", F.doStep(c, 0.0, 0.1, fmi2True), fmi2OK);
        CHECK("step", F.doStep(c, 0.1, 0.1, fmi2True), fmi2OK);
        CHECK("get state", F.getFMUstate(c, &s), fmi2OK);
        CHECK("get state again (reuse)", F.getFMUstate(c, &s), fmi2OK);
        CHECK("deserialize", F.deSerializeFMUstate(c, buf, n, &s2), fmi2OK);
        CHECK("set deserialized", F.setFMUstate(c, s2), fmi2OK);
        CHECK("step", F.doStep(c, 0.1, 0.1, fmi2True), fmi2OK);
        CHECK("get", F.getReal(c, vx, 1, a), fmi2OK);
        CHECK("set deserialized again", F.setFMUstate(c, s2), fmi2OK);
        CHECK("step", F.doStep(c, 0.1, 0.1, fmi2True), fmi2OK);
        CHECK("get", F.getReal(c, vx, 1, b), fmi2OK);
        CHECK_TRUE("same result after restore", a[0] == b[0] && a[0] > 0.0);
        CHECK("free state", F.freeFMUstate(c, &s), fmi2OK);
        CHECK_TRUE("state pointer cleared", s == NULL);
        CHECK("free NULL state", F.freeFMUstate(c, &s), fmi2OK);
        CHECK("free state 2", F.freeFMUstate(c, &s2), fmi2OK);
        buf[0] = 'X';
        CHECK("deserialize garbage", F.deSerializeFMUstate(c, buf, n, &s2), fmi2Error);
        F.freeInstance(c);
        c = new_vehicle();
        CHECK("deserialize truncated", F.deSerializeFMUstate(c, buf, 5, &s2), fmi2Error);
        F.freeInstance(c);
        c = new_vehicle();
        CHECK("set NULL state", F.setFMUstate(c, NULL), fmi2Error);
        F.freeInstance(c);
        free(buf);
    }

    /* controller: NaN obstacle, illegal step */
    c = new_controller();
    setup_case_i(c);
    {
        const fmi2ValueReference r[] = {VC_obs0_X};
        x[0] = NAN;
        CHECK("NaN obstacle", F.setReal(c, r, 1, x), fmi2Error);
    }
    F.freeInstance(c);
    c = new_controller();
    setup_case_i(c);
    CHECK("get string in Instantiated", F.getString(c, (const fmi2ValueReference[]){VC_road_file}, 1, sv), fmi2Error);
    F.freeInstance(c);
    c = new_controller();
    setup_case_i(c);
    CHECK("init controller", init(c), fmi2OK);
    CHECK("get string", F.getString(c, (const fmi2ValueReference[]){VC_road_file}, 1, sv), fmi2OK);
    CHECK_TRUE("road_file value", sv[0] && strcmp(sv[0], "highway-3lane/road.toml") == 0);
    CHECK("status before first step", F.getInteger(c, (const fmi2ValueReference[]){VC_status}, 1, iv), fmi2OK);
    CHECK("status -1", iv[0], -1);
    CHECK("controller step", F.doStep(c, 0.0, 0.05, fmi2True), fmi2OK);
    CHECK("get bool", F.getBoolean(c, (const fmi2ValueReference[]){VC_predicted_collision}, 1, bv), fmi2OK);
    CHECK("controller cancel", F.cancelStep(c), fmi2Error);
    F.freeInstance(c);
}

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static int cmp(const void* a, const void* b) {
    double x = *(const double*)a, y = *(const double*)b;
    return (x > y) - (x < y);
}

/* Case I closed loop; returns the per-step controller times (set, doStep, get) in t[] */
static void bench(int reps) {
    enum { STEPS = 8 };
    double* t = malloc(sizeof(double) * reps * STEPS);
    double total = 0.0;
    int k, r, n = 0;
    const fmi2ValueReference ego_in[] = {VC_ego_X, VC_ego_Y, VC_ego_psi, VC_ego_u, VC_ego_v, VC_ego_r};
    const fmi2ValueReference obs_in[] = {VC_obs0_X, VC_obs0_Y, VC_obs0_psi, VC_obs0_u};
    const fmi2ValueReference outs[] = {VC_u_r, VC_u_a, VC_pred_X, VC_pred_Y, VC_pred_psi, VC_pred_u, VC_energy, VC_solve_time};
    const fmi2ValueReference x_out[] = {VV_x_X, VV_x_Y, VV_x_psi, VV_x_u, VV_x_v, VV_x_r};
    const fmi2ValueReference x0[] = {VV_x0_X, VV_x0_Y, VV_x0_psi, VV_x0_u};
    const fmi2ValueReference uin[] = {VV_u_r, VV_u_a};
    const fmi2Real ego0[] = {7.0, 5.4, 0.0, 25.0}, obs0[] = {9.0, 9.0, 0.0, 25.0}, obs_u[] = {-1.5707963267948966, 3.0};
    for (r = 0; r < reps; r++) {
        fmi2Component c = new_controller(), e = new_vehicle(), o = new_vehicle();
        fmi2Real z[6], zo[6], y[8];
        setup_case_i(c);
        F.setReal(e, x0, 4, ego0);
        F.setReal(o, x0, 4, obs0);
        F.setReal(o, uin, 2, obs_u);
        if (init(c) != fmi2OK || init(e) != fmi2OK || init(o) != fmi2OK) {
            fprintf(stderr, "bench: init failed\n");
            n_fail++;
            return;
        }
        for (k = 0; k < STEPS; k++) {
            double t0, dt = 0.05, tk = k * 0.05;
            F.getReal(e, x_out, 6, z);
            F.getReal(o, x_out, 4, zo);
            t0 = now();
            F.setReal(c, ego_in, 6, z);
            F.setReal(c, obs_in, 4, zo);
            if (F.doStep(c, tk, dt, fmi2True) != fmi2OK) n_fail++;
            F.getReal(c, outs, 8, y);
            t[n] = now() - t0;
            total += t[n];
            n++;
            F.setReal(e, uin, 2, y);
            F.doStep(e, tk, dt, fmi2True);
            F.doStep(o, tk, dt, fmi2True);
        }
        F.freeInstance(c);
        F.freeInstance(e);
        F.freeInstance(o);
    }
    qsort(t, n, sizeof(double), cmp);
    printf("fmu_step_mean_us=%.3f fmu_step_median_us=%.3f steps=%d\n", 1e6 * total / n, 1e6 * t[n / 2], n);
    free(t);
}

/* FMU states left to fmi2FreeInstance (issue 15: they leaked, 7.5 KB per controller state) */
static void states(void) {
    int k;
    for (k = 0; k < 2; k++) {
        fmi2Component c = k == 0 ? new_controller() : new_vehicle();
        fmi2FMUstate s[3] = {NULL, NULL, NULL};
        char buf[65536];
        size_t n = 0;
        int i;
        CHECK_TRUE("instantiate", c != NULL);
        if (c == NULL) return;
        if (k == 0) setup_case_i(c);
        CHECK("init", init(c), fmi2OK);
        CHECK("step", F.doStep(c, 0.0, 0.05, fmi2True), fmi2OK);
        for (i = 0; i < 2; i++) CHECK("get state", F.getFMUstate(c, &s[i]), fmi2OK);
        CHECK("size", F.serializedFMUstateSize(c, s[0], &n), fmi2OK);
        CHECK_TRUE("fits", n <= sizeof buf);
        if (n > sizeof buf) return;
        CHECK("serialize", F.serializeFMUstate(c, s[0], buf, n), fmi2OK);
        CHECK("deserialize", F.deSerializeFMUstate(c, buf, n, &s[2]), fmi2OK);
        CHECK("set", F.setFMUstate(c, s[2]), fmi2OK);
        F.freeInstance(c); /* the three states go with it */
    }
}

int main(int argc, char** argv) {
    if (argc < 5) {
        fprintf(stderr, "usage: harness robust|bench|states <controller GUID> <vehicle GUID> <resources URI> [reps]\n");
        return 2;
    }
    CG = argv[2];
    VG = argv[3];
    RES = argv[4];
    verbose = getenv("HARNESS_VERBOSE") != NULL;
    if (strcmp(argv[1], "robust") == 0) {
        robust();
        printf("%s %d checks, %d failed, %d messages logged\n", n_fail ? "FAILED" : "ok", n_checks, n_fail, n_log);
    } else if (strcmp(argv[1], "states") == 0) {
        states();
        printf("%s %d checks, %d failed\n", n_fail ? "FAILED" : "ok", n_checks, n_fail);
    } else {
        bench(argc > 5 ? atoi(argv[5]) : 20);
    }
    return n_fail ? 1 : 0;
}
