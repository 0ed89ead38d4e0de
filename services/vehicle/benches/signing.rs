//! What MAVLink 2 signing costs the vehicle link per frame: an RC_CHANNELS_OVERRIDE (what
//! the sender sends at 400 Hz) encoded unsigned, encoded and signed, and a signed frame
//! decoded and verified as the receiver does. A timing print, not a test:
//! `cargo bench -p auv-vehicle --bench signing`.

use std::hint::black_box;
use std::time::Instant;

use auv_vehicle::link::frame::{encode, Decoder, MAX_FRAME};
use auv_vehicle::link::signing::{Key, Signer, Verifier};
use mavlink::dialects::ardupilotmega::{MavMessage, RC_CHANNELS_OVERRIDE_DATA};
use mavlink::{MavHeader, Message};

fn per_frame(name: &str, n: u64, mut f: impl FnMut(u64)) -> f64 {
    for k in 0..n / 10 {
        f(k);
    }
    let t0 = Instant::now();
    for k in 0..n {
        f(k);
    }
    let us = t0.elapsed().as_nanos() as f64 / n as f64 / 1e3;
    println!("{name:<44} {us:>8.2} us per frame");
    us
}

fn main() {
    let m = MavMessage::RC_CHANNELS_OVERRIDE(RC_CHANNELS_OVERRIDE_DATA {
        target_system: 1,
        target_component: 1,
        chan1_raw: 1500,
        chan5_raw: 1700,
        ..Default::default()
    });
    let extra = MavMessage::extra_crc(m.message_id());
    let header = |k: u64| MavHeader {
        system_id: 255,
        component_id: 191,
        sequence: k as u8,
    };
    let n = 200_000;
    let mut buf = [0u8; MAX_FRAME];
    let plain = per_frame("encode, unsigned", n, |k| {
        black_box(encode(header(k), black_box(&m), &mut buf));
    });
    let key = Key([9; 32]);
    let mut signer = Signer::new(key.clone(), 0, None);
    let signed = per_frame("encode + sign", n, |k| {
        let len = encode(header(k), black_box(&m), &mut buf);
        black_box(signer.sign(&mut buf, len, extra));
    });
    // Frames for the receiver: each signed once, in order (a verifier refuses a replay).
    let frames: Vec<Vec<u8>> = (0..n)
        .map(|k| {
            let len = encode(header(k), &m, &mut buf);
            let len = signer.sign(&mut buf, len, extra);
            buf[..len].to_vec()
        })
        .collect();
    let mut d = Decoder::default();
    d.verifier = Some(Verifier::new(key));
    let mut got = 0u64;
    let verified = per_frame("decode + verify (signed)", n * 9 / 10, |k| {
        let f = &frames[(k as usize + n as usize / 10).min(frames.len() - 1)];
        d.push(f, |_| got += 1);
    });
    black_box(got);
    println!(
        "signing adds {:.2} us per frame sent ({:.1} ms of CPU per s at 400 Hz); verifying {:.2} us per frame received",
        signed - plain,
        (signed - plain) * 400.0 / 1000.0,
        verified
    );
}
