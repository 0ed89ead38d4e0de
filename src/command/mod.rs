//! One file per `auv` subcommand, each with its own Args type (`main.rs` only dispatches).

pub mod bench;
pub mod blueos;
pub mod common;
pub mod compare;
pub mod dashboard;
pub mod doctor;
pub mod faults;
pub mod keygen;
pub mod monitor;
pub mod paper;
pub mod plot;
pub mod preflight;
pub mod recover;
pub mod run;
pub mod scenarios;
pub mod service;
pub mod sim;
pub mod sitl;
pub mod start;
pub mod sweep;
pub mod tune;
pub mod versus;
