//! What signing costs the bridge per sample: encoding a state envelope into a reused
//! buffer, the copy the Zenoh thread gets, and the Ed25519 signature over key expression
//! and body; and what verifying costs a `--trust` monitor. A timing print, not a test:
//! `cargo bench -p auv-bridge --bench sign`.

use std::hint::black_box;
use std::time::Instant;

use auv_bridge::auth::{Signer, SigningKey, Verifier};
use auv_bridge::envelope::{encode_into, Envelope, Payload, FORMAT_VERSION, TRAILER_LEN};

fn state(tick: u64) -> Envelope {
    Envelope {
        format_version: FORMAT_VERSION,
        vehicle_id: "rov1".into(),
        run_id: 1,
        tick,
        timestamp_ns: tick,
        payload: Payload::State {
            eta: [0.1 * tick as f64; 6],
            nu: [0.2; 6],
            status: 0,
            input_status: 0,
            source_ns: tick,
        },
    }
}

fn per_sample(name: &str, n: u64, mut f: impl FnMut(u64)) {
    for k in 0..n / 10 {
        f(k);
    }
    let t0 = Instant::now();
    for k in 0..n {
        f(k);
    }
    let ns = t0.elapsed().as_nanos() as f64 / n as f64;
    println!("{name:<44} {:>8.2} us per sample", ns / 1e3);
}

fn main() {
    let key = "auv/rov1/state";
    let mut signer = Signer::new(SigningKey::from_bytes(&[3; 32]));
    let mut scratch = Vec::with_capacity(1024);
    let n = 20_000;
    per_sample("encode (reused buffer) + copy, unsigned", n, |k| {
        scratch.clear();
        encode_into(&state(k), &mut scratch);
        let mut out = Vec::with_capacity(scratch.len() + TRAILER_LEN);
        out.extend_from_slice(&scratch);
        black_box(out);
    });
    per_sample("encode + copy + sign (what the bridge does)", n, |k| {
        scratch.clear();
        encode_into(&state(k), &mut scratch);
        let mut out = Vec::with_capacity(scratch.len() + TRAILER_LEN);
        out.extend_from_slice(&scratch);
        signer.sign(key, &mut out);
        black_box(out);
    });
    let signed: Vec<Vec<u8>> = (0..n).map(|k| signer.seal(key, &state(k + 1))).collect();
    let mut verifier = Verifier::new("rov1", signer.public());
    per_sample("verify: signature, key, vehicle (--trust)", n, |k| {
        black_box(verifier.authentic(key, &signed[k as usize]).unwrap());
    });
}
