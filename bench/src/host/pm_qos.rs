//! PM QoS for the probe and the checks: the runtime's own (`auv_shared::runtime::pm_qos`),
//! so what `auv doctor` tries is what a service does with `[runtime] cpu_dma_latency_us`.

pub use auv_shared::runtime::pm_qos::{current_us, PmQos, DEVICE as PATH};
