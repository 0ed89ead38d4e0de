//! The ROS 2 gateway's CDR encoding allocates nothing per sample once its buffer has grown
//! to the largest message (the counting allocator of `auv_shared::alloc_count`).

use auv_bridge::ros2::cdr::Cdr;
use auv_bridge::ros2::msgs::{self, Diagnostics, Pose, Stamp};
use auv_shared::alloc_count::{count_allocations, CountingAllocator};

#[global_allocator]
static A: CountingAllocator = CountingAllocator;

fn encode_all(c: &mut Cdr, i: u64) -> usize {
    let pose = Pose::default();
    let stamp = Stamp::from_unix_ns(i * 20_000_000);
    let mut n = 0;
    msgs::odometry(
        c,
        stamp,
        "rov1/odom",
        "rov1/base_link",
        &pose,
        [0.0; 3],
        [0.0; 3],
    );
    n += c.bytes().len();
    msgs::pose_stamped(c, stamp, "rov1/odom", &pose);
    n += c.bytes().len();
    msgs::wrench_stamped(c, stamp, "rov1/base_link", [1.0; 3], [2.0; 3]);
    n += c.bytes().len();
    let mut d = Diagnostics(c);
    d.begin(stamp, 5);
    for s in ["plant", "controller", "disturbance", "recorder", "bridge"] {
        d.status(0, format_args!("rov1/{s}"), "running", "rov1", 2);
        d.value("lateness_p99_us", format_args!("{:.1}", i as f64 * 0.1));
        d.value("ticks", format_args!("{i}"));
    }
    n + c.bytes().len()
}

#[test]
fn encoding_allocates_nothing_after_warm_up() {
    let mut c = Cdr::new();
    encode_all(&mut c, 1_000_000);
    let (n, allocs) = count_allocations(|| (0..1000).map(|i| encode_all(&mut c, i)).sum::<usize>());
    assert!(n > 1000 * 732, "{n}");
    assert_eq!(allocs, 0);
    // And the counter counts: a fresh encoder grows its buffer.
    let (_, fresh) = count_allocations(|| encode_all(&mut Cdr::default(), 1));
    assert!(fresh > 0);
}
