/* pickarm: the dynamic stepper axis, the C twin of codegen/motor/stepper.py
 * (see stepper.h).  Every function names the Python it mirrors; keep both in
 * step.  The right-hand sides, the RK4 stages, the hysteresis bridges'
 * switch location and the statistics are the Python expressions in the same
 * order of IEEE operations (no fused multiply-add: -ffp-contract=off), and
 * sin/cos are the libm's that Python's math module calls. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "stepper.h"
#include "cancel.h"

/* stepper.py FRICTION_WIDTH_RAD_S */
#define PA_FRICTION_WIDTH_RAD_S 0.05
#define PA_PI 3.141592653589793
#define QUARTER (PA_PI / 4.0)
#define HALF (PA_PI / 2.0)

struct pa_stepper {
    pa_stepper_params p;
    pa_stepper_state s;
    pa_stepper_stats stats;
    double load_torque_n_m;
    int64_t substeps;
    int64_t cycle;             /* 4 x microstepping: reference_table's length */
    double *ref_a, *ref_b;     /* reference_table */
    int stepped;               /* StepperAxis._stepped */
    double fine_until;         /* StepperAxis._fine_until */
};

/* stepper.py FINE_WINDOW_TAUS */
#define FINE_WINDOW_TAUS 5.0

/* StepperAxis._rhs_constants */
typedef struct {
    double nr, km, td, r, inv_l, inv_j, b, cslope, tc, gmid, gslope, ghalf, dmp, inv_tf, kf;
} rhs_constants;

static rhs_constants constants(const pa_stepper_params *p) {
    rhs_constants c;
    c.nr = (double)p->rotor_teeth;
    c.km = p->km_n_m_per_a;
    c.td = p->detent_n_m;
    c.r = p->resistance_ohm;
    c.inv_l = 1.0 / p->inductance_h;
    c.inv_j = 1.0 / p->inertia_kg_m2;
    c.b = p->viscous_n_m_s;
    c.cslope = p->coulomb_n_m / PA_FRICTION_WIDTH_RAD_S;
    c.tc = p->coulomb_n_m;
    c.gmid = p->gravity_n_m * 0.5 * (1.0 / p->efficiency + p->efficiency);
    c.gslope = p->gravity_n_m * 0.5 * (1.0 / p->efficiency - p->efficiency) / PA_FRICTION_WIDTH_RAD_S;
    c.ghalf = p->gravity_n_m * 0.5 * (1.0 / p->efficiency - p->efficiency);
    c.dmp = p->oscillation_damping_n_m_s;
    c.inv_tf = 1.0 / p->command_filter_s;
    c.kf = HALF / (double)p->rotor_teeth / p->command_filter_s;
    return c;
}

static int64_t index_of(const pa_stepper *s, int64_t n) {
    int64_t k = n % s->cycle;                      /* Python's % is never negative */
    return k < 0 ? k + s->cycle : k;
}

/* reference_table */
static void reference_table(pa_stepper *s) {
    const pa_stepper_params *p = &s->p;
    int64_t m = p->microstepping;
    double ipk = sqrt(2.0) * p->current_a;
    for (int64_t k = 0; k < 4 * m; k++) {
        if (k % m == 0) {
            int64_t q = k / m;
            s->ref_a[k] = p->current_a * ((q == 0 || q == 3) ? 1.0 : -1.0);
            s->ref_b[k] = p->current_a * ((q == 0 || q == 1) ? 1.0 : -1.0);
        } else {
            double a = QUARTER + (double)k * HALF / (double)m;
            s->ref_a[k] = ipk * cos(a);
            s->ref_b[k] = ipk * sin(a);
        }
    }
}

/* StepperAxis.__init__ */
PA_API pa_stepper *pa_stepper_new(const pa_stepper_params *p, int64_t start_microsteps) {
    if (!p || !(p->inductance_h > 0 && p->inertia_kg_m2 > 0 && p->time_step_s > 0
                && p->rotor_teeth >= 1 && p->microstepping >= 1 && p->efficiency > 0
                && p->command_filter_s > 0 && p->oscillation_damping_n_m_s >= 0
                && p->long_step_s >= 0)
            || p->chopper < 0 || p->chopper >= PA_CHOPPERS
            || (p->interpolate && p->chopper == PA_CHOPPER_HYSTERESIS))
        return NULL;
    pa_stepper *s = calloc(1, sizeof *s);
    if (!s) return NULL;
    s->p = *p;
    s->cycle = 4 * (int64_t)p->microstepping;
    s->ref_a = malloc((size_t)s->cycle * sizeof *s->ref_a);
    s->ref_b = malloc((size_t)s->cycle * sizeof *s->ref_b);
    if (!s->ref_a || !s->ref_b) {
        pa_stepper_delete(s);
        return NULL;
    }
    reference_table(s);
    int64_t k = index_of(s, start_microsteps);
    double full_steps = (double)start_microsteps / (double)p->microstepping;
    s->s.theta = (QUARTER + full_steps * HALF) / (double)p->rotor_teeth;   /* AxisParams.theta_at */
    s->s.i_a = s->ref_a[k];
    s->s.i_b = s->ref_b[k];
    s->s.n = start_microsteps;
    s->s.cmd_f = full_steps;
    s->s.sw_a = s->s.sw_b = 1;
    s->stepped = p->long_step_s > 0 && p->chopper == PA_CHOPPER_AVERAGED && !p->interpolate;
    s->fine_until = -INFINITY;
    s->stats = (pa_stepper_stats){0, 0.0, 0.0, -INFINITY, INFINITY};
    return s;
}

PA_API void pa_stepper_delete(pa_stepper *s) {
    if (!s) return;
    free(s->ref_a);
    free(s->ref_b);
    free(s);
}

PA_API void pa_stepper_set_load(pa_stepper *s, double load_torque_n_m) { s->load_torque_n_m = load_torque_n_m; }
PA_API void pa_stepper_state_of(const pa_stepper *s, pa_stepper_state *out) { *out = s->s; }
PA_API int64_t pa_stepper_substeps(const pa_stepper *s) { return s->substeps; }

/* StepperAxis.take_stats */
PA_API void pa_stepper_take_stats(pa_stepper *s, pa_stepper_stats *out) {
    *out = s->stats;
    s->stats = (pa_stepper_stats){0, 0.0, 0.0, -INFINITY, INFINITY};
}

/* StepperAxis.position_full_steps (AxisParams.full_steps_at) */
PA_API double pa_stepper_position(const pa_stepper *s) {
    return ((double)s->p.rotor_teeth * s->s.theta - QUARTER) / HALF;
}

/* StepperAxis.command_full_steps */
PA_API double pa_stepper_command(const pa_stepper *s) {
    return (double)s->s.n / (double)s->p.microstepping;
}

/* StepperAxis.field_full_steps: the filtered command on an interpolating drive */
PA_API double pa_stepper_field(const pa_stepper *s) {
    return s->p.interpolate ? s->s.cmd_f : pa_stepper_command(s);
}

/* the statistics' update after one RK4 step (the `st is not None` blocks):
   ScanStats.note, the lag behind the drive's field fld */
static inline void note_step(pa_stepper_stats *st, double nr, double th, double fld) {
    double pos = (nr * th - QUARTER) / HALF;
    double lag = fld - pos;
    st->lag_sum += lag;
    if (fabs(lag) > st->lag_peak) st->lag_peak = fabs(lag);
    if (pos > st->pos_max) st->pos_max = pos;
    if (pos < st->pos_min) st->pos_min = pos;
}

/* The load torque of both right-hand sides: friction and gravity through the screw. */
static inline double load_of(const rhs_constants *c, double w) {
    if (w > PA_FRICTION_WIDTH_RAD_S) return c->tc + c->gmid + c->ghalf;
    if (w < -PA_FRICTION_WIDTH_RAD_S) return -c->tc + c->gmid - c->ghalf;
    return (c->cslope + c->gslope) * w + c->gmid;
}

typedef struct { double th, w, ia, ib, e, cf; } rk_state;

/* what _bridge's hold and f close over */
typedef struct {
    double hold_a, hold_b, lt, vmax, t_load, ipk, cmd;
    int feed, interp;
} bridge;

typedef struct { double a, b; } hold_v;

/* _bridge's hold: the bridge's (R + lt) i_ref, of the filtered command when interpolating */
static inline hold_v hold_of(const rhs_constants *c, const bridge *g, double cf) {
    if (!g->interp) return (hold_v){g->hold_a, g->hold_b};
    double a = QUARTER + cf * HALF;
    double qa = g->ipk * cos(a);
    double qb = g->ipk * sin(a);
    return (hold_v){c->r * qa + g->lt * qa, c->r * qb + g->lt * qb};
}

/* _bridge's f, the right-hand side of both integrators: the derivatives, the
   supply's power as the bridge gives it (e_bridge: the fixed step's) and as the
   windings take it (e_windings: the exponential integrator's), the bridge
   voltages (the clamp's state) */
typedef struct { double th, w, ia, ib, e_bridge, cf, va, vb, e_windings; } bridge_deriv;

static inline bridge_deriv bridge_f(const rhs_constants *c, const bridge *g, double th, double w,
                                        double ia, double ib, double cf, hold_v hv) {
    double x = c->nr * th;
    double sn = sin(x);
    double cs = cos(x);
    double ea = -c->km * w * sn;
    double eb = c->km * w * cs;
    double ha = hv.a, hb = hv.b;
    double va, vb;
    if (g->feed) {
        va = ha + ea - g->lt * ia;
        vb = hb + eb - g->lt * ib;
        if (va > g->vmax) va = g->vmax;
        else if (va < -g->vmax) va = -g->vmax;
        if (vb > g->vmax) vb = g->vmax;
        else if (vb < -g->vmax) vb = -g->vmax;
    } else {                   /* the supply through the series resistor: no bridge limit */
        va = ha - g->lt * ia;
        vb = hb - g->lt * ib;
    }
    double te = c->km * (ib * cs - ia * sn) - c->td * 4.0 * sn * cs * (cs * cs - sn * sn);
    double load = load_of(c, w);
    double lead = g->cmd - cf;
    double dw = (te - c->b * w - c->dmp * (w - c->kf * lead) - load - g->t_load) * c->inv_j;
    return (bridge_deriv){w,
                          dw,
                          (va - c->r * ia - ea) * c->inv_l,
                          (vb - c->r * ib - eb) * c->inv_l,
                          va * ia + vb * ib,
                          lead * c->inv_tf,
                          va,
                          vb,
                          c->r * (ia * ia + ib * ib) + (ea * ia + eb * ib)};
}

/* _averaged's stage: the right-hand side with the hold of the stage's command */
static inline rk_state f_averaged(const rhs_constants *c, const bridge *g, double th, double w, double ia,
                                  double ib, double cf) {
    bridge_deriv d = bridge_f(c, g, th, w, ia, ib, cf, hold_of(c, g, cf));
    return (rk_state){d.th, d.w, d.ia, d.ib, d.e_bridge, d.cf};
}

/* _bridge's setup */
static bridge bridge_of(const pa_stepper *s, const rhs_constants *c) {
    const pa_stepper_params *p = &s->p;
    int64_t k = index_of(s, s->s.n);
    double ra = s->ref_a[k], rb = s->ref_b[k];
    bridge g;
    g.vmax = p->supply_v;
    g.feed = p->chopper != PA_CHOPPER_LR;
    g.lt = g.feed ? p->inductance_h / p->current_tau_s : p->series_ohm;
    g.hold_a = c->r * ra + g.lt * ra;
    g.hold_b = c->r * rb + g.lt * rb;
    g.interp = p->interpolate;
    g.ipk = sqrt(2.0) * p->current_a;
    g.t_load = s->load_torque_n_m;
    g.cmd = (double)s->s.n / (double)p->microstepping;
    return g;
}

/* StepperAxis._averaged: n RK4 steps of length h with the averaged chopper. */
static void averaged(pa_stepper *s, double h, int64_t n) {
    const pa_stepper_params *p = &s->p;
    pa_stepper_state *st = &s->s;
    rhs_constants c = constants(p);
    bridge g = bridge_of(s, &c);
    int energy = p->track_energy;
    double th = st->theta, w = st->omega, ia = st->i_a, ib = st->i_b, e_in = st->energy_in_j;
    double cf = st->cmd_f;
    double h2 = 0.5 * h, h6 = h / 6.0;
    double cmd = g.cmd;
    for (int64_t j = 0; j < n; j++) {
        if (pa_cancelled) break; /* a signal: Python raises once this returns */
        rk_state d1 = f_averaged(&c, &g, th, w, ia, ib, cf);
        rk_state d2 = f_averaged(&c, &g, th + h2 * d1.th, w + h2 * d1.w, ia + h2 * d1.ia, ib + h2 * d1.ib,
                                 cf + h2 * d1.cf);
        rk_state d3 = f_averaged(&c, &g, th + h2 * d2.th, w + h2 * d2.w, ia + h2 * d2.ia, ib + h2 * d2.ib,
                                 cf + h2 * d2.cf);
        rk_state d4 = f_averaged(&c, &g, th + h * d3.th, w + h * d3.w, ia + h * d3.ia, ib + h * d3.ib,
                                 cf + h * d3.cf);
        th += h6 * (d1.th + 2.0 * (d2.th + d3.th) + d4.th);
        w += h6 * (d1.w + 2.0 * (d2.w + d3.w) + d4.w);
        ia += h6 * (d1.ia + 2.0 * (d2.ia + d3.ia) + d4.ia);
        ib += h6 * (d1.ib + 2.0 * (d2.ib + d3.ib) + d4.ib);
        cf += h6 * (d1.cf + 2.0 * (d2.cf + d3.cf) + d4.cf);
        if (energy) e_in += h6 * (d1.e + 2.0 * (d2.e + d3.e) + d4.e);
        note_step(&s->stats, c.nr, th, g.interp ? cf : cmd);
    }
    st->theta = th;
    st->omega = w;
    st->i_a = ia;
    st->i_b = ib;
    st->energy_in_j = e_in;
    st->cmd_f = cf;
    s->stats.steps += n;
    s->substeps += n;
}

/* etd_coefficients: ETDRK4's (E, E^2, Q, f1, f2, f3) for y' = -a y + N at step h;
   0 below ETD_MIN_Z (then the plain RK4 coefficients) */
#define ETD_MIN_Z 0.05
typedef struct { double e, e2, q, f1, f2, f3; } etd_coef;

static int etd_coefficients(double a, double h, etd_coef *out) {
    double z = -a * h;
    if (-z < ETD_MIN_Z) return 0;
    double e = exp(0.5 * z);
    double e2 = exp(z);
    double z3 = z * z * z;
    out->e = e;
    out->e2 = e2;
    out->q = h * (e - 1.0) / z;
    out->f1 = h * (-4.0 - z + e2 * (4.0 - 3.0 * z + z * z)) / z3;
    out->f2 = h * 2.0 * (2.0 + z + e2 * (-2.0 + z)) / z3;
    out->f3 = h * (-4.0 - 3.0 * z - z * z + e2 * (4.0 - z)) / z3;
    return 1;
}

/* stepper.py REST_* */
#define REST_CHECK_STEPS 10
#define REST_OMEGA_RAD_S 1e-4
#define REST_ALPHA_RAD_S2 0.1
#define REST_DI_A_S 1e-3
#define REST_FILTER_FULL_STEPS 1e-9

/* StepperAxis._exponential: n steps of length h of the exponential integrator;
   an axis at rest (may_rest: no energy tracked) is left as it is. */
static void exponential(pa_stepper *s, double h, int64_t n, int may_rest) {
    const pa_stepper_params *p = &s->p;
    pa_stepper_state *st = &s->s;
    rhs_constants c = constants(p);
    bridge g = bridge_of(s, &c);
    int energy = p->track_energy;
    double cmd = g.cmd;
    double a_free = (c.r + g.lt) * c.inv_l;
    etd_coef free_c, plain = {1.0, 1.0, 0.5 * h, h / 6.0, h / 3.0, h / 6.0};
    int has_free = etd_coefficients(a_free, h, &free_c);
    double e_half = exp(-0.5 * h * c.inv_tf);
    double e_full = exp(-h * c.inv_tf);
    double half_l = 0.5 * p->inductance_h;
    double th = st->theta, w = st->omega, ia = st->i_a, ib = st->i_b, e_in = st->energy_in_j;
    double cf = st->cmd_f;
    double h2 = 0.5 * h, h6 = h / 6.0;
    hold_v h0 = hold_of(&c, &g, cf);
    int64_t done = n;
    for (int64_t j = 0; j < n; j++) {
        if (pa_cancelled) break; /* a signal: Python raises once this returns */
        if (may_rest && j % REST_CHECK_STEPS == 0 && fabs(w) <= REST_OMEGA_RAD_S
                && fabs(cmd - cf) <= REST_FILTER_FULL_STEPS) {
            bridge_deriv d0 = bridge_f(&c, &g, th, w, ia, ib, cf, h0);
            if (fabs(d0.w) <= REST_ALPHA_RAD_S2 && fabs(d0.ia) <= REST_DI_A_S && fabs(d0.ib) <= REST_DI_A_S) {
                done = j;
                break;
            }
        }
        double cf_half = cmd + (cf - cmd) * e_half;
        double cf_end = cmd + (cf - cmd) * e_full;
        hold_v h1 = hold_of(&c, &g, cf_half), h2v = hold_of(&c, &g, cf_end);
        bridge_deriv d1 = bridge_f(&c, &g, th, w, ia, ib, cf, h0);
        /* a phase whose bridge is at the supply's limit has no fast decay to take exactly */
        int fa = has_free && !(g.feed && (d1.va == g.vmax || d1.va == -g.vmax));
        int fb = has_free && !(g.feed && (d1.vb == g.vmax || d1.vb == -g.vmax));
        double ka = fa ? a_free : 0.0, kb = fb ? a_free : 0.0;
        const etd_coef *ca = fa ? &free_c : &plain, *cb = fb ? &free_c : &plain;
        double na1 = d1.ia + ka * ia, nb1 = d1.ib + kb * ib;
        double ia2 = ca->e * ia + ca->q * na1, ib2 = cb->e * ib + cb->q * nb1;
        bridge_deriv d2 = bridge_f(&c, &g, th + h2 * d1.th, w + h2 * d1.w, ia2, ib2, cf_half, h1);
        double na2 = d2.ia + ka * ia2, nb2 = d2.ib + kb * ib2;
        double ia3 = ca->e * ia + ca->q * na2, ib3 = cb->e * ib + cb->q * nb2;
        bridge_deriv d3 = bridge_f(&c, &g, th + h2 * d2.th, w + h2 * d2.w, ia3, ib3, cf_half, h1);
        double na3 = d3.ia + ka * ia3, nb3 = d3.ib + kb * ib3;
        double ia4 = ca->e * ia2 + ca->q * (2.0 * na3 - na1);
        double ib4 = cb->e * ib2 + cb->q * (2.0 * nb3 - nb1);
        bridge_deriv d4 = bridge_f(&c, &g, th + h * d3.th, w + h * d3.w, ia4, ib4, cf_end, h2v);
        double na4 = d4.ia + ka * ia4, nb4 = d4.ib + kb * ib4;
        th += h6 * (d1.th + 2.0 * (d2.th + d3.th) + d4.th);
        w += h6 * (d1.w + 2.0 * (d2.w + d3.w) + d4.w);
        double ia1 = ca->e2 * ia + ca->f1 * na1 + ca->f2 * (na2 + na3) + ca->f3 * na4;
        double ib1 = cb->e2 * ib + cb->f1 * nb1 + cb->f2 * (nb2 + nb3) + cb->f3 * nb4;
        if (energy) /* the supply's work as the windings take it */
            e_in += half_l * ((ia1 * ia1 + ib1 * ib1) - (ia * ia + ib * ib))
                    + h6 * (d1.e_windings + 2.0 * (d2.e_windings + d3.e_windings) + d4.e_windings);
        ia = ia1;
        ib = ib1;
        cf = cf_end;
        h0 = h2v;
        note_step(&s->stats, c.nr, th, g.interp ? cf : cmd);
    }
    st->theta = th;
    st->omega = w;
    st->i_a = ia;
    st->i_b = ib;
    st->energy_in_j = e_in;
    st->cmd_f = cf;
    s->stats.steps += done;
    s->substeps += done;
}

/* _hysteresis's f */
static inline rk_state f_bridge(const rhs_constants *c, double t_load, double cmd, double th, double w,
                                double ia, double ib, double cf, double va, double vb) {
    double x = c->nr * th;
    double sn = sin(x);
    double cs = cos(x);
    double ea = -c->km * w * sn;
    double eb = c->km * w * cs;
    double te = c->km * (ib * cs - ia * sn) - c->td * 4.0 * sn * cs * (cs * cs - sn * sn);
    double load = load_of(c, w);
    double lead = cmd - cf;
    double dw = (te - c->b * w - c->dmp * (w - c->kf * lead) - load - t_load) * c->inv_j;
    return (rk_state){w, dw, (va - c->r * ia - ea) * c->inv_l, (vb - c->r * ib - eb) * c->inv_l,
                      va * ia + vb * ib, lead * c->inv_tf};
}

/* _hysteresis's rk4 */
static rk_state rk4_bridge(const rhs_constants *c, double t_load, double cmd, rk_state y, double h, double va,
                           double vb) {
    double h2 = 0.5 * h;
    rk_state d1 = f_bridge(c, t_load, cmd, y.th, y.w, y.ia, y.ib, y.cf, va, vb);
    rk_state d2 = f_bridge(c, t_load, cmd, y.th + h2 * d1.th, y.w + h2 * d1.w, y.ia + h2 * d1.ia,
                           y.ib + h2 * d1.ib, y.cf + h2 * d1.cf, va, vb);
    rk_state d3 = f_bridge(c, t_load, cmd, y.th + h2 * d2.th, y.w + h2 * d2.w, y.ia + h2 * d2.ia,
                           y.ib + h2 * d2.ib, y.cf + h2 * d2.cf, va, vb);
    rk_state d4 = f_bridge(c, t_load, cmd, y.th + h * d3.th, y.w + h * d3.w, y.ia + h * d3.ia,
                           y.ib + h * d3.ib, y.cf + h * d3.cf, va, vb);
    double h6 = h / 6.0;
    return (rk_state){y.th + h6 * (d1.th + 2.0 * (d2.th + d3.th) + d4.th),
                      y.w + h6 * (d1.w + 2.0 * (d2.w + d3.w) + d4.w),
                      y.ia + h6 * (d1.ia + 2.0 * (d2.ia + d3.ia) + d4.ia),
                      y.ib + h6 * (d1.ib + 2.0 * (d2.ib + d3.ib) + d4.ib),
                      y.e + h6 * (d1.e + 2.0 * (d2.e + d3.e) + d4.e),
                      y.cf + h6 * (d1.cf + 2.0 * (d2.cf + d3.cf) + d4.cf)};
}

/* _hysteresis's crossing: the fraction of the step at which a phase's
   current left its band in the direction its bridge drives it; 0 if it did
   not (*found says which). */
static double crossing(double y0, double y1, int sw, double ref, double half, int *found) {
    double edge = sw > 0 ? ref + half : ref - half;
    double g0 = (y0 - edge) * (double)sw, g1 = (y1 - edge) * (double)sw;
    if (g1 <= 0.0 || g0 >= 0.0) {
        *found = 0;
        return 0.0;
    }
    *found = 1;
    return g0 / (g0 - g1);
}

/* StepperAxis._hysteresis: RK4 with the switching bridges, each switch on a step boundary. */
static void hysteresis(pa_stepper *s, double t_end, double h_max) {
    const pa_stepper_params *p = &s->p;
    pa_stepper_state *st = &s->s;
    rhs_constants c = constants(p);
    int64_t k = index_of(s, st->n);
    double ra = s->ref_a[k], rb = s->ref_b[k];
    double half = 0.5 * p->band_a;
    double vmax = p->supply_v;
    double t_load = s->load_torque_n_m;
    rk_state y = {st->theta, st->omega, st->i_a, st->i_b, st->energy_in_j, st->cmd_f};
    double cmd = (double)st->n / (double)p->microstepping;
    double t = st->t;
    int64_t n_steps = 0;
    while (t_end - t > 1e-15) {
        if (pa_cancelled) break; /* a signal: Python raises once this returns */
        double rem = t_end - t;
        double h = rem < h_max ? rem : h_max;
        if ((y.ia - ra - half * (double)st->sw_a) * (double)st->sw_a >= 0.0) st->sw_a = -st->sw_a;
        if ((y.ib - rb - half * (double)st->sw_b) * (double)st->sw_b >= 0.0) st->sw_b = -st->sw_b;
        int sa = st->sw_a, sb = st->sw_b;
        rk_state y1 = rk4_bridge(&c, t_load, cmd, y, h, (double)sa * vmax, (double)sb * vmax);
        int has_a, has_b;
        double fa = crossing(y.ia, y1.ia, sa, ra, half, &has_a);
        double fb = crossing(y.ib, y1.ib, sb, rb, half, &has_b);
        if (has_a || has_b) {
            double frac = has_a && has_b ? (fb < fa ? fb : fa) : has_a ? fa : fb;
            h = h * frac;
            y1 = rk4_bridge(&c, t_load, cmd, y, h, (double)sa * vmax, (double)sb * vmax);
            if (has_a && fa <= frac * (1.0 + 1e-12)) st->sw_a = -sa;
            if (has_b && fb <= frac * (1.0 + 1e-12)) st->sw_b = -sb;
        }
        y = y1;
        t += h;
        n_steps += 1;
        note_step(&s->stats, c.nr, y.th, cmd);
    }
    st->theta = y.th;
    st->omega = y.w;
    st->i_a = y.ia;
    st->i_b = y.ib;
    st->energy_in_j = y.e;
    st->cmd_f = y.cf;
    s->stats.steps += n_steps;
    s->substeps += n_steps;
}

/* StepperAxis._integrate_to */
static void integrate_to(pa_stepper *s, double t_end) {
    int exp_ = s->p.long_step_s > 0 && s->p.chopper != PA_CHOPPER_HYSTERESIS;
    if (exp_ && s->s.t < s->fine_until) {
        /* a stepped reference's current transient: the fixed steps */
        double t_fine = t_end < s->fine_until ? t_end : s->fine_until;
        double fspan = t_fine - s->s.t;
        int64_t fn = (int64_t)ceil(fspan / s->p.time_step_s - 1e-9);
        if (fn < 1) fn = 1;
        averaged(s, fspan / (double)fn, fn);
        s->s.t = t_fine;
        if (t_end <= t_fine) return;
    }
    double span = t_end - s->s.t;
    int64_t n = (int64_t)ceil(span / (exp_ ? s->p.long_step_s : s->p.time_step_s) - 1e-9);
    if (n < 1) n = 1;
    double h = span / (double)n;
    if (exp_) exponential(s, h, n, !s->p.track_energy);
    else if (s->p.chopper != PA_CHOPPER_HYSTERESIS) averaged(s, h, n);
    else hysteresis(s, t_end, h);
    s->s.t = t_end;
}

/* StepperAxis._recheck_bridges */
static void recheck_bridges(pa_stepper *s) {
    pa_stepper_state *st = &s->s;
    double half = 0.5 * s->p.band_a;
    int64_t k = index_of(s, st->n);
    double ra = s->ref_a[k], rb = s->ref_b[k];
    if (st->i_a < ra - half) st->sw_a = 1;
    else if (st->i_a > ra + half) st->sw_a = -1;
    if (st->i_b < rb - half) st->sw_b = 1;
    else if (st->i_b > rb + half) st->sw_b = -1;
}

/* StepperAxis.advance */
PA_API void pa_stepper_advance(pa_stepper *s, double t1, const pa_step_event *events, size_t n,
                               double *at_steps) {
    for (size_t i = 0; i < n; i++) {
        if (events[i].t > s->s.t) integrate_to(s, events[i].t);
        if (at_steps) at_steps[i] = pa_stepper_position(s);
        s->s.n += events[i].step;
        if (s->p.chopper == PA_CHOPPER_HYSTERESIS) recheck_bridges(s);
        else if (s->stepped) s->fine_until = events[i].t + FINE_WINDOW_TAUS * s->p.current_tau_s;
    }
    if (t1 > s->s.t) integrate_to(s, t1);
}
