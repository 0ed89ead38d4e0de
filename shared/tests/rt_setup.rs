//! The real-time setup never panics, whatever the scenario asks: a refusal is a warning.

use auv_shared::runtime::rt_setup;
use auv_shared::scenario::RuntimeSection;

#[test]
fn a_cpu_the_machine_does_not_have_is_a_warning_not_a_panic() {
    for cpu in [1024, 4096, usize::MAX] {
        let rt = RuntimeSection {
            cpu: Some(cpu),
            ..RuntimeSection::default()
        };
        let warnings = rt_setup::apply(&rt);
        assert!(
            warnings.iter().any(|w| w.contains(&format!("CPU {cpu}"))),
            "{warnings:?}"
        );
    }
}

#[test]
fn a_priority_out_of_range_is_a_warning_not_a_panic() {
    // Out of 1..=99 the kernel refuses SCHED_FIFO for everyone, root included, so this
    // thread stays as it is.
    for fifo_priority in [0, 1000, i32::MIN] {
        let rt = RuntimeSection {
            sched_fifo: true,
            fifo_priority,
            ..RuntimeSection::default()
        };
        let warnings = rt_setup::apply(&rt);
        assert!(
            warnings.iter().any(|w| w.contains("SCHED_FIFO")),
            "{warnings:?}"
        );
    }
}
