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

/// A PM QoS request is in force while it is held and gone when it is dropped (where the
/// device is writable; elsewhere `hold` is an error, which `rt_setup` turns into a warning).
#[test]
fn a_pm_qos_request_holds_while_it_lives() {
    use auv_shared::runtime::pm_qos::{current_us, PmQos};
    let Some(before) = current_us() else {
        eprintln!("no readable /dev/cpu_dma_latency: skipped");
        return;
    };
    match PmQos::hold(3) {
        Ok(held) => {
            let now = current_us().unwrap();
            assert!(now <= 3, "in force: {now} (before {before})");
            drop(held);
            // Another process may hold a lower value; ours is gone if the value is not 3
            // or was 3 or lower already.
            let after = current_us().unwrap();
            assert!(
                after == before || after != 3 || before <= 3,
                "{before} -> {after}"
            );
        }
        Err(e) => {
            let rt = RuntimeSection {
                cpu_dma_latency_us: Some(3),
                ..RuntimeSection::default()
            };
            let w = rt_setup::apply(&rt);
            assert!(w.iter().any(|w| w.contains("PM QoS")), "{e}: {w:?}");
        }
    }
}
