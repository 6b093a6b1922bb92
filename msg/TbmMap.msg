# An agent's whole grid. `data` is flock_slam's map encoding, the bytes of a
# map.tbm file: every allocated 32 x 32 tile with each cell's compact state
# (TBM: occupied and free masses as 16-bit fixed point), little-endian, ending
# in a CRC-32 of what precedes it. `checksum` repeats that CRC so a receiver
# can reject a corrupted map before it decodes it.
std_msgs/Header header         # stamp: when the map was taken; frame_id: the agent's map frame
string agent_id
uint32 map_version             # grows with every map update; a receiver keeps the newest
uint32 format_version          # of `data` (flock_slam::map::kMapFileVersion)
string cell_model              # tbm | bayes
float64 resolution_m           # cell size
int32 min_x_cell               # bounds of the cells that hold evidence,
int32 min_y_cell               # in cells of the agent's map frame
uint32 width_cells
uint32 height_cells
uint32 checksum                # CRC-32 of data[0 .. size - 4)
uint8[] data
