//! Real-time support for the nodes' 1 kHz work:
//!
//! - [`RtArgs`] and [`enter`]: the calling thread onto SCHED_FIFO (where the process may; a warning and
//!   normal scheduling where not, as libfranka's "ignore" real-time mode), all memory locked (`mlockall`),
//!   optionally pinned to one CPU;
//! - [`wait_until`]: an absolute deadline, met by sleeping to shortly before it and spinning the rest;
//! - [`Slot`]: a lock-free hand-off of the newest message between zenoh's threads and the real-time thread
//!   (a sequence lock over atomic words: the reader never blocks a writer and never allocates), with a
//!   doorbell that wakes the reader ([`Doorbell`], `Thread::unpark`, a futex on Linux; no mutex).
//!
//! The real-time thread therefore shares no lock with zenoh: it reads the newest inbound message from a
//! slot, computes, writes the outbound one into another slot and rings the publisher thread, which calls
//! zenoh.

use std::sync::atomic::{fence, AtomicBool, AtomicU64, Ordering};
use std::sync::OnceLock;
use std::thread::Thread;
use std::time::{Duration, Instant};

/// The default SCHED_FIFO priority of the real-time thread (libfranka's examples use the maximum, 99; 80
/// leaves room above for the kernel's own threads).
pub const DEFAULT_RT_PRIORITY: i32 = 80;
/// How long before a deadline the thread stops sleeping and spins.
pub const SPIN: Duration = Duration::from_micros(60);

/// The clock options of a node: lockstep or realtime, and the real-time thread of `--realtime`.
#[derive(Clone, Debug, clap::Args)]
pub struct RtArgs {
    /// Lockstep (the default): the plant steps once per command that answers its state (deterministic); the
    /// controller answers every state, a gap counted out of sequence.
    #[arg(long, conflicts_with = "realtime")]
    pub lockstep: bool,
    /// Realtime: the plant steps every millisecond of wall clock, the latest command held; the controller
    /// steps on the newest state, skipped states counted. The 1 kHz work runs on a real-time thread (see
    /// --rt-priority, --cpu).
    #[arg(long)]
    pub realtime: bool,
    /// SCHED_FIFO priority of the 1 kHz thread (1-99; 0: normal scheduling). Where the process may not use
    /// SCHED_FIFO, a warning and normal scheduling.
    #[arg(long, default_value_t = DEFAULT_RT_PRIORITY, value_name = "1-99")]
    pub rt_priority: i32,
    /// Pin the 1 kHz thread to this CPU.
    #[arg(long, value_name = "N")]
    pub cpu: Option<usize>,
}

impl Default for RtArgs {
    fn default() -> Self {
        RtArgs {
            lockstep: false,
            realtime: false,
            rt_priority: DEFAULT_RT_PRIORITY,
            cpu: None,
        }
    }
}

/// SCHED_FIFO, and threads the real-time thread starts begin with normal scheduling (a writer thread that
/// compresses an MCAP file must not inherit the 1 kHz thread's priority; the helpers set theirs).
const FIFO: libc::c_int = libc::SCHED_FIFO | libc::SCHED_RESET_ON_FORK;

/// What [`enter`] obtained (printed at start, in the status and the summary).
#[derive(Clone, Default, serde::Serialize)]
pub struct RtReport {
    /// The SCHED_FIFO priority in force, or None (normal scheduling).
    pub fifo_priority: Option<i32>,
    /// All memory of the process locked.
    pub memory_locked: bool,
    /// The CPU the thread is pinned to.
    pub cpu: Option<usize>,
    /// What was asked for and not obtained.
    pub warnings: Vec<String>,
    /// The affinity before pinning (restored by [`leave`]).
    #[serde(skip)]
    previous_affinity: Option<libc::cpu_set_t>,
}

impl std::fmt::Debug for RtReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.line())
    }
}

impl RtReport {
    /// One line for stderr.
    pub fn line(&self) -> String {
        let mut s = match self.fifo_priority {
            Some(p) => format!("SCHED_FIFO {p}"),
            None => "normal scheduling".to_string(),
        };
        if self.memory_locked {
            s.push_str(", memory locked");
        }
        if let Some(c) = self.cpu {
            s.push_str(&format!(", pinned to CPU {c}"));
        }
        s
    }
}

/// Checks the options before any thread starts.
pub fn check(a: &RtArgs) -> Result<(), String> {
    if !(0..=99).contains(&a.rt_priority) {
        return Err(format!(
            "--rt-priority: must be 0 (normal scheduling) to 99, got {}",
            a.rt_priority
        ));
    }
    if let Some(c) = a.cpu {
        let n = std::thread::available_parallelism().map_or(1, |n| n.get());
        if c >= 1024 {
            return Err(format!("--cpu: {c} is not a CPU number"));
        }
        if c >= n {
            eprintln!("tspvc-bridge: --cpu {c}: this process may use {n} CPUs; pinning may fail");
        }
    }
    Ok(())
}

/// Puts the calling thread into real-time mode as far as permitted; what was refused becomes a warning
/// (also printed on stderr, prefixed with `node`).
pub fn enter(a: &RtArgs, node: &str) -> RtReport {
    let mut r = RtReport::default();
    // SAFETY: mlockall takes two flags and touches no memory of ours.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
        r.memory_locked = true;
    } else {
        r.warnings.push(format!(
            "mlockall: {} (memory not locked: page faults may delay ticks)",
            std::io::Error::last_os_error()
        ));
    }
    prefault_stack();
    if let Some(c) = a.cpu {
        // SAFETY: a zeroed cpu_set_t is an empty set; CPU_SET writes inside it (c < 1024 = CPU_SETSIZE was
        // checked by `check`), and sched_setaffinity reads it for the calling thread (pid 0).
        let (ok, previous) = unsafe {
            let size = std::mem::size_of::<libc::cpu_set_t>();
            let mut previous: libc::cpu_set_t = std::mem::zeroed();
            let had = libc::sched_getaffinity(0, size, &mut previous) == 0;
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(c, &mut set);
            (
                libc::sched_setaffinity(0, size, &set) == 0,
                had.then_some(previous),
            )
        };
        if ok {
            r.cpu = Some(c);
            r.previous_affinity = previous;
        } else {
            r.warnings.push(format!(
                "pinning to CPU {c}: {}",
                std::io::Error::last_os_error()
            ));
        }
    }
    if a.rt_priority > 0 {
        let p = libc::sched_param {
            sched_priority: a.rt_priority,
        };
        // SAFETY: `p` is a valid sched_param that outlives the call; pid 0 is the calling thread.
        if unsafe { libc::sched_setscheduler(0, FIFO, &p) } == 0 {
            r.fifo_priority = Some(a.rt_priority);
        } else {
            r.warnings.push(format!(
                "SCHED_FIFO priority {}: {} (running with normal scheduling; grant CAP_SYS_NICE or an \
                 rtprio limit, e.g. in /etc/security/limits.conf)",
                a.rt_priority,
                std::io::Error::last_os_error()
            ));
        }
    }
    for w in &r.warnings {
        eprintln!("{node}: warning: {w}");
    }
    r
}

/// A helper thread of the 1 kHz work (the publisher): SCHED_FIFO one below the 1 kHz thread, so that a
/// busy machine does not delay the hand-off to zenoh; no warning (the 1 kHz thread gave it).
pub fn enter_helper(a: &RtArgs) {
    if a.rt_priority > 1 {
        let p = libc::sched_param {
            sched_priority: a.rt_priority - 1,
        };
        // SAFETY: as in `enter`.
        unsafe { libc::sched_setscheduler(0, FIFO, &p) };
    }
}

/// The names of zenoh's runtime threads (its receive, transmit, network, accept and application pools).
const ZENOH_THREADS: [&str; 5] = ["rx-", "tx-", "net-", "acc-", "app-"];

/// Raises zenoh's runtime threads of this process to SCHED_FIFO two below the 1 kHz thread, so that a busy
/// machine does not starve the links the 1 kHz work depends on; returns how many threads it raised (threads
/// are created as links open: call it again now and then, off the 1 kHz thread).
pub fn raise_zenoh_threads(a: &RtArgs) -> usize {
    if a.rt_priority <= 2 {
        return 0;
    }
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        return 0;
    };
    let mut raised = 0;
    for t in tasks.flatten() {
        let Some(tid) = t
            .file_name()
            .to_str()
            .and_then(|s| s.parse::<libc::pid_t>().ok())
        else {
            continue;
        };
        let Ok(name) = std::fs::read_to_string(t.path().join("comm")) else {
            continue;
        };
        if !ZENOH_THREADS.iter().any(|p| name.starts_with(p)) {
            continue;
        }
        // SAFETY: sched_getscheduler/sched_setscheduler take a thread id of this process and a valid
        // sched_param; a thread that has ended makes them fail, nothing else.
        unsafe {
            if libc::sched_getscheduler(tid) & !libc::SCHED_RESET_ON_FORK == libc::SCHED_FIFO {
                continue;
            }
            let p = libc::sched_param {
                sched_priority: a.rt_priority - 2,
            };
            if libc::sched_setscheduler(tid, FIFO, &p) == 0 {
                raised += 1;
            }
        }
    }
    raised
}

/// Returns the calling thread to normal scheduling and its previous affinity, and unlocks memory (after
/// [`enter`] on the same thread, when the 1 kHz work is over).
pub fn leave(r: RtReport) {
    if r.fifo_priority.is_some() {
        let p = libc::sched_param { sched_priority: 0 };
        // SAFETY: as in `enter`.
        unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &p) };
    }
    if let Some(set) = r.previous_affinity {
        // SAFETY: `set` is the mask sched_getaffinity filled for this thread.
        unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) };
    }
    if r.memory_locked {
        // SAFETY: munlockall takes no arguments.
        unsafe { libc::munlockall() };
    }
}

/// Touches 256 KiB of stack so that the thread's first deep call does not fault pages in.
fn prefault_stack() {
    let mut buf = [0u8; 256 * 1024];
    for i in (0..buf.len()).step_by(4096) {
        // Volatile, so that the writes are not optimised away.
        // SAFETY: `i` is inside `buf`.
        unsafe { std::ptr::write_volatile(buf.as_mut_ptr().add(i), 1) };
    }
    std::hint::black_box(&buf);
}

/// Sleeps until shortly before `deadline`, then spins until it; returns how late the thread woke (zero
/// when on time).
pub fn wait_until(deadline: Instant) -> Duration {
    let now = Instant::now();
    if deadline > now + SPIN {
        std::thread::sleep(deadline - now - SPIN);
    }
    loop {
        let now = Instant::now();
        if now >= deadline {
            return now - deadline;
        }
        std::hint::spin_loop();
    }
}

/// Wakes one reader thread when a slot it watches was written.
#[derive(Default)]
pub struct Doorbell {
    reader: OnceLock<Thread>,
    rung: AtomicBool,
}

impl Doorbell {
    /// The calling thread becomes the one that [`Doorbell::ring`] wakes (the first call wins).
    pub fn register(&self) {
        let _ = self.reader.set(std::thread::current());
    }

    pub fn ring(&self) {
        self.rung.store(true, Ordering::Release);
        if let Some(t) = self.reader.get() {
            t.unpark();
        }
    }

    /// Waits (parked) until rung or `timeout`; true when rung. Only the registered thread may wait.
    pub fn wait(&self, timeout: Duration) -> bool {
        if !self.rung.swap(false, Ordering::Acquire) {
            std::thread::park_timeout(timeout);
            return self.rung.swap(false, Ordering::Acquire);
        }
        true
    }
}

/// The newest message of one kind, handed from writer threads to readers without a lock: a sequence
/// lock over atomic words. A record is up to two byte strings (a payload and its attachment). Writers
/// exclude each other by the sequence number (yielding if two write at once); a reader copies the words out
/// and retries a few times if a writer came in between, and never waits for a writer. A record larger than
/// the capacity is refused and counted.
pub struct Slot {
    seq: AtomicU64,
    /// [len0, len1, data...]
    words: Box<[AtomicU64]>,
    refused: AtomicU64,
}

/// A record read out of a [`Slot`].
#[derive(Default)]
pub struct Record {
    buf: Vec<u8>,
    split: usize,
    /// The slot's sequence number of this record.
    pub seq: u64,
}

impl Record {
    /// A record with room for a slot of `capacity` bytes (reading into it does not allocate).
    pub fn with_capacity(capacity: usize) -> Record {
        Record {
            buf: Vec::with_capacity(capacity + 8),
            split: 0,
            seq: 0,
        }
    }
    pub fn payload(&self) -> &[u8] {
        &self.buf[..self.split]
    }
    /// The second part, when it is not empty.
    pub fn attachment(&self) -> Option<&[u8]> {
        (self.buf.len() > self.split).then(|| &self.buf[self.split..])
    }
}

impl Slot {
    /// A slot for records of up to `capacity` bytes in all.
    pub fn new(capacity: usize) -> Slot {
        let n = 2 + capacity.div_ceil(8);
        Slot {
            seq: AtomicU64::new(0),
            words: (0..n).map(|_| AtomicU64::new(0)).collect(),
            refused: AtomicU64::new(0),
        }
    }

    pub fn capacity(&self) -> usize {
        (self.words.len() - 2) * 8
    }

    /// Records refused for their size.
    pub fn refused(&self) -> u64 {
        self.refused.load(Ordering::Relaxed)
    }

    /// The sequence number of the newest record (even; 0: never written).
    pub fn seq(&self) -> u64 {
        self.seq.load(Ordering::Acquire) & !1
    }

    /// Writes a record (`b` may be empty); false when it is too large.
    pub fn write(&self, a: &[u8], b: &[u8]) -> bool {
        if a.len() + b.len() > self.capacity() {
            self.refused.fetch_add(1, Ordering::Relaxed);
            return false;
        }
        // Take the write side: an even sequence number made odd.
        let mut s = self.seq.load(Ordering::Relaxed);
        loop {
            if s & 1 == 1 {
                // Another writer is at it: let it finish (writers are zenoh's threads, of one priority;
                // spinning could wait on one preempted on this CPU).
                std::thread::yield_now();
                s = self.seq.load(Ordering::Relaxed);
                continue;
            }
            match self
                .seq
                .compare_exchange_weak(s, s + 1, Ordering::Acquire, Ordering::Relaxed)
            {
                Ok(_) => break,
                Err(now) => s = now,
            }
        }
        // The data stores below must not become visible before the odd number.
        fence(Ordering::Release);
        self.words[0].store(a.len() as u64, Ordering::Relaxed);
        self.words[1].store(b.len() as u64, Ordering::Relaxed);
        let mut w = 2;
        let mut word = [0u8; 8];
        let mut k = 0;
        for &byte in a.iter().chain(b) {
            word[k] = byte;
            k += 1;
            if k == 8 {
                self.words[w].store(u64::from_le_bytes(word), Ordering::Relaxed);
                w += 1;
                k = 0;
            }
        }
        if k > 0 {
            word[k..].fill(0);
            self.words[w].store(u64::from_le_bytes(word), Ordering::Relaxed);
        }
        self.seq.store(s + 2, Ordering::Release);
        true
    }

    /// Copies the newest record into `r` if it is newer than `r.seq`; true when it was. Wait-free: it
    /// never waits for a writer (a real-time reader that spun on a writer it had preempted on the same CPU
    /// would wait for ever); a record being written at this instant is read by the next call (the writer
    /// rings the doorbell when done). No allocation when `r` came from [`Record::with_capacity`] of this
    /// slot's capacity.
    pub fn read_newer(&self, r: &mut Record) -> bool {
        for _ in 0..4 {
            let s0 = self.seq.load(Ordering::Acquire);
            if s0 & 1 == 1 || s0 == r.seq {
                return false;
            }
            let la = self.words[0].load(Ordering::Relaxed) as usize;
            let lb = self.words[1].load(Ordering::Relaxed) as usize;
            let n = la.saturating_add(lb);
            if n <= self.capacity() {
                r.buf.clear();
                let mut left = n;
                for w in &self.words[2..2 + n.div_ceil(8)] {
                    let bytes = w.load(Ordering::Relaxed).to_le_bytes();
                    let take = left.min(8);
                    r.buf.extend_from_slice(&bytes[..take]);
                    left -= take;
                }
            }
            fence(Ordering::Acquire);
            if self.seq.load(Ordering::Relaxed) == s0 && n <= self.capacity() {
                r.split = la;
                r.seq = s0;
                return true;
            }
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    #[test]
    fn a_slot_hands_over_the_newest_record_whole() {
        let s = Slot::new(64);
        let mut r = Record::with_capacity(64);
        assert!(!s.read_newer(&mut r));
        assert!(s.write(b"hello", b""));
        assert!(s.read_newer(&mut r));
        assert_eq!(r.payload(), b"hello");
        assert_eq!(r.attachment(), None);
        assert!(!s.read_newer(&mut r));
        assert!(s.write(b"pose", b"rotation!"));
        assert!(s.write(b"newer pose", b"R"));
        assert!(s.read_newer(&mut r));
        assert_eq!(r.payload(), b"newer pose");
        assert_eq!(r.attachment(), Some(&b"R"[..]));
        assert!(!s.write(&[0; 60], &[0; 5]));
        assert_eq!(s.refused(), 1);
        assert!(!s.read_newer(&mut r));
    }

    /// Two writers and a reader at full speed: every record read is one that was written, never a mix.
    #[test]
    fn a_slot_never_tears_a_record() {
        let s = Arc::new(Slot::new(256));
        let stop = Arc::new(AtomicBool::new(false));
        let writers: Vec<_> = (0..2u8)
            .map(|id| {
                let (s, stop) = (s.clone(), stop.clone());
                std::thread::spawn(move || {
                    let mut n = 0u32;
                    while !stop.load(Ordering::Relaxed) {
                        // A record of length 1..=200 filled with one byte value, its length in the tail.
                        let len = 1 + (n as usize * 7 + id as usize * 13) % 200;
                        let v = vec![(n % 251) as u8; len];
                        s.write(&v, &[id, len as u8]);
                        n = n.wrapping_add(1);
                        // Leave the reader a CPU on a small machine.
                        std::thread::yield_now();
                    }
                })
            })
            .collect();
        let mut r = Record::with_capacity(256);
        let mut reads = 0;
        let t0 = Instant::now();
        while reads < 5_000 && t0.elapsed() < Duration::from_secs(5) {
            if s.read_newer(&mut r) {
                let p = r.payload();
                let tail = r.attachment().expect("the tail");
                assert_eq!(tail.len(), 2);
                assert_eq!(p.len(), tail[1] as usize);
                assert!(p.iter().all(|&b| b == p[0]), "a torn record");
                reads += 1;
            }
        }
        stop.store(true, Ordering::Relaxed);
        for w in writers {
            w.join().unwrap();
        }
        assert!(reads > 100, "{reads} records read");
    }

    #[test]
    fn a_doorbell_wakes_its_reader() {
        let bell = Arc::new(Doorbell::default());
        bell.register();
        assert!(!bell.wait(Duration::from_millis(1)));
        let b = bell.clone();
        let t = std::thread::spawn(move || b.ring());
        assert!(bell.wait(Duration::from_secs(5)));
        t.join().unwrap();
    }

    #[test]
    fn deadlines_are_absolute() {
        let t0 = Instant::now();
        let late = wait_until(t0 + Duration::from_millis(2));
        assert!(Instant::now() >= t0 + Duration::from_millis(2));
        assert!(late < Duration::from_millis(50));
        assert_eq!(check(&RtArgs::default()), Ok(()));
        assert!(check(&RtArgs {
            rt_priority: 120,
            ..RtArgs::default()
        })
        .unwrap_err()
        .contains("--rt-priority"));
    }
}
