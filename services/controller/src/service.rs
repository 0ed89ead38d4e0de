//! The controller as a 1 kHz service (see the multi-process runtime).
