# Handshake: each node announces itself before step 0 and waits for its partner's Hello.
uint32 version          # contract version (4)
string role             # "dem" or "fluid"
string scenario         # scenario name
uint64 scenario_digest  # FNV-1a digest of the scenario text both sides loaded
uint32 grains           # number of grains (the DEM's count; 0 from the fluid)
float64 interval        # coupling interval (s)
