//! The raw iceoryx2 ceiling of lockstep: three processes pass one token round a ring over
//! the stack's own ports (a `u64` published with [`Output`], awaited with [`Input`]: the
//! publish-subscribe sample and its event, as every service does). Lockstep does the
//! same hops and the services' work besides, so its rate over the ring's is what our
//! code and the chain's shape cost.
//!
//! Node `i` waits on topic `ring<i>` and publishes to `ring<i+1 mod 3>`. Every node says
//! `ready` on stdout once its ports are open; node 0 then waits for `go` on stdin, sends
//! the token, counts the round trips, sends [`STOP`] round and prints its timing as one
//! JSON line.

use std::io::{BufRead, BufReader, Write};
use std::process::{Child, Command, Stdio};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use auv_shared::runtime::bus::Bus;
use auv_shared::runtime::clock::now_ns;
use auv_shared::runtime::input::Input;
use auv_shared::runtime::output::Output;
use auv_shared::runtime::stats::TickStats;
use serde::Serialize;

/// Processes in the ring.
pub const NODES: usize = 3;
/// Hops of one cycle (one per process).
pub const HOPS_PER_CYCLE: u32 = NODES as u32;
/// The token that ends the ring.
pub const STOP: u64 = u64::MAX;
/// A node with no token for this long gives up (a peer died).
const TIMEOUT_NS: u64 = 10_000_000_000;

/// What the ring measured.
#[derive(Clone, Debug, Serialize)]
pub struct RingResult {
    /// Whether `/dev/cpu_dma_latency` was held at 0 while it ran.
    pub pm_qos: bool,
    /// `ok`, or what failed.
    pub status: String,
    pub cycles: u64,
    pub seconds: f64,
    pub cycles_per_s: Option<f64>,
    pub hops_per_cycle: u32,
    /// One hop: publish, notify, the next process woken and its receive (us).
    pub us_per_hop: Option<f64>,
}

/// The JSON line of node 0.
#[derive(serde::Deserialize, Serialize)]
struct Timing {
    cycles: u64,
    seconds: f64,
}

/// The body of `auv bench-ring-node`.
pub fn node(index: usize, vehicle: &str, cycles: u64) -> Result<()> {
    anyhow::ensure!(index < NODES, "--index {index}: 0 to {}", NODES - 1);
    let bus = Bus::new(vehicle, &format!("ring{index}"))?;
    let input = Input::<u64>::open(&bus, &format!("ring{index}"), 16)?;
    let output = Output::<u64>::notifying(&bus, &format!("ring{}", (index + 1) % NODES))?;
    let mut stats = TickStats::new();
    let mut stdout = std::io::stdout();
    writeln!(stdout, "ready")?;
    stdout.flush()?;
    if index == 0 {
        let mut line = String::new();
        std::io::stdin().read_line(&mut line)?;
        anyhow::ensure!(line.trim() == "go", "expected `go` on stdin");
        let t0 = Instant::now();
        let mut done = 0;
        output.publish(0, &mut stats);
        while done < cycles {
            next_token(&input)?;
            done += 1;
            let v = if done == cycles { STOP } else { done };
            output.publish(v, &mut stats);
        }
        let seconds = t0.elapsed().as_secs_f64();
        // The stop token comes back: every node has seen it.
        while next_token(&input)? != STOP {}
        let t = Timing { cycles, seconds };
        writeln!(stdout, "{}", serde_json::to_string(&t)?)?;
    } else {
        loop {
            let v = next_token(&input)?;
            output.publish(v, &mut stats);
            if v == STOP {
                break;
            }
        }
    }
    anyhow::ensure!(
        stats.publish_failures == 0,
        "{} publishes failed",
        stats.publish_failures
    );
    Ok(())
}

/// Block on the input's event until a token is there.
fn next_token(input: &Input<u64>) -> Result<u64> {
    let deadline = now_ns() + TIMEOUT_NS;
    loop {
        if let Some(v) = input.next() {
            return Ok(v);
        }
        if now_ns() >= deadline {
            bail!("no token for {} s", TIMEOUT_NS / 1_000_000_000);
        }
        input.wait(deadline);
    }
}

/// Run the ring of `NODES` `auv bench-ring-node` processes for `cycles` round trips,
/// holding PM QoS at 0 meanwhile when `pm_qos` (where permitted).
pub fn measure(cycles: u64, pm_qos: bool) -> RingResult {
    let mut r = RingResult {
        pm_qos,
        status: "ok".into(),
        cycles,
        seconds: 0.0,
        cycles_per_s: None,
        hops_per_cycle: HOPS_PER_CYCLE,
        us_per_hop: None,
    };
    let _qos = if pm_qos {
        match crate::host::pm_qos::PmQos::hold(0) {
            Ok(q) => Some(q),
            Err(e) => {
                r.status = format!("not permitted: /dev/cpu_dma_latency: {e}");
                return r;
            }
        }
    } else {
        None
    };
    match run_ring(cycles) {
        Ok(t) => {
            r.seconds = t.seconds;
            if t.seconds > 0.0 {
                let rate = t.cycles as f64 / t.seconds;
                r.cycles_per_s = Some(rate);
                r.us_per_hop = Some(1e6 / (rate * HOPS_PER_CYCLE as f64));
            }
        }
        Err(e) => r.status = format!("failed: {e:#}"),
    }
    r
}

fn run_ring(cycles: u64) -> Result<Timing> {
    let exe = std::env::current_exe().context("the auv binary")?;
    let vehicle = format!("bench-ring-{}", std::process::id());
    let mut kids: Vec<Child> = Vec::new();
    let result = (|| {
        for i in 0..NODES {
            let kid = Command::new(&exe)
                .args(["bench-ring-node", "--index", &i.to_string()])
                .args(["--vehicle", &vehicle, "--cycles", &cycles.to_string()])
                .stdin(Stdio::piped())
                .stdout(Stdio::piped())
                .spawn()
                .context("cannot start a ring node")?;
            kids.push(kid);
        }
        let mut outs = Vec::new();
        for (i, k) in kids.iter_mut().enumerate() {
            let mut out = BufReader::new(k.stdout.take().expect("piped"));
            let mut line = String::new();
            out.read_line(&mut line)?;
            anyhow::ensure!(line.trim() == "ready", "ring node {i} did not start");
            outs.push(out);
        }
        let mut stdin = kids[0].stdin.take().expect("piped");
        writeln!(stdin, "go")?;
        let mut line = String::new();
        outs[0].read_line(&mut line)?;
        serde_json::from_str::<Timing>(line.trim())
            .with_context(|| format!("ring node 0 said {:?}", line.trim()))
    })();
    for mut k in kids {
        if result.is_err() {
            let _ = k.kill();
        }
        let _ = k.wait();
    }
    result
}
