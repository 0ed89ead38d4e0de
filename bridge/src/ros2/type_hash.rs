//! REP 2011 type hashes, computed here by the documented algorithm (rosidl's
//! `generate_type_hash`): the type description of the message and of every type it refers
//! to (transitively, sorted by name), as JSON with Python's default separators and without
//! default values, SHA-256, prefixed `RIHS01_`. The message definitions are Jazzy's (the
//! same in Kilted and Rolling). The Python check of `tests/ros2.rs` compares the same
//! hashes with `rosbags`' own implementation: two sources.

use sha2::{Digest, Sha256};

use super::msgs;

/// `type_description_interfaces/msg/FieldType`.
const NESTED: u8 = 1;
const UINT8: u8 = 3;
const INT32: u8 = 6;
const UINT32: u8 = 7;
const FLOAT64: u8 = 11;
const BYTE: u8 = 16;
const STRING: u8 = 17;
const ARRAY: u8 = 48;
const UNBOUNDED_SEQUENCE: u8 = 144;

/// (name, type id, capacity, nested type)
type Field = (&'static str, u8, u32, &'static str);

const TIME: &str = "builtin_interfaces/msg/Time";
const HEADER: &str = "std_msgs/msg/Header";
const POINT: &str = "geometry_msgs/msg/Point";
const QUATERNION: &str = "geometry_msgs/msg/Quaternion";
const POSE: &str = "geometry_msgs/msg/Pose";
const POSE_COV: &str = "geometry_msgs/msg/PoseWithCovariance";
const VECTOR3: &str = "geometry_msgs/msg/Vector3";
const TWIST: &str = "geometry_msgs/msg/Twist";
const TWIST_COV: &str = "geometry_msgs/msg/TwistWithCovariance";
const WRENCH: &str = "geometry_msgs/msg/Wrench";
const KEY_VALUE: &str = "diagnostic_msgs/msg/KeyValue";
const STATUS: &str = "diagnostic_msgs/msg/DiagnosticStatus";

fn fields(ty: &str) -> Vec<Field> {
    let xyz = vec![
        ("x", FLOAT64, 0, ""),
        ("y", FLOAT64, 0, ""),
        ("z", FLOAT64, 0, ""),
    ];
    match ty {
        TIME => vec![("sec", INT32, 0, ""), ("nanosec", UINT32, 0, "")],
        HEADER => vec![("stamp", NESTED, 0, TIME), ("frame_id", STRING, 0, "")],
        POINT | VECTOR3 => xyz,
        QUATERNION => [xyz, vec![("w", FLOAT64, 0, "")]].concat(),
        POSE => vec![
            ("position", NESTED, 0, POINT),
            ("orientation", NESTED, 0, QUATERNION),
        ],
        POSE_COV => vec![
            ("pose", NESTED, 0, POSE),
            ("covariance", FLOAT64 + ARRAY, 36, ""),
        ],
        TWIST => vec![
            ("linear", NESTED, 0, VECTOR3),
            ("angular", NESTED, 0, VECTOR3),
        ],
        TWIST_COV => vec![
            ("twist", NESTED, 0, TWIST),
            ("covariance", FLOAT64 + ARRAY, 36, ""),
        ],
        WRENCH => vec![
            ("force", NESTED, 0, VECTOR3),
            ("torque", NESTED, 0, VECTOR3),
        ],
        KEY_VALUE => vec![("key", STRING, 0, ""), ("value", STRING, 0, "")],
        STATUS => vec![
            ("level", BYTE, 0, ""),
            ("name", STRING, 0, ""),
            ("message", STRING, 0, ""),
            ("hardware_id", STRING, 0, ""),
            ("values", NESTED + UNBOUNDED_SEQUENCE, 0, KEY_VALUE),
        ],
        "nav_msgs/msg/Odometry" => vec![
            ("header", NESTED, 0, HEADER),
            ("child_frame_id", STRING, 0, ""),
            ("pose", NESTED, 0, POSE_COV),
            ("twist", NESTED, 0, TWIST_COV),
        ],
        "geometry_msgs/msg/PoseStamped" => {
            vec![("header", NESTED, 0, HEADER), ("pose", NESTED, 0, POSE)]
        }
        "geometry_msgs/msg/WrenchStamped" => {
            vec![("header", NESTED, 0, HEADER), ("wrench", NESTED, 0, WRENCH)]
        }
        "diagnostic_msgs/msg/DiagnosticArray" => vec![
            ("header", NESTED, 0, HEADER),
            ("status", NESTED + UNBOUNDED_SEQUENCE, 0, STATUS),
        ],
        // A message without fields gets this one (rosidl), so an empty struct is valid IDL.
        _ => vec![("structure_needs_at_least_one_member", UINT8, 0, "")],
    }
}

fn description(ty: &str) -> String {
    let fs: Vec<String> = fields(ty)
        .iter()
        .map(|(name, id, cap, nested)| {
            format!(
                "{{\"name\": \"{name}\", \"type\": {{\"type_id\": {id}, \"capacity\": {cap}, \"string_capacity\": 0, \"nested_type_name\": \"{nested}\"}}}}"
            )
        })
        .collect();
    format!(
        "{{\"type_name\": \"{ty}\", \"fields\": [{}]}}",
        fs.join(", ")
    )
}

fn referenced(ty: &str, out: &mut std::collections::BTreeSet<&'static str>) {
    for (_, _, _, nested) in fields(ty) {
        if !nested.is_empty() && out.insert(nested) {
            referenced(nested, out);
        }
    }
}

/// `RIHS01_<hex>` of `ty` (`pkg/msg/Name`).
pub fn rihs01(ty: &str) -> String {
    let mut refs = std::collections::BTreeSet::new();
    referenced(ty, &mut refs);
    let refs: Vec<String> = refs.iter().map(|t| description(t)).collect();
    let json = format!(
        "{{\"type_description\": {}, \"referenced_type_descriptions\": [{}]}}",
        description(ty),
        refs.join(", ")
    );
    format!("RIHS01_{}", hex::encode(Sha256::digest(json.as_bytes())))
}

#[test]
fn the_published_hashes_follow_from_the_definitions() {
    for t in [
        msgs::ODOMETRY,
        msgs::POSE_STAMPED,
        msgs::WRENCH_STAMPED,
        msgs::DIAGNOSTIC_ARRAY,
    ] {
        assert_eq!(rihs01(t.ros), t.hash, "{}", t.ros);
        // The DDS name is the ROS one, `::`-joined, with `dds_` and a trailing `_`.
        let parts: Vec<&str> = t.ros.split('/').collect();
        assert_eq!(
            t.dds,
            format!("{}::{}::dds_::{}_", parts[0], parts[1], parts[2])
        );
    }
}

#[test]
fn a_hash_published_by_ros_itself_is_reproduced() {
    // std_msgs/msg/String, as `ros2 topic info -v /chatter` prints it on Jazzy.
    let s = "std_msgs/msg/String";
    assert_eq!(
        {
            let d = format!(
                "{{\"type_description\": {{\"type_name\": \"{s}\", \"fields\": [{{\"name\": \"data\", \"type\": {{\"type_id\": 17, \"capacity\": 0, \"string_capacity\": 0, \"nested_type_name\": \"\"}}}}]}}, \"referenced_type_descriptions\": []}}"
            );
            format!("RIHS01_{}", hex::encode(Sha256::digest(d.as_bytes())))
        },
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
    );
}
