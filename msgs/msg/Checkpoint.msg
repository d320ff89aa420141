# One part of a checkpoint: a side's whole state at coupling step `step`, from which dumpsim resumes
# a run to the bits of the run that never stopped (`dumpsim run --resume`). Optional for a fluid
# node; dumpsim's DEM and MAC nodes publish one every N coupling steps. The payload is read only by
# a dumpsim build of the same `format` and `physics` (see msgs/README.md, "Checkpoints").
uint32 version          # contract version (4)
uint32 format           # payload layout (1)
string side             # "dem" or "fluid"
uint8 dimensions        # 2 or 3
uint64 step             # coupling step of the cut
float64 time            # simulated time of the cut (s)
uint64 scenario_digest  # digest of the scenario run (as in Hello)
uint64 physics          # physics id of the writing build
uint32 part             # index of this part, 0 .. parts-1
uint32 parts            # parts of this checkpoint
uint64 size             # payload bytes of the whole checkpoint
uint64 digest           # FNV-1a 64 of the whole payload
uint8[] data            # this part's bytes of the payload, in order
