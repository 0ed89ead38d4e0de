//! What the host can do in real time, independent of the stack: the settings that decide
//! how late a 1 kHz thread wakes (`checks`), and a wake-up probe that measures it
//! (`probe`, the cyclictest method). `auv doctor` prints both, so a timing number of the
//! stack can be read against the floor of the machine it ran on.

pub mod checks;
pub mod parse;
pub mod pm_qos;
pub mod probe;
