//! The tick runtime every service uses: the iceoryx2 bus, the two clocks, real-time setup,
//! tick statistics, waiting on events with deadlines, the start handshake and the stop flag.
//!
//! Two clocks (see [`clock::ClockMode`]):
//! - `realtime`: tick k at `epoch + k * 1 ms` on CLOCK_MONOTONIC, absolute-deadline sleeps
//!   with 1 ns timer slack; lateness recorded per tick without allocating.
//! - `lockstep`: no wall clock; each service waits for its inputs of tick k (iceoryx2
//!   events), so a run is deterministic and as fast as the machine allows.
//!
//! Every service ticks in the one loop of [`tick_loop`], reads through [`input::Input`]
//! (a subscriber with its event's listener) and publishes through [`output::Output`]
//! (failures counted in the heartbeat). Nothing here busy-spins.

pub mod bus;
pub mod clock;
pub mod core;
pub mod cpus;
pub mod follower;
pub mod handshake;
pub mod heart;
pub mod input;
pub mod instance;
pub mod ipc_root;
pub mod names;
pub mod output;
pub mod pm_qos;
pub mod rejoin;
pub mod rt_setup;
pub mod stats;
pub mod stop;
pub mod tick_loop;
pub mod wait;
