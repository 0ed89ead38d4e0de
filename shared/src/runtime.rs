//! Tick runtime.
