(* pickarm: one axis's pulse-train/direction output playing a pulse table.

   Sections end on their exact whole pulse count, read back from the pulse
   output's counter and never from a timer, so no timing error accumulates
   (the counting method of the paper's Table 7).  The next section is always
   queued in the pulse output, which switches to it at the very pulse that ends
   the current one: section changes are seamless however late the PLC is.
   Interface and ErrorID codes: plc/README.md. *)

(* Table index of the section played at position Pos (1 = first played). *)
FUNCTION PA_PlayIndex : INT
VAR_INPUT
    Pos      : INT;
    Sections : INT;
    Reverse  : BOOL;
END_VAR
IF Reverse THEN
    PA_PlayIndex := Sections + 1 - Pos;
ELSE
    PA_PlayIndex := Pos;
END_IF;
END_FUNCTION

FUNCTION_BLOCK PA_AxisPto
VAR_INPUT
    Execute : BOOL;     (* rising edge: latch Table and Reverse, start playing *)
    Reverse : BOOL;     (* play last section first, direction inverted, each ramp end to start *)
    Abort   : BOOL;     (* TRUE: output off in this scan, a running command ends CommandAborted *)
    Reset   : BOOL;     (* rising edge: clear a latched fault (only while not Busy) *)
    ScanUs  : UDINT;    (* task interval, microseconds (PA_PARAMS.ScanUs), latched on Execute *)
    Count   : UDINT;    (* pulse output: pulses since Enable rose *)
    Running : BOOL;     (* pulse output: emitting *)
    Table   : PA_AXIS_TABLE;  (* latched on the Execute edge: it need only be given with that edge *)
END_VAR
VAR_OUTPUT
    Done           : BOOL;
    Busy           : BOOL;
    Active         : BOOL;
    CommandAborted : BOOL;
    Error          : BOOL;   (* latched until a Reset edge *)
    ErrorID        : WORD;
    SectionNo      : INT;    (* play position of the section now playing, 0 when not Busy *)
    Enable         : BOOL;   (* pulse output registers, see docs/architecture.md *)
    Freq           : REAL;
    Dir            : BOOL;
    Preset         : UDINT;
    NextFreq       : REAL;
    NextDir        : BOOL;
    NextCount      : UDINT;
    NextValid      : BOOL;
END_VAR
VAR CONSTANT
    ERR_TABLE   : WORD := 16#0001;  (* Sections outside 1..255, or a section with pulses but no duration or frequency *)
    ERR_SCAN    : WORD := 16#0002;  (* ScanUs is 0 *)
    ERR_RUNNING : WORD := 16#0003;  (* the pulse output is still emitting at the start *)
    ERR_TIMEOUT : WORD := 16#0004;  (* a section ran past its supervision limit *)
    ERR_OVERRUN : WORD := 16#0005;  (* Count passed the stop point the registers allow *)
    LIMIT_BIG   : UDINT := 2000000000;  (* above this a duration's limit would overflow UDINT *)
END_VAR
VAR
    Tab       : PA_AXIS_TABLE;  (* the latched table *)
    Rev       : BOOL;           (* the latched Reverse *)
    Tick      : UDINT;          (* the latched ScanUs *)
    Pos       : INT;            (* play position now playing *)
    LastPos   : INT;            (* play position of the last section with pulses, 0 = none *)
    Idx       : INT;            (* table index of a play position *)
    EndCount  : UDINT;          (* Count at which the section now playing ends *)
    StopCount : UDINT;          (* the furthest Count the registers written last scan allow *)
    ElapsedUs : UDINT;          (* time in the section now playing, as seen by the PLC *)
    MoveUs    : UDINT;          (* time since the start scan: scans x ScanUs *)
    PlanEndUs : UDINT;          (* planned end of the section now playing on that clock *)
    LimitUs   : UDINT;          (* supervision limit of the section now playing *)
    DurUs     : UDINT;
    Dwelling  : BOOL;           (* a zero-pulse section before more pulses: wait out its duration *)
    FirstScan : BOOL;           (* the start scan: Count still shows the previous run *)
    Enter     : BOOL;           (* Pos has just changed: set up its section *)
    Finished  : BOOL;
    BadTable  : BOOL;
    NewFault  : WORD;
    P         : INT;
    Fs        : REAL;
    Fe        : REAL;
    Frac      : REAL;           (* progress through a ramp section, 0..1 *)
    Span      : REAL;           (* pulses the coming interval will hold, at least 1 *)
    InSection : UDINT;          (* pulses of the section now playing already counted *)
    ExecEdge  : R_TRIG;
    ResetEdge : R_TRIG;
END_VAR

ExecEdge(CLK := Execute);
ResetEdge(CLK := Reset);
NewFault := 16#0000;
Finished := FALSE;

(* PLCopen: Done and CommandAborted reset when Execute is low; one reached
   after Execute fell is still shown until the next call. *)
IF NOT Execute THEN
    Done := FALSE;
    CommandAborted := FALSE;
END_IF;

IF ResetEdge.Q AND NOT Busy THEN
    Error := FALSE;
    ErrorID := 16#0000;
END_IF;

(* Abort: outputs off in this very scan (the block below the state machine). *)
IF Busy AND Abort THEN
    Busy := FALSE;
    CommandAborted := TRUE;
END_IF;

(* Start on the rising edge: latch, validate, set up the first section. *)
IF ExecEdge.Q AND NOT Busy AND NOT Error THEN
    Done := FALSE;
    CommandAborted := FALSE;
    IF Abort THEN
        CommandAborted := TRUE;
    ELSE
        Tab := Table;
        Rev := Reverse;
        Tick := ScanUs;
        LastPos := 0;
        BadTable := FALSE;
        IF Tab.Sections < 1 OR Tab.Sections > 255 THEN
            NewFault := ERR_TABLE;
        ELSIF Tick = 0 THEN
            NewFault := ERR_SCAN;
        ELSIF Running THEN
            NewFault := ERR_RUNNING;
        ELSE
            (* WHILE, not FOR: matiec 6bb2c33 runs a FOR of one iteration zero
               times, which would skip a one-section table *)
            P := 1;
            WHILE P <= Tab.Sections DO
                Idx := PA_PlayIndex(Pos := P, Sections := Tab.Sections, Reverse := Rev);
                IF Tab.Pulses[Idx] > 0 THEN
                    LastPos := P;
                    IF Tab.DurationUs[Idx] = 0
                       OR (Tab.StartHz[Idx] <= 0.0 AND Tab.EndHz[Idx] <= 0.0) THEN
                        BadTable := TRUE;
                    END_IF;
                END_IF;
                P := P + 1;
            END_WHILE;
            IF BadTable THEN
                NewFault := ERR_TABLE;
            END_IF;
        END_IF;
        IF NewFault <> 16#0000 THEN
            Error := TRUE;
            ErrorID := NewFault;
        ELSIF LastPos = 0 THEN
            Done := TRUE;        (* nothing to play, e.g. X during the lift *)
        ELSE
            Busy := TRUE;
            FirstScan := TRUE;
            Enable := TRUE;      (* its rising edge resets Count in the pulse output *)
            EndCount := 0;
            StopCount := 0;
            MoveUs := 0;
            PlanEndUs := 0;
            Pos := 1;
            Enter := TRUE;
        END_IF;
    END_IF;
END_IF;

(* Progress, from the scan after the start on: sections end by count; a
   dwell (zero-pulse section) ends by time. *)
IF Busy AND NOT FirstScan THEN
    ElapsedUs := ElapsedUs + Tick;
    MoveUs := MoveUs + Tick;
    IF Count > StopCount THEN
        NewFault := ERR_OVERRUN;
    ELSIF Dwelling THEN
        (* a dwell ends at its planned end on the move clock, not DurUs after
           the PLC saw it begin, so late section ends do not add up *)
        IF MoveUs >= PlanEndUs THEN
            Pos := Pos + 1;
            Enter := TRUE;
        END_IF;
    ELSIF Count >= EndCount THEN
        IF Pos >= LastPos THEN
            Finished := TRUE;
        ELSE
            Pos := Pos + 1;      (* the pulse output has already switched to it *)
            Enter := TRUE;
        END_IF;
    ELSIF ElapsedUs > LimitUs THEN
        NewFault := ERR_TIMEOUT;
    END_IF;
END_IF;

(* Set up the section at Pos.  A queued section the pulse output has already
   played out within the last interval, and a dwell whose planned end has
   passed, are passed over at once; with a correct pulse output the loop
   advances at most one section with pulses beyond the one just entered. *)
WHILE Enter AND NewFault = 16#0000 DO
    Enter := FALSE;
    Idx := PA_PlayIndex(Pos := Pos, Sections := Tab.Sections, Reverse := Rev);
    DurUs := Tab.DurationUs[Idx];
    PlanEndUs := PlanEndUs + DurUs;
    ElapsedUs := 0;
    SectionNo := Pos;
    IF Tab.Pulses[Idx] = 0 THEN
        Dwelling := TRUE;        (* Pos < LastPos here: more pulses follow *)
        IF MoveUs >= PlanEndUs THEN
            Pos := Pos + 1;      (* its planned end has passed already *)
            Enter := TRUE;
        END_IF;
    ELSE
        Dwelling := FALSE;
        EndCount := EndCount + Tab.Pulses[Idx];
        Dir := Tab.Forward[Idx] XOR Rev;
        IF DurUs > LIMIT_BIG THEN
            LimitUs := 16#FFFFFFFF;
        ELSE
            LimitUs := DurUs + DurUs / 2 + 2 * Tick;
        END_IF;
        IF NOT FirstScan AND Count >= EndCount THEN
            IF Pos >= LastPos THEN
                Finished := TRUE;
            ELSE
                Pos := Pos + 1;
                Enter := TRUE;
            END_IF;
        END_IF;
    END_IF;
END_WHILE;

IF NewFault <> 16#0000 THEN
    Busy := FALSE;
    Error := TRUE;
    ErrorID := NewFault;
ELSIF Finished THEN
    Busy := FALSE;
    Done := TRUE;
END_IF;

(* Registers for the next interval. *)
IF Busy THEN
    Idx := PA_PlayIndex(Pos := Pos, Sections := Tab.Sections, Reverse := Rev);
    IF Dwelling THEN
        Freq := 0.0;             (* Preset = Count already holds it; belt and braces *)
    ELSE
        IF Rev THEN
            Fs := Tab.EndHz[Idx];
            Fe := Tab.StartHz[Idx];
        ELSE
            Fs := Tab.StartHz[Idx];
            Fe := Tab.EndHz[Idx];
        END_IF;
        (* A ramp section follows its linear-in-time law by count: with n of
           its P pulses done, f = SQRT(Fs^2 + (Fe^2 - Fs^2) * n / P), because
           f^2 of a linear ramp is linear in the pulses emitted.  n is taken
           half-way through the coming interval (at least half a pulse ahead).
           Driven by the count and not the clock, a late section neither
           stalls at a 0 Hz end nor carries its lateness through the ramp. *)
        IF Fs = Fe THEN
            Freq := Fs;
        ELSE
            InSection := 0;
            IF NOT FirstScan THEN
                InSection := Count - (EndCount - Tab.Pulses[Idx]);
            END_IF;
            Span := Freq * UDINT_TO_REAL(Tick) * 0.000001;
            IF Span < 1.0 THEN
                Span := 1.0;
            END_IF;
            Frac := (UDINT_TO_REAL(InSection) + 0.5 * Span) / UDINT_TO_REAL(Tab.Pulses[Idx]);
            IF Frac > 1.0 THEN
                Frac := 1.0;
            END_IF;
            Freq := SQRT(Fs * Fs + (Fe * Fe - Fs * Fs) * Frac);
        END_IF;
    END_IF;
    Preset := EndCount;
    NextValid := FALSE;
    NextCount := 0;
    NextFreq := 0.0;
    IF NOT Dwelling AND Pos < LastPos THEN
        Idx := PA_PlayIndex(Pos := Pos + 1, Sections := Tab.Sections, Reverse := Rev);
        IF Rev THEN
            NextFreq := Tab.EndHz[Idx];
            Fe := Tab.StartHz[Idx];
        ELSE
            NextFreq := Tab.StartHz[Idx];
            Fe := Tab.EndHz[Idx];
        END_IF;
        (* a ramp from 0 Hz is queued at the frequency of its first half
           pulse (the ramp law above at n = 0), since 0 Hz emits nothing *)
        IF NextFreq <= 0.0 AND Tab.Pulses[Idx] > 0 THEN
            NextFreq := Fe * SQRT(0.5 / UDINT_TO_REAL(Tab.Pulses[Idx]));
        END_IF;
        IF Tab.Pulses[Idx] > 0 AND NextFreq > 0.0 THEN
            NextDir := Tab.Forward[Idx] XOR Rev;
            NextCount := Tab.Pulses[Idx];
            NextValid := TRUE;
        ELSE
            NextFreq := 0.0;
        END_IF;
    END_IF;
    StopCount := EndCount + NextCount;
    FirstScan := FALSE;
ELSE
    Enable := FALSE;
    Freq := 0.0;
    NextValid := FALSE;
    NextCount := 0;
    NextFreq := 0.0;
    SectionNo := 0;
    Dwelling := FALSE;
    FirstScan := FALSE;
    Enter := FALSE;
END_IF;
Active := Busy;
END_FUNCTION_BLOCK
