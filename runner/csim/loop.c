/* pickarm: the closed scan loop in C for the matiec backend.
 *
 * The C twin of runner/simulate.py run_loop() between two operator actions:
 * each scan writes the plant's inputs into the program's input image, runs the
 * program once (pa_scan, the glue's scan), notes the recorder's keys when they
 * change, and drives the gantry (plant.c) with the outputs over the following
 * scan interval.  Python (runner/fastloop.py) owns the operator: it writes the
 * push buttons between chunks and runs a chunk up to the next scan at which the
 * operator could act, so the operator script behaves exactly as in the Python
 * loop.  A chunk also ends after any scan that changed Fault or SeqBusy, which
 * are the only outputs the operator reacts to.
 *
 * The signals are found in the images through byte offsets the Python side
 * gives (pa_sim_bind), taken from the same layout the backend uses.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "plant.h"

#define PA_API __attribute__((visibility("default")))

struct pa_in_image;
struct pa_out_image;
extern struct pa_in_image pa_in;
extern struct pa_out_image pa_out;
void pa_scan(void);

/* Input signals, in the order of the offsets given to pa_sim_bind. */
enum { I_START, I_STOP, I_RESET, I_ROWS, I_ESTOP_OK, I_XLIMIT_OK, I_YLIMIT_OK, I_TRAY_DONE,
       I_XRUNNING, I_YRUNNING, I_XCOUNT, I_YCOUNT, I_COUNT };
/* Output signals: the eight PTO registers per axis (PulseOutput.apply order),
   the auxiliaries, then the recorder's keys (simulate.Recorder.KEYS order). */
enum { O_X = 0, O_Y = 8, O_GRIPPER = 16, O_TRAY_ADVANCE, O_MOVE_ID, O_SECTION_NO, O_ROW_NO,
       O_FAULT, O_ERROR_ID, O_SEQ_BUSY, O_SEQ_DONE, O_COUNT };
/* Register order inside one axis block. */
enum { R_ENABLE, R_FREQ, R_DIR, R_PRESET, R_NEXT_FREQ, R_NEXT_DIR, R_NEXT_COUNT, R_NEXT_VALID };

/* The recorder's state tuple (MoveId, SectionNo, RowNo, Fault, ErrorID,
   SeqBusy, SeqDone, Gripper, TrayAdvance) at the scans where it changed. */
#define PA_RECORD_KEYS 9
typedef struct { double t; int32_t v[PA_RECORD_KEYS]; } pa_change;

/* Why pa_sim_run returned. */
enum { PA_RUN_CHUNK = 0, PA_RUN_DONE = 1, PA_RUN_FAULT = 2, PA_RUN_STOPPED = 3, PA_RUN_ERROR = -1 };

/* Loop parameters the Python side gives at pa_sim_init. */
typedef struct {
    pa_gantry_params gantry;
    double scan_time_s;
    double settle_after_fault_s;
} pa_sim_params;

static struct {
    long in_off[I_COUNT], out_off[O_COUNT];
    int bound;
    double dt, settle;
    pa_gantry g;
    int64_t k;                  /* scans run */
    int fault, busy, started;   /* outputs of the last scan, SeqBusy seen once */
    int has_fault_end;
    double fault_end;
    pa_change *changes;
    size_t n_changes, cap_changes;
    int has_last;
    int32_t last[PA_RECORD_KEYS];
    int oom;
    int profile;                /* time the program and the plant (benchmarks) */
    int64_t program_ns, plant_ns;
} sim;

static int64_t now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

/* -- image access ---------------------------------------------------------- */

static inline unsigned char *in_at(int i) { return (unsigned char *)&pa_in + sim.in_off[i]; }
static inline const unsigned char *out_at(int i) { return (const unsigned char *)&pa_out + sim.out_off[i]; }

static inline int out_bool(int i) { return *out_at(i) != 0; }
static inline float out_real(int i) { float v; memcpy(&v, out_at(i), sizeof v); return v; }
static inline uint32_t out_udint(int i) { uint32_t v; memcpy(&v, out_at(i), sizeof v); return v; }
static inline int16_t out_int(int i) { int16_t v; memcpy(&v, out_at(i), sizeof v); return v; }
static inline uint16_t out_word(int i) { uint16_t v; memcpy(&v, out_at(i), sizeof v); return v; }

static inline void in_bool(int i, int v) { *in_at(i) = (unsigned char)(v != 0); }
static inline void in_udint(int i, int64_t v) { uint32_t u = (uint32_t)v; memcpy(in_at(i), &u, sizeof u); }
static inline void in_int(int i, int v) { int16_t s = (int16_t)v; memcpy(in_at(i), &s, sizeof s); }

static void read_registers(int base, pa_registers *r) {
    r->enable = out_bool(base + R_ENABLE);
    r->freq = (double)out_real(base + R_FREQ);
    r->forward = out_bool(base + R_DIR);
    r->preset = out_udint(base + R_PRESET);
    r->next_freq = (double)out_real(base + R_NEXT_FREQ);
    r->next_forward = out_bool(base + R_NEXT_DIR);
    r->next_count = out_udint(base + R_NEXT_COUNT);
    r->next_valid = out_bool(base + R_NEXT_VALID);
}

static void write_plant_inputs(const pa_plant_inputs *in) {
    in_bool(I_ESTOP_OK, in->estop_ok);
    in_bool(I_XLIMIT_OK, in->x_limit_ok);
    in_bool(I_YLIMIT_OK, in->y_limit_ok);
    in_bool(I_TRAY_DONE, in->tray_done);
    in_bool(I_XRUNNING, in->x_running);
    in_bool(I_YRUNNING, in->y_running);
    in_udint(I_XCOUNT, in->x_count);
    in_udint(I_YCOUNT, in->y_count);
}

/* Recorder.record */
static void record(double t) {
    int32_t v[PA_RECORD_KEYS] = {
        out_int(O_MOVE_ID), out_int(O_SECTION_NO), out_int(O_ROW_NO), out_bool(O_FAULT),
        out_word(O_ERROR_ID), out_bool(O_SEQ_BUSY), out_bool(O_SEQ_DONE), out_bool(O_GRIPPER),
        out_bool(O_TRAY_ADVANCE)};
    if (sim.has_last && memcmp(v, sim.last, sizeof v) == 0) return;
    if (sim.n_changes == sim.cap_changes) {
        size_t cap = sim.cap_changes ? 2 * sim.cap_changes : 1024;
        pa_change *w = realloc(sim.changes, cap * sizeof *w);
        if (!w) {
            sim.oom = 1;
            return;
        }
        sim.changes = w;
        sim.cap_changes = cap;
    }
    sim.changes[sim.n_changes].t = t;
    memcpy(sim.changes[sim.n_changes].v, v, sizeof v);
    sim.n_changes++;
    memcpy(sim.last, v, sizeof v);
    sim.has_last = 1;
}

/* -- the API -------------------------------------------------------------- */

/* The byte offsets of the signals in pa_in (I_* order) and pa_out (O_* order). */
PA_API void pa_sim_bind(const long *in_off, const long *out_off) {
    memcpy(sim.in_off, in_off, sizeof sim.in_off);
    memcpy(sim.out_off, out_off, sizeof sim.out_off);
    sim.bound = 1;
}

PA_API void pa_sim_free(void) {
    pa_gantry_free(&sim.g);
    free(sim.changes);
    sim.changes = NULL;
    sim.n_changes = sim.cap_changes = 0;
}

/* A fresh plant and loop; the plant's initial inputs (Gantry.initial_inputs)
   written into the input image.  The program itself is not reset here.
   Returns 0 when unbound or the faults do not fit. */
PA_API int pa_sim_init(const pa_sim_params *p, const pa_fault *faults, int n_faults) {
    if (!sim.bound) return 0;
    pa_sim_free();
    if (!pa_gantry_init(&sim.g, &p->gantry, faults, n_faults)) return 0;
    sim.dt = p->scan_time_s;
    sim.settle = p->settle_after_fault_s;
    sim.k = 0;
    sim.fault = sim.busy = sim.started = 0;
    sim.has_fault_end = 0;
    sim.has_last = 0;
    sim.oom = 0;
    sim.program_ns = sim.plant_ns = 0;
    pa_plant_inputs in;
    pa_gantry_inputs(&sim.g, 0.0, &in);
    write_plant_inputs(&in);
    return 1;
}

/* The operator's push buttons and RowsRequest for the scans to come. */
PA_API void pa_sim_operator(int start, int stop, int reset, int rows) {
    in_bool(I_START, start);
    in_bool(I_STOP, stop);
    in_bool(I_RESET, reset);
    in_int(I_ROWS, rows);
}

/* Up to n_max scans (run_loop's body).  waiting_to_restart and halted_for_good
   are the operator's flags, constant between operator actions.  Returns why it
   stopped: PA_RUN_CHUNK after n_max scans or after a scan that changed Fault or
   SeqBusy, else the run's end (done, fault after the settle time, stopped). */
PA_API int pa_sim_run(long n_max, int waiting_to_restart, int halted_for_good) {
    const double dt = sim.dt;
    pa_registers x, y;
    pa_plant_inputs in;
    for (long j = 0; j < n_max; j++) {
        double t = (double)sim.k * dt;
        int64_t t0 = sim.profile ? now_ns() : 0;
        pa_scan();
        int64_t t1 = sim.profile ? now_ns() : 0;
        record(t);
        read_registers(O_X, &x);
        read_registers(O_Y, &y);
        pa_gantry_apply(&sim.g, &x, &y, out_bool(O_GRIPPER), out_bool(O_TRAY_ADVANCE), t, dt, &in);
        write_plant_inputs(&in);
        if (sim.profile) {
            int64_t t2 = now_ns();
            sim.program_ns += t1 - t0;
            sim.plant_ns += t2 - t1;
        }
        sim.k++;
        int was_fault = sim.fault, was_busy = sim.busy;
        sim.fault = out_bool(O_FAULT);
        sim.busy = out_bool(O_SEQ_BUSY);
        sim.started = sim.started || sim.busy;
        if (sim.fault && !waiting_to_restart) {
            if (!sim.has_fault_end) {
                sim.has_fault_end = 1;
                sim.fault_end = t + sim.settle;
            } else if (t >= sim.fault_end) {
                return PA_RUN_FAULT;
            }
        } else if (!sim.fault) {
            sim.has_fault_end = 0;
            if (sim.started && out_bool(O_SEQ_DONE) && !sim.busy) return PA_RUN_DONE;
            if (halted_for_good) return PA_RUN_STOPPED;
        }
        if (sim.fault != was_fault || sim.busy != was_busy) return PA_RUN_CHUNK;
    }
    return PA_RUN_CHUNK;
}

/* Time the program's scans and the plant's intervals of the runs to come
   (two clock reads a scan; for bench/sim_bench.py). */
PA_API void pa_sim_profile(int on) { sim.profile = on; }
/* Nanoseconds spent in the program (which = 0) or the plant with its recorder (1). */
PA_API long long pa_sim_profile_ns(int which) { return which ? sim.plant_ns : sim.program_ns; }

/* -- results -------------------------------------------------------------- */

PA_API long long pa_sim_scans(void) { return sim.k; }
PA_API int pa_sim_last_fault(void) { return sim.fault; }
PA_API int pa_sim_last_busy(void) { return sim.busy; }
PA_API int pa_sim_oom(void) { return sim.oom || sim.g.oom || sim.g.x.oom || sim.g.y.oom; }
PA_API const pa_change *pa_sim_changes(size_t *n) { *n = sim.n_changes; return sim.changes; }
PA_API const pa_gantry *pa_sim_gantry(void) { return &sim.g; }
/* Layout checks for the ctypes mirrors in runner/fastloop.py. */
PA_API unsigned long pa_sim_sizeof_gantry(void) { return sizeof(pa_gantry); }
PA_API unsigned long pa_sim_sizeof_params(void) { return sizeof(pa_sim_params); }
PA_API unsigned long pa_sim_sizeof_fault(void) { return sizeof(pa_fault); }
