# The explicit end of a run, sent by the DEM after its last GrainStates.
uint8 REST=0
uint8 END_TIME=1
uint8 ABORTED=2
uint32 version          # contract version (4)
uint64 step             # last coupling step
float64 time            # simulated time (s)
uint8 reason            # REST, END_TIME or ABORTED
