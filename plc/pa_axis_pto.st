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
VAR CONSTANT
    ERR_TABLE   : WORD := 16#0001;  (* Sections outside 1..255, or a section with pulses but no duration or frequency *)
    ERR_SCAN    : WORD := 16#0002;  (* ScanUs is 0 *)
    ERR_RUNNING : WORD := 16#0003;  (* the pulse output is still emitting at the start *)
    ERR_TIMEOUT : WORD := 16#0004;  (* a section ran past its supervision limit *)
    ERR_OVERRUN : WORD := 16#0005;  (* Count passed the stop point the registers allow *)
    ERR_FOLLOWING : WORD := 16#0006;  (* |FollowingError| beyond FollowWindow: steps lost, or the drive does not follow *)
    LIMIT_BIG   : UDINT := 2000000000;  (* above this a duration's limit would overflow UDINT *)
    CATCH_UP    : REAL := 1.25;   (* a ramp may run this much above its faster end to regain its law *)
    CREEP       : REAL := 0.01;   (* ... and no slower than this share of it: never 0 Hz with pulses left *)
END_VAR
VAR
    State         : PA_AXIS_STATE;
    PlayTable     : PA_AXIS_TABLE;  (* the latched Table *)
    Reversed      : BOOL;           (* the latched Reverse *)
    TickUs        : UDINT;          (* the latched ScanUs *)
    TickS         : REAL;           (* the same in seconds *)
    PlayPos       : INT;            (* play position of the section now playing *)
    LastPulsePos  : INT;            (* play position of the last section with pulses *)
    SectionPulses : UDINT;          (* pulses of the section now playing (0 while dwelling) *)
    EndCount      : UDINT;          (* Count at which the section now playing ends *)
    StopCount     : UDINT;          (* the furthest Count the registers written last scan allow *)
    MoveUs        : UDINT;          (* the move clock: scans x ScanUs since the start scan *)
    PlanStartUs   : UDINT;          (* planned start of the section now playing on the move clock *)
    PlanEndUs     : UDINT;          (* ... and its planned end *)
    PlanDurUs     : UDINT;          (* its planned duration *)
    SectionUs     : UDINT;          (* time in the section now playing, as seen by the PLC *)
    LimitUs       : UDINT;          (* supervision limit of SectionUs *)
    PlayedBefore  : DINT;           (* signed pulses of the sections played before the one now playing *)
    SectionSigned : DINT;           (* signed pulses of the section now playing *)
    Phase         : REAL;           (* the pulse output's sub-pulse phase, 0..1, as the PLC models it *)
    LastCount     : UDINT;          (* Count in the scan before *)
    FollowRef     : DINT;           (* pulses of the commands before this one, less the offset a Reset accepted *)
    ExecEdge      : R_TRIG;
    ResetEdge     : R_TRIG;
END_VAR
VAR_TEMP
    StartScan      : BOOL;   (* this scan latched the command: Count still shows the last one *)
    EnterSection   : BOOL;   (* PlayPos has moved on: set up its section *)
    AllPlayed      : BOOL;   (* Count reached the end of the last section with pulses *)
    BadTable       : BOOL;
    NewFault       : WORD;
    CheckPos       : INT;    (* play position checked at the start *)
    TabIndex       : INT;    (* table index of a play position *)
    FromHz         : REAL;   (* frequency of the section now playing at its start, in play order *)
    ToHz           : REAL;   (* ... and at its end *)
    NextToHz       : REAL;   (* end frequency, in play order, of the section queued *)
    CountInSection : UDINT;  (* pulses of the section now playing already counted *)
    PulsesR        : REAL;   (* SectionPulses as a REAL *)
    TauNowUs       : REAL;   (* time in the ramp section now, on the planned clock *)
    TauNextUs      : REAL;   (* ... at the end of the coming interval, at most its duration *)
    MaxHz          : REAL;   (* CATCH_UP x the ramp's faster end *)
    SwitchS        : REAL;   (* seconds into the last interval at which the output switched *)
    Supervised     : BOOL;   (* an encoder and a window: the following error is supervised *)
    ActualPulses   : LINT;   (* the encoder's position in pulses *)
    FollowErr      : LINT;   (* commanded less actual position, pulses *)
    AbortedNow     : BOOL;   (* this scan aborted the command *)
END_VAR

ExecEdge(CLK := Execute);
ResetEdge(CLK := Reset);

(* PLCopen: Done and CommandAborted reset when Execute is low; one reached
   after Execute fell is still shown until the next call. *)
IF NOT Execute THEN
    Done := FALSE;
    CommandAborted := FALSE;
END_IF;

(* The encoder's position in pulses, in LINT: counts x pulses per revolution
   exceeds DINT within a few revolutions of a fine encoder.  The division
   truncates towards zero, an error below one pulse. *)
Supervised := EncoderCounts > 0 AND FollowWindow > 0 AND PulsesPerRev > 0;
IF Supervised THEN
    ActualPulses := DINT_TO_LINT(Encoder) * UDINT_TO_LINT(PulsesPerRev) / UDINT_TO_LINT(EncoderCounts);
END_IF;

(* A latched fault is cleared by a Reset edge; from then on an Execute edge
   starts again, in this scan already.  The Reset also accepts the encoder's
   position as the axis's (PLCopen: after ErrorStop the commanded position is
   the actual one): a following error starts again from 0. *)
IF ResetEdge.Q AND State = AXIS_ERROR THEN
    State := AXIS_IDLE;
    ErrorID := 16#0000;
    IF Supervised THEN
        FollowRef := LINT_TO_DINT(ActualPulses) - Played;
    END_IF;
END_IF;

(* What the pulse output did in the last interval, measured in every busy
   scan, so also in the one that aborts. *)
IF State = AXIS_PLAYING OR State = AXIS_DWELLING THEN
    (* Signed pulses played: pulses past EndCount belong to the queued
       section, which the pulse output may have begun in the last interval. *)
    IF PtoStatus.Count <= EndCount THEN
        CountInSection := PtoStatus.Count - (EndCount - SectionPulses);
        IF Pto.Dir THEN
            Played := PlayedBefore + UDINT_TO_DINT(CountInSection);
        ELSE
            Played := PlayedBefore - UDINT_TO_DINT(CountInSection);
        END_IF;
    ELSIF Pto.NextDir THEN
        Played := PlayedBefore + SectionSigned + UDINT_TO_DINT(PtoStatus.Count - EndCount);
    ELSE
        Played := PlayedBefore + SectionSigned - UDINT_TO_DINT(PtoStatus.Count - EndCount);
    END_IF;
    SectionUs := SectionUs + TickUs;
    MoveUs := MoveUs + TickUs;
    (* The output's phase after the interval, from the registers written for
       it (docs/architecture.md: phase carried across intervals, the first
       pulse one period after a start or a switch).  Clamped, so a pulse
       output that differs corrects it as soon as a pulse shows. *)
    IF NOT PtoStatus.Running THEN
        Phase := 0.0;
    ELSIF Pto.NextValid AND LastCount < EndCount AND PtoStatus.Count >= EndCount THEN
        SwitchS := 0.0;
        IF Pto.Freq > 0.0 THEN
            SwitchS := (UDINT_TO_REAL(EndCount - LastCount) - Phase) / Pto.Freq;
        END_IF;
        Phase := Pto.NextFreq * (TickS - SwitchS) - UDINT_TO_REAL(PtoStatus.Count - EndCount);
    ELSE
        Phase := Phase + Pto.Freq * TickS - UDINT_TO_REAL(PtoStatus.Count - LastCount);
    END_IF;
    Phase := LIMIT(0.0, Phase, 1.0);
    (* Abort: the output goes off in this very scan (the registers below). *)
    IF Abort THEN
        State := AXIS_IDLE;
        CommandAborted := TRUE;
        AbortedNow := TRUE;
    END_IF;
END_IF;

(* The following error: every pulse this block played since power-up (the
   commands before this one in FollowRef, this one in Played) against the
   encoder, in every state but ERROR, so that steps lost at a stop show
   before the next command.  The scan that aborts a command leaves it to the
   next, so that a command ends either aborted or in error. *)
IF Supervised THEN
    FollowErr := DINT_TO_LINT(FollowRef) + DINT_TO_LINT(Played) - ActualPulses;
    FollowingError := LINT_TO_DINT(FollowErr);
    IF State <> AXIS_ERROR AND NOT AbortedNow AND ABS(FollowErr) > UDINT_TO_LINT(FollowWindow) THEN
        NewFault := ERR_FOLLOWING;
    END_IF;
ELSE
    FollowingError := 0;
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
                TickS := UDINT_TO_REAL(TickUs) * 0.000001;
                FollowRef := FollowRef + Played;    (* the last command's pulses, before Played restarts *)
                Played := 0;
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
                    (* WHILE, not FOR: matiec 6bb2c33 runs a FOR of one iteration
                       zero times, which would skip a one-section table *)
                    CheckPos := 1;
                    WHILE CheckPos <= PlayTable.Sections DO
                        TabIndex := PA_PlayIndex(Pos := CheckPos, Sections := PlayTable.Sections,
                                                 Reverse := Reversed);
                        IF PlayTable.Pulses[TabIndex] > 0 THEN
                            LastPulsePos := CheckPos;
                            IF PlayTable.DurationUs[TabIndex] = 0
                               OR (PlayTable.StartHz[TabIndex] <= 0.0 AND PlayTable.EndHz[TabIndex] <= 0.0) THEN
                                BadTable := TRUE;
                            END_IF;
                        END_IF;
                        CheckPos := CheckPos + 1;
                    END_WHILE;
                    IF BadTable THEN
                        NewFault := ERR_TABLE;
                    END_IF;
                END_IF;
                IF NewFault = 16#0000 THEN
                    IF LastPulsePos = 0 THEN
                        Done := TRUE;            (* nothing to play, e.g. X during the lift *)
                    ELSE
                        State := AXIS_PLAYING;   (* or AXIS_DWELLING: the section entry decides *)
                        StartScan := TRUE;
                        Pto.Enable := TRUE;      (* its rising edge resets Count in the pulse output *)
                        EndCount := 0;
                        MoveUs := 0;
                        PlanEndUs := 0;
                        Phase := 0.0;            (* a train from standstill: first pulse one period on *)
                        PlayPos := 1;
                        EnterSection := TRUE;
                    END_IF;
                END_IF;
            END_IF;
        END_IF;

    AXIS_PLAYING:
        (* a section with pulses ends by count, never by time *)
        IF PtoStatus.Count > StopCount THEN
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
        IF PtoStatus.Count > StopCount THEN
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
    PlanStartUs := PlanEndUs;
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
        Pto.Dir := PlayTable.Forward[TabIndex] XOR Reversed;
        IF Pto.Dir THEN
            SectionSigned := UDINT_TO_DINT(SectionPulses);
        ELSE
            SectionSigned := -UDINT_TO_DINT(SectionPulses);
        END_IF;
        IF PlanDurUs > LIMIT_BIG THEN
            LimitUs := 16#FFFFFFFF;
        ELSE
            LimitUs := PlanDurUs + PlanDurUs / 2 + 2 * TickUs;
        END_IF;
        IF NOT StartScan AND PtoStatus.Count >= EndCount THEN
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

(* Registers for the next interval. *)
CASE State OF
    AXIS_PLAYING:
        TabIndex := PA_PlayIndex(Pos := PlayPos, Sections := PlayTable.Sections, Reverse := Reversed);
        IF Reversed THEN
            FromHz := PlayTable.EndHz[TabIndex];
            ToHz := PlayTable.StartHz[TabIndex];
        ELSE
            FromHz := PlayTable.StartHz[TabIndex];
            ToHz := PlayTable.EndHz[TabIndex];
        END_IF;
        (* A ramp section tracks its planned position law on the move clock
           (PA_RampPhase): each scan the frequency for the coming interval is
           the one that carries the output from where it is (Count and the
           modelled Phase) to the planned count at the end of the interval,
           or at the section's planned end if that comes first.  A section
           begun late catches up (at most CATCH_UP above its faster end),
           one begun early waits (never below CREEP of it, so the output
           never stops with pulses left); neither error is carried on. *)
        IF FromHz = ToHz THEN
            Pto.Freq := FromHz;
        ELSE
            CountInSection := 0;
            IF NOT StartScan THEN
                CountInSection := PtoStatus.Count - (EndCount - SectionPulses);
            END_IF;
            PulsesR := UDINT_TO_REAL(SectionPulses);
            TauNowUs := DINT_TO_REAL(UDINT_TO_DINT(MoveUs) - UDINT_TO_DINT(PlanStartUs));
            TauNextUs := MIN(TauNowUs + UDINT_TO_REAL(TickUs), UDINT_TO_REAL(PlanDurUs));
            MaxHz := MAX(FromHz, ToHz) * CATCH_UP;
            IF TauNextUs > TauNowUs THEN
                Pto.Freq := (PA_RampPhase(TauUs := TauNextUs, P := PulsesR, Fs := FromHz, Fe := ToHz,
                                          DurUs := UDINT_TO_REAL(PlanDurUs))
                             - UDINT_TO_REAL(CountInSection) - Phase) / ((TauNextUs - TauNowUs) * 0.000001);
                Pto.Freq := LIMIT(MaxHz * CREEP, Pto.Freq, MaxHz);
            ELSE
                Pto.Freq := MaxHz;       (* past its planned end: the last pulses at once *)
            END_IF;
        END_IF;
        Pto.Preset := EndCount;
        (* queue the next section, if it has pulses *)
        Pto.NextValid := FALSE;
        Pto.NextCount := 0;
        Pto.NextFreq := 0.0;
        IF PlayPos < LastPulsePos THEN
            TabIndex := PA_PlayIndex(Pos := PlayPos + 1, Sections := PlayTable.Sections, Reverse := Reversed);
            IF Reversed THEN
                Pto.NextFreq := PlayTable.EndHz[TabIndex];
                NextToHz := PlayTable.StartHz[TabIndex];
            ELSE
                Pto.NextFreq := PlayTable.StartHz[TabIndex];
                NextToHz := PlayTable.EndHz[TabIndex];
            END_IF;
            (* a ramp is queued at the mean frequency of its first pulse period,
               so that its first pulse comes at its planned instant; a ramp from
               0 Hz could not start at its start frequency at all *)
            IF Pto.NextFreq <> NextToHz AND PlayTable.Pulses[TabIndex] > 0 THEN
                Pto.NextFreq := 1000000.0 / PA_RampPulseUs(K := 1.0, P := UDINT_TO_REAL(PlayTable.Pulses[TabIndex]),
                                                           Fs := Pto.NextFreq, Fe := NextToHz,
                                                           DurUs := UDINT_TO_REAL(PlayTable.DurationUs[TabIndex]));
            END_IF;
            IF PlayTable.Pulses[TabIndex] > 0 AND Pto.NextFreq > 0.0 THEN
                Pto.NextDir := PlayTable.Forward[TabIndex] XOR Reversed;
                Pto.NextCount := PlayTable.Pulses[TabIndex];
                Pto.NextValid := TRUE;
            ELSE
                Pto.NextFreq := 0.0;
            END_IF;
        END_IF;

    AXIS_DWELLING:
        (* held at Count = Preset, nothing queued *)
        Pto.Freq := 0.0;                 (* Preset = Count already holds it; belt and braces *)
        Pto.Preset := EndCount;
        Pto.NextValid := FALSE;
        Pto.NextCount := 0;
        Pto.NextFreq := 0.0;

ELSE
    Pto.Enable := FALSE;
    Pto.Freq := 0.0;
    Pto.NextValid := FALSE;
    Pto.NextCount := 0;
    Pto.NextFreq := 0.0;
    SectionNo := 0;
END_CASE;

IF State = AXIS_PLAYING OR State = AXIS_DWELLING THEN
    StopCount := EndCount + Pto.NextCount;
    IF StartScan THEN
        LastCount := 0;                  (* Enable's rising edge resets Count *)
    ELSE
        LastCount := PtoStatus.Count;
    END_IF;
END_IF;

Busy := State = AXIS_PLAYING OR State = AXIS_DWELLING;
Active := Busy;
Error := State = AXIS_ERROR;
END_FUNCTION_BLOCK
