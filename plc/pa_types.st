(* pickarm: data types of the hand-written PLC program.
   The pulse tables are parallel arrays of elementary types, one array per
   column and axis, because matiec cannot initialise arrays of structs
   (docs/architecture.md, "Hand-written ST types").  One type per TYPE block:
   blark parses no more.  Enumerations have no explicit values (matiec
   refuses them); their value names are global identifiers in matiec, so each
   carries its type's prefix. *)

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

(* One move: both axes' tables, which share the section boundaries. *)
TYPE PA_MOVE_TABLE :
STRUCT
    X : PA_AXIS_TABLE;
    Y : PA_AXIS_TABLE;
END_STRUCT;
END_TYPE

(* The four tables of a pick-and-drop cycle; the returns play the arcs
   reversed. *)
TYPE PA_CYCLE_TABLES :
STRUCT
    Lift    : PA_MOVE_TABLE;
    Arc1    : PA_MOVE_TABLE;
    Arc2    : PA_MOVE_TABLE;
    Descent : PA_MOVE_TABLE;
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
    Blended   : BOOL;        (* the blended plan: out and back are one move each *)
    PulsesPerRev   : UDINT;  (* pulses per motor revolution (steps x microstepping) *)
    XEncoderCounts : UDINT;  (* X encoder counts per revolution, 0 = no encoder *)
    YEncoderCounts : UDINT;  (* Y encoder counts per revolution, 0 = no encoder *)
    FollowWindow   : UDINT;  (* following-error window, pulses, 0 = not supervised *)
END_STRUCT;
END_TYPE

(* The registers the PLC writes to one axis's pulse output every scan
   (docs/architecture.md, "Pulse-output (PTO) hardware interface"). *)
TYPE PA_PTO_REGS :
STRUCT
    Enable    : BOOL;        (* its rising edge resets Count; FALSE stops at once *)
    Freq      : REAL;        (* Hz of the segment now playing *)
    Dir       : BOOL;        (* TRUE = +axis *)
    Preset    : UDINT;       (* Count at which the segment now playing ends *)
    NextFreq  : REAL;        (* the queued segment, taken at the pulse that reaches Preset *)
    NextDir   : BOOL;
    NextCount : UDINT;       (* its pulses *)
    NextValid : BOOL;        (* a segment is queued *)
    (* The two sections as planned, for a pulse module that plays a ramp by
       itself (the network plant at wall pace, docs/modbus-map.md): a pulse
       output that takes only Freq ignores them. *)
    FromHz        : REAL;    (* the section now playing: its frequency where it begins *)
    ToHz          : REAL;    (* ... where it ends (= FromHz: no ramp) *)
    SectionUs     : UDINT;   (* ... its planned duration, microseconds *)
    SectionPulses : UDINT;   (* ... its pulses (0: none playing) *)
    NextFromHz    : REAL;    (* the queued section's, 0 when none is queued *)
    NextToHz      : REAL;
    NextUs        : UDINT;
END_STRUCT;
END_TYPE

(* What one axis's pulse output reports back every scan. *)
TYPE PA_PTO_STATUS :
STRUCT
    Count   : UDINT;         (* pulses since Enable rose *)
    Running : BOOL;          (* emitting *)
END_STRUCT;
END_TYPE

(* One section of an axis table as it is played (PA_SectionChain): in play
   order, so a reversed table's section runs from its end frequency to its
   start frequency, in the inverted direction. *)
TYPE PA_SECTION :
STRUCT
    Pulses     : UDINT;      (* whole pulses, 0 = a dwell *)
    FromHz     : REAL;       (* frequency where it begins, in play order *)
    ToHz       : REAL;       (* ... and where it ends *)
    Forward    : BOOL;       (* direction as played: TRUE = +axis *)
    DurationUs : UDINT;      (* planned duration, microseconds *)
END_STRUCT;
END_TYPE

(* What PA_AxisPto does with its pulse output: nothing (IDLE), play a
   section's pulses (PLAYING), wait out a zero-pulse section (DWELLING), or
   hold it off with a latched fault until a Reset edge (ERROR). *)
TYPE PA_AXIS_STATE : (AXIS_IDLE, AXIS_PLAYING, AXIS_DWELLING, AXIS_ERROR); END_TYPE

(* The steps of PA_PickSequence, in the order of their step numbers
   (PA_StepNo, plc/README.md). *)
TYPE PA_SEQ_STEP :
(
    STEP_IDLE,
    STEP_DESCEND,
    STEP_GRIP,
    STEP_LIFT,
    STEP_ARC_OUT,
    STEP_RELEASE,
    STEP_ARC_BACK,
    STEP_TRAY_ADVANCE,
    STEP_HALTED,
    STEP_FAULT,
    STEP_RECOVER_Y,
    STEP_RECOVER_X,
    STEP_HOME_RELEASE
);
END_TYPE

(* The move a sequence step plays, in the order of the soft PLC's MoveId
   numbers (PA_MoveId). *)
TYPE PA_MOVE :
(
    MOVE_NONE,
    MOVE_LIFT,
    MOVE_ARC1,
    MOVE_ARC1_BACK,
    MOVE_ARC2,
    MOVE_ARC2_BACK,
    MOVE_DESCENT,
    MOVE_RECOVER
);
END_TYPE
