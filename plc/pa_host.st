(* pickarm: the link to a host (an HMI, the implement controller on the
   tractor's bus, a test bench) and to CiA 402 drives, as a CAN stack hands
   them to the program: the newest command frame's signals, how many command
   frames were delivered, the controller's bus state and each drive's
   statusword and heartbeat.  No CAN call is made here: a vendor's stack (or
   the soft PLC's bridge, runner/can) fills the inputs and sends the frames
   (plc/can/pickarm.dbc, docs/vendor-import.md).  Reactions, bounds and
   ErrorID codes: plc/README.md, "PA_HostLink". *)

(* The sequence's state as the host's status frame shows it:
   0 idle, 1 running, 2 done (the scan Done shows), 3 halted, 4 fault. *)
FUNCTION PA_SeqState : INT
VAR_INPUT
    Busy   : BOOL;
    Done   : BOOL;
    Error  : BOOL;
    StepNo : INT;    (* PA_PickSequence.StepNo: 80 is STEP_HALTED *)
END_VAR
IF Error THEN
    PA_SeqState := 4;
ELSIF Busy THEN
    PA_SeqState := 1;
ELSIF StepNo = 80 THEN
    PA_SeqState := 3;
ELSIF Done THEN
    PA_SeqState := 2;
ELSE
    PA_SeqState := 0;
END_IF;
END_FUNCTION

(* TRUE when a CiA 402 statusword says FAULT (bits 0-3 and 6 masked: xxxx 1000). *)
FUNCTION PA_DriveFaulted : BOOL
VAR_INPUT
    Status : WORD;
END_VAR
PA_DriveFaulted := (Status AND 16#004F) = 16#0008;
END_FUNCTION

FUNCTION_BLOCK PA_HostLink
VAR_INPUT
    Execute        : BOOL;    (* rising edge: start supervising the link (the soft PLC holds it TRUE) *)
    Reset          : BOOL;    (* the machine's own Reset push button *)
    LocalStart     : BOOL;    (* the machine's own Start and Stop push buttons *)
    LocalStop      : BOOL;
    LocalRows      : INT;     (* the machine's own rows request *)
    ScanUs         : UDINT;   (* task interval, us *)
    HostStart      : BOOL;    (* the newest command frame's bits (taken when its counter is new) *)
    HostStop       : BOOL;
    HostReset      : BOOL;
    HostRemoteStop : BOOL;    (* level: stop the axes now and latch a fault *)
    HostRows       : INT;
    HostCounter    : UINT;    (* the command frame's rolling counter, 0..15 *)
    HostFrames     : UINT;    (* command frames the CAN stack delivered so far (wraps at 65536) *)
    HostTimeoutUs  : UDINT := 300000;  (* longest silence of a host once seen: 3 command periods *)
    BusOff         : BOOL;    (* the CAN controller is bus-off *)
    Drives402      : BOOL;    (* the axes are CiA 402 drives: supervise them *)
    XDriveStatus   : WORD;    (* X drive's statusword 0x6041 *)
    YDriveStatus   : WORD;
    XDriveLost     : BOOL;    (* X drive's heartbeat missed its consumer time *)
    YDriveLost     : BOOL;
    SeqStepNo      : INT;     (* the sequence's StepNo and TrayAdvance of the scan before *)
    SeqTrayAdvance : BOOL;
    TrayDone       : BOOL;
END_VAR
VAR_OUTPUT
    Done           : BOOL;    (* never: the supervision does not end *)
    Busy           : BOOL;    (* supervising *)
    Active         : BOOL;    (* supervising a host that has been seen *)
    CommandAborted : BOOL;
    Error          : BOOL;    (* a link fault, latched until a Reset edge with its cause gone *)
    ErrorID        : WORD;
    Cause          : WORD;    (* the link fault now present, 0 = none: the sequence's LinkFault *)
    StartCmd       : BOOL;    (* the commands for the sequence: the machine's or a live host's *)
    StopCmd        : BOOL;
    ResetCmd       : BOOL;
    RowsCmd        : INT;
    HostOk         : BOOL;    (* no host timeout *)
    CmdLost        : UINT;    (* command frames missed, from gaps of the rolling counter *)
    CmdDuplicates  : UINT;    (* command frames repeated, or late behind newer ones: ignored *)
    RowsDone       : INT;     (* rows finished in this run *)
    XDriveReset    : BOOL;    (* ask the drive master for a fault reset of the X drive *)
    YDriveReset    : BOOL;
END_VAR
VAR CONSTANT
    ERR_HOST_TIMEOUT : WORD := 16#1010;  (* no command frame within HostTimeoutUs *)
    ERR_REMOTE_STOP  : WORD := 16#1011;  (* the host requests a stop *)
    ERR_BUS_OFF      : WORD := 16#1012;  (* the CAN controller is bus-off *)
    ERR_X_DRIVE_LOST : WORD := 16#1013;  (* the X drive's heartbeat is lost *)
    ERR_Y_DRIVE_LOST : WORD := 16#1014;
    ERR_X_DRIVE      : WORD := 16#1015;  (* the X drive is in FAULT (e.g. following error, EMCY) *)
    ERR_Y_DRIVE      : WORD := 16#1016;
END_VAR
VAR
    Supervising  : BOOL;
    HostSeen     : BOOL;     (* a command frame has arrived since supervision began *)
    TimedOut     : BOOL;
    LastFrames   : UINT;
    LastCounter  : UINT;
    SinceUs      : UDINT;    (* time since the last command frame with a new counter *)
    CmdStart     : BOOL;     (* the commands of the last frame taken *)
    CmdStop      : BOOL;
    CmdReset     : BOOL;
    CmdRemoteStop : BOOL;
    CmdRows      : INT;
    ExecEdge     : R_TRIG;
    ResetEdge    : R_TRIG;
    StartEdge    : R_TRIG;
END_VAR
VAR_TEMP
    Counter  : UINT;
    Delta    : UINT;
    Accept   : BOOL;
    Live     : BOOL;
    ResetIn  : BOOL;
    XFault   : BOOL;
    YFault   : BOOL;
END_VAR

ExecEdge(CLK := Execute);
IF ExecEdge.Q THEN
    Supervising := TRUE;
    HostSeen := FALSE;
    TimedOut := FALSE;
    SinceUs := 0;
    LastFrames := HostFrames;
END_IF;
IF NOT Execute THEN
    Supervising := FALSE;
END_IF;

(* Command frames: a counter ahead of the last one (by 1 to 8, mod 16) is
   the host's heartbeat and its commands are taken; the steps it skipped are
   frames lost.  The same counter (a repeated frame) or one behind (a frame
   that arrives late, after newer ones) is ignored and counted.  The first
   frame, and the first after a timeout, set the counter. *)
IF Supervising AND HostFrames <> LastFrames THEN
    LastFrames := HostFrames;
    Counter := HostCounter MOD 16;
    IF Counter >= LastCounter THEN
        Delta := Counter - LastCounter;
    ELSE
        Delta := Counter + 16 - LastCounter;
    END_IF;
    Accept := FALSE;
    IF NOT HostSeen OR TimedOut THEN
        HostSeen := TRUE;
        Accept := TRUE;
    ELSIF Delta = 0 OR Delta > 8 THEN
        CmdDuplicates := CmdDuplicates + 1;
    ELSE
        CmdLost := CmdLost + Delta - 1;
        Accept := TRUE;
    END_IF;
    IF Accept THEN
        LastCounter := Counter;
        SinceUs := 0;
        CmdStart := HostStart;
        CmdStop := HostStop;
        CmdReset := HostReset;
        CmdRemoteStop := HostRemoteStop;
        CmdRows := HostRows;
    END_IF;
ELSIF HostSeen AND SinceUs <= HostTimeoutUs THEN
    SinceUs := SinceUs + ScanUs;
END_IF;
TimedOut := Supervising AND HostSeen AND SinceUs > HostTimeoutUs;
HostOk := NOT TimedOut;
Live := Supervising AND HostSeen AND NOT TimedOut;

XFault := Drives402 AND PA_DriveFaulted(Status := XDriveStatus);
YFault := Drives402 AND PA_DriveFaulted(Status := YDriveStatus);

(* The cause now present, the first of these. *)
Cause := 16#0000;
IF Supervising THEN
    IF BusOff THEN
        Cause := ERR_BUS_OFF;
    ELSIF TimedOut THEN
        Cause := ERR_HOST_TIMEOUT;
    ELSIF Live AND CmdRemoteStop THEN
        Cause := ERR_REMOTE_STOP;
    ELSIF Drives402 AND XDriveLost THEN
        Cause := ERR_X_DRIVE_LOST;
    ELSIF Drives402 AND YDriveLost THEN
        Cause := ERR_Y_DRIVE_LOST;
    ELSIF XFault THEN
        Cause := ERR_X_DRIVE;
    ELSIF YFault THEN
        Cause := ERR_Y_DRIVE;
    END_IF;
END_IF;

(* The commands: the machine's push buttons or a live host's command frame.
   A Reset first resets a drive in FAULT; the sequence sees it once no drive
   is in fault, so a held Reset clears the drive and then the sequence. *)
StartCmd := LocalStart OR (Live AND CmdStart);
StopCmd := LocalStop OR (Live AND CmdStop);
ResetIn := Reset OR (Live AND CmdReset);
XDriveReset := ResetIn AND XFault;
YDriveReset := ResetIn AND YFault;
ResetCmd := ResetIn AND NOT XFault AND NOT YFault;
IF Live AND CmdStart THEN
    RowsCmd := CmdRows;
ELSE
    RowsCmd := LocalRows;
END_IF;

ResetEdge(CLK := ResetCmd);
IF ResetEdge.Q AND Error AND Cause = 16#0000 THEN
    Error := FALSE;
    ErrorID := 16#0000;
END_IF;
IF Cause <> 16#0000 AND NOT Error THEN
    Error := TRUE;
    ErrorID := Cause;
END_IF;

(* Rows finished: a tray advance ends in the scan TrayDone comes while the
   sequence holds TrayAdvance; a Start from idle begins a new count. *)
StartEdge(CLK := StartCmd);
IF StartEdge.Q AND SeqStepNo = 0 THEN
    RowsDone := 0;
END_IF;
IF TrayDone AND SeqTrayAdvance THEN
    RowsDone := RowsDone + 1;
END_IF;

Busy := Supervising;
Active := Live;
Done := FALSE;
CommandAborted := FALSE;
END_FUNCTION_BLOCK
