(* pickarm: data types of the hand-written PLC program.
   The pulse tables are parallel arrays of elementary types, one array per
   column and axis, because matiec cannot initialise arrays of structs
   (docs/architecture.md, "Hand-written ST types").  One type per TYPE block:
   blark parses no more. *)

TYPE PA_REALS : ARRAY[1..255] OF REAL; END_TYPE

TYPE PA_UDINTS : ARRAY[1..255] OF UDINT; END_TYPE

TYPE PA_BOOLS : ARRAY[1..255] OF BOOL; END_TYPE

(* One axis of one move: section k plays Pulses[k] whole pulses in direction
   Forward[k], its frequency going from StartHz[k] to EndHz[k] (equal for the
   paper's staircase of Table 7). *)
TYPE PA_AXIS_TABLE :
STRUCT
    Sections   : INT;        (* sections in use, 1..255 *)
    StartHz    : PA_REALS;   (* frequency at the section start *)
    EndHz      : PA_REALS;   (* frequency at the section end (= StartHz for a staircase) *)
    Pulses     : PA_UDINTS;  (* whole pulses of the section *)
    Forward    : PA_BOOLS;   (* direction: TRUE = +axis *)
    DurationUs : PA_UDINTS;  (* planned duration, microseconds, for supervision *)
END_STRUCT;
END_TYPE

(* Parameters of the pick-and-drop sequence, filled by PA_LoadParams. *)
TYPE PA_PARAMS :
STRUCT
    Rows      : INT;         (* rows per tray *)
    GripUs    : UDINT;       (* dwell with the gripper closing, microseconds *)
    ReleaseUs : UDINT;       (* dwell with the gripper opening, microseconds *)
    ScanUs    : UDINT;       (* task interval, microseconds *)
    HomeHz    : REAL;        (* start-stop frequency, pulses/s: the recovery moves to home *)
END_STRUCT;
END_TYPE
