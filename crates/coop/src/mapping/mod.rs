//! Occupancy grids.
