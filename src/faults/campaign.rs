//! `auv faults`: the standard campaign. (Stub: filled in by the campaign work.)
