//! Realtime: work longer than a tick on the 1 kHz thread (the replanning after the load identification,
//! about 10 ms) while a helper thread answers each new state with the last torque, stamped with that state.
//! Without it the plant — a robot — counts every state of those milliseconds as a missed command and
//! stops after 20 in a row. The arm is at rest at that point (the settle phase): holding the torque that
//! holds it is what the robot itself does for a missed command, only on time.

use super::inputs::{Kind, StateSlots, STATE_SLOT_BYTES};
use super::outputs::{Encoder, Publishers};
use crate::msgs::Joints7;
use crate::rt::{self, Record, RtArgs};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;
use tspvc_controller::model::Vector7;

/// How often the helper looks for a new state.
const POLL: Duration = Duration::from_micros(50);

/// Runs `work` here while a helper holds `tau` on every new joint state of `slots`; returns what `work`
/// returned and how many states the helper answered.
pub fn hold_while<R>(
    slots: &StateSlots,
    out: &Publishers,
    names: &[String],
    tau: Vector7,
    last_stamp: Option<i64>,
    rt_args: &RtArgs,
    work: impl FnOnce() -> R,
) -> (R, u64) {
    let done = AtomicBool::new(false);
    std::thread::scope(|sc| {
        let helper = sc.spawn(|| {
            rt::enter_helper(rt_args);
            let mut enc = Encoder::new(names.to_vec());
            let mut rec = Record::with_capacity(STATE_SLOT_BYTES);
            let mut last = last_stamp;
            let mut answered = 0u64;
            while !done.load(Ordering::Acquire) {
                if slots.read_newer(Kind::Joint, &mut rec) {
                    if let Ok(js) = Joints7::decode(rec.payload(), names) {
                        let stamp = js.stamp.ns();
                        if last.map_or(true, |l| stamp > l) {
                            enc.command(stamp, &tau);
                            if out.send(&enc).is_ok() {
                                answered += 1;
                            }
                            last = Some(stamp);
                        }
                    }
                }
                std::thread::sleep(POLL);
            }
            answered
        });
        let r = work();
        done.store(true, Ordering::Release);
        (r, helper.join().unwrap_or(0))
    })
}
