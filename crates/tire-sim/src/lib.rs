//! tire-sim (work in progress).
