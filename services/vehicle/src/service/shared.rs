//! What the vehicle service's three threads share: lock-free slots and atomics only.
//!
//! - the tick thread writes [`Shared::command`] (the newest admitted `tau`);
//! - the receiving thread writes [`Shared::state`] (ArduSub's estimate and its motor
//!   pulses) and the vehicle's status atomics;
//! - the sending thread reads both at 400 Hz.

use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::Mutex;

use super::slot::Slot;
use super::streams::WANTED;

/// Command slot words: `tau` (6, f64 bits), when the tick thread admitted it (ns), the
/// controller's publish time of it (ns), its tick.
pub const CMD_WORDS: usize = 9;

/// State slot words, see [`StateWords`].
pub const STATE_WORDS: usize = 26;

/// Indices into the state slot.
pub struct StateWords;
impl StateWords {
    pub const ATT_NS: usize = 0;
    /// roll, pitch, yaw, p, q, r
    pub const ATT: usize = 1;
    pub const POS_NS: usize = 7;
    /// x, y, z, vx, vy, vz (NED)
    pub const POS: usize = 8;
    /// The depth sensor's depth (m, down), from `GLOBAL_POSITION_INT.relative_alt`.
    pub const DEPTH_NS: usize = 14;
    pub const DEPTH: usize = 15;
    pub const SERVO_NS: usize = 16;
    /// eight pulses (us, as integers)
    pub const SERVO: usize = 17;
    /// The vertical rate (m/s, down) with the depth, `GLOBAL_POSITION_INT.vz`.
    pub const DEPTH_RATE: usize = 25;
}

#[derive(Default)]
pub struct Shared {
    pub command: Slot<CMD_WORDS>,
    pub state: Slot<STATE_WORDS>,
    /// The vehicle's system id (0: none heard yet).
    pub vehicle_sysid: AtomicU32,
    pub vehicle_compid: AtomicU32,
    /// Its last heartbeat (ns, CLOCK_MONOTONIC; 0: never).
    pub heartbeat_ns: AtomicU64,
    pub armed: AtomicBool,
    /// ArduSub's heartbeat says a failsafe is on (`MAV_STATE_CRITICAL`).
    pub failsafe: AtomicBool,
    pub mode: AtomicU32,
    /// A heartbeat from something that is not an ArduSub submarine: its MAV_TYPE, +1.
    pub foreign_type: AtomicU32,
    /// Our commands are not flying the vehicle (disarmed, or a mode we did not set).
    pub not_commanded: AtomicBool,
    /// We stopped commanding for good: ArduSub went to a mode we did not set.
    pub given_up: AtomicBool,
    /// The sending thread is to send neutral, disarm what it armed, and end.
    pub quit: AtomicBool,
    /// The sending thread has finished its way out.
    pub done: AtomicBool,
    /// Acks of arm (1) / disarm (0) commands: last result + 1 (0: none).
    pub arm_ack: AtomicU32,
    /// The last arming command sent: 1 arm, 2 disarm (0: none); its accepted ack is
    /// taken as the new state at once (the next heartbeat, up to 1 s away, confirms).
    pub arm_sent: AtomicU32,
    /// A `MAV_CMD_DO_SET_MODE` to MANUAL was sent: its accepted ack means MANUAL.
    pub manual_sent: AtomicBool,
    /// Lockstep: the tick thread's step request (tick + 1; 0: none), and the newest tick
    /// the vehicle has stepped to and sent the state of (tick + 1; 0: none).
    pub step_request: AtomicU64,
    pub step_done: AtomicU64,
    /// Lockstep (the run's clock): the sender steps the vehicle instead of pacing it.
    pub lockstep: AtomicBool,
    /// ArduSub's `FRAME_CONFIG` as it answered (value + 1; 0: not yet).
    pub frame_config: AtomicU32,
    /// The start's checks passed: the sender may arm and set the mode.
    pub cleared: AtomicBool,
    /// The vehicle answered a step request with other than ACCEPTED: it does not step
    /// (not `auv sitl --lockstep`). The result + 1.
    pub step_refused: AtomicU32,
    /// Messages received per stream of [`WANTED`], and the rate measured over the last
    /// second (mHz; the sender measures it).
    pub received: [AtomicU64; WANTED.len()],
    pub rate_mhz: [AtomicU64; WANTED.len()],
    /// The answer to the last `SET_MESSAGE_INTERVAL` (MAV_RESULT + 1; 0: none new).
    pub interval_ack: AtomicU32,
    /// Arming refused by ArduSub (acks other than ACCEPTED to our arm), and why it said
    /// (its last "Arm: ..." or "PreArm: ..." line).
    pub arm_refused: AtomicU32,
    pub refusal: Mutex<Option<String>>,
    /// Frames from the vehicle's system before its first heartbeat was heard (not
    /// "other systems").
    pub before_heartbeat: AtomicU64,
    /// `ATTITUDE`s refused (non-finite or absurd): never the state.
    pub state_refused: AtomicU64,
    /// The vehicle reports a depth sensor (`SCALED_PRESSURE2`, the Bar30).
    pub depth_sensor: AtomicBool,
    /// `SYS_STATUS`: battery voltage (mV, 0: unknown) and remaining (%, +1; 0 unknown).
    pub battery_mv: AtomicU32,
    pub battery_pct: AtomicU32,
    /// ArduSub's motor outputs, read back, are not what we command (a sustained
    /// difference, [`super::readback`]: someone else is flying the vehicle), and how many
    /// such events so far.
    pub overridden: AtomicBool,
    pub overridden_events: AtomicU32,
    /// The sender's streams as last answered (it writes on each change; read before
    /// arming and at the end).
    pub streams: Mutex<super::streams::Streams>,
}

impl Shared {
    pub fn heard(&self) -> bool {
        self.heartbeat_ns.load(Ordering::Acquire) != 0
    }

    /// The measured rate of stream `i` (Hz).
    pub fn rate_hz(&self, i: usize) -> f64 {
        self.rate_mhz[i].load(Ordering::Acquire) as f64 / 1e3
    }

    /// What ArduSub last said when it refused to arm.
    pub fn refusal(&self) -> Option<String> {
        self.refusal.lock().ok().and_then(|r| r.clone())
    }
}
