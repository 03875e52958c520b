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

(* Planned time, microseconds from the section start, of pulse K of a ramp
   section of P pulses whose frequency goes linearly in time from Fs to Fe in
   DurUs.  Its position law n(t) = P * u * (2 Fs + (Fe - Fs) u) / (Fs + Fe),
   u = t / DurUs, scaled so that n(DurUs) = P exactly whatever the rounding of
   the table, solved for n = K in the form without cancellation:
   t = DurUs * (K / P) * (Fs + Fe) / (Fs + f(K)), f(K) = SQRT(Fs^2 + (Fe^2 - Fs^2) K / P)
   (f^2 of a linear ramp is linear in the pulses emitted). *)
FUNCTION PA_RampPulseUs : REAL
VAR_INPUT
    K     : REAL;
    P     : REAL;
    Fs    : REAL;
    Fe    : REAL;
    DurUs : REAL;
END_VAR
VAR
    F : REAL;
END_VAR
IF K <= 0.0 THEN
    PA_RampPulseUs := 0.0;
ELSIF K >= P THEN
    PA_RampPulseUs := DurUs;
ELSE
    F := SQRT(Fs * Fs + (Fe * Fe - Fs * Fs) * K / P);
    PA_RampPulseUs := DurUs * (K / P) * (Fs + Fe) / (Fs + F);
END_IF;
END_FUNCTION

(* Planned count, in pulses with a fraction, of a ramp section at TauUs
   microseconds from its start: whole pulse K exactly at its planned instant
   PA_RampPulseUs(K), linear in time in between.  Linear between the instants
   and not the continuous law, so that the phase the pulse output must cover
   before a pulse is never a sliver: near a 0 Hz end the law creeps, and a
   small error in the phase would move the last pulse by many scans. *)
FUNCTION PA_RampPhase : REAL
VAR_INPUT
    TauUs : REAL;
    P     : REAL;
    Fs    : REAL;
    Fe    : REAL;
    DurUs : REAL;
END_VAR
VAR
    U  : REAL;
    M  : DINT;    (* whole pulses due by TauUs *)
    Lo : REAL;
    Hi : REAL;
    W  : REAL;
END_VAR
IF TauUs <= 0.0 THEN
    PA_RampPhase := 0.0;
ELSIF TauUs >= DurUs THEN
    PA_RampPhase := P;
ELSE
    U := TauUs / DurUs;
    (* rounding (there is no portable floor) may land one pulse off at an
       instant; the clamped fraction below makes that harmless *)
    M := REAL_TO_DINT(P * U * (2.0 * Fs + (Fe - Fs) * U) / (Fs + Fe) - 0.5);
    M := LIMIT(0, M, REAL_TO_DINT(P) - 1);
    Lo := PA_RampPulseUs(K := DINT_TO_REAL(M), P := P, Fs := Fs, Fe := Fe, DurUs := DurUs);
    Hi := PA_RampPulseUs(K := DINT_TO_REAL(M + 1), P := P, Fs := Fs, Fe := Fe, DurUs := DurUs);
    W := 1.0;
    IF Hi > Lo THEN
        W := LIMIT(0.0, (TauUs - Lo) / (Hi - Lo), 1.0);
    END_IF;
    PA_RampPhase := DINT_TO_REAL(M) + W;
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
    Played         : DINT;   (* signed pulses of this command so far (+ = +axis), an aborted one's too; kept until the next *)
END_VAR
VAR CONSTANT
    ERR_TABLE   : WORD := 16#0001;  (* Sections outside 1..255, or a section with pulses but no duration or frequency *)
    ERR_SCAN    : WORD := 16#0002;  (* ScanUs is 0 *)
    ERR_RUNNING : WORD := 16#0003;  (* the pulse output is still emitting at the start *)
    ERR_TIMEOUT : WORD := 16#0004;  (* a section ran past its supervision limit *)
    ERR_OVERRUN : WORD := 16#0005;  (* Count passed the stop point the registers allow *)
    LIMIT_BIG   : UDINT := 2000000000;  (* above this a duration's limit would overflow UDINT *)
    CATCH_UP    : REAL := 1.25;   (* a ramp may run this much above its faster end to regain its law *)
    CREEP       : REAL := 0.01;   (* ... and no slower than this share of it: never 0 Hz with pulses left *)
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
    InSection : UDINT;          (* pulses of the section now playing already counted *)
    SecPulses : UDINT;          (* pulses of the section now playing *)
    SecStartUs : UDINT;         (* planned start of the section now playing on the move clock *)
    BaseSigned : DINT;          (* signed pulses of the sections played before it *)
    SecSigned : DINT;           (* signed pulses of the section now playing *)
    Phase     : REAL;           (* the pulse output's sub-pulse phase, 0..1, as the PLC models it *)
    CountPrev : UDINT;          (* Count in the scan before *)
    TickS     : REAL;           (* ScanUs in seconds *)
    TNow      : REAL;           (* time in the ramp section now, planned clock, microseconds *)
    TNext     : REAL;           (* ... at the end of the coming interval, at most its duration *)
    FMax      : REAL;
    PR        : REAL;
    TSw       : REAL;           (* seconds into the last interval at which the output switched *)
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

(* Signed pulses played, every scan while Busy and so also in the scan that
   aborts: pulses past EndCount belong to the queued section, which the
   pulse output may have begun in the last interval. *)
IF Busy AND NOT FirstScan THEN
    IF Count <= EndCount THEN
        InSection := Count - (EndCount - SecPulses);
        IF Dir THEN
            Played := BaseSigned + UDINT_TO_DINT(InSection);
        ELSE
            Played := BaseSigned - UDINT_TO_DINT(InSection);
        END_IF;
    ELSIF NextDir THEN
        Played := BaseSigned + SecSigned + UDINT_TO_DINT(Count - EndCount);
    ELSE
        Played := BaseSigned + SecSigned - UDINT_TO_DINT(Count - EndCount);
    END_IF;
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
        TickS := UDINT_TO_REAL(Tick) * 0.000001;
        Played := 0;
        BaseSigned := 0;
        SecSigned := 0;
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
            Phase := 0.0;        (* a train from standstill: first pulse one period on *)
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
    (* The output's phase after the interval just played, from the registers
       written for it (docs/architecture.md: phase carried across intervals,
       the first pulse one period after a start or a switch).  Clamped, so a
       pulse output that differs corrects it as soon as a pulse shows. *)
    IF NOT Running THEN
        Phase := 0.0;
    ELSIF NextValid AND CountPrev < EndCount AND Count >= EndCount THEN
        TSw := 0.0;
        IF Freq > 0.0 THEN
            TSw := (UDINT_TO_REAL(EndCount - CountPrev) - Phase) / Freq;
        END_IF;
        Phase := NextFreq * (TickS - TSw) - UDINT_TO_REAL(Count - EndCount);
    ELSE
        Phase := Phase + Freq * TickS - UDINT_TO_REAL(Count - CountPrev);
    END_IF;
    Phase := LIMIT(0.0, Phase, 1.0);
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
    SecStartUs := PlanEndUs;
    PlanEndUs := PlanEndUs + DurUs;
    ElapsedUs := 0;
    SectionNo := Pos;
    BaseSigned := BaseSigned + SecSigned;
    SecPulses := Tab.Pulses[Idx];
    SecSigned := 0;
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
        IF Dir THEN
            SecSigned := UDINT_TO_DINT(Tab.Pulses[Idx]);
        ELSE
            SecSigned := -UDINT_TO_DINT(Tab.Pulses[Idx]);
        END_IF;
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
        (* A ramp section tracks its planned position law on the move clock
           (PA_RampPhase): each scan the frequency for the coming interval is
           the one that carries the output from where it is (Count and the
           modelled Phase) to the planned count at the end of the interval,
           or at the section's planned end if that comes first.  A section
           begun late catches up (at most CATCH_UP above its faster end),
           one begun early waits (never below CREEP of it, so the output
           never stops with pulses left); neither error is carried on. *)
        IF Fs = Fe THEN
            Freq := Fs;
        ELSE
            InSection := 0;
            IF NOT FirstScan THEN
                InSection := Count - (EndCount - Tab.Pulses[Idx]);
            END_IF;
            PR := UDINT_TO_REAL(Tab.Pulses[Idx]);
            TNow := DINT_TO_REAL(UDINT_TO_DINT(MoveUs) - UDINT_TO_DINT(SecStartUs));
            TNext := MIN(TNow + UDINT_TO_REAL(Tick), UDINT_TO_REAL(DurUs));
            FMax := MAX(Fs, Fe) * CATCH_UP;
            IF TNext > TNow THEN
                Freq := (PA_RampPhase(TauUs := TNext, P := PR, Fs := Fs, Fe := Fe,
                                      DurUs := UDINT_TO_REAL(DurUs))
                         - UDINT_TO_REAL(InSection) - Phase) / ((TNext - TNow) * 0.000001);
                Freq := LIMIT(FMax * CREEP, Freq, FMax);
            ELSE
                Freq := FMax;    (* past its planned end: the last pulses at once *)
            END_IF;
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
        (* a ramp is queued at the mean frequency of its first pulse period,
           so that its first pulse comes at its planned instant; a ramp from
           0 Hz could not start at its start frequency at all *)
        IF NextFreq <> Fe AND Tab.Pulses[Idx] > 0 THEN
            NextFreq := 1000000.0 / PA_RampPulseUs(K := 1.0, P := UDINT_TO_REAL(Tab.Pulses[Idx]),
                                                   Fs := NextFreq, Fe := Fe,
                                                   DurUs := UDINT_TO_REAL(Tab.DurationUs[Idx]));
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
    IF FirstScan THEN
        CountPrev := 0;          (* Enable's rising edge resets Count *)
    ELSE
        CountPrev := Count;
    END_IF;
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
