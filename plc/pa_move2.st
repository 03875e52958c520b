(* pickarm: a coordinated two-axis move.  Both axes start in the same scan
   and the move is Done when both have counted their last pulse; between
   start and stop each axis plays its own sections by count, which keeps them
   together because both tables share the section boundaries.
   Interface and ErrorID codes: plc/README.md. *)

(* TRUE when both axis tables of a move are usable: 1..255 sections, the same
   number on both axes.  An in-out, so the table is not copied. *)
FUNCTION PA_MoveTableOk : BOOL
VAR_IN_OUT
    Table : PA_MOVE_TABLE;
END_VAR
PA_MoveTableOk := Table.X.Sections >= 1 AND Table.X.Sections <= 255
                  AND Table.X.Sections = Table.Y.Sections;
END_FUNCTION

FUNCTION_BLOCK PA_Move2
VAR_INPUT
    Execute    : BOOL;           (* rising edge: latch the tables and Reverse, start both axes *)
    Reverse    : BOOL;           (* play the move backwards (the return arcs) *)
    Abort      : BOOL;           (* TRUE: both outputs off in this scan, a running move ends CommandAborted *)
    Reset      : BOOL;           (* rising edge: clear a latched fault (only while not Busy) *)
    ScanUs     : UDINT;          (* task interval, microseconds *)
    XPtoStatus : PA_PTO_STATUS;  (* the X pulse output's Count and Running, every scan *)
    YPtoStatus : PA_PTO_STATUS;
    Table      : PA_MOVE_TABLE;  (* latched on the Execute edge: it need only be given with that edge *)
    XEncoder       : DINT;       (* the X encoder's counts since power-up, every scan *)
    YEncoder       : DINT;
    PulsesPerRev   : UDINT;      (* pulses per motor revolution *)
    XEncoderCounts : UDINT;      (* X encoder counts per revolution, 0 = no encoder *)
    YEncoderCounts : UDINT;
    FollowWindow   : UDINT;      (* following-error window, pulses, 0 = not supervised *)
END_VAR
VAR_OUTPUT
    Done           : BOOL;
    Busy           : BOOL;
    Active         : BOOL;
    CommandAborted : BOOL;
    Error          : BOOL;         (* latched until a Reset edge *)
    ErrorID        : WORD;
    SectionNo      : INT;          (* furthest play position of the two axes, 0 when not Busy *)
    XPto           : PA_PTO_REGS;  (* the X pulse output's registers for the next interval *)
    YPto           : PA_PTO_REGS;
    XPlayed        : DINT;         (* signed X pulses of this command so far, an aborted one's too; 0 if it never started *)
    YPlayed        : DINT;
    XFollowing     : DINT;         (* X following error, pulses (PA_AxisPto.FollowingError), 0 unsupervised *)
    YFollowing     : DINT;
END_VAR
VAR CONSTANT
    AXIS_X       : WORD := 16#0100;  (* ORed into an X axis ErrorID *)
    AXIS_Y       : WORD := 16#0200;  (* ORed into a Y axis ErrorID *)
    ERR_SECTIONS : WORD := 16#0301;  (* the axis tables disagree on the section count *)
END_VAR
VAR
    AxisX     : PA_AxisPto;
    AxisY     : PA_AxisPto;
    Run       : BOOL;   (* Execute of both axes: high while the move is Busy *)
    Reversed  : BOOL;   (* the latched Reverse *)
    Stopping  : BOOL;   (* abort both axes until neither is Busy *)
    Started   : BOOL;   (* this command started the axes: their Played counts are its own *)
    ExecEdge  : R_TRIG;
    ResetEdge : R_TRIG;
END_VAR

ExecEdge(CLK := Execute);
ResetEdge(CLK := Reset);
IF NOT Execute THEN
    Done := FALSE;
    CommandAborted := FALSE;
END_IF;
IF ResetEdge.Q AND NOT Busy THEN
    Error := FALSE;
    ErrorID := 16#0000;
END_IF;

IF ExecEdge.Q AND NOT Busy THEN
    Started := FALSE;    (* a refused command has played nothing *)
    XPlayed := 0;
    YPlayed := 0;
END_IF;

IF ExecEdge.Q AND NOT Busy AND NOT Error THEN
    Done := FALSE;
    CommandAborted := FALSE;
    IF Table.X.Sections <> Table.Y.Sections THEN
        Error := TRUE;
        ErrorID := ERR_SECTIONS;
    ELSIF Abort THEN
        CommandAborted := TRUE;
    ELSE
        Busy := TRUE;
        Run := TRUE;
        Started := TRUE;
        Reversed := Reverse;
        (* the axes latch their tables on the rising edge of Run, which is now *)
        AxisX.Table := Table.X;
        AxisY.Table := Table.Y;
    END_IF;
END_IF;

AxisX(Execute := Run, Reverse := Reversed, Abort := Abort OR Stopping, Reset := Reset,
      ScanUs := ScanUs, PtoStatus := XPtoStatus, Encoder := XEncoder, PulsesPerRev := PulsesPerRev,
      EncoderCounts := XEncoderCounts, FollowWindow := FollowWindow);
AxisY(Execute := Run, Reverse := Reversed, Abort := Abort OR Stopping, Reset := Reset,
      ScanUs := ScanUs, PtoStatus := YPtoStatus, Encoder := YEncoder, PulsesPerRev := PulsesPerRev,
      EncoderCounts := YEncoderCounts, FollowWindow := FollowWindow);
XFollowing := AxisX.FollowingError;
YFollowing := AxisY.FollowingError;

IF Busy THEN
    IF AxisX.Error THEN
        Busy := FALSE;
        Error := TRUE;
        ErrorID := AxisX.ErrorID OR AXIS_X;
        Stopping := TRUE;
    ELSIF AxisY.Error THEN
        Busy := FALSE;
        Error := TRUE;
        ErrorID := AxisY.ErrorID OR AXIS_Y;
        Stopping := TRUE;
    ELSIF AxisX.CommandAborted OR AxisY.CommandAborted THEN
        Busy := FALSE;
        CommandAborted := TRUE;
        Stopping := TRUE;
    ELSIF AxisX.Done AND AxisY.Done THEN
        Busy := FALSE;
        Done := TRUE;
    END_IF;
END_IF;
(* An axis also faults between moves (its following error is supervised at
   standstill too): the move reports it at once. *)
IF NOT Busy AND NOT Error THEN
    IF AxisX.Error THEN
        Error := TRUE;
        ErrorID := AxisX.ErrorID OR AXIS_X;
    ELSIF AxisY.Error THEN
        Error := TRUE;
        ErrorID := AxisY.ErrorID OR AXIS_Y;
    END_IF;
END_IF;
IF Stopping AND NOT AxisX.Busy AND NOT AxisY.Busy THEN
    Stopping := FALSE;
END_IF;
IF Started THEN
    XPlayed := AxisX.Played;
    YPlayed := AxisY.Played;
END_IF;

IF Busy THEN
    XPto := AxisX.Pto;
    YPto := AxisY.Pto;
    SectionNo := MAX(AxisX.SectionNo, AxisY.SectionNo);
ELSE
    (* terminal: both outputs off in this scan, also the axis still running
       when the other one faulted (it is aborted from the next scan on) *)
    Run := FALSE;
    XPto.Enable := FALSE;
    XPto.Freq := 0.0;
    XPto.NextValid := FALSE;
    XPto.NextCount := 0;
    XPto.NextFreq := 0.0;
    YPto.Enable := FALSE;
    YPto.Freq := 0.0;
    YPto.NextValid := FALSE;
    YPto.NextCount := 0;
    YPto.NextFreq := 0.0;
    SectionNo := 0;
END_IF;
Active := Busy AND (AxisX.Active OR AxisY.Active);
END_FUNCTION_BLOCK
