//! `tendon-joint rig` as a process: watchdog, position and rate limits, malformed and lost
//! commands, liveliness, and the JSON summary, observed over zenoh on 127.0.0.1 (scouting off).
#![cfg(feature = "zenoh")]

use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};
use tendon_joint_bridge::{
    open, Fault, Inbox, Keys, Liveliness, Options, Outbox, Session, TendonSample, Topic,
};

/// A port on 127.0.0.1 that was free a moment ago.
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("bind 127.0.0.1:0")
        .port()
}

struct RigProcess {
    child: Child,
    lines: mpsc::Receiver<String>,
    endpoint: String,
    keys: Keys,
}

/// Start `tendon-joint rig` on a free port with `extra` options and wait for its ready line.
fn start_rig(rig_id: &str, duration: f64, extra: &[&str]) -> RigProcess {
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let d = duration.to_string();
    let mut child = Command::new(env!("CARGO_BIN_EXE_tendon-joint"))
        .args(["rig", "--listen", &endpoint, "--rig-id", rig_id])
        .args(["--duration", &d, "--json-summary"])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start tendon-joint rig");
    let stdout = child.stdout.take().expect("piped stdout");
    let (tx, lines) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let first = lines
        .recv_timeout(Duration::from_secs(30))
        .expect("the rig prints its ready line within 30 s");
    assert_eq!(
        first,
        format!("rig {rig_id} listening on {endpoint}"),
        "ready line"
    );
    RigProcess {
        child,
        lines,
        endpoint,
        keys: Keys::new(rig_id).unwrap(),
    }
}

impl RigProcess {
    fn session(&self) -> Session {
        open(&Options {
            connect: vec![self.endpoint.clone()],
            timeout: Duration::from_secs(5),
            ..Options::default()
        })
        .expect("connect to the rig")
    }

    /// Wait for the exit (bounded), check the status, return the JSON summary.
    fn finish(mut self, within: Duration) -> Value {
        let deadline = Instant::now() + within;
        let status = loop {
            if let Some(s) = self.child.try_wait().expect("try_wait") {
                break s;
            }
            if Instant::now() > deadline {
                let _ = self.child.kill();
                let _ = self.child.wait();
                panic!("the rig did not exit within {within:?}");
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        assert!(status.success(), "rig exit status {status}");
        let rest: Vec<String> = self.lines.try_iter().collect();
        let last = rest.last().expect("a summary line");
        serde_json::from_str(last).unwrap_or_else(|e| panic!("summary {last:?}: {e}"))
    }
}

/// Subscribe to faults and wait until the rig is alive and has seen our declarations.
fn faults(
    session: &Session,
    keys: &Keys,
) -> (
    Inbox<Fault>,
    tendon_joint_bridge::zenoh::pubsub::Subscriber<()>,
) {
    let inbox = Inbox::<Fault>::new(true);
    let sub = inbox.subscribe(session, &keys.fault).unwrap();
    (inbox, sub)
}

fn wait_alive(session: &Session, keys: &Keys) -> Liveliness {
    let alive = Liveliness::watch(session, &keys.alive_rig).unwrap();
    assert!(
        alive.wait_alive(Duration::from_secs(10)),
        "alive/rig appears"
    );
    // declarations travel in order, but give the rig's routing a moment for ours
    std::thread::sleep(Duration::from_millis(300));
    alive
}

/// Wait until a fault of `kind` is queued; return it.
fn wait_fault(inbox: &Inbox<Fault>, kind: &str, timeout: Duration) -> Fault {
    let k = kind.to_string();
    assert!(
        inbox.wait_for(timeout, |q| q.iter().any(|f| f.kind == k)),
        "a {kind} fault within {timeout:?}; queued: {:?}",
        inbox.drain()
    );
    inbox.drain().into_iter().find(|f| f.kind == kind).unwrap()
}

fn send(out: &mut Outbox, seq_t_h: (u64, f64, [f64; 4])) {
    let (seq, t, h) = seq_t_h;
    // publish with an explicit seq: the Outbox numbers from 0, the tests need gaps too
    let bytes = serde_json::to_vec(&TendonSample { seq, t, h }).unwrap();
    out.publish_raw(bytes).unwrap();
}

fn n(v: &Value, key: &str) -> u64 {
    v[key]
        .as_u64()
        .unwrap_or_else(|| panic!("summary {key} missing: {v}"))
}

#[test]
fn watchdog_trips_once_when_commands_stop_and_clears_when_they_resume() {
    let rig = start_rig("wd", 4.0, &["--watchdog", "0.2"]);
    let session = rig.session();
    let (inbox, _sub) = faults(&session, &rig.keys);
    let _alive = wait_alive(&session, &rig.keys);
    let mut out = Outbox::new(&session, &rig.keys.cmd_tendon, Topic::CmdTendon).unwrap();
    for k in 0..20u64 {
        send(&mut out, (k, k as f64 * 0.01, [0.0; 4]));
        std::thread::sleep(Duration::from_millis(10));
    }
    // commands flowed every 10 ms: no watchdog yet
    let early = inbox.drain();
    assert!(
        early.iter().all(|f| f.kind != "watchdog"),
        "no watchdog while commands flow: {early:?}"
    );
    let stopped = Instant::now();
    let f = wait_fault(&inbox, "watchdog", Duration::from_secs(3));
    let after = stopped.elapsed();
    assert!(
        after >= Duration::from_millis(150),
        "the watchdog waits for its deadline (tripped after {after:?})"
    );
    assert_eq!(f.count, 1, "{f:?}");
    assert_eq!(f.key, rig.keys.cmd_tendon);
    // once per episode: still one after another half second of silence
    std::thread::sleep(Duration::from_millis(500));
    assert!(inbox.drain().iter().all(|f| f.kind != "watchdog"));
    for k in 20..30u64 {
        send(&mut out, (k, 0.2 + k as f64 * 0.01, [0.0; 4]));
        std::thread::sleep(Duration::from_millis(10));
    }
    let c = wait_fault(&inbox, "watchdog_cleared", Duration::from_secs(3));
    assert_eq!(c.count, 1);
    drop(out);
    let s = rig.finish(Duration::from_secs(20));
    assert_eq!(n(&s, "commands_received"), 30, "{s}");
    assert_eq!(n(&s, "commands_accepted"), 30, "{s}");
    assert_eq!(n(&s, "commands_rejected"), 0, "{s}");
    assert_eq!(n(&s, "lost"), 0, "{s}");
    // the first episode, and the second after the last command (the rig ran on)
    assert_eq!(n(&s, "watchdog_trips"), 2, "{s}");
    assert!(n(&s, "samples_measured_tendon") > 100, "{s}");
}

#[test]
fn commands_beyond_the_position_or_rate_limit_are_rejected_and_reported() {
    let rig = start_rig(
        "limits",
        3.0,
        &[
            "--pos-limit",
            "0.01",
            "--rate-limit",
            "0.05",
            "--no-tracker-noise",
        ],
    );
    let session = rig.session();
    let (inbox, _sub) = faults(&session, &rig.keys);
    let measured = Inbox::<TendonSample>::new(false);
    let _m = measured
        .subscribe(&session, &rig.keys.measured_tendon)
        .unwrap();
    let _alive = wait_alive(&session, &rig.keys);
    let mut out = Outbox::new(&session, &rig.keys.cmd_tendon, Topic::CmdTendon).unwrap();
    send(&mut out, (0, 0.0, [0.0; 4]));
    send(&mut out, (1, 0.01, [0.0, 0.0, 0.02, 0.0])); // |h3| > 0.01 m
    let p = wait_fault(&inbox, "position_limit", Duration::from_secs(3));
    assert!(
        p.detail.contains("tendon 3") && p.detail.contains("0.02"),
        "{p:?}"
    );
    send(&mut out, (2, 0.02, [0.0, 0.005, 0.0, 0.0])); // 5 mm in 20 ms = 0.25 m/s
    let r = wait_fault(&inbox, "rate_limit", Duration::from_secs(3));
    assert!(
        r.detail.contains("tendon 2") && r.detail.contains("0.05"),
        "{r:?}"
    );
    // the rejected commands were not applied
    std::thread::sleep(Duration::from_millis(150));
    let (held, _) = measured.latest().expect("measured/tendon flows");
    assert_eq!(held.h, [0.0; 4], "rejected commands are not held");
    send(&mut out, (3, 0.03, [1e-4, 0.0, 0.0, 0.0])); // 3.3 mm/s: accepted
    let deadline = Instant::now() + Duration::from_secs(3);
    while measured.latest().map(|l| l.0.h) != Some([1e-4, 0.0, 0.0, 0.0]) {
        assert!(Instant::now() < deadline, "the accepted command is held");
        std::thread::sleep(Duration::from_millis(10));
    }
    send(&mut out, (4, 0.04, [1e-4, 0.0, 0.0, -0.0101])); // |h4| > 0.01 m
    let p4 = wait_fault(&inbox, "position_limit", Duration::from_secs(3));
    assert!(p4.detail.contains("tendon 4"), "{p4:?}");
    assert_eq!(p4.count, 2);
    drop(out);
    let s = rig.finish(Duration::from_secs(20));
    assert_eq!(n(&s, "commands_received"), 5, "{s}");
    assert_eq!(n(&s, "commands_accepted"), 2, "{s}");
    assert_eq!(n(&s, "commands_rejected"), 3, "{s}");
    assert_eq!(n(&s, "rejected_position_limit"), 2, "{s}");
    assert_eq!(n(&s, "rejected_rate_limit"), 1, "{s}");
    assert_eq!(s["h"][0].as_f64(), Some(1e-4), "{s}");
}

#[test]
fn malformed_payloads_are_counted_and_reported_and_lost_commands_too() {
    let rig = start_rig("bad", 3.0, &[]);
    let session = rig.session();
    let (inbox, _sub) = faults(&session, &rig.keys);
    let measured = Inbox::<TendonSample>::new(false);
    let _m = measured
        .subscribe(&session, &rig.keys.measured_tendon)
        .unwrap();
    let _alive = wait_alive(&session, &rig.keys);
    let out = Outbox::new(&session, &rig.keys.cmd_tendon, Topic::CmdTendon).unwrap();
    let bad: [&[u8]; 6] = [
        b"not json",
        br#"{"seq":0,"t":0,"h":[0,0,0]}"#,
        br#"{"seq":0,"t":0,"h":[0,0,0,0,0]}"#,
        br#"{"seq":0,"t":0,"h":[0,1e999,0,0]}"#,
        br#"{"seq":0,"t":0,"h":[0,NaN,0,0]}"#,
        b"\xff\xfe",
    ];
    for b in bad {
        out.publish_raw(b.to_vec()).unwrap();
    }
    let deadline = Instant::now() + Duration::from_secs(3);
    let mut reports = Vec::new();
    while reports.iter().all(|f: &Fault| f.count < 6) {
        assert!(
            Instant::now() < deadline,
            "a malformed fault with count 6; got {reports:?}"
        );
        inbox.wait_for(Duration::from_millis(50), |q| !q.is_empty());
        reports.extend(inbox.drain().into_iter().filter(|f| f.kind == "malformed"));
    }
    assert!(reports.len() <= 6, "{reports:?}");
    assert_eq!(reports.last().unwrap().count, 6);
    // the rig keeps running: measurements still flow, and valid commands are followed
    let before = measured.latest().expect("measured/tendon flows").0.seq;
    let mut o = out;
    for (seq, h1) in [(0u64, 1e-5), (1, 2e-5), (4, 3e-5)] {
        send(&mut o, (seq, seq as f64 * 0.01, [h1, 0.0, 0.0, 0.0]));
    }
    let lost = wait_fault(&inbox, "lost", Duration::from_secs(3));
    assert_eq!(lost.count, 2, "{lost:?}");
    std::thread::sleep(Duration::from_millis(200));
    let (now, _) = measured.latest().unwrap();
    assert!(
        now.seq > before + 5,
        "measurements continue ({before} -> {})",
        now.seq
    );
    assert_eq!(now.h, [3e-5, 0.0, 0.0, 0.0]);
    drop(o);
    let s = rig.finish(Duration::from_secs(20));
    assert_eq!(n(&s, "malformed"), 6, "{s}");
    assert_eq!(n(&s, "commands_received"), 3, "{s}");
    assert_eq!(n(&s, "commands_accepted"), 3, "{s}");
    assert_eq!(n(&s, "lost"), 2, "{s}");
}

#[test]
fn the_liveliness_token_is_visible_while_the_rig_runs_and_gone_after() {
    let rig = start_rig("live", 1.5, &["--rate", "1000"]);
    let session = rig.session();
    let alive = wait_alive(&session, &rig.keys);
    let measured = Inbox::<TendonSample>::new(true);
    let _m = measured
        .subscribe(&session, &rig.keys.measured_tendon)
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    assert!(alive.alive());
    let s = rig.finish(Duration::from_secs(20));
    let deadline = Instant::now() + Duration::from_secs(5);
    while alive.alive() {
        assert!(Instant::now() < deadline, "alive/rig withdrawn after exit");
        std::thread::sleep(Duration::from_millis(10));
    }
    // at 1 kHz, seq +1 per sample, t = rig time. Measurements are published with
    // CongestionControl::Drop (the rig's loop must never stall), so a loaded machine drops some
    // (1 and 36 of about 1,100 in two runs of the test command here): every gap in seq must then
    // be counted as lost, and a gap of k samples spans k + 1 ms
    let got = measured.drain();
    assert!(got.len() > 100, "{} samples", got.len());
    let mut dts = Vec::new();
    let mut gaps = 0;
    for w in got.windows(2) {
        assert!(w[1].seq > w[0].seq, "{w:?}");
        assert!(w[1].t > w[0].t, "{w:?}");
        let k = w[1].seq - w[0].seq;
        gaps += k - 1;
        dts.push((w[1].t - w[0].t) / k as f64);
    }
    // samples at the model's 1 ms steps (a stalled machine may make the rig catch up once)
    dts.sort_by(f64::total_cmp);
    let median = dts[dts.len() / 2];
    assert!((median - 1e-3).abs() < 1e-9, "median spacing {median} s");
    // how many a busy machine drops is the soak's to bound (tests/python/soak.py); here, that
    // each one is counted
    assert_eq!(measured.counts().lost, gaps);
    assert!(n(&s, "samples_measured_tendon") >= got.len() as u64, "{s}");
}
