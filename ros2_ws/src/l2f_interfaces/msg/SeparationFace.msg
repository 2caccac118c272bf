# Face of the separation cube chosen at one step (paper eq. pickaside), z = p_low - p_high.
# Decision arrays elsewhere are uint8[] of these values; the paper numbers them value + 1.

uint8 X_POS = 0   # z_x >= delta: the lower-priority UAS east of the other by delta
uint8 X_NEG = 1   # z_x <= -delta
uint8 Y_POS = 2   # z_y >= delta (north)
uint8 Y_NEG = 3   # z_y <= -delta
uint8 Z_POS = 4   # z_z >= delta (above)
uint8 Z_NEG = 5   # z_z <= -delta

uint8 face
