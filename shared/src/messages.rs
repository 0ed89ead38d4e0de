//! Messages (see the multi-process runtime).
