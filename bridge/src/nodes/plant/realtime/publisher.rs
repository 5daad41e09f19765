//! The realtime plant's publisher thread: it puts the states the 1 kHz thread hands over, the status (from a
//! fixed-size snapshot of the counters, so that the 1 kHz thread never allocates for it) and the replies to
//! reset requests, and prints the node's events.

use super::{Event, RtCounters, Shared, MAX_MISSED_IN_A_ROW, SLOT_BYTES};
use crate::nodes::plant::{PlantCountersJson, PlantStatus, Pubs, NODE, STATUS_PERIOD};
use crate::rt::{self, Record, RtArgs};
use std::sync::atomic::Ordering;
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};
use zenoh::Wait;

pub(super) const SNAPSHOT_WORDS: usize = 26;
pub(super) const SNAPSHOT_BYTES: usize = SNAPSHOT_WORDS * 8;

/// The status of one tick, as fixed words (so that the real-time thread hands it over without allocating).
#[derive(Clone, Default)]
pub(super) struct Snapshot {
    pub(super) counters: PlantCountersJson,
    pub(super) rt: RtCounters,
    /// 0 waiting, 1 running, 2 safe, 3 stopped.
    pub(super) state: u8,
    pub(super) stamp_ns: i64,
}

impl Snapshot {
    pub(super) fn words(&self) -> [u64; SNAPSHOT_WORDS] {
        let k = &self.counters;
        let r = &self.rt;
        [
            k.steps,
            k.commands,
            k.clamped,
            k.malformed,
            k.out_of_sequence,
            k.late,
            k.missed,
            k.overruns,
            k.safe_events,
            k.safe_steps,
            k.resets,
            k.resets_refused,
            k.republished,
            k.saturated_steps,
            k.rate_limited_steps,
            r.missed,
            r.longest_miss_run as u64,
            r.communication_errors,
            r.success_rate.to_bits(),
            r.superseded,
            r.states_not_published,
            self.state as u64,
            self.stamp_ns as u64,
            r.received,
            0,
            0,
        ]
    }

    pub(super) fn encode(&self, out: &mut [u8; SNAPSHOT_BYTES]) {
        for (i, w) in self.words().iter().enumerate() {
            out[i * 8..i * 8 + 8].copy_from_slice(&w.to_le_bytes());
        }
    }

    pub(super) fn decode(b: &[u8]) -> Option<Snapshot> {
        if b.len() != SNAPSHOT_BYTES {
            return None;
        }
        let w = |i: usize| u64::from_le_bytes(b[i * 8..i * 8 + 8].try_into().unwrap_or([0; 8]));
        Some(Snapshot {
            counters: PlantCountersJson {
                steps: w(0),
                commands: w(1),
                clamped: w(2),
                malformed: w(3),
                out_of_sequence: w(4),
                late: w(5),
                missed: w(6),
                overruns: w(7),
                safe_events: w(8),
                safe_steps: w(9),
                resets: w(10),
                resets_refused: w(11),
                republished: w(12),
                saturated_steps: w(13),
                rate_limited_steps: w(14),
            },
            rt: RtCounters {
                missed: w(15),
                longest_miss_run: w(16) as u32,
                communication_errors: w(17),
                success_rate: f64::from_bits(w(18)),
                superseded: w(19),
                received: w(23),
                states_not_published: w(20),
            },
            state: w(21) as u8,
            stamp_ns: w(22) as i64,
        })
    }

    pub(super) fn state_name(&self) -> &'static str {
        ["waiting", "running", "safe", "stopped"][self.state.min(3) as usize]
    }
}

/// The publisher thread: states as they come, the status every 100 ms and on events, reset replies.
pub(super) fn publish_loop(
    pubs: &Pubs,
    shared: &Shared,
    events: Receiver<Event>,
    robot: &str,
    rt_args: &RtArgs,
) {
    shared.publisher.register();
    let mut last_raise = Instant::now() - Duration::from_secs(1);
    let mut js = Record::with_capacity(SLOT_BYTES);
    let mut pose = Record::with_capacity(SLOT_BYTES);
    let mut twist = Record::with_capacity(SLOT_BYTES);
    let mut status = Record::with_capacity(SLOT_BYTES);
    let mut snap = Snapshot::default();
    let mut last_status = Instant::now() - STATUS_PERIOD;
    let mut not_published = 0u64;
    let mut matched = [false; 3];
    loop {
        let done = shared.done.load(Ordering::Acquire);
        let before = js.seq;
        // States are put from the moment a subscriber first matched (none listens before: nothing is lost),
        // and every one put is counted: a recorder started before the first controller holds them all.
        let mut put = |p: &zenoh::pubsub::Publisher<'static>, r: &Record, i: usize| {
            matched[i] = matched[i] || p.matching_status().wait().is_ok_and(|m| m.matching());
            if !matched[i] {
                return;
            }
            let mut b = p.put(r.payload().to_vec());
            if let Some(a) = r.attachment() {
                b = b.attachment(a.to_vec());
            }
            if b.wait().is_ok() {
                shared.published[i].fetch_add(1, Ordering::Relaxed);
            }
        };
        if shared.joint_states.read_newer(&mut js) {
            not_published += ((js.seq - before) / 2).saturating_sub(1);
            put(&pubs.joint_states, &js, 0);
        }
        if shared.tcp_pose.read_newer(&mut pose) {
            put(&pubs.tcp_pose, &pose, 1);
        }
        if shared.tcp_twist.read_newer(&mut twist) {
            put(&pubs.tcp_twist, &twist, 2);
        }
        if shared.status.read_newer(&mut status) {
            if let Some(s) = Snapshot::decode(status.payload()) {
                snap = s;
                snap.rt.states_not_published = not_published;
            }
        }
        let mut status_now = false;
        while let Ok(e) = events.try_recv() {
            status_now = true;
            match e {
                Event::Safe(why) => eprintln!(
                    "{NODE}: safe command engaged (gravity compensation with joint damping): {why}"
                ),
                Event::CommunicationError => eprintln!(
                    "{NODE}: communication_constraints_violation: {MAX_MISSED_IN_A_ROW} ticks in a row \
                     without a command; safe stop (gravity compensation with joint damping)"
                ),
                Event::Released => eprintln!("{NODE}: commands flow; safe command released"),
                Event::SessionEnded => eprintln!(
                    "{NODE}: the controller ended its session; safe command (gravity compensation with \
                     joint damping)"
                ),
                Event::Reset(q, r) => crate::nodes::plant::reply_reset(q, r),
            }
        }
        if last_raise.elapsed() >= Duration::from_millis(500) {
            // zenoh starts its link threads as peers connect.
            rt::raise_zenoh_threads(rt_args);
            last_raise = Instant::now();
        }
        if status_now || last_status.elapsed() >= STATUS_PERIOD || done {
            last_status = Instant::now();
            let s = status_of(&snap, robot, None, None);
            if let Ok(text) = serde_json::to_vec(&s) {
                let _ = pubs.status.put(text).wait();
            }
        }
        if done {
            return;
        }
        shared.publisher.wait(Duration::from_millis(10));
    }
}

/// The node's status from a snapshot.
fn status_of(
    s: &Snapshot,
    robot: &str,
    error: Option<String>,
    stopped: Option<String>,
) -> PlantStatus {
    PlantStatus {
        node: "plant",
        robot: robot.to_owned(),
        mode: "realtime",
        state: s.state_name(),
        stamp_ns: s.stamp_ns,
        counters: s.counters.clone(),
        realtime: Some(s.rt),
        published: None,
        tick_jitter: None,
        scheduling: None,
        rtt: Default::default(),
        error,
        stopped,
    }
}
