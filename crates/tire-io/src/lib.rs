//! tire-io (work in progress).
