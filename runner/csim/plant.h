/* pickarm: the gantry and its two pulse outputs in C.
 *
 * The twin of runner/plant/pto.py (PulseOutput) and runner/plant/gantry.py
 * (Gantry), line by line, so that the C scan loop (loop.h) can run a whole
 * simulation without leaving C.  In dynamic mode (pa_gantry_params.dynamic)
 * it is the twin of runner/plant/dynamic.py (DynamicGantry): a stepper.h
 * model on each axis, driven by the pulse outputs' step events, the carriage
 * and the encoders following the rotors, one motor sample per interval (by column).  Same IEEE double arithmetic in the same
 * operation order (built with -ffp-contract=off), same burst log, same event
 * logs; the Python classes stay the reference, and the tests run both on the
 * same register sequences and compare every number.
 *
 * A pa_gantry is opaque: its owner (runner/csim/__init__.py, CGantry) holds
 * the handle pa_gantry_new returns and asks for the state through the
 * pa_gantry_* accessors below, which give what runner/plant/records.py's
 * AxisState and GantryState hold.
 */
#ifndef PA_PLANT_H
#define PA_PLANT_H

#include <stddef.h>
#include <stdint.h>

#include "stepper.h"

/* Exported from the library; everything else is hidden (-fvisibility=hidden). */
#ifndef PA_API
#define PA_API __attribute__((visibility("default")))
#endif

/* One burst of equally spaced pulses: PulseTrainLog.bursts[i]. */
typedef struct {
    double t_first;
    double period;
    int64_t n;
    int64_t step;              /* +1, -1, or 0 for pulses the motor lost */
} pa_burst;

/* A time-stamped event with one small integer: gripper state, limit axis. */
typedef struct { double t; int64_t value; } pa_event;

/* The PTO registers of one axis as the PLC wrote them, in the order of
   pa_register_names (runner/signals.py REGISTERS). */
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

/* Fault kinds, in the order of pa_fault_kind_names (runner/plant/faults.py FAULT_KINDS). */
enum { PA_FAULT_ESTOP = 0, PA_FAULT_DRIVE_BLOCKED = 1, PA_FAULT_LOST_PULSES = 2, PA_FAULT_LIMIT = 3,
       PA_FAULT_KINDS };

/* One injected fault; given sorted by at_s (stable), as Gantry keeps its
   pending faults.  label indexes the fault_times keys (0 .. PA_MAX_FAULTS-1). */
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
    double x_limits[2], y_limits[2];   /* GantryParams.limit_steps() */
    double tray_advance_time_s;
    double max_pulse_hz;
    int64_t home[2];
    int64_t pulses_per_rev;            /* GantryParams.pulses_per_rev */
    int64_t encoder_counts[2];         /* GantryParams.encoder_counts, 0 = no encoder */
    int32_t dynamic;                   /* the dynamic plant: motor[] models the axes */
    int32_t reserved;
    pa_stepper_params motor[2];        /* DynamicGantry.motor_params (X, Y) */
} pa_gantry_params;

/* The dynamic plant's samples (records.py MotorRecord), one a plant interval,
   kept column by column: column 0 the interval's end, then per axis (X, then Y)
   the RotorTrace columns in ROTOR_COLUMNS order (pos, cmd, lag_mean, lag_peak,
   pos_max, pos_min).  A column is one block of doubles, so that the owner
   copies it whole and lets C free it before it copies the next. */
#define PA_ROTOR_COLUMNS 6
#define PA_SAMPLE_COLUMNS (1 + 2 * PA_ROTOR_COLUMNS)

/* The PLC inputs the plant provides (runner/signals.py PLANT_INPUTS order). */
typedef struct {
    int estop_ok, x_limit_ok, y_limit_ok, tray_done, x_running, y_running;
    int64_t x_count, y_count;
    int64_t x_encoder, y_encoder;
} pa_plant_inputs;

/* One axis now: AxisState without its log, and the log's lengths. */
typedef struct {
    int64_t position, count, pulses_total, clamped_intervals;
    int32_t running, blocked;
    int64_t n_bursts, n_starts, n_switches;
} pa_axis_state;

/* The gantry now: GantryState without the axes, and the logs' lengths. */
typedef struct {
    int64_t rows_advanced;
    int32_t gripper_closed;
    int32_t oom;               /* an allocation failed: a log is incomplete */
    int64_t n_gripper, n_tray_advances, n_limit_open;
} pa_gantry_state;

typedef struct pa_gantry pa_gantry;

/* A gantry at power-up (Gantry.__init__), or NULL when the faults do not
   fit or memory is short.  Free it with pa_gantry_delete. */
PA_API pa_gantry *pa_gantry_new(const pa_gantry_params *params, const pa_fault *faults, int n_faults);
PA_API void pa_gantry_delete(pa_gantry *g);
/* Gantry _inputs: the plant's PLC inputs at t. */
PA_API void pa_gantry_inputs(pa_gantry *g, double t, pa_plant_inputs *in);
/* Gantry.apply: the machine over [t_s, t_s + dt_s]; the inputs at its end. */
PA_API void pa_gantry_apply(pa_gantry *g, const pa_registers *x, const pa_registers *y,
                            int gripper, int advance, double t_s, double dt_s, pa_plant_inputs *in);

/* The state, read by the owner after a run.  axis: 0 = x, 1 = y.  The log
   pointers stay valid until the next apply or the delete; their lengths are
   in the state records. */
PA_API void pa_gantry_axis(const pa_gantry *g, int axis, pa_axis_state *out);
PA_API const pa_burst *pa_gantry_bursts(const pa_gantry *g, int axis);
PA_API const double *pa_gantry_starts(const pa_gantry *g, int axis);
PA_API const double *pa_gantry_switches(const pa_gantry *g, int axis);
PA_API void pa_gantry_state_of(const pa_gantry *g, pa_gantry_state *out);
PA_API const pa_event *pa_gantry_gripper(const pa_gantry *g);      /* (t, closed) */
PA_API const double *pa_gantry_tray_advances(const pa_gantry *g);
PA_API const pa_event *pa_gantry_limit_open(const pa_gantry *g);   /* (t, axis) */
/* GantryLog.fault_times for one label: 0 when the fault has not been
   injected, else 1 + the rank at which its time was set (*t). */
PA_API int pa_gantry_fault_time(const pa_gantry *g, int label, double *t);
/* The dynamic plant: the intervals' samples so far (NULL, *n = 0 otherwise),
   valid until the next apply; where a rotor stands, pulses from the origin. */
/* Column k of the samples not yet dropped (n of them; NULL and 0 for no such column). */
PA_API const double *pa_gantry_motor_column(const pa_gantry *g, int k, size_t *n);
/* Free column k, once its owner has copied it; when every column is dropped the
   samples start again from none.  A sample taken with only some dropped marks
   the log incomplete (oom). */
PA_API void pa_gantry_motor_drop(pa_gantry *g, int k);
/* PA_SAMPLE_COLUMNS, for the owner's check */
PA_API int pa_gantry_motor_columns(void);
PA_API double pa_gantry_rotor_pulses(const pa_gantry *g, int axis);
/* The dynamic plant: the rotor's position at each step event of an axis so
   far (RotorTrace.at_steps), valid until the next apply. */
PA_API const double *pa_gantry_at_steps(const pa_gantry *g, int axis, size_t *n);

/* Names of the enumerations above, NULL-terminated, which the Python
   binding compares with runner/signals.py and runner/plant/faults.py. */
PA_API extern const char *const pa_register_names[];
PA_API extern const char *const pa_plant_input_names[];
PA_API extern const char *const pa_fault_kind_names[];

#endif
