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
    (* CAN: what the CAN stack delivers (plc/can/pickarm.dbc, runner/can) *)
    HostStart       AT %IX2.0 : BOOL;   (* PA_Command: the newest command frame's bits *)
    HostStop        AT %IX2.1 : BOOL;
    HostReset       AT %IX2.2 : BOOL;
    HostRemoteStop  AT %IX2.3 : BOOL;
    Drives402       AT %IX2.4 : BOOL;   (* the axes are CiA 402 drives on the drive bus *)
    XDriveLost      AT %IX2.5 : BOOL;   (* X drive's heartbeat missed its consumer time *)
    YDriveLost      AT %IX2.6 : BOOL;
    HostRows        AT %IW20 : INT;     (* PA_Command: rows to run; 0 = a full tray *)
    HostCounter     AT %IW21 : UINT;    (* PA_Command: rolling counter, 0..15 *)
    HostFrames      AT %IW22 : UINT;    (* command frames delivered so far *)
    CanBusState     AT %IW23 : INT;     (* 0 error active, 1 error passive, 2 bus-off *)
    CanRxRejected   AT %IW24 : UINT;    (* frames of the DBC refused (wrong DLC) so far *)
    CanRxUnknown    AT %IW25 : UINT;    (* frames of unknown identifiers ignored so far *)
    XDriveStatus    AT %IW26 : WORD;    (* X drive's statusword 0x6041 *)
    YDriveStatus    AT %IW27 : WORD;
    XDriveActual    AT %ID20 : DINT;    (* X drive's position actual 0x6064, pulses from power-up *)
    YDriveActual    AT %ID21 : DINT;
    XDriveFollowing AT %ID22 : DINT;    (* X drive's following error actual 0x60F4, pulses *)
    YDriveFollowing AT %ID23 : DINT;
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
    (* CAN: what the CAN stack sends (plc/can/pickarm.dbc) *)
    HostOk          AT %QX2.0 : BOOL;   (* no host timeout *)
    XDriveReset     AT %QX2.1 : BOOL;   (* ask the drive master for a fault reset *)
    YDriveReset     AT %QX2.2 : BOOL;
    StatusStepNo    AT %QW20 : INT;     (* PA_PickSequence.StepNo *)
    StatusState     AT %QW21 : INT;     (* PA_SeqState: 0 idle, 1 running, 2 done, 3 halted, 4 fault *)
    StatusRowsDone  AT %QW22 : INT;     (* rows finished in this run *)
    LinkCause       AT %QW23 : WORD;    (* PA_HostLink.Cause: the link fault now present *)
    LinkCmdLost     AT %QW24 : UINT;    (* command frames missed *)
    LinkCmdDuplicates AT %QW25 : UINT;  (* command frames repeated or late, ignored *)
    StatusXPos      AT %QD20 : DINT;    (* X pulses from home, PA_PickSequence.XPos *)
    StatusYPos      AT %QD21 : DINT;
    DiagXFollowing  AT %QD22 : DINT;    (* X following error, pulses (CiA 402 drive or encoder) *)
    DiagYFollowing  AT %QD23 : DINT;
    DiagXStepsLost  AT %QD24 : DINT;    (* X pulses played minus where the axis stands, at standstill *)
    DiagYStepsLost  AT %QD25 : DINT;
    (* the sections as planned, for a pulse module that ramps by itself
       (PA_PTO_REGS; the in-process pulse output plays Freq only) *)
    XFromHz         AT %QD30 : REAL;
    XToHz           AT %QD31 : REAL;
    XSectionUs      AT %QD32 : UDINT;
    XSectionPulses  AT %QD33 : UDINT;
    XNextFromHz     AT %QD34 : REAL;
    XNextToHz       AT %QD35 : REAL;
    XNextUs         AT %QD36 : UDINT;
    YFromHz         AT %QD40 : REAL;
    YToHz           AT %QD41 : REAL;
    YSectionUs      AT %QD42 : UDINT;
    YSectionPulses  AT %QD43 : UDINT;
    YNextFromHz     AT %QD44 : REAL;
    YNextToHz       AT %QD45 : REAL;
    YNextUs         AT %QD46 : UDINT;
END_VAR
VAR
    Loaded     : BOOL;
    Params     : PA_PARAMS;
    Cycle      : PA_CYCLE_TABLES;
    XPtoStatus : PA_PTO_STATUS;
    YPtoStatus : PA_PTO_STATUS;
    Seq        : PA_PickSequence;
    Link       : PA_HostLink;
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
(* The push buttons and a host's command frame, merged by the host link,
   whose supervision is one more cause of the sequence's faults. *)
Link(Execute := TRUE, Reset := Reset, LocalStart := Start, LocalStop := Stop,
     LocalRows := RowsRequest, ScanUs := Params.ScanUs,
     HostStart := HostStart, HostStop := HostStop, HostReset := HostReset,
     HostRemoteStop := HostRemoteStop, HostRows := HostRows, HostCounter := HostCounter,
     HostFrames := HostFrames, BusOff := CanBusState = 2, Drives402 := Drives402,
     XDriveStatus := XDriveStatus, YDriveStatus := YDriveStatus,
     XDriveLost := XDriveLost, YDriveLost := YDriveLost,
     SeqStepNo := Seq.StepNo, SeqTrayAdvance := Seq.TrayAdvance, TrayDone := TrayDone);
Seq(Execute := Link.StartCmd, Stop := Link.StopCmd, Reset := Link.ResetCmd,
    EStopOk := EStopOk, XLimitOk := XLimitOk, YLimitOk := YLimitOk, TrayDone := TrayDone,
    XPtoStatus := XPtoStatus, YPtoStatus := YPtoStatus,
    RowsRequest := Link.RowsCmd, LinkFault := Link.Cause,
    XEncoder := XEncoder, YEncoder := YEncoder, Params := Params);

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
XFromHz := Seq.XPto.FromHz;
XToHz := Seq.XPto.ToHz;
XSectionUs := Seq.XPto.SectionUs;
XSectionPulses := Seq.XPto.SectionPulses;
XNextFromHz := Seq.XPto.NextFromHz;
XNextToHz := Seq.XPto.NextToHz;
XNextUs := Seq.XPto.NextUs;
YFromHz := Seq.YPto.FromHz;
YToHz := Seq.YPto.ToHz;
YSectionUs := Seq.YPto.SectionUs;
YSectionPulses := Seq.YPto.SectionPulses;
YNextFromHz := Seq.YPto.NextFromHz;
YNextToHz := Seq.YPto.NextToHz;
YNextUs := Seq.YPto.NextUs;
Gripper := Seq.Gripper;
TrayAdvance := Seq.TrayAdvance;
Fault := Seq.Error;
SeqBusy := Seq.Busy;
SeqDone := Seq.Done;
MoveId := PA_MoveId(SeqMove := Seq.CurrentMove);
SectionNo := Seq.SectionNo;
ErrorID := Seq.ErrorID;
RowNo := Seq.RowNo;
HostOk := Link.HostOk;
XDriveReset := Link.XDriveReset;
YDriveReset := Link.YDriveReset;
StatusStepNo := Seq.StepNo;
StatusState := PA_SeqState(Busy := Seq.Busy, Done := Seq.Done, Error := Seq.Error, StepNo := Seq.StepNo);
StatusRowsDone := Link.RowsDone;
LinkCause := Link.Cause;
LinkCmdLost := Link.CmdLost;
LinkCmdDuplicates := Link.CmdDuplicates;
StatusXPos := Seq.XPos;
StatusYPos := Seq.YPos;
(* The axes' diagnostics: from the CiA 402 drives, or else from the encoders
   the PLC supervises (0 without an encoder).  Steps lost: what the PLC played
   against where the axis is, taken once the axis stands; with encoders, since
   the last Reset accepted the encoder's position. *)
IF Drives402 THEN
    DiagXFollowing := XDriveFollowing;
    DiagYFollowing := YDriveFollowing;
    IF NOT XRunning THEN
        DiagXStepsLost := Seq.XPos - XDriveActual;
    END_IF;
    IF NOT YRunning THEN
        DiagYStepsLost := Seq.YPos - YDriveActual;
    END_IF;
ELSE
    DiagXFollowing := Seq.XFollowing;
    DiagYFollowing := Seq.YFollowing;
    IF NOT XRunning THEN
        DiagXStepsLost := Seq.XFollowing;
    END_IF;
    IF NOT YRunning THEN
        DiagYStepsLost := Seq.YFollowing;
    END_IF;
END_IF;
END_PROGRAM
