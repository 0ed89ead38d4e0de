//! rmw_zenoh's naming of the ROS 2 graph (rmw_zenoh `docs/design.md`, and
//! `rmw_zenoh_cpp/src/detail/liveliness_utils.cpp`, Jazzy 0.2.4 and later, Kilted, Rolling):
//!
//! - data key: `<domain>/<topic without its outer slashes>/<dds type>/<RIHS01 hash>`;
//! - liveliness token: `@ros2_lv/<domain>/<zid>/<node id>/<entity id>/<NN|MP|...>/
//!   <enclave>/<namespace>/<node>[/<topic>/<dds type>/<hash>/<qos>]`, each name with its
//!   `/` replaced by `%` (the empty namespace `/` is `%`);
//! - QoS: `reliability:durability:history,depth:deadline s,ns:lifespan s,ns:liveliness,lease s,ns`,
//!   each value left empty where it equals rmw_zenoh's default (reliable, volatile, keep
//!   last 42, infinite durations, automatic liveliness);
//! - an entity's GID: XXH3-128 of its liveliness key, low 64 bits then high, little-endian;
//! - the attachment of every sample: the Zenoh serialization of (i64 sequence number from 1,
//!   i64 source timestamp in Unix ns, [u8; 16] GID), 33 bytes (the array is a sequence: a
//!   LEB128 length 0x10, then the bytes).
//!
//! Humble's rmw_zenoh (0.1.x) used other keys and a 24-byte GID: it is not supported.

use super::msgs::MsgType;

pub const ADMIN_SPACE: &str = "@ros2_lv";

/// The ROS node the gateway declares.
#[derive(Clone, Debug)]
pub struct Node {
    pub domain: u32,
    pub zid: String,
    /// `/auv/<vehicle>`.
    pub namespace: String,
    pub name: String,
}

/// The QoS the gateway's publishers declare: reliable, volatile, keep last 10 (the
/// `rclcpp` default profile, which rviz2 and `ros2 topic echo` subscribe with).
pub const QOS_DEPTH: u32 = 10;

/// A vehicle id (`[A-Za-z0-9_-]`, 1-32 characters) as a ROS name token: `-` is not allowed
/// in ROS names, nor a leading digit.
pub fn ros_name(vehicle: &str) -> String {
    let mut s: String = vehicle
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.chars().next().is_none_or(|c| c.is_ascii_digit()) {
        s.insert(0, 'v');
    }
    s
}

fn mangle(name: &str) -> String {
    name.replace('/', "%")
}

/// `<domain>/<topic>/<type>/<hash>`; `topic` is absolute (`/auv/rov1/odom`).
pub fn data_key(domain: u32, topic: &str, ty: &MsgType) -> String {
    format!(
        "{domain}/{}/{}/{}",
        topic.trim_matches('/'),
        ty.dds,
        ty.hash
    )
}

/// rmw_zenoh's QoS string for `depth` with every other policy at its default.
pub fn qos_string(depth: u32) -> String {
    let depth = if depth == 42 {
        String::new()
    } else {
        depth.to_string()
    };
    format!("::,{depth}:,:,:,,")
}

fn node_part(n: &Node, entity_id: u32, kind: &str) -> String {
    format!(
        "{ADMIN_SPACE}/{}/{}/0/{entity_id}/{kind}/%/{}/{}",
        n.domain,
        n.zid,
        mangle(&n.namespace),
        mangle(&n.name)
    )
}

/// The node's token (node id 0, entity id 0, enclave `/`).
pub fn node_token(n: &Node) -> String {
    node_part(n, 0, "NN")
}

/// A publisher's token.
pub fn publisher_token(n: &Node, entity_id: u32, topic: &str, ty: &MsgType, depth: u32) -> String {
    format!(
        "{}/{}/{}/{}/{}",
        node_part(n, entity_id, "MP"),
        mangle(topic),
        ty.dds,
        ty.hash,
        qos_string(depth)
    )
}

/// The GID rmw_zenoh derives from a liveliness key.
pub fn gid(token: &str) -> [u8; 16] {
    let h = xxhash_rust::xxh3::xxh3_128(token.as_bytes());
    let mut g = [0u8; 16];
    g[..8].copy_from_slice(&(h as u64).to_le_bytes());
    g[8..].copy_from_slice(&((h >> 64) as u64).to_le_bytes());
    g
}

pub const ATTACHMENT_LEN: usize = 33;

/// The attachment of one sample.
pub fn attachment(sequence: i64, source_timestamp_ns: i64, gid: &[u8; 16]) -> [u8; ATTACHMENT_LEN] {
    let mut a = [0u8; ATTACHMENT_LEN];
    a[..8].copy_from_slice(&sequence.to_le_bytes());
    a[8..16].copy_from_slice(&source_timestamp_ns.to_le_bytes());
    a[16] = 16;
    a[17..].copy_from_slice(gid);
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vehicle_ids_become_ros_names() {
        assert_eq!(ros_name("rov1"), "rov1");
        assert_eq!(ros_name("rov-2"), "rov_2");
        assert_eq!(ros_name("7up"), "v7up");
    }
}
