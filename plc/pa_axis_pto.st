(* pickarm: one axis's pulse-train/direction output playing a pulse table.

   Sections end on their exact whole pulse count, read back from the pulse
   output's counter and never from a timer, so no timing error accumulates
   (the counting method of the paper's Table 7).  The next section is always
   queued in the pulse output, which switches to it at the very pulse that ends
   the current one: section changes are seamless however late the PLC is.
   With an encoder the block supervises the following error, the pulses it
   played against the encoder's position, in every state but ERROR.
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
    Fk : REAL;   (* f(K): the frequency at pulse K *)
END_VAR
IF K <= 0.0 THEN
    PA_RampPulseUs := 0.0;
ELSIF K >= P THEN
    PA_RampPulseUs := DurUs;
ELSE
    Fk := SQRT(Fs * Fs + (Fe * Fe - Fs * Fs) * K / P);
    PA_RampPulseUs := DurUs * (K / P) * (Fs + Fe) / (Fs + Fk);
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
    U      : REAL;   (* TauUs / DurUs *)
    Due    : DINT;   (* whole pulses due by TauUs *)
    DueUs  : REAL;   (* planned instant of pulse Due *)
    NextUs : REAL;   (* planned instant of pulse Due + 1 *)
    Frac   : REAL;   (* share of the way from DueUs to NextUs *)
END_VAR
IF TauUs <= 0.0 THEN
    PA_RampPhase := 0.0;
ELSIF TauUs >= DurUs THEN
    PA_RampPhase := P;
ELSE
    U := TauUs / DurUs;
    (* rounding (there is no portable floor) may land one pulse off at an
       instant; the clamped fraction below makes that harmless *)
    Due := REAL_TO_DINT(P * U * (2.0 * Fs + (Fe - Fs) * U) / (Fs + Fe) - 0.5);
    Due := LIMIT(0, Due, REAL_TO_DINT(P) - 1);
    DueUs := PA_RampPulseUs(K := DINT_TO_REAL(Due), P := P, Fs := Fs, Fe := Fe, DurUs := DurUs);
    NextUs := PA_RampPulseUs(K := DINT_TO_REAL(Due + 1), P := P, Fs := Fs, Fe := Fe, DurUs := DurUs);
    Frac := 1.0;
    IF NextUs > DueUs THEN
        Frac := LIMIT(0.0, (TauUs - DueUs) / (NextUs - DueUs), 1.0);
    END_IF;
    PA_RampPhase := DINT_TO_REAL(Due) + Frac;
END_IF;
END_FUNCTION

(* Signed pulses an axis command has played (+ = +axis), from the pulse
   output's Count and the section bookkeeping of PA_SectionChain as the last
   scan left it: pulses past EndCount belong to the queued section, which the
   pulse output may have begun in the last interval. *)
FUNCTION PA_PlayedPulses : DINT
VAR_INPUT
    Count         : UDINT;   (* the pulse output's Count now *)
    EndCount      : UDINT;   (* Count at which the section now playing ends *)
    SectionPulses : UDINT;   (* its pulses (0 while dwelling) *)
    SectionSigned : DINT;    (* ... signed *)
    PlayedBefore  : DINT;    (* signed pulses of the sections before it *)
    Dir           : BOOL;    (* the direction written for it *)
    NextDir       : BOOL;    (* the direction written for the queued section *)
END_VAR
VAR
    CountInSection : UDINT;
END_VAR
IF Count <= EndCount THEN
    CountInSection := Count - (EndCount - SectionPulses);
    IF Dir THEN
        PA_PlayedPulses := PlayedBefore + UDINT_TO_DINT(CountInSection);
    ELSE
        PA_PlayedPulses := PlayedBefore - UDINT_TO_DINT(CountInSection);
    END_IF;
ELSIF NextDir THEN
    PA_PlayedPulses := PlayedBefore + SectionSigned + UDINT_TO_DINT(Count - EndCount);
ELSE
    PA_PlayedPulses := PlayedBefore + SectionSigned - UDINT_TO_DINT(Count - EndCount);
END_IF;
END_FUNCTION

(* The following-error supervision of one axis: every pulse the axis played
   since power-up (the commands before this one in FollowRef, this one in
   Played) against the encoder's position in pulses.  Execute is a level,
   TRUE while the axis may fault (not in error, not aborting in this scan);
   the following error is computed in every call, the window checked only
   then.  A Reset edge clears the latched fault and accepts the encoder's
   position as the axis's (PLCopen: after ErrorStop the commanded position is
   the actual one): the following error starts again from 0. *)
FUNCTION_BLOCK PA_AxisFollow
VAR_INPUT
    Execute       : BOOL;    (* TRUE: check the window in this call *)
    Reset         : BOOL;    (* rising edge: clear the fault, accept the encoder's position *)
    Restarted     : BOOL;    (* a new command began after the last call: Played restarted from 0 *)
    Played        : DINT;    (* signed pulses of the axis's command now (PA_AxisPto.Played) *)
    Encoder       : DINT;    (* encoder counts since power-up (+ = +axis) *)
    PulsesPerRev  : UDINT;   (* pulses per motor revolution *)
    EncoderCounts : UDINT;   (* encoder counts per revolution, 0 = no encoder: not supervised *)
    FollowWindow  : UDINT;   (* largest |following error| in pulses, 0 = not supervised *)
END_VAR
VAR_OUTPUT
    Done           : BOOL;   (* never: the supervision does not end *)
    Busy           : BOOL;   (* supervising: an encoder and a window, no fault latched *)
    Active         : BOOL;   (* an encoder and a window: the following error is computed *)
    CommandAborted : BOOL;
    Error          : BOOL;   (* latched until a Reset edge *)
    ErrorID        : WORD;
    FollowingError : DINT;   (* pulses played since power-up less the encoder's position in pulses, 0 when not supervised *)
END_VAR
VAR CONSTANT
    ERR_FOLLOWING : WORD := 16#0006;  (* |FollowingError| beyond FollowWindow: steps lost, or the drive does not follow *)
END_VAR
VAR
    FollowRef  : DINT;       (* pulses of the commands before this one, less the offset a Reset accepted *)
    LastPlayed : DINT;       (* Played in the last call *)
    ResetEdge  : R_TRIG;
END_VAR
VAR_TEMP
    Supervised   : BOOL;
    ActualPulses : LINT;     (* the encoder's position in pulses *)
    FollowErr    : LINT;     (* commanded less actual position, pulses *)
END_VAR

ResetEdge(CLK := Reset);

(* The encoder's position in pulses, in LINT: counts x pulses per revolution
   exceeds DINT within a few revolutions of a fine encoder.  The division
   truncates towards zero, an error below one pulse. *)
Supervised := EncoderCounts > 0 AND FollowWindow > 0 AND PulsesPerRev > 0;
IF Supervised THEN
    ActualPulses := DINT_TO_LINT(Encoder) * UDINT_TO_LINT(PulsesPerRev) / UDINT_TO_LINT(EncoderCounts);
END_IF;

(* the last command's pulses, now that Played restarts *)
IF Restarted THEN
    FollowRef := FollowRef + LastPlayed;
END_IF;
IF ResetEdge.Q THEN
    Error := FALSE;
    ErrorID := 16#0000;
    IF Supervised THEN
        FollowRef := LINT_TO_DINT(ActualPulses) - Played;
    END_IF;
END_IF;

IF Supervised THEN
    FollowErr := DINT_TO_LINT(FollowRef) + DINT_TO_LINT(Played) - ActualPulses;
    FollowingError := LINT_TO_DINT(FollowErr);
    IF Execute AND NOT Error AND ABS(FollowErr) > UDINT_TO_LINT(FollowWindow) THEN
        Error := TRUE;
        ErrorID := ERR_FOLLOWING;
    END_IF;
ELSE
    FollowingError := 0;
END_IF;
LastPlayed := Played;

Busy := Supervised AND NOT Error;
Active := Supervised;
Done := FALSE;
CommandAborted := FALSE;
END_FUNCTION_BLOCK

(* The play position of the last section with pulses of a table (0: no
   pulses at all), or -1 when a section with pulses has no duration or no
   frequency.  An in-out, so the table is not copied. *)
FUNCTION PA_LastPulsePos : INT
VAR_INPUT
    Reverse : BOOL;   (* played last section first *)
END_VAR
VAR_IN_OUT
    T : PA_AXIS_TABLE;
END_VAR
VAR
    CheckPos : INT;   (* play position checked *)
    TabIndex : INT;   (* its table index *)
    Last     : INT;
    Bad      : BOOL;
END_VAR
(* WHILE, not FOR: matiec 6bb2c33 runs a FOR of one iteration zero times,
   which would skip a one-section table *)
CheckPos := 1;
Last := 0;
Bad := FALSE;
WHILE CheckPos <= T.Sections DO
    TabIndex := PA_PlayIndex(Pos := CheckPos, Sections := T.Sections, Reverse := Reverse);
    IF T.Pulses[TabIndex] > 0 THEN
        Last := CheckPos;
        IF T.DurationUs[TabIndex] = 0 OR (T.StartHz[TabIndex] <= 0.0 AND T.EndHz[TabIndex] <= 0.0) THEN
            Bad := TRUE;
        END_IF;
    END_IF;
    CheckPos := CheckPos + 1;
END_WHILE;
IF Bad THEN
    PA_LastPulsePos := -1;
ELSE
    PA_LastPulsePos := Last;
END_IF;
END_FUNCTION

(* One axis table played section by section on the pulse output's count: the
   command's state machine.  It latches the table, checks it, enters each
   section (a dwell for a zero-pulse one), ends a section when Count reaches
   its end and a dwell at its planned end on the move clock, and supervises
   each section's time and the count against what the registers allow.  It
   says what plays now and next (Now, Next); PA_PtoRegs writes the
   registers from that.  A supervision fault from outside (Fault, the
   following error) latches the same way as its own. *)
FUNCTION_BLOCK PA_SectionChain
VAR_INPUT
    Execute   : BOOL;           (* rising edge: latch Table, Reverse and ScanUs, start at the first section *)
    Reverse   : BOOL;           (* play last section first, direction inverted, each ramp end to start *)
    Abort     : BOOL;           (* TRUE: a running command ends CommandAborted in this scan *)
    Reset     : BOOL;           (* rising edge: clear a latched fault (only while not Busy) *)
    ScanUs    : UDINT;          (* task interval, microseconds, latched on Execute *)
    PtoStatus : PA_PTO_STATUS;  (* the pulse output's Count and Running, every scan *)
    Queued    : UDINT;          (* NextCount written to the pulse output in the last scan *)
    Fault     : WORD;           (* a supervision fault now raised (PA_AxisFollow.ErrorID), 0 = none *)
    Table     : PA_AXIS_TABLE;  (* latched on the Execute edge: it need only be given with that edge *)
END_VAR
VAR_OUTPUT
    Done           : BOOL;
    Busy           : BOOL;
    Active         : BOOL;
    CommandAborted : BOOL;
    Error          : BOOL;         (* latched until a Reset edge *)
    ErrorID        : WORD;
    Latched        : BOOL;         (* this call latched a new command (Played restarts) *)
    Started        : BOOL;         (* this call started playing: the pulse output's Enable rises, Count still shows the last command *)
    Dwelling       : BOOL;         (* State = AXIS_DWELLING: the output held at Count = EndCount *)
    SectionNo      : INT;          (* play position of the section now playing, 0 when not Busy *)
    Now            : PA_SECTION;   (* the section now playing: its Pulses always (0 while dwelling), the rest while playing *)
    Next           : PA_SECTION;   (* the section after it, Pulses 0 when there is none with pulses to queue *)
    Dir            : BOOL;         (* direction of the last section with pulses entered *)
    EndCount       : UDINT;        (* Count at which the section now playing ends *)
    SectionSigned  : DINT;         (* signed pulses of the section now playing *)
    PlayedBefore   : DINT;         (* signed pulses of the sections played before it *)
    MoveUs         : UDINT;        (* the move clock: scans x ScanUs since the start scan *)
    SectionStartUs : UDINT;        (* planned start of the section now playing on the move clock *)
    TickUs         : UDINT;        (* the latched ScanUs *)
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
    State         : PA_AXIS_STATE;
    PlayTable     : PA_AXIS_TABLE;  (* the latched Table *)
    Reversed      : BOOL;           (* the latched Reverse *)
    PlayPos       : INT;            (* play position of the section now playing *)
    LastPulsePos  : INT;            (* play position of the last section with pulses *)
    SectionPulses : UDINT;          (* pulses of the section now playing (0 while dwelling) *)
    PlanEndUs     : UDINT;          (* planned end of the section now playing on the move clock *)
    PlanDurUs     : UDINT;          (* its planned duration *)
    SectionUs     : UDINT;          (* time in the section now playing, as seen by the PLC *)
    LimitUs       : UDINT;          (* supervision limit of SectionUs *)
    ExecEdge      : R_TRIG;
    ResetEdge     : R_TRIG;
END_VAR
VAR_TEMP
    EnterSection : BOOL;   (* PlayPos has moved on: set up its section *)
    AllPlayed    : BOOL;   (* Count reached the end of the last section with pulses *)
    NewFault     : WORD;
    TabIndex     : INT;    (* table index of a play position *)
    AbortedNow   : BOOL;   (* this scan aborted the command *)
END_VAR

ExecEdge(CLK := Execute);
ResetEdge(CLK := Reset);
Latched := FALSE;
Started := FALSE;

(* PLCopen: Done and CommandAborted reset when Execute is low; one reached
   after Execute fell is still shown until the next call. *)
IF NOT Execute THEN
    Done := FALSE;
    CommandAborted := FALSE;
END_IF;

(* A latched fault is cleared by a Reset edge; from then on an Execute edge
   starts again, in this scan already. *)
IF ResetEdge.Q AND State = AXIS_ERROR THEN
    State := AXIS_IDLE;
    ErrorID := 16#0000;
END_IF;

(* The clocks of the last interval, in every busy scan, so also in the one
   that aborts; Abort takes the output off in this very scan. *)
IF State = AXIS_PLAYING OR State = AXIS_DWELLING THEN
    SectionUs := SectionUs + TickUs;
    MoveUs := MoveUs + TickUs;
    IF Abort THEN
        State := AXIS_IDLE;
        CommandAborted := TRUE;
        AbortedNow := TRUE;
    END_IF;
END_IF;

(* The scan that aborts a command leaves a supervision fault to the next, so
   that a command ends either aborted or in error. *)
IF Fault <> 16#0000 AND State <> AXIS_ERROR AND NOT AbortedNow THEN
    NewFault := Fault;
END_IF;

CASE State OF
    AXIS_IDLE:
        (* Start on the rising edge: latch, validate, enter the first section. *)
        IF ExecEdge.Q AND NewFault = 16#0000 THEN
            Done := FALSE;
            CommandAborted := FALSE;
            IF Abort THEN
                CommandAborted := TRUE;
            ELSE
                PlayTable := Table;
                Reversed := Reverse;
                TickUs := ScanUs;
                Latched := TRUE;
                PlayedBefore := 0;
                SectionSigned := 0;
                LastPulsePos := 0;
                IF PlayTable.Sections < 1 OR PlayTable.Sections > 255 THEN
                    NewFault := ERR_TABLE;
                ELSIF TickUs = 0 THEN
                    NewFault := ERR_SCAN;
                ELSIF PtoStatus.Running THEN
                    NewFault := ERR_RUNNING;
                ELSE
                    LastPulsePos := PA_LastPulsePos(Reverse := Reversed, T := PlayTable);
                    IF LastPulsePos < 0 THEN
                        NewFault := ERR_TABLE;
                    END_IF;
                END_IF;
                IF NewFault = 16#0000 THEN
                    IF LastPulsePos = 0 THEN
                        Done := TRUE;            (* nothing to play, e.g. X during the lift *)
                    ELSE
                        State := AXIS_PLAYING;   (* or AXIS_DWELLING: the section entry decides *)
                        Started := TRUE;
                        EndCount := 0;
                        MoveUs := 0;
                        PlanEndUs := 0;
                        PlayPos := 1;
                        EnterSection := TRUE;
                    END_IF;
                END_IF;
            END_IF;
        END_IF;

    AXIS_PLAYING:
        (* a section with pulses ends by count, never by time *)
        IF PtoStatus.Count > EndCount + Queued THEN
            NewFault := ERR_OVERRUN;
        ELSIF PtoStatus.Count >= EndCount THEN
            IF PlayPos >= LastPulsePos THEN
                AllPlayed := TRUE;
            ELSE
                PlayPos := PlayPos + 1;      (* the pulse output has already switched to it *)
                EnterSection := TRUE;
            END_IF;
        ELSIF SectionUs > LimitUs THEN
            NewFault := ERR_TIMEOUT;
        END_IF;

    AXIS_DWELLING:
        (* a dwell ends at its planned end on the move clock, not PlanDurUs
           after the PLC saw it begin, so late section ends do not add up *)
        IF PtoStatus.Count > EndCount + Queued THEN
            NewFault := ERR_OVERRUN;
        ELSIF MoveUs >= PlanEndUs THEN
            PlayPos := PlayPos + 1;
            EnterSection := TRUE;
        END_IF;

    (* AXIS_ERROR: waits for the Reset edge handled above *)
END_CASE;

(* Entry into the section at PlayPos.  This is a loop because the pulse
   output may already have played out the queued section within the last
   interval, and a dwell's planned end may already have passed: such a
   section is passed over in this scan.  With a correct pulse output it
   advances at most one section with pulses beyond the one just entered. *)
WHILE EnterSection DO
    EnterSection := FALSE;
    TabIndex := PA_PlayIndex(Pos := PlayPos, Sections := PlayTable.Sections, Reverse := Reversed);
    PlanDurUs := PlayTable.DurationUs[TabIndex];
    SectionStartUs := PlanEndUs;
    PlanEndUs := PlanEndUs + PlanDurUs;
    SectionUs := 0;
    SectionNo := PlayPos;
    PlayedBefore := PlayedBefore + SectionSigned;
    SectionPulses := PlayTable.Pulses[TabIndex];
    SectionSigned := 0;
    IF SectionPulses = 0 THEN
        State := AXIS_DWELLING;          (* PlayPos < LastPulsePos here: more pulses follow *)
        IF MoveUs >= PlanEndUs THEN
            PlayPos := PlayPos + 1;      (* its planned end has passed already *)
            EnterSection := TRUE;
        END_IF;
    ELSE
        State := AXIS_PLAYING;
        EndCount := EndCount + SectionPulses;
        Dir := PlayTable.Forward[TabIndex] XOR Reversed;
        IF Dir THEN
            SectionSigned := UDINT_TO_DINT(SectionPulses);
        ELSE
            SectionSigned := -UDINT_TO_DINT(SectionPulses);
        END_IF;
        IF PlanDurUs > LIMIT_BIG THEN
            LimitUs := 16#FFFFFFFF;
        ELSE
            LimitUs := PlanDurUs + PlanDurUs / 2 + 2 * TickUs;
        END_IF;
        IF NOT Started AND PtoStatus.Count >= EndCount THEN
            IF PlayPos >= LastPulsePos THEN
                AllPlayed := TRUE;
            ELSE
                PlayPos := PlayPos + 1;
                EnterSection := TRUE;
            END_IF;
        END_IF;
    END_IF;
END_WHILE;

IF NewFault <> 16#0000 THEN
    State := AXIS_ERROR;
    ErrorID := NewFault;
ELSIF AllPlayed THEN
    State := AXIS_IDLE;
    Done := TRUE;
END_IF;

(* What plays now and what is to be queued, in play order. *)
Now.Pulses := SectionPulses;
IF State = AXIS_PLAYING THEN
    TabIndex := PA_PlayIndex(Pos := PlayPos, Sections := PlayTable.Sections, Reverse := Reversed);
    Now.Forward := Dir;
    Now.DurationUs := PlanDurUs;
    IF Reversed THEN
        Now.FromHz := PlayTable.EndHz[TabIndex];
        Now.ToHz := PlayTable.StartHz[TabIndex];
    ELSE
        Now.FromHz := PlayTable.StartHz[TabIndex];
        Now.ToHz := PlayTable.EndHz[TabIndex];
    END_IF;
    Next.Pulses := 0;
    Next.FromHz := 0.0;
    Next.ToHz := 0.0;
    Next.Forward := FALSE;
    Next.DurationUs := 0;
    IF PlayPos < LastPulsePos THEN
        TabIndex := PA_PlayIndex(Pos := PlayPos + 1, Sections := PlayTable.Sections, Reverse := Reversed);
        Next.Pulses := PlayTable.Pulses[TabIndex];
        Next.Forward := PlayTable.Forward[TabIndex] XOR Reversed;
        Next.DurationUs := PlayTable.DurationUs[TabIndex];
        IF Reversed THEN
            Next.FromHz := PlayTable.EndHz[TabIndex];
            Next.ToHz := PlayTable.StartHz[TabIndex];
        ELSE
            Next.FromHz := PlayTable.StartHz[TabIndex];
            Next.ToHz := PlayTable.EndHz[TabIndex];
        END_IF;
    END_IF;
END_IF;

Busy := State = AXIS_PLAYING OR State = AXIS_DWELLING;
IF NOT Busy THEN
    SectionNo := 0;
END_IF;
Dwelling := State = AXIS_DWELLING;
Active := Busy;
Error := State = AXIS_ERROR;
END_FUNCTION_BLOCK

(* The pulse output's registers for the next interval, from the section
   PA_SectionChain has playing and queued: Execute is a level, TRUE while
   the chain is Busy.  It models the output's sub-pulse phase from the
   registers it wrote, so that a ramp section tracks its planned position
   law on the move clock, and queues the next section with pulses so that
   the output switches to it at the very pulse that ends the current one. *)
FUNCTION_BLOCK PA_PtoRegs
VAR_INPUT
    Execute        : BOOL;           (* TRUE: drive the output (the chain is Busy); FALSE: off *)
    Reset          : BOOL;           (* no fault of its own to clear: a Count beyond the registers is the chain's ERR_OVERRUN *)
    Dwell          : BOOL;           (* hold the output at Count = Preset, nothing queued *)
    Start          : BOOL;           (* the command's first interval: Enable rises, Count still shows the last command *)
    ScanUs         : UDINT;          (* task interval, microseconds (the chain's latched TickUs) *)
    PtoStatus      : PA_PTO_STATUS;  (* the pulse output's Count and Running, every scan *)
    Now            : PA_SECTION;     (* the section now playing *)
    Next           : PA_SECTION;     (* the one to queue, Pulses 0 = none *)
    EndCount       : UDINT;          (* Count at which Now ends *)
    MoveUs         : UDINT;          (* the move clock *)
    SectionStartUs : UDINT;          (* Now's planned start on the move clock *)
    Dir            : BOOL;           (* direction of the last section with pulses entered *)
END_VAR
VAR_OUTPUT
    Done           : BOOL;           (* never: the registers are written every scan *)
    Busy           : BOOL;           (* driving the output *)
    Active         : BOOL;
    CommandAborted : BOOL;
    Error          : BOOL;           (* never: see Reset *)
    ErrorID        : WORD;
    Pto            : PA_PTO_REGS;    (* the pulse output's registers for the next interval *)
END_VAR
VAR CONSTANT
    CATCH_UP    : REAL := 1.25;   (* a ramp may run this much above its faster end to regain its law *)
    CREEP       : REAL := 0.01;   (* ... and no slower than this share of it: never 0 Hz with pulses left *)
END_VAR
VAR
    Phase     : REAL;             (* the pulse output's sub-pulse phase, 0..1, as modelled *)
    LastCount : UDINT;            (* Count in the scan before *)
    WasBusy   : BOOL;             (* Execute in the last call: the registers then were a section's *)
END_VAR
VAR_TEMP
    TickS          : REAL;   (* ScanUs in seconds *)
    CountInSection : UDINT;  (* pulses of the section now playing already counted *)
    PulsesR        : REAL;   (* Now.Pulses as a REAL *)
    TauNowUs       : REAL;   (* time in the ramp section now, on the planned clock *)
    TauNextUs      : REAL;   (* ... at the end of the coming interval, at most its duration *)
    MaxHz          : REAL;   (* CATCH_UP x the ramp's faster end *)
    SwitchS        : REAL;   (* seconds into the last interval at which the output switched *)
END_VAR

TickS := UDINT_TO_REAL(ScanUs) * 0.000001;

(* The output's phase after the last interval, from the registers written for
   it (docs/architecture.md: phase carried across intervals, the first pulse
   one period after a start or a switch).  Clamped, so a pulse output that
   differs corrects it as soon as a pulse shows. *)
IF WasBusy THEN
    IF NOT PtoStatus.Running THEN
        Phase := 0.0;
    ELSIF Pto.NextValid AND LastCount < Pto.Preset AND PtoStatus.Count >= Pto.Preset THEN
        SwitchS := 0.0;
        IF Pto.Freq > 0.0 THEN
            SwitchS := (UDINT_TO_REAL(Pto.Preset - LastCount) - Phase) / Pto.Freq;
        END_IF;
        Phase := Pto.NextFreq * (TickS - SwitchS) - UDINT_TO_REAL(PtoStatus.Count - Pto.Preset);
    ELSE
        Phase := Phase + Pto.Freq * TickS - UDINT_TO_REAL(PtoStatus.Count - LastCount);
    END_IF;
    Phase := LIMIT(0.0, Phase, 1.0);
END_IF;
IF Start THEN
    Pto.Enable := TRUE;      (* its rising edge resets Count in the pulse output *)
    Phase := 0.0;            (* a train from standstill: first pulse one period on *)
END_IF;
Pto.Dir := Dir;

IF Execute AND NOT Dwell THEN
    (* A ramp section tracks its planned position law on the move clock
       (PA_RampPhase): each scan the frequency for the coming interval is
       the one that carries the output from where it is (Count and the
       modelled Phase) to the planned count at the end of the interval,
       or at the section's planned end if that comes first.  A section
       begun late catches up (at most CATCH_UP above its faster end),
       one begun early waits (never below CREEP of it, so the output
       never stops with pulses left); neither error is carried on. *)
    IF Now.FromHz = Now.ToHz THEN
        Pto.Freq := Now.FromHz;
    ELSE
        CountInSection := 0;
        IF NOT Start THEN
            CountInSection := PtoStatus.Count - (EndCount - Now.Pulses);
        END_IF;
        PulsesR := UDINT_TO_REAL(Now.Pulses);
        TauNowUs := DINT_TO_REAL(UDINT_TO_DINT(MoveUs) - UDINT_TO_DINT(SectionStartUs));
        TauNextUs := MIN(TauNowUs + UDINT_TO_REAL(ScanUs), UDINT_TO_REAL(Now.DurationUs));
        MaxHz := MAX(Now.FromHz, Now.ToHz) * CATCH_UP;
        IF TauNextUs > TauNowUs THEN
            Pto.Freq := (PA_RampPhase(TauUs := TauNextUs, P := PulsesR, Fs := Now.FromHz, Fe := Now.ToHz,
                                      DurUs := UDINT_TO_REAL(Now.DurationUs))
                         - UDINT_TO_REAL(CountInSection) - Phase) / ((TauNextUs - TauNowUs) * 0.000001);
            Pto.Freq := LIMIT(MaxHz * CREEP, Pto.Freq, MaxHz);
        ELSE
            Pto.Freq := MaxHz;       (* past its planned end: the last pulses at once *)
        END_IF;
    END_IF;
    Pto.Preset := EndCount;
    Pto.FromHz := Now.FromHz;
    Pto.ToHz := Now.ToHz;
    Pto.SectionUs := Now.DurationUs;
    Pto.SectionPulses := Now.Pulses;
    (* queue the next section, if it has pulses *)
    Pto.NextValid := FALSE;
    Pto.NextCount := 0;
    Pto.NextFreq := 0.0;
    Pto.NextFromHz := 0.0;
    Pto.NextToHz := 0.0;
    Pto.NextUs := 0;
    IF Next.Pulses > 0 THEN
        Pto.NextFreq := Next.FromHz;
        (* a ramp is queued at the mean frequency of its first pulse period,
           so that its first pulse comes at its planned instant; a ramp from
           0 Hz could not start at its start frequency at all *)
        IF Pto.NextFreq <> Next.ToHz THEN
            Pto.NextFreq := 1000000.0 / PA_RampPulseUs(K := 1.0, P := UDINT_TO_REAL(Next.Pulses),
                                                       Fs := Pto.NextFreq, Fe := Next.ToHz,
                                                       DurUs := UDINT_TO_REAL(Next.DurationUs));
        END_IF;
        IF Pto.NextFreq > 0.0 THEN
            Pto.NextDir := Next.Forward;
            Pto.NextCount := Next.Pulses;
            Pto.NextValid := TRUE;
            Pto.NextFromHz := Next.FromHz;
            Pto.NextToHz := Next.ToHz;
            Pto.NextUs := Next.DurationUs;
        ELSE
            Pto.NextFreq := 0.0;
        END_IF;
    END_IF;
ELSE
    IF Execute THEN
        (* held at Count = Preset, nothing queued *)
        Pto.Preset := EndCount;      (* Preset = Count already holds it; Freq 0 is belt and braces *)
    ELSE
        Pto.Enable := FALSE;
    END_IF;
    Pto.Freq := 0.0;
    Pto.NextValid := FALSE;
    Pto.NextCount := 0;
    Pto.NextFreq := 0.0;
    Pto.FromHz := 0.0;
    Pto.ToHz := 0.0;
    Pto.SectionUs := 0;
    Pto.SectionPulses := 0;
    Pto.NextFromHz := 0.0;
    Pto.NextToHz := 0.0;
    Pto.NextUs := 0;
END_IF;

IF Execute THEN
    IF Start THEN
        LastCount := 0;                  (* Enable's rising edge resets Count *)
    ELSE
        LastCount := PtoStatus.Count;
    END_IF;
END_IF;
WasBusy := Execute;
Busy := Execute;
Active := Pto.Enable;
Done := FALSE;
CommandAborted := FALSE;
Error := FALSE;
ErrorID := 16#0000;
END_FUNCTION_BLOCK

(* One axis playing one table on a pulse output: the command interface of
   PA_SectionChain (the table, section by section), with its following-error
   supervision (PA_AxisFollow) and its pulse-output registers (PA_PtoRegs). *)
FUNCTION_BLOCK PA_AxisPto
VAR_INPUT
    Execute   : BOOL;           (* rising edge: latch Table and Reverse, start playing *)
    Reverse   : BOOL;           (* play last section first, direction inverted, each ramp end to start *)
    Abort     : BOOL;           (* TRUE: output off in this scan, a running command ends CommandAborted *)
    Reset     : BOOL;           (* rising edge: clear a latched fault (only while not Busy) *)
    ScanUs    : UDINT;          (* task interval, microseconds (PA_PARAMS.ScanUs), latched on Execute *)
    PtoStatus : PA_PTO_STATUS;  (* the pulse output's Count and Running, every scan *)
    Table     : PA_AXIS_TABLE;  (* latched on the Execute edge: it need only be given with that edge *)
    Encoder       : DINT;       (* encoder counts since power-up (+ = +axis), every scan *)
    PulsesPerRev  : UDINT;      (* pulses per motor revolution (PA_PARAMS.PulsesPerRev) *)
    EncoderCounts : UDINT;      (* encoder counts per revolution, 0 = no encoder: not supervised *)
    FollowWindow  : UDINT;      (* largest |following error| in pulses, 0 = not supervised *)
END_VAR
VAR_OUTPUT
    Done           : BOOL;
    Busy           : BOOL;
    Active         : BOOL;
    CommandAborted : BOOL;
    Error          : BOOL;         (* latched until a Reset edge *)
    ErrorID        : WORD;
    SectionNo      : INT;          (* play position of the section now playing, 0 when not Busy *)
    Pto            : PA_PTO_REGS;  (* the pulse output's registers for the next interval *)
    Played         : DINT;         (* signed pulses of this command so far (+ = +axis), an aborted one's too; kept until the next *)
    FollowingError : DINT;         (* pulses played since power-up less the encoder's position in pulses, 0 when not supervised *)
END_VAR
VAR
    Chain     : PA_SectionChain;
    Follow    : PA_AxisFollow;
    Regs      : PA_PtoRegs;
    Restarted : BOOL;            (* the chain latched a new command in the last scan *)
    ExecEdge  : R_TRIG;
    ResetEdge : R_TRIG;
END_VAR
VAR_TEMP
    Accept  : BOOL;   (* this scan's Reset edge clears the chain's fault *)
    Aborted : BOOL;   (* this scan aborts the running command *)
END_VAR

ExecEdge(CLK := Execute);
ResetEdge(CLK := Reset);
Accept := ResetEdge.Q AND Chain.Error;
Aborted := Abort AND Chain.Busy;

(* The chain latches the table itself; it is handed over with an edge the
   chain may take, never while it plays one. *)
IF ExecEdge.Q AND NOT Chain.Busy THEN
    Chain.Table := Table;
END_IF;

(* What the pulse output played in the last interval, measured in every busy
   scan, so also in the one that aborts. *)
IF Chain.Busy THEN
    Played := PA_PlayedPulses(Count := PtoStatus.Count, EndCount := Chain.EndCount,
                              SectionPulses := Chain.Now.Pulses, SectionSigned := Chain.SectionSigned,
                              PlayedBefore := Chain.PlayedBefore, Dir := Chain.Dir, NextDir := Pto.NextDir);
END_IF;

(* The following error, in every state but ERROR, so that steps lost at a
   stop show before the next command. *)
Follow(Execute := (NOT Chain.Error OR Accept) AND NOT Aborted, Reset := Accept, Restarted := Restarted,
       Played := Played, Encoder := Encoder, PulsesPerRev := PulsesPerRev,
       EncoderCounts := EncoderCounts, FollowWindow := FollowWindow);
FollowingError := Follow.FollowingError;

Chain(Execute := Execute, Reverse := Reverse, Abort := Abort, Reset := Reset, ScanUs := ScanUs,
      PtoStatus := PtoStatus, Queued := Pto.NextCount, Fault := Follow.ErrorID);
IF Chain.Latched THEN
    Played := 0;
END_IF;
Restarted := Chain.Latched;

Regs(Execute := Chain.Busy, Reset := Reset, Dwell := Chain.Dwelling, Start := Chain.Started,
     ScanUs := Chain.TickUs, PtoStatus := PtoStatus, Now := Chain.Now, Next := Chain.Next,
     EndCount := Chain.EndCount, MoveUs := Chain.MoveUs, SectionStartUs := Chain.SectionStartUs,
     Dir := Chain.Dir);
Pto := Regs.Pto;

SectionNo := Chain.SectionNo;
Done := Chain.Done;
Busy := Chain.Busy;
Active := Busy;
CommandAborted := Chain.CommandAborted;
Error := Chain.Error;
ErrorID := Chain.ErrorID;
END_FUNCTION_BLOCK
