//! The access-controlled router of `deploy/zenoh/acl-router.json5`, with the shipped vehicle
//! and operator client files, on loopback with throwaway certificates: the vehicle (CN
//! `rov1`) is heard, an operator listens but cannot speak, a client whose certificate the
//! same CA signed but whose name is in no subject (CN `intruder`) can neither speak nor
//! listen, and a client with a certificate from another CA, or with none, gets no session.
//!
//! What the ACL refuses is shown against something it allows that was sent after it (on
//! the same link where there is one, so that it would have arrived first): a test can then
//! not pass because a link was dead. Across links Zenoh does not order, so the tests also
//! keep listening a little (`LINGER`) after the proof. Every wait is bounded; nothing
//! asserts on speed.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use rcgen::{
    BasicConstraints, CertificateParams, CertifiedIssuer, DnType, ExtendedKeyUsagePurpose, IsCa,
    KeyPair, KeyUsagePurpose,
};
use zenoh::handlers::FifoChannelHandler;
use zenoh::query::{ConsolidationMode, QueryTarget};
use zenoh::sample::{Sample, SampleKind};
use zenoh::{Config, Session, Wait};

mod common;

/// Long enough for anything that should arrive on a loaded 2-core machine.
const ARRIVES: Duration = Duration::from_secs(20);
/// How long to keep listening, after the proof that the link works, for something that
/// must not arrive.
const LINGER: Duration = Duration::from_millis(300);

const STATE: &str = "auv/rov1/state";
const ALIVE: &str = "auv/rov1/alive/**";
const INFO: &str = "auv/rov1/info";

fn deploy(file: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("deploy/zenoh")
        .join(file)
}

/// A CA, and the PEM files of the certificates it signs, in a directory of this test.
struct Ca {
    issuer: CertifiedIssuer<'static, KeyPair>,
    dir: PathBuf,
}

impl Ca {
    fn new(dir: &Path, name: &str) -> Ca {
        let mut params = CertificateParams::new(Vec::<String>::new()).unwrap();
        params.distinguished_name.push(DnType::CommonName, name);
        params.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
        params.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
        let issuer = CertifiedIssuer::self_signed(params, KeyPair::generate().unwrap()).unwrap();
        let ca = Ca {
            issuer,
            dir: dir.to_path_buf(),
        };
        std::fs::write(ca.path(name, "pem"), ca.issuer.pem()).unwrap();
        ca
    }

    fn path(&self, name: &str, ext: &str) -> String {
        self.dir
            .join(format!("{name}.{ext}"))
            .to_string_lossy()
            .into_owned()
    }

    /// `<dir>/<name>.pem` and `<dir>/<name>.key`: a certificate with common name `cn`.
    fn sign(&self, name: &str, cn: &str, sans: &[&str], usage: ExtendedKeyUsagePurpose) {
        let sans: Vec<String> = sans.iter().map(|s| s.to_string()).collect();
        let mut params = CertificateParams::new(sans).unwrap();
        params.distinguished_name.push(DnType::CommonName, cn);
        params.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        params.extended_key_usages = vec![usage];
        let key = KeyPair::generate().unwrap();
        let cert = params.signed_by(&key, &self.issuer).unwrap();
        std::fs::write(self.path(name, "pem"), cert.pem()).unwrap();
        std::fs::write(self.path(name, "key"), key.serialize_pem()).unwrap();
    }

    fn client(&self, name: &str, cn: &str) {
        self.sign(name, cn, &[], ExtendedKeyUsagePurpose::ClientAuth);
    }
}

fn set(c: &mut Config, key: &str, value: &str) {
    c.insert_json5(key, value)
        .unwrap_or_else(|e| panic!("{key} = {value}: {e}"));
}

fn quoted(s: &str) -> String {
    serde_json::to_string(s).unwrap()
}

/// A running router from the shipped file, the certificates of every client, and the
/// shipped client files pointed at them.
struct Net {
    dir: PathBuf,
    port: u16,
    router: Session,
}

impl Net {
    fn start(test: &str) -> Net {
        Net::start_for(test, "rov1")
    }

    /// With `vehicle` in place of the router file's vehicle id `rov1` (the placeholder),
    /// and a vehicle certificate `<vehicle>.pem` with that common name.
    fn start_for(test: &str, vehicle: &str) -> Net {
        let dir = common::tmp(&format!("acl-{test}"));
        std::fs::create_dir_all(&dir).unwrap();
        let ca = Ca::new(&dir, "ca");
        ca.sign(
            "router",
            "router",
            &["localhost", "127.0.0.1"],
            ExtendedKeyUsagePurpose::ServerAuth,
        );
        ca.client(vehicle, vehicle);
        ca.client("operator", "operator");
        ca.client("intruder", "intruder");
        // Same CN as the vehicle, from a CA the router does not trust.
        Ca::new(&dir, "other-ca").client("foreign", "rov1");

        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let text = std::fs::read_to_string(deploy("acl-router.json5")).unwrap();
        let mut c = Config::from_json5(&text.replace("rov1", vehicle)).unwrap();
        set(
            &mut c,
            "listen/endpoints",
            &format!("[\"tls/127.0.0.1:{port}\"]"),
        );
        let p = |f: &str| quoted(&dir.join(f).to_string_lossy());
        set(
            &mut c,
            "transport/link/tls/root_ca_certificate",
            &p("ca.pem"),
        );
        set(
            &mut c,
            "transport/link/tls/listen_certificate",
            &p("router.pem"),
        );
        set(
            &mut c,
            "transport/link/tls/listen_private_key",
            &p("router.key"),
        );
        let router = zenoh::open(c).wait().expect("the ACL router opens");
        Net { dir, port, router }
    }

    /// The shipped client file `file`, connecting to this router with certificate `cert`.
    fn client_config(&self, file: &str, cert: &str) -> Config {
        let mut c = Config::from_file(deploy(file)).unwrap();
        // The files wait for the router forever; a test must not.
        set(
            &mut c,
            "connect/timeout_ms",
            &ARRIVES.as_millis().to_string(),
        );
        let p = |f: &str| quoted(&self.dir.join(f).to_string_lossy());
        set(
            &mut c,
            "connect/endpoints",
            &format!("[\"tls/127.0.0.1:{}\"]", self.port),
        );
        set(
            &mut c,
            "transport/link/tls/root_ca_certificate",
            &p("ca.pem"),
        );
        set(
            &mut c,
            "transport/link/tls/connect_certificate",
            &p(&format!("{cert}.pem")),
        );
        set(
            &mut c,
            "transport/link/tls/connect_private_key",
            &p(&format!("{cert}.key")),
        );
        c
    }

    fn open(&self, file: &str, cert: &str) -> Session {
        zenoh::open(self.client_config(file, cert))
            .wait()
            .unwrap_or_else(|e| panic!("{cert} opens a session: {e}"))
    }

    fn vehicle(&self) -> Session {
        self.open("acl-vehicle.json5", "rov1")
    }
    fn operator(&self) -> Session {
        self.open("acl-operator.json5", "operator")
    }
    /// Signed by the fleet's CA, in no subject of the ACL. The operator's file: a client
    /// like any other.
    fn intruder(&self) -> Session {
        self.open("acl-operator.json5", "intruder")
    }
}

impl Drop for Net {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

fn text(s: &Sample) -> String {
    s.payload().try_to_string().unwrap().into_owned()
}

/// Puts `payload` (again, until the subscriber's declaration has reached the publisher)
/// until `sub` receives it; returns every payload `sub` received meanwhile.
fn put_until_heard(put: impl Fn(), sub: &FifoChannelHandler<Sample>, payload: &str) -> Vec<String> {
    let deadline = Instant::now() + ARRIVES;
    let mut seen = Vec::new();
    while Instant::now() < deadline {
        put();
        while let Some(s) = sub.recv_timeout(Duration::from_millis(100)).unwrap() {
            seen.push(text(&s));
            if seen.last().unwrap() == payload {
                return seen;
            }
        }
    }
    panic!("{payload:?} never arrived; received {seen:?}");
}

/// Everything `sub` receives within `LINGER`.
fn linger<T>(sub: &FifoChannelHandler<T>) -> Vec<T> {
    let deadline = Instant::now() + LINGER;
    let mut seen = Vec::new();
    while let Some(s) = sub.recv_deadline(deadline).unwrap() {
        seen.push(s);
    }
    seen
}

#[test]
fn only_the_vehicle_is_heard_under_its_keys_and_only_operators_hear_it() {
    let net = Net::start("put");
    let (vehicle, operator, operator2, intruder) = (
        net.vehicle(),
        net.operator(),
        net.operator(),
        net.intruder(),
    );
    // Declared first, so the router knows of it once `heard` hears anything.
    let other_vehicle = operator
        .declare_subscriber("auv/rov2/state")
        .wait()
        .unwrap();
    // Sessions of their own for listening: a session hears its own puts locally, without
    // the router.
    let heard = operator.declare_subscriber(STATE).wait().unwrap();
    let eavesdropper = net.intruder();
    let overheard = eavesdropper.declare_subscriber(STATE).wait().unwrap();
    // A declared publisher, as the bridge's: it sends only once the router has told it of
    // a subscriber, which the ACL must let through.
    let publisher = vehicle.declare_publisher(STATE).wait().unwrap();
    put_until_heard(
        || publisher.put("vehicle 0").wait().unwrap(),
        &heard,
        "vehicle 0",
    );

    // Session::put, not a publisher: no waiting for subscribers, so these do reach the
    // router, and it is the router that drops them.
    for i in 0..5 {
        intruder.put(STATE, format!("intruder {i}")).wait().unwrap();
        operator2
            .put(STATE, format!("operator {i}"))
            .wait()
            .unwrap();
    }
    // The vehicle under another vehicle's key: sent before "vehicle 1" on the same link,
    // so it would reach the operator first.
    vehicle.put("auv/rov2/state", "impostor").wait().unwrap();
    let mut seen = put_until_heard(
        || publisher.put("vehicle 1").wait().unwrap(),
        &heard,
        "vehicle 1",
    );
    seen.extend(linger(&heard).iter().map(text));
    assert!(
        seen.iter().all(|s| s.starts_with("vehicle")),
        "forged samples reached the operator: {seen:?}"
    );
    assert!(
        other_vehicle.try_recv().unwrap().is_none(),
        "rov1 spoke for rov2"
    );
    let leaked: Vec<String> = linger(&overheard).iter().map(text).collect();
    assert!(leaked.is_empty(), "the intruder heard {leaked:?}");
}

#[test]
fn only_the_vehicle_can_declare_its_services_alive() {
    let net = Net::start("alive");
    let (vehicle, operator, operator2, intruder) = (
        net.vehicle(),
        net.operator(),
        net.operator(),
        net.intruder(),
    );
    let alive = operator
        .liveliness()
        .declare_subscriber(ALIVE)
        .history(true)
        .wait()
        .unwrap();
    let _fake = intruder
        .liveliness()
        .declare_token("auv/rov1/alive/controller")
        .wait()
        .unwrap();
    let _fake2 = operator2
        .liveliness()
        .declare_token("auv/rov1/alive/plant")
        .wait()
        .unwrap();
    let _real = vehicle
        .liveliness()
        .declare_token("auv/rov1/alive/bridge")
        .wait()
        .unwrap();

    let mut seen = Vec::new();
    let deadline = Instant::now() + ARRIVES;
    while !seen.iter().any(|k: &String| k.ends_with("/bridge")) {
        let s = alive
            .recv_deadline(deadline)
            .unwrap()
            .unwrap_or_else(|| panic!("the vehicle's token never arrived; saw {seen:?}"));
        assert_eq!(s.kind(), SampleKind::Put);
        seen.push(s.key_expr().to_string());
    }
    seen.extend(linger(&alive).iter().map(|s| s.key_expr().to_string()));
    assert_eq!(seen, ["auv/rov1/alive/bridge"]);

    // The liveliness query of auv monitor (without --vehicle), from a session of its own
    // as the monitor's: the same answer.
    let lister = net.operator();
    let replies = lister
        .liveliness()
        .get(ALIVE)
        .timeout(ARRIVES)
        .wait()
        .unwrap();
    let mut keys = Vec::new();
    while let Ok(r) = replies.recv() {
        keys.push(r.result().expect("a token").key_expr().to_string());
    }
    assert_eq!(keys, ["auv/rov1/alive/bridge"]);
}

#[test]
fn the_bridge_can_itself_be_the_router() {
    // On the vehicle, the bridge may run with acl-router.json5 itself (no zenohd): its own
    // publications are local to the router, and the ACL still decides who receives them.
    let net = Net::start("bridge-router");
    let (operator, intruder) = (net.operator(), net.intruder());
    let eavesdropper = intruder.declare_subscriber(STATE).wait().unwrap();
    let heard = operator.declare_subscriber(STATE).wait().unwrap();
    let publisher = net.router.declare_publisher(STATE).wait().unwrap();
    put_until_heard(
        || publisher.put("vehicle 0").wait().unwrap(),
        &heard,
        "vehicle 0",
    );
    let leaked: Vec<String> = linger(&eavesdropper).iter().map(text).collect();
    assert!(leaked.is_empty(), "the intruder heard {leaked:?}");
}

/// Replies to a `get` on `auv/rov1/info`, from every queryable and none merged: payload or
/// error strings.
fn ask(session: &Session, timeout: Duration) -> Vec<String> {
    let replies = session
        .get(INFO)
        .target(QueryTarget::All)
        .consolidation(ConsolidationMode::None)
        .timeout(timeout)
        .wait()
        .unwrap();
    let mut out = Vec::new();
    while let Ok(r) = replies.recv() {
        match r.result() {
            Ok(s) => out.push(text(s)),
            Err(e) => out.push(format!("error {}", e.payload().try_to_string().unwrap())),
        }
    }
    out
}

#[test]
fn only_the_vehicle_answers_queries_and_an_intruder_gets_no_answer() {
    let net = Net::start("query");
    let (vehicle, operator, operator2, intruder) = (
        net.vehicle(),
        net.operator(),
        net.operator(),
        net.intruder(),
    );
    let answer = |text: &'static str| {
        move |q: zenoh::query::Query| {
            let _ = q.reply(INFO, text).wait();
        }
    };
    let _forged = intruder
        .declare_queryable(INFO)
        .callback(answer("intruder"))
        .wait()
        .unwrap();
    let _forged2 = operator2
        .declare_queryable(INFO)
        .callback(answer("operator"))
        .wait()
        .unwrap();
    let _real = vehicle
        .declare_queryable(INFO)
        .callback(answer("vehicle"))
        .wait()
        .unwrap();

    // Until the vehicle's queryable has reached the router, a get finds no queryable.
    let deadline = Instant::now() + ARRIVES;
    let answers = loop {
        let a = ask(&operator, ARRIVES);
        if !a.is_empty() || Instant::now() > deadline {
            break a;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    assert_eq!(answers, ["vehicle"]);
    // The forged queryables were declared first, but on other links: once more later.
    std::thread::sleep(LINGER);
    assert_eq!(ask(&operator, ARRIVES), ["vehicle"]);
    // The router drops an intruder's query (from a session without the forged queryable,
    // which would answer locally): it ends empty at its timeout.
    assert_eq!(ask(&net.intruder(), LINGER), Vec::<String>::new());
}

fn assert_refused(mut c: Config, who: &str) {
    // One attempt.
    set(&mut c, "connect/timeout_ms", "0");
    if zenoh::open(c).wait().is_ok() {
        panic!("{who}: a session opened");
    }
}

#[test]
fn a_certificate_from_another_ca_or_none_gets_no_session() {
    let net = Net::start("refused");
    // The control: the same file with the operator's certificate connects.
    net.operator();
    assert_refused(
        net.client_config("acl-vehicle.json5", "foreign"),
        "CN rov1 from another CA",
    );
    let mut none = net.client_config("acl-operator.json5", "operator");
    set(&mut none, "transport/link/tls/enable_mtls", "false");
    assert_refused(none, "no client certificate");
}

#[test]
fn auv_run_and_auv_monitor_work_through_the_router_with_the_shipped_files() {
    // A vehicle id of this test's own (shared-memory names contain it), in place of rov1.
    let v = common::vehicle("acl");
    let net = Net::start_for("bridge", &v);
    // The shipped client files with their placeholders, and nothing else, replaced.
    let shipped = |name: &str| {
        let file = net.dir.join(name);
        let text = std::fs::read_to_string(deploy(name))
            .unwrap()
            .replace("ROUTER_HOST:7447", &format!("127.0.0.1:{}", net.port))
            .replace("/etc/auv/tls/", &format!("{}/", net.dir.display()))
            .replace("rov1.", &format!("{v}."));
        std::fs::write(&file, text).unwrap();
        file
    };
    let (file, monitor_file) = (shipped("acl-vehicle.json5"), shipped("acl-operator.json5"));
    let monitor = common::auv()
        .args([
            "monitor",
            "--vehicle",
            &v,
            "--json",
            "3",
            "--topic",
            "state",
        ])
        .args(["--timeout", "20", "--config"])
        .arg(&monitor_file)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();

    let operator = net.operator();
    let states = operator
        .declare_subscriber(format!("auv/{v}/state"))
        .wait()
        .unwrap();
    let alive = operator
        .liveliness()
        .declare_subscriber(format!("auv/{v}/alive/bridge"))
        .history(true)
        .wait()
        .unwrap();
    let run = common::auv()
        .args([
            "run",
            "--clock",
            "realtime",
            "--duration",
            "3",
            "--vehicle",
            &v,
        ])
        .arg("--zenoh-config")
        .arg(&file)
        .arg("--out")
        .arg(net.dir.join("run"))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let token = alive.recv_timeout(ARRIVES).unwrap();
    let sample = states.recv_timeout(ARRIVES).unwrap();
    let out = run.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        token.is_some(),
        "no liveliness token from the bridge; {stderr}"
    );
    let sample = sample.unwrap_or_else(|| panic!("no state from the bridge; {stderr}"));
    let envelope = auv_bridge::envelope::decode(&sample.payload().to_bytes()).unwrap();
    assert_eq!(envelope.vehicle_id, v);
    assert!(out.status.success(), "auv run: {}; {stderr}", out.status);

    // auv monitor, with the operator file.
    let mon = monitor.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&mon.stdout);
    assert!(
        mon.status.success(),
        "auv monitor: {}; {}",
        mon.status,
        String::from_utf8_lossy(&mon.stderr)
    );
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 3, "{text}");
    assert!(
        lines.iter().all(|l| l["vehicle_id"] == v.as_str()),
        "{text}"
    );
}
