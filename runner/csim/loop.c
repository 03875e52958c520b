/* pickarm: the C scan loop (see loop.h). */
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "loop.h"
#include "pathdev.h"
#include "stepper.h"
#include "cancel.h"

/* Register order inside one axis block: pa_register_names. */
enum { R_ENABLE, R_FREQ, R_DIR, R_PRESET, R_NEXT_FREQ, R_NEXT_DIR, R_NEXT_COUNT, R_NEXT_VALID };

const char *const pa_loop_input_names[] = {
    "Start", "Stop", "Reset", "RowsRequest", "EStopOk", "XLimitOk", "YLimitOk", "TrayDone",
    "XRunning", "YRunning", "XCount", "YCount", "XEncoder", "YEncoder", NULL};
const char *const pa_loop_output_names[] = {
    "XEnable", "XFreq", "XDir", "XPreset", "XNextFreq", "XNextDir", "XNextCount", "XNextValid",
    "YEnable", "YFreq", "YDir", "YPreset", "YNextFreq", "YNextDir", "YNextCount", "YNextValid",
    "Gripper", "TrayAdvance", "MoveId", "SectionNo", "RowNo", "Fault", "ErrorID", "SeqBusy",
    "SeqDone", NULL};
const char *const pa_recorder_key_names[] = {
    "MoveId", "SectionNo", "RowNo", "Fault", "ErrorID", "SeqBusy", "SeqDone", "Gripper",
    "TrayAdvance", NULL};

struct pa_loop {
    long in_off[I_COUNT], out_off[O_COUNT];
    unsigned char *in;
    const unsigned char *out;
    pa_scan_fn scan;
    pa_gantry *g;
    double dt, settle;
    int64_t k;                  /* scans run */
    int fault, busy, started;   /* outputs of the last scan, SeqBusy seen once */
    int has_fault_end;
    double fault_end;
    pa_change *changes;
    size_t n_changes, cap_changes;
    int has_last;
    int32_t last[PA_RECORD_KEYS];
    int oom;
    int profile;
    int64_t program_ns, plant_ns;
};

static int64_t now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

/* -- image access ---------------------------------------------------------- */

static inline unsigned char *in_at(pa_loop *L, int i) { return L->in + L->in_off[i]; }
static inline const unsigned char *out_at(const pa_loop *L, int i) { return L->out + L->out_off[i]; }

static inline int out_bool(const pa_loop *L, int i) { return *out_at(L, i) != 0; }
static inline float out_real(const pa_loop *L, int i) { float v; memcpy(&v, out_at(L, i), sizeof v); return v; }
static inline uint32_t out_udint(const pa_loop *L, int i) { uint32_t v; memcpy(&v, out_at(L, i), sizeof v); return v; }
static inline int16_t out_int(const pa_loop *L, int i) { int16_t v; memcpy(&v, out_at(L, i), sizeof v); return v; }
static inline uint16_t out_word(const pa_loop *L, int i) { uint16_t v; memcpy(&v, out_at(L, i), sizeof v); return v; }

static inline void in_bool(pa_loop *L, int i, int v) { *in_at(L, i) = (unsigned char)(v != 0); }
static inline void in_udint(pa_loop *L, int i, int64_t v) { uint32_t u = (uint32_t)v; memcpy(in_at(L, i), &u, sizeof u); }
static inline void in_dint(pa_loop *L, int i, int64_t v) { int32_t d = (int32_t)(uint32_t)v; memcpy(in_at(L, i), &d, sizeof d); }
static inline void in_int(pa_loop *L, int i, int v) { int16_t s = (int16_t)v; memcpy(in_at(L, i), &s, sizeof s); }

static void read_registers(const pa_loop *L, int base, pa_registers *r) {
    r->enable = out_bool(L, base + R_ENABLE);
    r->freq = (double)out_real(L, base + R_FREQ);
    r->forward = out_bool(L, base + R_DIR);
    r->preset = out_udint(L, base + R_PRESET);
    r->next_freq = (double)out_real(L, base + R_NEXT_FREQ);
    r->next_forward = out_bool(L, base + R_NEXT_DIR);
    r->next_count = out_udint(L, base + R_NEXT_COUNT);
    r->next_valid = out_bool(L, base + R_NEXT_VALID);
}

static void write_plant_inputs(pa_loop *L, const pa_plant_inputs *in) {
    in_bool(L, I_ESTOP_OK, in->estop_ok);
    in_bool(L, I_XLIMIT_OK, in->x_limit_ok);
    in_bool(L, I_YLIMIT_OK, in->y_limit_ok);
    in_bool(L, I_TRAY_DONE, in->tray_done);
    in_bool(L, I_XRUNNING, in->x_running);
    in_bool(L, I_YRUNNING, in->y_running);
    in_udint(L, I_XCOUNT, in->x_count);
    in_udint(L, I_YCOUNT, in->y_count);
    in_dint(L, I_XENCODER, in->x_encoder);
    in_dint(L, I_YENCODER, in->y_encoder);
}

/* Recorder.record */
static void record(pa_loop *L, double t) {
    int32_t v[PA_RECORD_KEYS] = {
        out_int(L, O_MOVE_ID), out_int(L, O_SECTION_NO), out_int(L, O_ROW_NO), out_bool(L, O_FAULT),
        out_word(L, O_ERROR_ID), out_bool(L, O_SEQ_BUSY), out_bool(L, O_SEQ_DONE),
        out_bool(L, O_GRIPPER), out_bool(L, O_TRAY_ADVANCE)};
    if (L->has_last && memcmp(v, L->last, sizeof v) == 0) return;
    if (L->n_changes == L->cap_changes) {
        size_t cap = L->cap_changes ? 2 * L->cap_changes : 1024;
        pa_change *w = realloc(L->changes, cap * sizeof *w);
        if (!w) {
            L->oom = 1;
            return;
        }
        L->changes = w;
        L->cap_changes = cap;
    }
    L->changes[L->n_changes].t = t;
    memcpy(L->changes[L->n_changes].v, v, sizeof v);
    L->n_changes++;
    memcpy(L->last, v, sizeof v);
    L->has_last = 1;
}

/* -- the API -------------------------------------------------------------- */

PA_API pa_loop *pa_loop_new(const pa_loop_params *params, pa_gantry *g, pa_scan_fn scan,
                            void *in_image, const void *out_image, const long *in_off,
                            const long *out_off) {
    if (!params || !g || !scan || !in_image || !out_image || !in_off || !out_off) return NULL;
    pa_loop *L = calloc(1, sizeof *L);
    if (!L) return NULL;
    memcpy(L->in_off, in_off, sizeof L->in_off);
    memcpy(L->out_off, out_off, sizeof L->out_off);
    L->in = in_image;
    L->out = out_image;
    L->scan = scan;
    L->g = g;
    L->dt = params->scan_time_s;
    L->settle = params->settle_after_fault_s;
    pa_plant_inputs in;
    pa_gantry_inputs(g, 0.0, &in);
    write_plant_inputs(L, &in);
    return L;
}

PA_API void pa_loop_delete(pa_loop *L) {
    if (!L) return;
    free(L->changes);
    free(L);
}

PA_API void pa_loop_operator(pa_loop *L, int start, int stop, int reset, int rows) {
    in_bool(L, I_START, start);
    in_bool(L, I_STOP, stop);
    in_bool(L, I_RESET, reset);
    in_int(L, I_ROWS, rows);
}

PA_API int pa_loop_run(pa_loop *L, long n_max, int waiting_to_restart, int halted_for_good) {
    const double dt = L->dt;
    const pa_scan_fn scan = L->scan;
    pa_gantry *const g = L->g;
    pa_registers x, y;
    pa_plant_inputs in;
    for (long j = 0; j < n_max; j++) {
        if (pa_cancelled) return PA_RUN_CHUNK; /* a signal: the chunk ends, Python raises */
        double t = (double)L->k * dt;
        int64_t t0 = L->profile ? now_ns() : 0;
        scan();
        int64_t t1 = L->profile ? now_ns() : 0;
        record(L, t);
        read_registers(L, O_X, &x);
        read_registers(L, O_Y, &y);
        pa_gantry_apply(g, &x, &y, out_bool(L, O_GRIPPER), out_bool(L, O_TRAY_ADVANCE), t, dt, &in);
        write_plant_inputs(L, &in);
        if (L->profile) {
            int64_t t2 = now_ns();
            L->program_ns += t1 - t0;
            L->plant_ns += t2 - t1;
        }
        L->k++;
        int was_fault = L->fault, was_busy = L->busy;
        L->fault = out_bool(L, O_FAULT);
        L->busy = out_bool(L, O_SEQ_BUSY);
        L->started = L->started || L->busy;
        if (L->fault && !waiting_to_restart) {
            if (!L->has_fault_end) {
                L->has_fault_end = 1;
                L->fault_end = t + L->settle;
            } else if (t >= L->fault_end) {
                return PA_RUN_FAULT;
            }
        } else if (!L->fault) {
            L->has_fault_end = 0;
            if (L->started && out_bool(L, O_SEQ_DONE) && !L->busy) return PA_RUN_DONE;
            if (halted_for_good) return PA_RUN_STOPPED;
        }
        if (L->fault != was_fault || L->busy != was_busy) return PA_RUN_CHUNK;
    }
    return PA_RUN_CHUNK;
}

PA_API void pa_loop_profile(pa_loop *L, int on) { L->profile = on; }
PA_API long long pa_loop_profile_ns(const pa_loop *L, int which) { return which ? L->plant_ns : L->program_ns; }

/* -- results -------------------------------------------------------------- */

PA_API long long pa_loop_scans(const pa_loop *L) { return L->k; }
PA_API int pa_loop_fault(const pa_loop *L) { return L->fault; }
PA_API int pa_loop_busy(const pa_loop *L) { return L->busy; }
PA_API int pa_loop_oom(const pa_loop *L) { return L->oom; }
PA_API const pa_change *pa_loop_changes(const pa_loop *L, size_t *n) { *n = L->n_changes; return L->changes; }

PA_API size_t pa_sizeof(const char *type) {
    static const struct { const char *name; size_t size; } sizes[] = {
        {"pa_burst", sizeof(pa_burst)}, {"pa_event", sizeof(pa_event)},
        {"pa_registers", sizeof(pa_registers)}, {"pa_fault", sizeof(pa_fault)},
        {"pa_gantry_params", sizeof(pa_gantry_params)}, {"pa_plant_inputs", sizeof(pa_plant_inputs)},
        {"pa_axis_state", sizeof(pa_axis_state)}, {"pa_gantry_state", sizeof(pa_gantry_state)},
        {"pa_loop_params", sizeof(pa_loop_params)}, {"pa_change", sizeof(pa_change)},
        {"pa_span", sizeof(pa_span)}, {"pa_polyline", sizeof(pa_polyline)},
        {"pa_stepper_params", sizeof(pa_stepper_params)},
        {"pa_stepper_state", sizeof(pa_stepper_state)}, {"pa_stepper_stats", sizeof(pa_stepper_stats)},
        {"pa_step_event", sizeof(pa_step_event)}};
    for (size_t i = 0; i < sizeof sizes / sizeof sizes[0]; i++)
        if (strcmp(sizes[i].name, type) == 0) return sizes[i].size;
    return 0;
}
