//! tire-daemon (work in progress).
