/* pickarm: the kinematic gantry and its pulse outputs, the C twin of
 * runner/plant/pto.py and runner/plant/gantry.py (see plant.h).  Every
 * function below names the Python method it mirrors; keep both in step.
 * Arithmetic is IEEE double in the Python operation order (the library is
 * built with -ffp-contract=off, so no fused multiply-add); Python ints become
 * int64_t, which holds every count and position of a run. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "plant.h"

#define UDINT_MOD (((int64_t)1) << 32)
/* pto.py BOUNDARY_S: a pulse due this close to an interval's end belongs to it */
#define PA_BOUNDARY_S 1e-12

typedef struct { pa_burst *v; size_t len, cap; } pa_bursts;
typedef struct { double *v; size_t len, cap; } pa_times;
typedef struct { pa_event *v; size_t len, cap; } pa_events;

/* PulseOutput; field names follow the Python attributes. */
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

typedef struct {
    double *col[PA_SAMPLE_COLUMNS];
    size_t len, cap;
    int dropped;               /* columns freed since the last full drop */
} pa_samples;

/* Gantry (and DynamicGantry's motors) */
struct pa_gantry {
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
    /* DynamicGantry */
    pa_stepper *motor[2];
    size_t cursor_burst[2];                /* BurstEvents._i */
    int64_t cursor_pulse[2];               /* BurstEvents._k */
    pa_step_event *events;                 /* one interval's step events */
    size_t events_cap;
    double theta0[2];
    double counts_per_rad[2];
    pa_samples samples;
    pa_times at_steps[2];                  /* RotorTrace.at_steps */
};

const char *const pa_register_names[] = {"Enable", "Freq", "Dir", "Preset", "NextFreq", "NextDir",
                                         "NextCount", "NextValid", NULL};
const char *const pa_plant_input_names[] = {"EStopOk", "XLimitOk", "YLimitOk", "TrayDone", "XRunning",
                                            "YRunning", "XCount", "YCount", "XEncoder", "YEncoder",
                                            NULL};
const char *const pa_fault_kind_names[] = {"estop", "drive_blocked", "lost_pulses", "limit", NULL};

/* ---------------------------------------------------------------- growable logs */

static int grow(void **v, size_t *cap, size_t len, size_t size) {
    if (len < *cap) return 1;
    size_t cap2 = *cap ? 2 * *cap : 256;
    void *w = realloc(*v, cap2 * size);
    if (!w) return 0;
    *v = w;
    *cap = cap2;
    return 1;
}

static int push_time(pa_times *a, double t) {
    if (!grow((void **)&a->v, &a->cap, a->len, sizeof *a->v)) return 0;
    a->v[a->len++] = t;
    return 1;
}

static int push_event(pa_events *a, double t, int64_t value) {
    if (!grow((void **)&a->v, &a->cap, a->len, sizeof *a->v)) return 0;
    a->v[a->len].t = t;
    a->v[a->len].value = value;
    a->len++;
    return 1;
}

static ptrdiff_t push_burst(pa_pto *p, double t_first, double period, int64_t n, int64_t step) {
    pa_bursts *a = &p->bursts;
    if (!grow((void **)&a->v, &a->cap, a->len, sizeof *a->v)) {
        p->oom = 1;
        return -1;
    }
    a->v[a->len] = (pa_burst){t_first, period, n, step};
    return (ptrdiff_t)a->len++;
}

/* ---------------------------------------------------------------- PulseOutput */

static void pto_init(pa_pto *p, double max_hz, int64_t start_position) {
    memset(p, 0, sizeof *p);
    p->max_hz = max_hz;
    p->position = start_position;
    p->burst = -1;
    p->last_f = 0.0;
}

static void pto_free(pa_pto *p) {
    free(p->bursts.v);
    free(p->starts.v);
    free(p->switches.v);
    memset(&p->bursts, 0, sizeof p->bursts);
    memset(&p->starts, 0, sizeof p->starts);
    memset(&p->switches, 0, sizeof p->switches);
}

/* PulseOutput _clamp */
static double clamp(pa_pto *p, double f) {
    if (f > p->max_hz) {
        p->clamped_intervals += 1;
        return p->max_hz;
    }
    return f;
}

/* PulseOutput _start */
static void start(pa_pto *p, double t) {
    p->emitting = 1;
    p->phase = 0.0;
    p->burst = -1;
    if (!push_time(&p->starts, t)) p->oom = 1;
}

/* PulseOutput _emit: count n pulses at f, the first at t_first. */
static void emit(pa_pto *p, double t_first, double f, int64_t n, int forward, int merge) {
    if (n <= 0) return;
    p->count = (p->count + n) % UDINT_MOD;
    p->pulses_total += n;
    int64_t step = forward ? 1 : -1;
    int64_t lost = p->lose < n ? p->lose : n;
    p->lose -= lost;
    p->position += step * (n - lost);
    double period = 1.0 / f;
    if (lost) {
        push_burst(p, t_first, period, lost, 0);
        t_first += (double)lost * period;
        n -= lost;
        p->burst = -1;
        if (n == 0) return;
    }
    if (merge && p->burst >= 0 && p->bursts.v[p->burst].period == period
            && p->bursts.v[p->burst].step == step) {
        p->bursts.v[p->burst].n += n;
    } else {
        p->burst = push_burst(p, t_first, period, n, step);
    }
}

/* PulseOutput _switch: take the queued segment at the pulse that reached the stop point. */
static void take_queue(pa_pto *p, double t_switch, double t_end, int64_t preset, int64_t stop,
                       double next_freq, int next_forward, int64_t next_count) {
    double f = clamp(p, next_freq);
    p->last_f = f;
    stop += next_count;
    p->has_taken = 1;
    p->taken_preset = preset;
    p->taken_f = f;
    p->taken_forward = next_forward ? 1 : 0;
    p->taken_stop = stop;
    if (!push_time(&p->switches, t_switch)) p->oom = 1;
    int64_t left = stop - p->count;
    if (left < 0) left = 0;
    if (left == 0) {
        p->emitting = p->running = 0;
        p->phase = 0.0;
        return;
    }
    if (!p->emitting) start(p, t_switch);
    double span = f * (t_end - t_switch);
    int64_t n = (int64_t)floor(span + f * PA_BOUNDARY_S);
    if (left < n) n = left;
    emit(p, t_switch + 1.0 / f, f, n, next_forward, 0);
    if (n == left) {
        p->emitting = p->running = 0;
        p->phase = 0.0;
        p->burst = -1;
    } else {
        p->emitting = p->running = 1;
        p->phase = span - (double)n;
    }
}

/* PulseOutput.apply: the pulses of [t0, t0 + dt] for the registers r. */
static void pto_apply(pa_pto *p, double t0, double dt, const pa_registers *r) {
    if (!r->enable) {
        p->enabled = p->emitting = p->running = 0;
        p->burst = -1;
        return;
    }
    if (!p->enabled) {                             /* rising edge of Enable */
        p->enabled = 1;
        p->count = 0;
        p->emitting = 0;
        p->has_taken = 0;
    }
    int64_t preset = r->preset % UDINT_MOD;        /* UDINT: already in range */
    if (preset < 0) preset += UDINT_MOD;
    double freq;
    int forward, queue;
    int64_t stop;
    if (p->has_taken && preset == p->taken_preset) {
        freq = p->taken_f;
        forward = p->taken_forward;
        stop = p->taken_stop;
        queue = 0;
    } else {
        p->has_taken = 0;
        freq = r->freq;
        forward = r->forward ? 1 : 0;
        stop = preset;
        queue = r->next_valid ? 1 : 0;
    }
    if (p->blocked) {
        p->running = p->emitting = (freq > 0 && p->count < stop);
        p->burst = -1;
        return;
    }
    double t_end = t0 + dt;
    double f = freq <= p->max_hz ? freq : clamp(p, freq);
    int64_t remaining = stop - p->count;
    if (f <= 0.0) {
        p->emitting = p->running = 0;
        p->burst = -1;
        return;
    }
    if (f != p->last_f) p->burst = -1;             /* a burst holds one frequency only */
    p->last_f = f;
    double t_stop;
    if (remaining > 0) {
        if (!p->emitting) start(p, t0);
        double span = p->phase + f * dt;
        int64_t avail = (int64_t)(span + f * PA_BOUNDARY_S);   /* floor: span >= 0 */
        if (avail < remaining) {
            int64_t step = forward ? 1 : -1;
            if (p->burst >= 0 && !p->lose && p->bursts.v[p->burst].step == step) {
                /* the hot path: a steady train continuing the open burst (no wrap, as in Python) */
                p->count += avail;
                p->pulses_total += avail;
                p->position += step * avail;
                p->bursts.v[p->burst].n += avail;
            } else {
                emit(p, t0 + (1.0 - p->phase) / f, f, avail, forward, 1);
            }
            p->phase = span - (double)avail;
            p->running = 1;
            return;
        }
        t_stop = t0 + ((double)remaining - p->phase) / f;
        emit(p, t0 + (1.0 - p->phase) / f, f, remaining, forward, 1);
    } else {
        t_stop = t0;                               /* already at the stop point */
    }
    p->burst = -1;
    if (queue && r->next_count > 0 && r->next_freq > 0) {
        take_queue(p, t_stop, t_end, preset, stop, r->next_freq, r->next_forward, r->next_count);
    } else {
        p->emitting = p->running = 0;
        p->phase = 0.0;
    }
}

/* ---------------------------------------------------------------- Gantry */

/* Gantry __init__ */
PA_API pa_gantry *pa_gantry_new(const pa_gantry_params *params, const pa_fault *faults, int n_faults) {
    if (n_faults < 0 || n_faults > PA_MAX_FAULTS) return NULL;
    for (int i = 0; i < n_faults; i++)
        if (faults[i].label < 0 || faults[i].label >= PA_MAX_FAULTS || faults[i].kind < 0
                || faults[i].kind >= PA_FAULT_KINDS || faults[i].axis < 0 || faults[i].axis > 1)
            return NULL;
    pa_gantry *g = calloc(1, sizeof *g);
    if (!g) return NULL;
    g->params = *params;
    pto_init(&g->x, params->max_pulse_hz, params->home[0]);
    pto_init(&g->y, params->max_pulse_hz, params->home[1]);
    if (n_faults) memcpy(g->faults, faults, (size_t)n_faults * sizeof *faults);
    g->n_faults = n_faults;
    g->estop_label = -1;
    for (int i = 0; i < n_faults; i++) {
        if (faults[i].kind == PA_FAULT_ESTOP) {
            g->has_estops = 1;
            g->estop_label = faults[i].label;
        } else if (faults[i].kind == PA_FAULT_LIMIT) {
            g->has_trips = 1;
        }
    }
    g->limit_ok[0] = g->limit_ok[1] = 1;
    if (params->dynamic) {                 /* DynamicGantry.__init__ */
        for (int a = 0; a < 2; a++) {
            const pa_stepper_params *m = &params->motor[a];
            if (4 * (int64_t)m->rotor_teeth * m->microstepping != params->pulses_per_rev
                    || !(g->motor[a] = pa_stepper_new(m, params->home[a]))) {
                pa_gantry_delete(g);
                return NULL;
            }
            pa_stepper_state s;
            pa_stepper_state_of(g->motor[a], &s);
            g->theta0[a] = s.theta;
            g->counts_per_rad[a] = (double)params->encoder_counts[a] / (2.0 * 3.141592653589793);
        }
    }
    return g;
}

PA_API void pa_gantry_delete(pa_gantry *g) {
    if (!g) return;
    pa_stepper_delete(g->motor[0]);
    pa_stepper_delete(g->motor[1]);
    free(g->events);
    for (int k = 0; k < PA_SAMPLE_COLUMNS; k++) free(g->samples.col[k]);
    free(g->at_steps[0].v);
    free(g->at_steps[1].v);
    pto_free(&g->x);
    pto_free(&g->y);
    free(g->gripper.v);
    free(g->tray_advances.v);
    free(g->limit_open.v);
    free(g);
}

/* dict.setdefault(label, t) on GantryLog.fault_times */
static void set_fault_time(pa_gantry *g, int label, double t) {
    if (g->label_order[label]) return;
    g->label_order[label] = ++g->labels_set;
    g->label_time[label] = t;
}

/* Gantry _activate: start every fault whose time has come. */
static void activate(pa_gantry *g, double t_s) {
    while (g->next_pending < g->n_faults && g->faults[g->next_pending].at_s <= t_s) {
        const pa_fault *f = &g->faults[g->next_pending++];
        set_fault_time(g, f->label, t_s);
        pa_pto *axis = f->axis == 0 ? &g->x : &g->y;
        if (f->kind == PA_FAULT_DRIVE_BLOCKED) axis->blocked = 1;
        else if (f->kind == PA_FAULT_LOST_PULSES) axis->lose += f->pulses;
    }
}

/* Gantry _tray: TrayAdvance held TRUE runs the drive; TrayDone after the advance time. */
static void tray(pa_gantry *g, int advance, double t_s, double t_end) {
    if (advance) {
        if (!g->has_tray_since) {
            g->has_tray_since = 1;
            g->tray_since = t_s;
        }
        if (!g->tray_done && t_end - g->tray_since >= g->params.tray_advance_time_s - 1e-12) {
            g->tray_done = 1;
            g->rows_advanced += 1;
            if (!push_time(&g->tray_advances, t_end)) g->oom = 1;
        }
    } else {
        g->has_tray_since = 0;
        g->tray_done = 0;
    }
}

/* Gantry _estop_ok */
static int estop_ok(pa_gantry *g, double t) {
    for (int i = 0; i < g->n_faults; i++) {
        const pa_fault *f = &g->faults[i];
        if (f->kind == PA_FAULT_ESTOP && f->at_s <= t && (!f->has_release || t < f->release_s)) {
            set_fault_time(g, g->estop_label, f->at_s);
            return 0;
        }
    }
    return 1;
}

/* Gantry _limit_ok_at (pos: the kinematic step count, exact as a double
   below 2**53, or the dynamic rotor's position in pulses) */
static int limit_ok_at(pa_gantry *g, int axis, double p, double t) {
    const double *lim = axis == 0 ? g->params.x_limits : g->params.y_limits;
    int ok = lim[0] <= p && p <= lim[1];
    for (int i = 0; i < g->n_faults; i++) {
        const pa_fault *f = &g->faults[i];
        if (f->kind == PA_FAULT_LIMIT && f->axis == axis && f->at_s <= t
                && (!f->has_release || t < f->release_s))
            ok = 0;
    }
    if (!ok && g->limit_ok[axis] && !push_event(&g->limit_open, t, axis)) g->oom = 1;
    g->limit_ok[axis] = ok;
    return ok;
}

/* Python's // on int64: the floor, for either sign. */
static int64_t floor_div(int64_t a, int64_t b) {
    int64_t q = a / b;
    return (a % b != 0 && ((a < 0) != (b < 0))) ? q - 1 : q;
}

/* GantryParams.encoder_count: the ideal encoder after `pulses` steps from power-up. */
static int64_t encoder_count(const pa_gantry_params *p, int axis, int64_t pulses) {
    int64_t cpr = p->encoder_counts[axis];
    if (!cpr) return 0;
    return floor_div(2 * pulses * cpr + p->pulses_per_rev, 2 * p->pulses_per_rev);
}

/* DynamicGantry.rotor_pulses */
static double rotor_pulses(const pa_gantry *g, int axis) {
    return pa_stepper_position(g->motor[axis]) * (double)g->params.motor[axis].microstepping;
}

/* DynamicGantry._encoder_count */
static int64_t rotor_count(const pa_gantry *g, int axis) {
    double k = g->counts_per_rad[axis];
    if (k == 0.0) return 0;
    pa_stepper_state s;
    pa_stepper_state_of(g->motor[axis], &s);
    return (int64_t)floor((s.theta - g->theta0[axis]) * k + 0.5);
}

/* Gantry._inputs (over DynamicGantry._positions and _encoder_count in dynamic mode): the plant's PLC inputs at t. */
PA_API void pa_gantry_inputs(pa_gantry *g, double t, pa_plant_inputs *in) {
    int dynamic = g->params.dynamic;
    double xp = dynamic ? rotor_pulses(g, 0) : (double)g->x.position;
    double yp = dynamic ? rotor_pulses(g, 1) : (double)g->y.position;
    const double *xl = g->params.x_limits, *yl = g->params.y_limits;
    if (g->has_trips || !(xl[0] <= xp && xp <= xl[1] && yl[0] <= yp && yp <= yl[1])
            || !(g->limit_ok[0] && g->limit_ok[1])) {
        in->x_limit_ok = limit_ok_at(g, 0, xp, t);
        in->y_limit_ok = limit_ok_at(g, 1, yp, t);
    } else {
        in->x_limit_ok = in->y_limit_ok = 1;       /* the common case: inside the travel, no trips */
    }
    in->estop_ok = g->has_estops ? estop_ok(g, t) : 1;
    in->tray_done = g->tray_done;
    in->x_running = g->x.running;
    in->y_running = g->y.running;
    in->x_count = g->x.count;
    in->y_count = g->y.count;
    if (dynamic) {
        in->x_encoder = rotor_count(g, 0);
        in->y_encoder = rotor_count(g, 1);
    } else {
        in->x_encoder = encoder_count(&g->params, 0, g->x.position - g->params.home[0]);
        in->y_encoder = encoder_count(&g->params, 1, g->y.position - g->params.home[1]);
    }
}

/* BurstEvents.between: the step events of (t0, t1] of one axis's burst log
   into g->events; their number. */
static size_t burst_events(pa_gantry *g, int axis, double t0, double t1) {
    const pa_pto *p = axis ? &g->y : &g->x;
    size_t *i = &g->cursor_burst[axis];
    int64_t *k = &g->cursor_pulse[axis];
    size_t out = 0;
    while (*i < p->bursts.len) {
        const pa_burst *b = &p->bursts.v[*i];
        while (*k < b->n) {
            double t = b->t_first + (double)*k * b->period;
            if (t > t1 + 1e-12) return out;
            if (b->step != 0 && t > t0) {
                if (out == g->events_cap) {
                    size_t cap = g->events_cap ? 2 * g->events_cap : 256;
                    pa_step_event *w = realloc(g->events, cap * sizeof *w);
                    if (!w) {
                        g->oom = 1;
                        return out;
                    }
                    g->events = w;
                    g->events_cap = cap;
                }
                g->events[out++] = (pa_step_event){t, b->step};
            }
            (*k)++;
        }
        if (*i == p->bursts.len - 1) return out;
        (*i)++;
        *k = 0;
    }
    return out;
}

/* room for one more sample in every column */
static int grow_samples(pa_samples *a) {
    if (a->dropped) return 0; /* some columns were let go, the others not: no whole row */
    if (a->len < a->cap) return 1;
    size_t cap2 = a->cap ? 2 * a->cap : 256;
    for (int k = 0; k < PA_SAMPLE_COLUMNS; k++) {
        double *w = realloc(a->col[k], cap2 * sizeof *w);
        if (!w) return 0;
        a->col[k] = w;
    }
    a->cap = cap2;
    return 1;
}

/* DynamicGantry.apply after the machine: both motors over the interval, one sample. */
static void drive_motors(pa_gantry *g, double t_s, double t_end) {
    pa_samples *a = &g->samples;
    if (!grow_samples(a)) {
        g->oom = 1;
        return;
    }
    size_t row = a->len++;
    a->col[0][row] = t_end;
    for (int axis = 0; axis < 2; axis++) {
        pa_stepper *m = g->motor[axis];
        size_t n = burst_events(g, axis, t_s, t_end);
        pa_times *at = &g->at_steps[axis];
        while (at->cap < at->len + n) {
            if (!grow((void **)&at->v, &at->cap, at->cap, sizeof *at->v)) {
                g->oom = 1;
                return;
            }
        }
        pa_stepper_advance(m, t_end, g->events, n, n ? at->v + at->len : NULL);
        at->len += n;
        pa_stepper_stats st;
        pa_stepper_take_stats(m, &st);
        double pos = pa_stepper_position(m), cmd = pa_stepper_command(m);
        double *const *v = a->col + 1 + axis * PA_ROTOR_COLUMNS;
        v[0][row] = pos;
        v[1][row] = cmd;
        v[2][row] = st.steps ? st.lag_sum / (double)st.steps : cmd - pos;
        v[3][row] = st.steps ? st.lag_peak : fabs(cmd - pos);
        v[4][row] = st.steps ? st.pos_max : pos;
        v[5][row] = st.steps ? st.pos_min : pos;
    }
}

/* Gantry.apply: the machine over [t_s, t_s + dt_s]; the inputs at its end. */
PA_API void pa_gantry_apply(pa_gantry *g, const pa_registers *x, const pa_registers *y,
                            int gripper, int advance, double t_s, double dt_s, pa_plant_inputs *in) {
    if (g->next_pending < g->n_faults && g->faults[g->next_pending].at_s <= t_s) activate(g, t_s);
    pto_apply(&g->x, t_s, dt_s, x);
    pto_apply(&g->y, t_s, dt_s, y);
    double t_end = t_s + dt_s;
    if ((gripper != 0) != g->gripper_closed) {
        g->gripper_closed = gripper != 0;
        if (!push_event(&g->gripper, t_s, g->gripper_closed)) g->oom = 1;
    }
    if (advance || g->has_tray_since) tray(g, advance != 0, t_s, t_end);
    if (g->params.dynamic) drive_motors(g, t_s, t_end);
    pa_gantry_inputs(g, t_end, in);
}

/* ---------------------------------------------------------------- the state, for the owner */

static const pa_pto *axis_of(const pa_gantry *g, int axis) { return axis ? &g->y : &g->x; }

/* PulseOutput's public attributes */
PA_API void pa_gantry_axis(const pa_gantry *g, int axis, pa_axis_state *out) {
    const pa_pto *p = axis_of(g, axis);
    out->position = g->params.dynamic ? (int64_t)floor(rotor_pulses(g, axis) + 0.5) : p->position;
    out->count = p->count;
    out->pulses_total = p->pulses_total;
    out->clamped_intervals = p->clamped_intervals;
    out->running = p->running;
    out->blocked = p->blocked;
    out->n_bursts = (int64_t)p->bursts.len;
    out->n_starts = (int64_t)p->starts.len;
    out->n_switches = (int64_t)p->switches.len;
}

PA_API const pa_burst *pa_gantry_bursts(const pa_gantry *g, int axis) { return axis_of(g, axis)->bursts.v; }
PA_API const double *pa_gantry_starts(const pa_gantry *g, int axis) { return axis_of(g, axis)->starts.v; }
PA_API const double *pa_gantry_switches(const pa_gantry *g, int axis) { return axis_of(g, axis)->switches.v; }

/* Gantry's public attributes and GantryLog's lengths */
PA_API void pa_gantry_state_of(const pa_gantry *g, pa_gantry_state *out) {
    out->rows_advanced = g->rows_advanced;
    out->gripper_closed = g->gripper_closed;
    out->oom = g->oom || g->x.oom || g->y.oom;
    out->n_gripper = (int64_t)g->gripper.len;
    out->n_tray_advances = (int64_t)g->tray_advances.len;
    out->n_limit_open = (int64_t)g->limit_open.len;
}

PA_API const pa_event *pa_gantry_gripper(const pa_gantry *g) { return g->gripper.v; }
PA_API const double *pa_gantry_tray_advances(const pa_gantry *g) { return g->tray_advances.v; }
PA_API const pa_event *pa_gantry_limit_open(const pa_gantry *g) { return g->limit_open.v; }

PA_API const double *pa_gantry_motor_column(const pa_gantry *g, int k, size_t *n) {
    if (k < 0 || k >= PA_SAMPLE_COLUMNS || !g->samples.col[k]) {
        *n = 0;
        return NULL;
    }
    *n = g->samples.len;
    return g->samples.col[k];
}

PA_API void pa_gantry_motor_drop(pa_gantry *g, int k) {
    pa_samples *a = &g->samples;
    if (k < 0 || k >= PA_SAMPLE_COLUMNS || !a->col[k]) return;
    free(a->col[k]);
    a->col[k] = NULL;
    if (++a->dropped < PA_SAMPLE_COLUMNS) return;
    a->len = a->cap = 0;
    a->dropped = 0;
}

PA_API int pa_gantry_motor_columns(void) { return PA_SAMPLE_COLUMNS; }

PA_API const double *pa_gantry_at_steps(const pa_gantry *g, int axis, size_t *n) {
    *n = g->at_steps[axis].len;
    return g->at_steps[axis].v;
}

PA_API double pa_gantry_rotor_pulses(const pa_gantry *g, int axis) {
    return g->params.dynamic ? rotor_pulses(g, axis) : (double)axis_of(g, axis)->position;
}

PA_API int pa_gantry_fault_time(const pa_gantry *g, int label, double *t) {
    if (label < 0 || label >= PA_MAX_FAULTS || !g->label_order[label]) return 0;
    *t = g->label_time[label];
    return g->label_order[label];
}
