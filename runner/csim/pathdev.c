/* pickarm: the per-vertex path deviations in C (see pathdev.h).
 *
 * Vertices are the pulses of both spans in time order.  Each step takes the
 * earliest pulse (X first on a tie), then every further pulse of X and then
 * of Y at that same instant, and counts the one distance of the resulting
 * position once per pulse taken: vertices at one instant all see every pulse
 * of that instant (metrics.py, "Path deviation", rule 2).
 */
#include <math.h>

#include "pathdev.h"

/* The next pulse of a span: its time and step, while left > 0. */
typedef struct {
    const pa_burst *bursts;
    int64_t n_bursts, burst, offset, left;
    double t;
    int64_t step;
} cursor;

/* Point at the pulse (burst, offset), skipping exhausted bursts.  Pulse i of
   a burst is at t_first + i * period: the expression of PulseTrainLog. */
static int cursor_load(cursor *c) {
    if (c->left <= 0)
        return 0;
    for (;;) {
        if (c->burst >= c->n_bursts)
            return -1;
        const pa_burst *b = c->bursts + c->burst;
        if (c->offset < b->n) {
            c->t = b->t_first + (double)c->offset * b->period;
            c->step = b->step;
            return 0;
        }
        c->burst++;
        c->offset = 0;
    }
}

static int cursor_init(cursor *c, const pa_span *s) {
    if (s->n_bursts < 0 || s->burst < 0 || s->offset < 0 || s->count < 0)
        return -1;
    c->bursts = s->bursts;
    c->n_bursts = s->n_bursts;
    c->burst = s->burst;
    c->offset = s->offset;
    c->left = s->count;
    c->t = 0.0;
    c->step = 0;
    return cursor_load(c);
}

/* Take the pulse the cursor points at: move the position, point at the next. */
static int cursor_take(cursor *c, int64_t *position) {
    *position += c->step;
    c->left--;
    c->offset++;
    return cursor_load(c);
}

/* metrics.staircase_vertices: the next vertex, while either span has pulses
   left: the earliest pulse (X first on a tie), then every further pulse of X
   and then of Y at that same instant; *taken says how many pulses it took. */
static int next_vertex(cursor *x, cursor *y, int64_t *x_pos, int64_t *y_pos, int64_t *taken) {
    int take_x = y->left <= 0 || (x->left > 0 && x->t <= y->t);
    double t = take_x ? x->t : y->t;
    *taken = 1;
    if (cursor_take(take_x ? x : y, take_x ? x_pos : y_pos))
        return -1;
    for (; x->left > 0 && x->t <= t; (*taken)++)
        if (cursor_take(x, x_pos))
            return -1;
    for (; y->left > 0 && y->t <= t; (*taken)++)
        if (cursor_take(y, y_pos))
            return -1;
    return 0;
}

PA_API int pa_path_deviation(const pa_span *xs, const pa_span *ys, double cx, double cy, double r,
                             double steps_per_m, double out[2]) {
    cursor x, y;
    if (cursor_init(&x, xs) || cursor_init(&y, ys))
        return -1;
    int64_t x_pos = xs->position, y_pos = ys->position;
    double largest = 0.0, total = 0.0;
    while (x.left > 0 || y.left > 0) {
        int64_t taken;
        if (next_vertex(&x, &y, &x_pos, &y_pos, &taken))
            return -1;
        double dx = (double)x_pos / steps_per_m - cx;
        double dy = (double)y_pos / steps_per_m - cy;
        double d = fabs(sqrt(dx * dx + dy * dy) - r);
        if (d > largest)
            largest = d;
        double dd = d * d;
        for (; taken > 0; taken--)
            total += dd;
    }
    out[0] = largest;
    out[1] = total;
    return 0;
}

/* Rule 6: the distance of (x, y) from segment i. */
static double segment_distance(const pa_polyline *p, int64_t i, double x, double y) {
    double ax = p->ax[i], ay = p->ay[i];
    double dx = p->bx[i] - ax, dy = p->by[i] - ay;
    double length2 = dx * dx + dy * dy;
    double t = length2 == 0.0 ? 0.0 : ((x - ax) * dx + (y - ay) * dy) / length2;
    if (t < 0.0)
        t = 0.0;
    else if (t > 1.0)
        t = 1.0;
    double ex = x - (ax + t * dx);
    double ey = y - (ay + t * dy);
    return sqrt(ex * ex + ey * ey);
}

/* Rule 6: the distance of (x, y) from the path: from the first segment with
   hi >= x upwards while lo <= x + best, then downwards while hi >= x - best. */
static double path_distance(const pa_polyline *p, double x, double y) {
    int64_t a = 0, b = p->n;
    while (a < b) {
        int64_t m = a + (b - a) / 2;
        if (p->hi[m] < x)
            a = m + 1;
        else
            b = m;
    }
    double best = INFINITY;
    for (int64_t i = a; i < p->n && p->lo[i] <= x + best; i++) {
        double d = segment_distance(p, i, x, y);
        if (d < best)
            best = d;
    }
    for (int64_t i = a - 1; i >= 0 && p->hi[i] >= x - best; i--) {
        double d = segment_distance(p, i, x, y);
        if (d < best)
            best = d;
    }
    return best;
}

PA_API int pa_blended_deviation(const pa_span *xs, const pa_span *ys, const pa_polyline *path,
                                int64_t mouth, int64_t apex, int64_t column, double steps_per_m,
                                double out[2], int64_t *least) {
    cursor x, y;
    if (path->n < 1 || cursor_init(&x, xs) || cursor_init(&y, ys) || x.left + y.left <= 0)
        return -1;
    int64_t x_pos = xs->position, y_pos = ys->position;
    double largest = 0.0, total = 0.0;
    int64_t lowest = 0;
    int first = 1;
    while (x.left > 0 || y.left > 0) {
        int64_t taken;
        if (next_vertex(&x, &y, &x_pos, &y_pos, &taken))
            return -1;
        double d = path_distance(path, (double)x_pos / steps_per_m, (double)y_pos / steps_per_m);
        if (d > largest)
            largest = d;
        double dd = d * d;
        for (; taken > 0; taken--)
            total += dd;
        int64_t clearance = apex - y_pos;
        if (x_pos != column && y_pos - mouth < clearance)
            clearance = y_pos - mouth;
        if (first || clearance < lowest) {
            lowest = clearance;
            first = 0;
        }
    }
    out[0] = largest;
    out[1] = total;
    *least = lowest;
    return 0;
}

void pa_burst_sums(const pa_burst *bursts, int64_t n, int64_t start, int64_t *cum,
                   int64_t *pos) {
    cum[0] = 0;
    pos[0] = start;
    for (int64_t i = 0; i < n; i++) {
        cum[i + 1] = cum[i] + bursts[i].n;
        pos[i + 1] = pos[i] + bursts[i].n * bursts[i].step;
    }
}
