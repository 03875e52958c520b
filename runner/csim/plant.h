/* pickarm: the kinematic gantry and its two pulse outputs in C.
 *
 * A line-by-line equivalent of runner/pto.py (PulseOutput) and runner/gantry.py
 * (Gantry), so that the matiec backend can run the closed scan loop without
 * leaving C (runner/csim/loop.c).  Same IEEE double arithmetic in the same
 * operation order (built with -ffp-contract=off), same burst log, same event
 * logs; the Python classes stay the reference and tests/test_fastloop.py
 * checks that both give identical runs.
 */
#ifndef PA_PLANT_H
#define PA_PLANT_H

#include <stddef.h>
#include <stdint.h>

/* One burst of equally spaced pulses: PulseTrainLog.bursts[i]. */
typedef struct {
    double t_first;
    double period;
    int64_t n;
    int64_t step;              /* +1, -1, or 0 for pulses the motor lost */
} pa_burst;

typedef struct { pa_burst *v; size_t len, cap; } pa_bursts;
typedef struct { double *v; size_t len, cap; } pa_times;

/* A time-stamped event with one small integer: gripper state, limit axis. */
typedef struct { double t; int64_t value; } pa_event;
typedef struct { pa_event *v; size_t len, cap; } pa_events;

/* runner/pto.py PulseOutput; field names follow the Python attributes. */
typedef struct {
    double max_hz;
    int64_t count, position, pulses_total, clamped_intervals;
    int running, blocked, enabled, emitting;
    double phase;
    int64_t lose;
    int has_taken;             /* _taken_preset is not None */
    int64_t taken_preset;
    double taken_f;
    int taken_forward;
    int64_t taken_stop;
    ptrdiff_t burst;           /* index of the open burst in bursts, -1 = None */
    double last_f;
    pa_bursts bursts;
    pa_times starts, switches;
    int oom;                   /* an allocation failed: the log is incomplete */
} pa_pto;

/* The PTO registers of one axis as the PLC wrote them. */
typedef struct {
    int enable;
    double freq;
    int forward;
    int64_t preset;
    double next_freq;
    int next_forward;
    int64_t next_count;
    int next_valid;
} pa_registers;

void pa_pto_init(pa_pto *p, double max_hz, int64_t start_position);
void pa_pto_free(pa_pto *p);
void pa_pto_apply(pa_pto *p, double t0, double dt, const pa_registers *r);

/* Fault kinds, as runner/gantry.py's fault classes. */
enum { PA_FAULT_ESTOP = 0, PA_FAULT_DRIVE_BLOCKED = 1, PA_FAULT_LOST_PULSES = 2, PA_FAULT_LIMIT = 3 };

/* One injected fault; the caller gives them sorted by at_s (stable), like
   Gantry._pending.  label indexes GantryLog.fault_times keys. */
typedef struct {
    int32_t kind;
    int32_t axis;              /* 0 = x, 1 = y */
    int64_t pulses;
    double at_s;
    double release_s;
    int32_t has_release;
    int32_t label;
} pa_fault;

#define PA_MAX_FAULTS 32

typedef struct {
    double x_limits[2], y_limits[2];   /* Gantry._x_limits, _y_limits (steps) */
    double tray_advance_time_s;
    double max_pulse_hz;
    int64_t home[2];
} pa_gantry_params;

/* The PLC inputs the plant provides. */
typedef struct {
    int estop_ok, x_limit_ok, y_limit_ok, tray_done, x_running, y_running;
    int64_t x_count, y_count;
} pa_plant_inputs;

typedef struct {
    pa_gantry_params params;
    pa_pto x, y;
    pa_fault faults[PA_MAX_FAULTS];
    int n_faults, next_pending;
    int estop_label;                       /* label of "estop", -1 if none */
    int has_estops, has_trips;
    /* GantryLog.fault_times: setdefault order and time per label */
    double label_time[PA_MAX_FAULTS];
    int label_order[PA_MAX_FAULTS];        /* 0 = unset, else 1 + insertion rank */
    int labels_set;
    int gripper_closed;
    int64_t rows_advanced;
    int has_tray_since;
    double tray_since;
    int tray_done;
    int limit_ok[2];
    pa_events gripper;                     /* (t, closed) */
    pa_times tray_advances;
    pa_events limit_open;                  /* (t, axis) */
    int oom;
} pa_gantry;

int pa_gantry_init(pa_gantry *g, const pa_gantry_params *params, const pa_fault *faults, int n_faults);
void pa_gantry_free(pa_gantry *g);
void pa_gantry_inputs(pa_gantry *g, double t, pa_plant_inputs *in);
void pa_gantry_apply(pa_gantry *g, const pa_registers *x, const pa_registers *y,
                     int gripper, int advance, double t_s, double dt_s, pa_plant_inputs *in);

#endif
