"""pymavlink against `auv sitl` and the vehicle service (tests/mavlink.rs).

`sitl PORT`: a ground station at udpout:127.0.0.1:PORT checks what ArduSub would answer,
then sends garbage, bad checksums, another system's pilot input and a flood, and checks
that none of it moved a motor. `vehicle PORT KIND`: a fake ArduSub at udpin:127.0.0.1:PORT
for the vehicle service (KIND: `submarine-then-alt-hold`, `quadrotor`). Prints one JSON
object of what it saw.
"""
import json
import os
import random
import socket
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mav  # noqa: E402


def servo(m, timeout=2.0):
    """The next SERVO_OUTPUT_RAW's eight pulses."""
    msg = m.recv_match(type="SERVO_OUTPUT_RAW", blocking=True, timeout=timeout)
    return [getattr(msg, f"servo{i}_raw") for i in range(1, 9)] if msg else None


def settle(m, seconds):
    """Pulses after `seconds` (drains what came meanwhile)."""
    t = time.time() + seconds
    last = None
    while time.time() < t:
        s = servo(m, 0.2)
        last = s or last
    return servo(m) or last


def heartbeat(m):
    hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=3)
    return None if hb is None else {"type": hb.type, "autopilot": hb.autopilot,
                                    "base_mode": hb.base_mode, "custom_mode": hb.custom_mode}


def ack(m, command):
    t = time.time() + 2
    while time.time() < t:
        a = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.5)
        if a and a.command == command:
            return a.result
    return None


def sitl(port):
    out = {}
    m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190)
    m.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    out["heartbeat"] = heartbeat(m)
    tgt = m.target_system = 1
    m.target_component = 1
    # Message intervals: ATTITUDE at 400 Hz (too fast for ArduSub's 400 Hz loop: denied),
    # then 250 Hz; SERVO_OUTPUT_RAW at 50 Hz; an unknown id.
    m.mav.command_long_send(tgt, 1, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 30, 2500, 0, 0, 0, 0, 0)
    out["too_fast_interval_ack"] = ack(m, mav.MAV_CMD_SET_MESSAGE_INTERVAL)
    m.mav.command_long_send(tgt, 1, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 30, 4000, 0, 0, 0, 0, 0)
    out["interval_ack"] = ack(m, mav.MAV_CMD_SET_MESSAGE_INTERVAL)
    m.mav.command_long_send(tgt, 1, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 36, 20000, 0, 0, 0, 0, 0)
    ack(m, mav.MAV_CMD_SET_MESSAGE_INTERVAL)
    m.mav.command_long_send(tgt, 1, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 999, 20000, 0, 0, 0, 0, 0)
    out["unknown_interval_ack"] = ack(m, mav.MAV_CMD_SET_MESSAGE_INTERVAL)
    t0, n = time.time(), 0
    while time.time() - t0 < 1.0:
        if m.recv_match(type="ATTITUDE", blocking=True, timeout=0.2):
            n += 1
    out["attitude_per_s"] = n
    # Arm: accepted, the heartbeat says armed (209), neutral while spooling up.
    m.mav.command_long_send(tgt, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    out["arm_ack"] = ack(m, mav.MAV_CMD_COMPONENT_ARM_DISARM)
    out["armed_heartbeat"] = heartbeat(m)

    def override(forward, sysid=None):
        ch = [1500, 1500, 1500, 1500, forward, 1500, 65535, 65535]
        if sysid is None:
            m.mav.rc_channels_override_send(tgt, 1, *ch)
        else:
            other = mav.MAVLink(None, srcSystem=sysid, srcComponent=190)
            m.write(mav.MAVLink_rc_channels_override_message(tgt, 1, *ch).pack(other))

    # Pilot input: forward 0.5 by RC override, then by MANUAL_CONTROL (gain 0.5, x = 1000).
    t = time.time() + 1.0
    while time.time() < t:
        override(1700)
        time.sleep(0.02)
    out["override_forward_pwm"] = settle(m, 0.1)
    t = time.time() + 0.5
    while time.time() < t:
        m.mav.manual_control_send(tgt, 1000, 0, 500, 0, 0)
        time.sleep(0.02)
    out["manual_control_pwm"] = settle(m, 0.1)
    # Held at forward 0.5 by us; none of what follows may move a motor.
    sock = m.port
    addr = ("127.0.0.1", port)
    rnd = random.Random(7)
    end = time.time() + 1.0
    bad = 0
    while time.time() < end:
        override(1700)
        # another system's pilot input: full reverse
        override(1100, sysid=42)
        # a frame with its checksum broken: full reverse from the right system
        frame = bytearray(mav.MAVLink_rc_channels_override_message(tgt, 1, 1500, 1500, 1500, 1500, 1100, 1500, 65535, 65535).pack(m.mav))
        frame[-1] ^= 0x5A
        sock.sendto(bytes(frame), addr)
        bad += 1
        # garbage
        sock.sendto(bytes(rnd.getrandbits(8) for _ in range(rnd.randint(1, 300))), addr)
        time.sleep(0.01)
    out["bad_crc_sent"] = bad
    out["under_attack_pwm"] = settle(m, 0.05)
    # A flood: 20000 datagrams of garbage and heartbeats as fast as Python sends them.
    junk = bytes(rnd.getrandbits(8) for _ in range(64))
    hb = mav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mav.MAVLink(None, srcSystem=77))
    t = time.time()
    for i in range(20000):
        sock.sendto(junk if i % 2 else hb, addr)
    out["flood_s"] = time.time() - t
    for _ in range(20):
        override(1700)
        time.sleep(0.01)
    out["after_flood_heartbeat"] = heartbeat(m)
    out["after_flood_pwm"] = settle(m, 0.1)
    # Mode by SET_MODE (as pymavlink's set_mode does), then back.
    m.mav.set_mode_send(tgt, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 2)
    time.sleep(0.1)
    m.mav.command_long_send(tgt, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, 0, 0, 0, 0, 0, 0, 0)
    out["alt_hold_heartbeat"] = heartbeat(m)
    m.mav.command_long_send(tgt, 1, mav.MAV_CMD_DO_SET_MODE, 0, 1, 19, 0, 0, 0, 0, 0)
    out["manual_ack"] = ack(m, mav.MAV_CMD_DO_SET_MODE)
    # Disarm: neutral.
    m.mav.command_long_send(tgt, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0)
    out["disarm_ack"] = ack(m, mav.MAV_CMD_COMPONENT_ARM_DISARM)
    out["disarmed_pwm"] = settle(m, 0.1)
    # TIMESYNC answered.
    m.mav.timesync_send(0, 12345)
    ts = m.recv_match(type="TIMESYNC", blocking=True, timeout=2)
    out["timesync"] = None if ts is None else {"tc1_nonzero": ts.tc1 != 0, "ts1": ts.ts1}
    return out


# The fake ArduSub's parameters: ArduSub's names and types, values that pass the preflight.
PARAMS = [
    ("MAV_GCS_SYSID", 255.0, mav.MAV_PARAM_TYPE_INT16),
    ("FRAME_CONFIG", 2.0, mav.MAV_PARAM_TYPE_INT8),
    ("RC_OVERRIDE_TIME", 0.5, mav.MAV_PARAM_TYPE_REAL32),
    ("FS_PILOT_INPUT", 2.0, mav.MAV_PARAM_TYPE_INT8),
    ("FS_PILOT_TIMEOUT", 0.5, mav.MAV_PARAM_TYPE_REAL32),
    ("FS_GCS_ENABLE", 2.0, mav.MAV_PARAM_TYPE_INT8),
    ("ARMING_CHECK", 1.0, mav.MAV_PARAM_TYPE_INT32),
    ("MAV1_EXTRA1", 50.0, mav.MAV_PARAM_TYPE_INT16),
    ("MAV1_POSITION", 50.0, mav.MAV_PARAM_TYPE_INT16),
    ("EK3_SRC1_POSXY", 3.0, mav.MAV_PARAM_TYPE_INT8),
]


def param_send(m, i):
    name, value, kind = PARAMS[i]
    m.mav.param_value_send(name.encode(), value, kind, len(PARAMS), i)


def vehicle(port, kind):
    """A fake ArduSub: heartbeats, acks, ATTITUDE and LOCAL_POSITION_NED at 100 Hz, its
    parameters (list and read) and its version."""
    m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=1, source_component=1)
    out = {"overrides_before": 0, "overrides_after": 0, "heartbeats": [], "commands": []}
    armed, mode = False, 19
    mavtype = mav.MAV_TYPE_QUADROTOR if kind == "quadrotor" else mav.MAV_TYPE_SUBMARINE
    start = time.time()
    switched = None
    last_hb = last_state = 0
    while time.time() - start < 11:
        now = time.time()
        if now - last_hb > 0.05:
            base = 81 | (128 if armed else 0)
            m.mav.heartbeat_send(mavtype, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, base, mode, 4)
            last_hb = now
        if kind != "quadrotor" and now - last_state > 0.01:
            ms = int((now - start) * 1000)
            m.mav.attitude_send(ms, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            m.mav.local_position_ned_send(ms, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            last_state = now
        if kind == "submarine-then-alt-hold" and switched is None and armed and out["overrides_before"] > 400:
            mode, switched = 2, now  # a pilot's ground station put it in ALT_HOLD
        msg = m.recv_match(blocking=True, timeout=0.002)
        if msg is None:
            continue
        t = msg.get_type()
        if t == "HEARTBEAT":
            out["heartbeats"].append({"type": msg.type, "sysid": msg.get_srcSystem()})
        elif t == "COMMAND_LONG":
            out["commands"].append(msg.command)
            if msg.command == mav.MAV_CMD_COMPONENT_ARM_DISARM:
                armed = msg.param1 == 1
            if msg.command == mav.MAV_CMD_DO_SET_MODE:
                mode = int(msg.param2)
            if msg.command == mav.MAV_CMD_REQUEST_MESSAGE and int(msg.param1) == 148:
                m.mav.autopilot_version_send(0, 0x04070000, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0)
            m.mav.command_ack_send(msg.command, 0)
        elif t == "PARAM_REQUEST_LIST":
            out["param_lists"] = out.get("param_lists", 0) + 1
            for i in range(len(PARAMS)):
                param_send(m, i)
        elif t == "PARAM_REQUEST_READ":
            out.setdefault("params", []).append(msg.param_id)
            for i, p in enumerate(PARAMS):
                if p[0] == msg.param_id or i == msg.param_index:
                    param_send(m, i)
        elif t == "RC_CHANNELS_OVERRIDE":
            if switched is None:
                out["overrides_before"] += 1
            elif now - switched > 0.1:
                out["overrides_after"] += 1
    out["switched"] = switched is not None
    out["armed_at_end"] = armed
    return out


def signed(port, key_hex):
    """pymavlink's signing against `auv sitl --signing-key`: its heartbeats verify with
    the key, and a signed request is answered; an unsigned one is not."""
    m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190)
    m.setup_signing(bytes.fromhex(key_hex), sign_outgoing=True)
    m.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    out = {"heartbeat": heartbeat(m)}
    m.mav.command_long_send(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
    v = m.recv_match(type="AUTOPILOT_VERSION", blocking=True, timeout=2)
    out["version_signed"] = v.flight_sw_version if v else None
    out["good_signatures"] = m.mav.signing.goodsig_count
    out["bad_signatures"] = m.mav.signing.badsig_count
    # The same request unsigned: refused (the sitl counts it), so nothing comes back.
    m.mav.signing.sign_outgoing = False
    m.mav.command_long_send(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
    v = m.recv_match(type="AUTOPILOT_VERSION", blocking=True, timeout=1.5)
    out["version_unsigned"] = v.flight_sw_version if v else None
    return out


if __name__ == "__main__":
    what, port = sys.argv[1], int(sys.argv[2])
    if what == "signed":
        print(json.dumps(signed(port, sys.argv[3])), flush=True)
        sys.exit(0)
    result = sitl(port) if what == "sitl" else vehicle(port, sys.argv[3])
    print(json.dumps(result), flush=True)
