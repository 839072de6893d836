//! The simulated I/O board and cell (in progress).
