/* pickarm: the per-vertex path deviations of runner/sim/metrics.py in C.
 *
 * The definition lives in runner/sim/metrics.py's module docstring ("Path
 * deviation"); metrics.path_deviation is the reference and this kernel follows
 * it operation for operation, so that (built with -ffp-contract=off, no
 * fast-math) both give the same doubles; likewise metrics.blended_deviation
 * and pa_blended_deviation (rules 5-7).  Bound by runner/csim/__init__.py.
 */
#ifndef PA_PATHDEV_H
#define PA_PATHDEV_H

#include <stdint.h>

#include "plant.h"

/* Consecutive pulses of one axis, located in its burst log: metrics.Span plus
   the log (PulseTrainLog.bursts as pa_burst records). */
typedef struct {
    const pa_burst *bursts;
    int64_t n_bursts;
    int64_t burst;        /* burst holding the first pulse */
    int64_t offset;       /* the first pulse's index within that burst */
    int64_t count;        /* pulses in the span */
    int64_t position;     /* carriage position (steps) before the first pulse */
} pa_span;

/* Largest distance (out[0], m) and sum of squared distances (out[1], m^2) of
   the vertices of spans x and y from the circle (cx, cy, r).  Returns 0, or -1
   when a span is malformed or runs past its log (out untouched). */
PA_API int pa_path_deviation(const pa_span *x, const pa_span *y, double cx, double cy, double r,
                             double steps_per_m, double out[2]);

/* A blended move's planned path: segments (ax, ay) -> (bx, by) in metres, in
   X order, lo/hi each one's least and largest X (metrics.PlannedPath). */
typedef struct {
    const double *ax, *ay, *bx, *by, *lo, *hi;
    int64_t n;
} pa_polyline;

/* Largest distance (out[0], m) and sum of squared distances (out[1], m^2) of
   the vertices of spans x and y from the planned path, and their least
   corridor clearance in steps (*least; mouth, apex and the pick column's X
   in steps): metrics.blended_deviation, rules 1-2 and 5-7.  Returns 0, or -1
   when a span is malformed, runs past its log or holds no vertex (out and
   *least untouched). */
PA_API int pa_blended_deviation(const pa_span *x, const pa_span *y, const pa_polyline *path,
                                int64_t mouth, int64_t apex, int64_t column, double steps_per_m,
                                double out[2], int64_t *least);

/* The pulses before each of the n bursts and the carriage position before
   it, from `start` (runner.sim.pulse_accounting.AxisPulses.cum and .pos, the
   sums its Python path takes with itertools.accumulate): n + 1 of each. */
PA_API void pa_burst_sums(const pa_burst *bursts, int64_t n, int64_t start, int64_t *cum,
                          int64_t *pos);

#endif
