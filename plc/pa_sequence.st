(* pickarm: the pick-and-drop sequence of the paper's Figures 3 and 4.

   Home is above the pick point at tray-mouth height.  Per row: descend into
   the tray, grip, lift to the tray mouth, arc out to drop position 1 (odd
   rows) or 2 (even rows), release, arc back along the same table reversed,
   advance the tray by one row.  Interface, steps and ErrorID codes:
   plc/README.md. *)

(* The step that brings the arm home before the interrupted row continues
   at Resume: Y first, vertically to tray-mouth height (out of the tray cell,
   or down from the arc), then X along that level, then the gripper opened
   over the pick point, so a seedling still held is released back over its
   tray cell instead of being carried into the next pick. *)
FUNCTION PA_RecoverStep : INT
VAR_INPUT
    XPos    : DINT;   (* pulses from home *)
    YPos    : DINT;
    Gripper : BOOL;   (* TRUE = closed *)
    Resume  : INT;    (* the step that follows at home *)
END_VAR
IF YPos <> 0 THEN
    PA_RecoverStep := 100;
ELSIF XPos <> 0 THEN
    PA_RecoverStep := 110;
ELSIF Gripper THEN
    PA_RecoverStep := 120;
ELSE
    PA_RecoverStep := Resume;
END_IF;
END_FUNCTION

(* T := one constant section at Hz that moves an axis standing Steps pulses
   from home back to it (Steps = 0: nothing to play). *)
FUNCTION PA_HomeTable : BOOL
VAR_INPUT
    Steps : DINT;
    Hz    : REAL;
END_VAR
VAR_IN_OUT
    T : PA_AXIS_TABLE;
END_VAR
T.Sections := 1;
T.StartHz[1] := Hz;
T.EndHz[1] := Hz;
T.Pulses[1] := DINT_TO_UDINT(ABS(Steps));
T.Forward[1] := Steps < 0;
T.DurationUs[1] := REAL_TO_UDINT(UDINT_TO_REAL(T.Pulses[1]) * 1000000.0 / Hz);
PA_HomeTable := TRUE;
END_FUNCTION

FUNCTION_BLOCK PA_PickSequence
VAR_INPUT
    Execute       : BOOL;    (* rising edge: start a run, or resume a halted one (soft PLC: Start) *)
    Stop          : BOOL;    (* rising edge: finish the current step, then halt *)
    Reset         : BOOL;    (* rising edge: clear a latched fault once its cause is gone; abandon a halted run *)
    EStopOk       : BOOL;    (* FALSE = E-stop pressed (normally closed) *)
    XLimitOk      : BOOL;    (* FALSE = X travel limit tripped (normally closed) *)
    YLimitOk      : BOOL;    (* FALSE = Y travel limit tripped (normally closed) *)
    TrayDone      : BOOL;    (* tray drive finished advancing one row *)
    XRunning      : BOOL;
    YRunning      : BOOL;
    XCount        : UDINT;
    YCount        : UDINT;
    RowsRequest   : INT;     (* rows to run, 1..Params.Rows; 0 = a full tray *)
    TrayTimeoutUs : UDINT := 5000000;  (* longest tray advance before a fault *)
    (* The tables are kept between calls: give them once, before the first
       Execute edge (an FB's inputs hold their last value), not every scan. *)
    LiftX    : PA_AXIS_TABLE;
    LiftY    : PA_AXIS_TABLE;
    Arc1X    : PA_AXIS_TABLE;
    Arc1Y    : PA_AXIS_TABLE;
    Arc2X    : PA_AXIS_TABLE;
    Arc2Y    : PA_AXIS_TABLE;
    DescentX : PA_AXIS_TABLE;
    DescentY : PA_AXIS_TABLE;
END_VAR
VAR_IN_OUT
    Params   : PA_PARAMS;
END_VAR
VAR_OUTPUT
    Done           : BOOL;
    Busy           : BOOL;
    Active         : BOOL;
    CommandAborted : BOOL;   (* halted by Stop *)
    Error          : BOOL;   (* latched until a Reset edge with the cause gone *)
    ErrorID        : WORD;
    XEnable        : BOOL;
    XFreq          : REAL;
    XDir           : BOOL;
    XPreset        : UDINT;
    XNextFreq      : REAL;
    XNextDir       : BOOL;
    XNextCount     : UDINT;
    XNextValid     : BOOL;
    YEnable        : BOOL;
    YFreq          : REAL;
    YDir           : BOOL;
    YPreset        : UDINT;
    YNextFreq      : REAL;
    YNextDir       : BOOL;
    YNextCount     : UDINT;
    YNextValid     : BOOL;
    Gripper        : BOOL;   (* TRUE = closed *)
    TrayAdvance    : BOOL;   (* held TRUE until TrayDone *)
    MoveId         : INT;    (* 0 none, 1 lift, 2 arc1, 3 arc1 return, 4 arc2, 5 arc2 return, 6 descent, 7 recover *)
    SectionNo      : INT;    (* section of the move now playing, 1 = first played; 0 when no move *)
    RowNo          : INT;    (* row now handled, 1-based; 0 when idle *)
    StepNo         : INT;    (* sequence step, see plc/README.md *)
    XPos           : DINT;   (* X pulses from home, from every pulse the axis blocks played *)
    YPos           : DINT;   (* Y pulses from home (negative: down into the tray) *)
END_VAR
VAR CONSTANT
    ERR_ESTOP   : WORD := 16#1001;
    ERR_XLIMIT  : WORD := 16#1002;
    ERR_YLIMIT  : WORD := 16#1003;
    ERR_TRAY    : WORD := 16#1004;  (* TrayDone did not come within TrayTimeoutUs *)
    ERR_PARAMS  : WORD := 16#1005;  (* Params.Rows < 1, Params.ScanUs = 0 or Params.HomeHz <= 0 *)
    ERR_ROWS    : WORD := 16#1006;  (* RowsRequest outside 0..Params.Rows *)
    ERR_TABLES  : WORD := 16#1007;  (* a move's tables are not loaded or disagree *)
END_VAR
VAR
    (* steps, as literals in the CASE below (matiec takes no named CASE labels):
       0 idle, 10 descend, 20 grip, 30 lift, 40 arc out, 50 release,
       60 arc back, 70 tray advance, 80 halted, 90 fault,
       100 recover Y, 110 recover X, 120 release at home *)
    NextStep   : INT;
    ResumeStep : INT;       (* where a halted run resumes *)
    RowResume  : INT;       (* where the row goes on once a recovery is home: 10 or 70 *)
    FaultStep  : INT;       (* the step a fault interrupted *)
    Recover    : BOOL;      (* the halted run was interrupted by a fault: go home first *)
    XBase      : DINT;      (* XPos when the move now playing started *)
    YBase      : DINT;
    RecX       : PA_AXIS_TABLE;  (* the recovery move's tables *)
    RecY       : PA_AXIS_TABLE;
    Built      : BOOL;
    RowsToRun  : INT;
    MoveSel    : INT;       (* MoveId of the move step now (or last) selected *)
    MoveStep   : BOOL;      (* StepNo is a move step *)
    MvExec     : BOOL;      (* Execute of Mv *)
    StepEnded  : BOOL;
    Entry      : BOOL;      (* first scan in StepNo *)
    StopReq    : BOOL;
    ElapsedUs  : UDINT;     (* time in a dwell or tray step: scans x ScanUs *)
    Cause      : WORD;      (* safety input now tripped, 0 = none *)
    NewFault   : WORD;
    Mv         : PA_Move2;
    MvExecWas  : BOOL;      (* MvExec of the scan before: its rising edge is where Mv latches its tables *)
    StartEdge  : R_TRIG;
    StopEdge   : R_TRIG;
    ResetEdge  : R_TRIG;
END_VAR

StartEdge(CLK := Execute);
StopEdge(CLK := Stop);
ResetEdge(CLK := Reset);
NewFault := 16#0000;
StepEnded := FALSE;
IF NOT Execute THEN
    Done := FALSE;
    CommandAborted := FALSE;
END_IF;

(* Safety inputs are supervised in every step, idle included. *)
Cause := 16#0000;
IF NOT EStopOk THEN
    Cause := ERR_ESTOP;
ELSIF NOT XLimitOk THEN
    Cause := ERR_XLIMIT;
ELSIF NOT YLimitOk THEN
    Cause := ERR_YLIMIT;
END_IF;
IF Cause <> 16#0000 AND NOT Error THEN
    NewFault := Cause;
END_IF;

IF ResetEdge.Q THEN
    IF Error AND Cause = 16#0000 THEN
        Error := FALSE;
        ErrorID := 16#0000;
        IF FaultStep = 0 THEN
            StepNo := 0;
            RowNo := 0;
        ELSE
            (* the run is kept, halted: Start resumes it after a recovery
               home.  A row whose seedling was released (the release step
               had opened the gripper) goes on with its tray advance; any
               other is done again from its descent. *)
            IF FaultStep >= 10 AND FaultStep <= 70 THEN
                IF FaultStep < 50 OR (FaultStep = 50 AND Gripper) THEN
                    RowResume := 10;
                ELSE
                    RowResume := 70;
                END_IF;
            END_IF;
            IF FaultStep <> 80 THEN
                Recover := TRUE;
            END_IF;
            StepNo := 80;
        END_IF;
    ELSIF StepNo = 80 THEN
        StepNo := 0;             (* abandon the halted run *)
        RowNo := 0;
        CommandAborted := FALSE;
    END_IF;
END_IF;

(* Start or resume on the rising edge. *)
IF StartEdge.Q AND NOT Error AND NewFault = 16#0000 THEN
    IF StepNo = 0 THEN
        IF Params.Rows < 1 OR Params.ScanUs = 0 OR Params.HomeHz <= 0.0 THEN
            NewFault := ERR_PARAMS;
        ELSIF RowsRequest < 0 OR RowsRequest > Params.Rows THEN
            NewFault := ERR_ROWS;
        ELSIF NOT (PA_MoveTablesOk(X := LiftX, Y := LiftY)
                   AND PA_MoveTablesOk(X := Arc1X, Y := Arc1Y)
                   AND PA_MoveTablesOk(X := Arc2X, Y := Arc2Y)
                   AND PA_MoveTablesOk(X := DescentX, Y := DescentY)) THEN
            NewFault := ERR_TABLES;
        ELSE
            IF RowsRequest = 0 THEN
                RowsToRun := Params.Rows;
            ELSE
                RowsToRun := RowsRequest;
            END_IF;
            RowNo := 1;
            RowResume := 10;
            Recover := FALSE;
            (* from anywhere but home (an abandoned run), home first *)
            StepNo := PA_RecoverStep(XPos := XPos, YPos := YPos, Gripper := Gripper, Resume := 10);
            Entry := TRUE;
            StopReq := FALSE;
            Busy := TRUE;
            Done := FALSE;
            CommandAborted := FALSE;
        END_IF;
    ELSIF StepNo = 80 THEN
        IF Recover THEN
            StepNo := PA_RecoverStep(XPos := XPos, YPos := YPos, Gripper := Gripper, Resume := RowResume);
            Recover := FALSE;
        ELSE
            StepNo := ResumeStep;
        END_IF;
        Entry := TRUE;
        StopReq := FALSE;
        Busy := TRUE;
        CommandAborted := FALSE;
    END_IF;
END_IF;
IF StopEdge.Q AND Busy THEN
    StopReq := TRUE;
END_IF;

(* The move of this step; odd rows drop at position 1, even rows at 2. *)
MoveStep := StepNo = 10 OR StepNo = 30 OR StepNo = 40 OR StepNo = 60
            OR StepNo = 100 OR StepNo = 110;
IF StepNo = 100 OR StepNo = 110 THEN
    MoveSel := 7;
ELSIF StepNo = 10 THEN
    MoveSel := 6;
ELSIF StepNo = 30 THEN
    MoveSel := 1;
ELSIF StepNo = 40 OR StepNo = 60 THEN
    IF RowNo MOD 2 = 1 THEN
        MoveSel := 2;
    ELSE
        MoveSel := 4;
    END_IF;
    IF StepNo = 60 THEN
        MoveSel := MoveSel + 1;  (* the return: the same table reversed *)
    END_IF;
END_IF;

(* One instance plays every move; a fault raised above aborts it in this scan.
   Execute is low in a step's first scan, so that consecutive move steps
   (lift, arc out) each give it a fresh rising edge. *)
MvExec := MoveStep AND Busy AND NOT Entry;
IF MvExec AND NOT MvExecWas THEN
    XBase := XPos;
    YBase := YPos;
    (* Mv latches its tables with this edge: hand over the selected move's *)
    CASE MoveSel OF
        7:
            (* recovery: one axis at a time, at the start-stop frequency *)
            IF StepNo = 100 THEN
                Built := PA_HomeTable(Steps := 0, Hz := Params.HomeHz, T := RecX);
                Built := PA_HomeTable(Steps := YPos, Hz := Params.HomeHz, T := RecY);
            ELSE
                Built := PA_HomeTable(Steps := XPos, Hz := Params.HomeHz, T := RecX);
                Built := PA_HomeTable(Steps := 0, Hz := Params.HomeHz, T := RecY);
            END_IF;
            Mv.X := RecX;
            Mv.Y := RecY;
        1:
            Mv.X := LiftX;
            Mv.Y := LiftY;
        2, 3:
            Mv.X := Arc1X;
            Mv.Y := Arc1Y;
        4, 5:
            Mv.X := Arc2X;
            Mv.Y := Arc2Y;
    ELSE
        Mv.X := DescentX;
        Mv.Y := DescentY;
    END_CASE;
END_IF;
Mv(Execute := MvExec, Reverse := MoveSel = 3 OR MoveSel = 5, Abort := Error OR NewFault <> 16#0000,
   Reset := Reset, ScanUs := Params.ScanUs, XCount := XCount, XRunning := XRunning,
   YCount := YCount, YRunning := YRunning);
MvExecWas := MvExec;
(* the absolute position: every pulse played, also those of an aborted move *)
XPos := XBase + Mv.XPlayed;
YPos := YBase + Mv.YPlayed;

(* Step actions and their ends. *)
IF Busy AND NewFault = 16#0000 THEN
    IF Entry THEN
        ElapsedUs := 0;
    END_IF;
    CASE StepNo OF
        10, 30, 40, 60, 100, 110:
            IF Mv.Done THEN
                StepEnded := TRUE;
            ELSIF Mv.Error THEN
                NewFault := Mv.ErrorID;
            END_IF;
        20:
            Gripper := TRUE;
            IF ElapsedUs >= Params.GripUs THEN
                StepEnded := TRUE;
            ELSE
                ElapsedUs := ElapsedUs + Params.ScanUs;
            END_IF;
        50, 120:
            Gripper := FALSE;
            IF ElapsedUs >= Params.ReleaseUs THEN
                StepEnded := TRUE;
            ELSE
                ElapsedUs := ElapsedUs + Params.ScanUs;
            END_IF;
        70:
            (* TrayDone is read from the scan after TrayAdvance was first
               written, so a level left over from the last advance is ignored *)
            TrayAdvance := TRUE;
            IF TrayDone AND NOT Entry THEN
                TrayAdvance := FALSE;
                StepEnded := TRUE;
            ELSIF ElapsedUs >= TrayTimeoutUs THEN
                NewFault := ERR_TRAY;
            ELSE
                ElapsedUs := ElapsedUs + Params.ScanUs;
            END_IF;
    END_CASE;
    Entry := FALSE;
END_IF;

IF StepEnded THEN
    CASE StepNo OF
        10: NextStep := 20;
        20: NextStep := 30;
        30: NextStep := 40;
        40: NextStep := 50;
        50: NextStep := 60;
        60: NextStep := 70;
        100, 110, 120:
            NextStep := PA_RecoverStep(XPos := XPos, YPos := YPos, Gripper := Gripper,
                                       Resume := RowResume);
    ELSE
        (* 70: the row is finished *)
        IF RowNo >= RowsToRun THEN
            NextStep := 0;
        ELSE
            RowNo := RowNo + 1;
            NextStep := 10;
        END_IF;
    END_CASE;
    IF NextStep = 0 THEN
        StepNo := 0;
        RowNo := 0;
        Busy := FALSE;
        Done := TRUE;
    ELSIF StopReq THEN
        ResumeStep := NextStep;
        StepNo := 80;
        Busy := FALSE;
        CommandAborted := TRUE;
    ELSE
        StepNo := NextStep;
        Entry := TRUE;
    END_IF;
END_IF;

IF NewFault <> 16#0000 THEN
    Error := TRUE;
    ErrorID := NewFault;
    FaultStep := StepNo;
    StepNo := 90;
    Busy := FALSE;
    StopReq := FALSE;
END_IF;

(* Outputs.  On a fault both pulse outputs are off in this very scan and the
   tray drive stops; the gripper keeps its state, so a held seedling is not
   dropped where the arm stopped. *)
XEnable := Mv.XEnable;
XFreq := Mv.XFreq;
XDir := Mv.XDir;
XPreset := Mv.XPreset;
XNextFreq := Mv.XNextFreq;
XNextDir := Mv.XNextDir;
XNextCount := Mv.XNextCount;
XNextValid := Mv.XNextValid;
YEnable := Mv.YEnable;
YFreq := Mv.YFreq;
YDir := Mv.YDir;
YPreset := Mv.YPreset;
YNextFreq := Mv.YNextFreq;
YNextDir := Mv.YNextDir;
YNextCount := Mv.YNextCount;
YNextValid := Mv.YNextValid;
IF Error OR NOT EStopOk THEN
    XEnable := FALSE;
    XFreq := 0.0;
    XNextValid := FALSE;
    YEnable := FALSE;
    YFreq := 0.0;
    YNextValid := FALSE;
    TrayAdvance := FALSE;
END_IF;
IF MoveStep AND Busy THEN
    MoveId := MoveSel;
    SectionNo := Mv.SectionNo;
ELSE
    MoveId := 0;
    SectionNo := 0;
END_IF;
Active := Busy;
END_FUNCTION_BLOCK
