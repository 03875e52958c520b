/* pickarm: the C scan loop.
 *
 * The C twin of runner/sim/loop.py run_loop() between two operator actions:
 * each scan writes the plant's inputs into the program's input image, runs
 * the program once (the scan function the PLC library exports), notes the
 * recorder's keys when they change, and drives the gantry (plant.h) with the
 * outputs over the following scan interval.  Python (runner/sim/c_loop.py)
 * owns the operator: it writes the push buttons between chunks and runs a
 * chunk up to the next scan at which the operator could act, so the operator
 * script behaves exactly as in the Python loop.  A chunk also ends after any
 * scan that changed Fault or SeqBusy, the only outputs the operator reacts to.
 *
 * The PLC program lives in another library: the loop reaches it through the
 * scan function's address and the addresses of its two process images, and
 * finds each signal in them through byte offsets, all given at pa_loop_new.
 */
#ifndef PA_LOOP_H
#define PA_LOOP_H

#include <stddef.h>
#include <stdint.h>

#include "plant.h"

/* The signals the loop reads or writes, in the order of the offsets given to
   pa_loop_new and of pa_loop_input_names / pa_loop_output_names
   (runner/signals.py LOOP_INPUTS and LOOP_OUTPUTS, with their IEC types). */
enum { I_START, I_STOP, I_RESET, I_ROWS, I_ESTOP_OK, I_XLIMIT_OK, I_YLIMIT_OK, I_TRAY_DONE,
       I_XRUNNING, I_YRUNNING, I_XCOUNT, I_YCOUNT, I_XENCODER, I_YENCODER, I_COUNT };
/* the eight PTO registers per axis (pa_registers order), the plant's other
   outputs, then the recorder's keys the plant does not take */
enum { O_X = 0, O_Y = 8, O_GRIPPER = 16, O_TRAY_ADVANCE, O_MOVE_ID, O_SECTION_NO, O_ROW_NO,
       O_FAULT, O_ERROR_ID, O_SEQ_BUSY, O_SEQ_DONE, O_COUNT };

/* The recorder's state tuple at the scans where it changed, in the order of
   pa_recorder_key_names (runner/signals.py RECORDER_KEYS). */
#define PA_RECORD_KEYS 9
typedef struct { double t; int32_t v[PA_RECORD_KEYS]; } pa_change;

/* Why pa_loop_run returned. */
enum { PA_RUN_CHUNK = 0, PA_RUN_DONE = 1, PA_RUN_FAULT = 2, PA_RUN_STOPPED = 3, PA_RUN_ERROR = -1 };

typedef struct {
    double scan_time_s;
    double settle_after_fault_s;
} pa_loop_params;

/* One scan of the PLC program, PLC time advanced by one scan time. */
typedef void (*pa_scan_fn)(void);

typedef struct pa_loop pa_loop;

/* A loop over the program (scan, in_image, out_image; offsets in I_* and O_*
   order) and the gantry g, which must stay alive as long as the loop.  The
   plant's initial inputs (Gantry.initial_inputs) are written into the input
   image.  NULL when memory is short or an argument is missing. */
PA_API pa_loop *pa_loop_new(const pa_loop_params *params, pa_gantry *g, pa_scan_fn scan,
                            void *in_image, const void *out_image, const long *in_off,
                            const long *out_off);
PA_API void pa_loop_delete(pa_loop *loop);
/* The operator's push buttons and RowsRequest for the scans to come. */
PA_API void pa_loop_operator(pa_loop *loop, int start, int stop, int reset, int rows);
/* Up to n_max scans (run_loop's body).  waiting_to_restart and
   halted_for_good are the operator's flags, constant between operator
   actions.  Returns why it stopped: PA_RUN_CHUNK after n_max scans or after
   a scan that changed Fault or SeqBusy, else the run's end (done, fault
   after the settle time, stopped). */
PA_API int pa_loop_run(pa_loop *loop, long n_max, int waiting_to_restart, int halted_for_good);

PA_API long long pa_loop_scans(const pa_loop *loop);
PA_API int pa_loop_fault(const pa_loop *loop);   /* Fault of the last scan */
PA_API int pa_loop_busy(const pa_loop *loop);    /* SeqBusy of the last scan */
PA_API int pa_loop_oom(const pa_loop *loop);     /* the recorder ran out of memory */
PA_API const pa_change *pa_loop_changes(const pa_loop *loop, size_t *n);

/* Time the program's scans and the plant's intervals of the runs to come
   (two clock reads a scan; for bench/sim_bench.py), and the nanoseconds
   spent in the program (which = 0) or the plant with the recorder (1). */
PA_API void pa_loop_profile(pa_loop *loop, int on);
PA_API long long pa_loop_profile_ns(const pa_loop *loop, int which);

PA_API extern const char *const pa_loop_input_names[];
PA_API extern const char *const pa_loop_output_names[];
PA_API extern const char *const pa_recorder_key_names[];

/* sizeof of the structs the Python binding mirrors, by name; 0 if unknown. */
PA_API size_t pa_sizeof(const char *type);

#endif
