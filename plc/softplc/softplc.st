(* pickarm: the soft PLC's I/O map.  This is the only file a vendor user
   replaces: it wires PA_PickSequence to the process image and loads the
   generated tables (plc/generated/pa_tables.st) on the first scan.  The
   addresses are fixed by docs/architecture.md, "Soft-PLC I/O map"; the
   runner reads them from the declarations below, one per line.  The
   CONFIGURATION (task and scan time) is written by the matiec backend. *)

PROGRAM SoftPlc
VAR
    Start       AT %IX0.0 : BOOL;   (* rising edge starts a run of RowsRequest rows *)
    Stop        AT %IX0.1 : BOOL;   (* rising edge: finish the current step, then halt *)
    Reset       AT %IX0.2 : BOOL;   (* rising edge clears a latched fault *)
    EStopOk     AT %IX0.3 : BOOL;   (* FALSE = E-stop pressed (normally closed) *)
    XLimitOk    AT %IX0.4 : BOOL;   (* FALSE = X travel limit tripped (normally closed) *)
    YLimitOk    AT %IX0.5 : BOOL;   (* FALSE = Y travel limit tripped (normally closed) *)
    TrayDone    AT %IX0.6 : BOOL;   (* tray drive finished advancing one row *)
    XRunning    AT %IX0.7 : BOOL;   (* X pulse output emitting *)
    YRunning    AT %IX1.0 : BOOL;   (* Y pulse output emitting *)
    XCount      AT %ID1 : UDINT;    (* X pulses since XEnable rose *)
    YCount      AT %ID2 : UDINT;    (* Y pulses since YEnable rose *)
    RowsRequest AT %IW3 : INT;      (* rows to run; 0 = a full tray *)
    XEncoder    AT %ID4 : DINT;     (* X encoder counts since power-up (0 without an encoder) *)
    YEncoder    AT %ID5 : DINT;     (* Y encoder counts since power-up *)
END_VAR
VAR
    XEnable     AT %QX0.0 : BOOL;
    XDir        AT %QX0.1 : BOOL;
    XNextDir    AT %QX0.2 : BOOL;
    XNextValid  AT %QX0.3 : BOOL;
    YEnable     AT %QX0.4 : BOOL;
    YDir        AT %QX0.5 : BOOL;
    YNextDir    AT %QX0.6 : BOOL;
    YNextValid  AT %QX0.7 : BOOL;
    Gripper     AT %QX1.0 : BOOL;   (* TRUE = closed *)
    TrayAdvance AT %QX1.1 : BOOL;   (* held TRUE until TrayDone *)
    Fault       AT %QX1.2 : BOOL;   (* a latched fault *)
    SeqBusy     AT %QX1.3 : BOOL;
    SeqDone     AT %QX1.4 : BOOL;
    XFreq       AT %QD1 : REAL;
    XPreset     AT %QD2 : UDINT;
    XNextFreq   AT %QD3 : REAL;
    XNextCount  AT %QD4 : UDINT;
    YFreq       AT %QD5 : REAL;
    YPreset     AT %QD6 : UDINT;
    YNextFreq   AT %QD7 : REAL;
    YNextCount  AT %QD8 : UDINT;
    MoveId      AT %QW9 : INT;      (* 0 idle, 1 lift, 2 arc1, 3 arc1 return, 4 arc2, 5 arc2 return, 6 descent, 7 recover *)
    SectionNo   AT %QW10 : INT;     (* section now playing, 0 when idle *)
    ErrorID     AT %QW11 : WORD;    (* latched fault code, plc/README.md *)
    RowNo       AT %QW12 : INT;     (* row now being handled *)
END_VAR
VAR
    Loaded     : BOOL;
    Params     : PA_PARAMS;
    Cycle      : PA_CYCLE_TABLES;
    XPtoStatus : PA_PTO_STATUS;
    YPtoStatus : PA_PTO_STATUS;
    Seq        : PA_PickSequence;
END_VAR

(* First scan: fill the tables.  Each call stands first in its AND so that
   every one is made. *)
IF NOT Loaded THEN
    Loaded := PA_LoadLift(X := Cycle.Lift.X, Y := Cycle.Lift.Y);
    Loaded := PA_LoadArc1(X := Cycle.Arc1.X, Y := Cycle.Arc1.Y) AND Loaded;
    Loaded := PA_LoadArc2(X := Cycle.Arc2.X, Y := Cycle.Arc2.Y) AND Loaded;
    Loaded := PA_LoadDescent(X := Cycle.Descent.X, Y := Cycle.Descent.Y) AND Loaded;
    Loaded := PA_LoadParams(P := Params) AND Loaded;
    (* hand the tables to the sequence once: it keeps them between calls *)
    Seq.Tables := Cycle;
END_IF;

XPtoStatus.Count := XCount;
XPtoStatus.Running := XRunning;
YPtoStatus.Count := YCount;
YPtoStatus.Running := YRunning;
Seq(Execute := Start, Stop := Stop, Reset := Reset,
    EStopOk := EStopOk, XLimitOk := XLimitOk, YLimitOk := YLimitOk, TrayDone := TrayDone,
    XPtoStatus := XPtoStatus, YPtoStatus := YPtoStatus,
    RowsRequest := RowsRequest, XEncoder := XEncoder, YEncoder := YEncoder, Params := Params);

(* The located outputs are elementary: the registers' members one by one. *)
XEnable := Seq.XPto.Enable;
XFreq := Seq.XPto.Freq;
XDir := Seq.XPto.Dir;
XPreset := Seq.XPto.Preset;
XNextFreq := Seq.XPto.NextFreq;
XNextDir := Seq.XPto.NextDir;
XNextCount := Seq.XPto.NextCount;
XNextValid := Seq.XPto.NextValid;
YEnable := Seq.YPto.Enable;
YFreq := Seq.YPto.Freq;
YDir := Seq.YPto.Dir;
YPreset := Seq.YPto.Preset;
YNextFreq := Seq.YPto.NextFreq;
YNextDir := Seq.YPto.NextDir;
YNextCount := Seq.YPto.NextCount;
YNextValid := Seq.YPto.NextValid;
Gripper := Seq.Gripper;
TrayAdvance := Seq.TrayAdvance;
Fault := Seq.Error;
SeqBusy := Seq.Busy;
SeqDone := Seq.Done;
MoveId := PA_MoveId(SeqMove := Seq.CurrentMove);
SectionNo := Seq.SectionNo;
ErrorID := Seq.ErrorID;
RowNo := Seq.RowNo;
END_PROGRAM
