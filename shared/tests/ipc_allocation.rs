//! What the iceoryx2 calls on the tick path allocate once the ports are connected.
//!
//! receive, notify and our event wait allocate nothing. `loan_uninit` allocates exactly one
//! small block per sample: iceoryx2 0.10 wraps each loaned chunk's shared state in an `Rc`
//! (`ChunkMutSharedState::new`; upstream issue eclipse-iceoryx/iceoryx2#101, "Introduce Rc
//! with custom allocator"). It is freed when the sample is sent, on the same thread, so
//! glibc's per-thread cache hands the same block back on the next tick. The service tests
//! hold the services to exactly that: no allocation per tick beyond one per publish.

use auv_shared::alloc_count::{count_allocations, CountingAllocator};
use auv_shared::messages::PlantState;
use auv_shared::runtime::bus::{publish, Bus};
use auv_shared::runtime::clock::now_ns;
use auv_shared::runtime::wait::wait_any;

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

#[test]
fn tick_path_ipc_calls_allocate_only_the_rc_of_a_loan() {
    let vehicle = format!("alloc{}", std::process::id());
    let bus = Bus::new(&vehicle, "test").unwrap();
    let p = bus.publisher::<PlantState>("state").unwrap();
    let s = bus.subscriber::<PlantState>("state", 64).unwrap();
    let n = bus.notifier("state").unwrap();
    let l = bus.listener("state").unwrap();
    for _ in 0..3 {
        publish(&p, PlantState::default());
        let _ = n.notify();
        while let Ok(Some(_)) = s.receive() {}
        wait_any(&[&l], now_ns());
    }
    let (_, loan) = count_allocations(|| drop(p.loan_uninit().unwrap()));
    let (_, send) = count_allocations(|| {
        p.loan_uninit()
            .unwrap()
            .write_payload(PlantState::default())
            .send()
            .unwrap()
    });
    let (_, recv) = count_allocations(|| while let Ok(Some(_)) = s.receive() {});
    let (_, notify) = count_allocations(|| n.notify().unwrap());
    let (_, wait) = count_allocations(|| wait_any(&[&l], now_ns() + 1_000_000));
    assert_eq!((recv, notify, wait), (0, 0, 0), "receive, notify, wait");
    // If iceoryx2 stops allocating per loan, this fails: then the service tests can demand
    // zero allocations per tick.
    assert_eq!(
        (loan, send),
        (1, 1),
        "loan, loan + write + send: one Rc per sample (iceoryx2#101)"
    );
}
