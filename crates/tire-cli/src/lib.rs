//! Library side of the `tire` tool.
