//! Golden bytes: each piece of rmw_zenoh's wire format against bytes worked out by hand
//! from its design (`docs/design.md`, `liveliness_utils.cpp`, `attachment_helpers.cpp`)
//! and the CDR rules, not against our own encoder's output.

use super::cdr::Cdr;
use super::graph::{self, Node};
use super::msgs::{self, Pose, Stamp};

const ZID: &str = "1f2e3d4c5b6a79880123456789abcdef";
const ODOM_HASH: &str = "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0";

fn node() -> Node {
    Node {
        domain: 0,
        zid: ZID.into(),
        namespace: "/auv/rov1".into(),
        name: "auv_bridge".into(),
    }
}

#[test]
fn the_data_key() {
    assert_eq!(
        graph::data_key(0, "/auv/rov1/odom", &msgs::ODOMETRY),
        format!("0/auv/rov1/odom/nav_msgs::msg::dds_::Odometry_/{ODOM_HASH}")
    );
    assert_eq!(
        graph::data_key(42, "/diagnostics", &msgs::DIAGNOSTIC_ARRAY),
        "42/diagnostics/diagnostic_msgs::msg::dds_::DiagnosticArray_/RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e"
    );
}

#[test]
fn the_node_token() {
    // admin space / domain / zid / node id / entity id / NN / enclave "/" / namespace / name
    assert_eq!(
        graph::node_token(&node()),
        format!("@ros2_lv/0/{ZID}/0/0/NN/%/%auv%rov1/auv_bridge")
    );
}

#[test]
fn the_publisher_token_and_its_gid() {
    let t = graph::publisher_token(&node(), 1, "/auv/rov1/odom", &msgs::ODOMETRY, 10);
    // ... / MP / node / mangled topic / type / hash / QoS: reliable, volatile and the
    // infinite durations are rmw_zenoh's defaults (empty), keep-last is too, depth 10 is not.
    assert_eq!(
        t,
        format!(
            "@ros2_lv/0/{ZID}/0/1/MP/%/%auv%rov1/auv_bridge/%auv%rov1%odom/nav_msgs::msg::dds_::Odometry_/{ODOM_HASH}/::,10:,:,:,,"
        )
    );
    assert_eq!(graph::qos_string(42), "::,:,:,:,,");
    // XXH3-128 of the token (Python's `xxhash` gave the same), low half first, little-endian.
    assert_eq!(
        hex::encode(graph::gid(&t)),
        "afd09d62062985882c746dbb18ce36eb"
    );
}

#[test]
fn the_attachment() {
    let gid: [u8; 16] = core::array::from_fn(|i| i as u8);
    let a = graph::attachment(1, 0x0102_0304_0506_0708, &gid);
    let want: [u8; 33] = [
        1, 0, 0, 0, 0, 0, 0, 0, // sequence number 1, i64 LE
        8, 7, 6, 5, 4, 3, 2, 1,  // source timestamp, i64 LE
        16, // the GID is a sequence in Zenoh's serialization: LEB128 length 16
        0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15,
    ];
    assert_eq!(a, want);
}

#[test]
fn an_odometry_payload() {
    let mut c = Cdr::new();
    let pose = Pose {
        position: [1.0, 2.0, 3.0],
        orientation: [0.0, 0.0, 0.0, 1.0],
    };
    msgs::odometry(
        &mut c,
        Stamp { sec: 1, nanosec: 2 },
        "rov1/odom",
        "rov1/base_link",
        &pose,
        [0.5, 0.0, 0.0],
        [0.0, 0.0, 0.25],
    );
    let mut want: Vec<u8> = vec![
        0, 1, 0, 0, // CDR_LE encapsulation
        1, 0, 0, 0, // 0: header.stamp.sec
        2, 0, 0, 0, // 4: header.stamp.nanosec
        10, 0, 0, 0, // 8: frame_id length, NUL included
        b'r', b'o', b'v', b'1', b'/', b'o', b'd', b'o', b'm', 0, // 12..22
        0, 0, // 22: pad to 4
        15, 0, 0, 0, // 24: child_frame_id length
        b'r', b'o', b'v', b'1', b'/', b'b', b'a', b's', b'e', b'_', b'l', b'i', b'n', b'k',
        0, // 28..43
        0, 0, 0, 0, 0, // 43: pad to 8
    ];
    let f = |v: &mut Vec<u8>, x: f64| v.extend_from_slice(&x.to_le_bytes());
    for x in [1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0] {
        f(&mut want, x); // 48: pose.pose.position, orientation
    }
    for _ in 0..36 {
        f(&mut want, 0.0); // 104: pose.covariance
    }
    for x in [0.5, 0.0, 0.0, 0.0, 0.0, 0.25] {
        f(&mut want, x); // 392: twist.twist.linear, angular
    }
    for _ in 0..36 {
        f(&mut want, 0.0); // 440: twist.covariance
    }
    assert_eq!(want.len(), 4 + 728);
    assert_eq!(c.bytes(), &want[..]);
}
