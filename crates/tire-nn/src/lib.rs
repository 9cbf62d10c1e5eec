//! tire-nn (work in progress).
