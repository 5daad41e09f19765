//! The diagnostics JSON the recorder node decodes (`serde_json::from_slice::<DiagnosticsMsg>` in
//! `nodes/record.rs`, on every message of `tspvc/<robot>/diagnostics`) against mutated and random input, and
//! what the node makes of a decoded one: the derived `tcp_desired` pose and `/tf` transform
//! (`pose_in_frame_json`, `frame_transform_json` of `p_d` and `q_d`). 100,000 seeded cases: mutations of
//! messages as the controller node writes them (`DiagnosticsMsg::write_json`; bytes flipped, deleted or
//! inserted, numbers replaced with out-of-range, negative, fractional or non-numeric values, keys removed,
//! duplicated or renamed, values swapped, deep nesting, bad escapes) and random bytes. Each decodes to a
//! message that round-trips and derives both messages, or to a serde_json error with its position, never a
//! panic (bounded: well under a second in release).
//!
//! The node's own decode step (`Recorder::derived`, private to the crate) is not reachable from here; this
//! target runs the same call on the same type (`tspvc_record::DiagnosticsMsg`) and the same derivation.

#[path = "../../controller/tests/common/text_fuzz.rs"]
mod text_fuzz;

use nalgebra::Vector3;
use std::borrow::Cow;
use text_fuzz::{fuzz_in, Outcome, Syntax, CASES};
use tspvc_controller::controller::Phase;
use tspvc_record::{
    frame_transform_json, pose_in_frame_json, DiagnosticsMsg, JsonTime, Stage, Xyz, Xyzw,
    FRAME_BASE, FRAME_TCP_DESIRED,
};

fn message(stage: Stage, phase: Phase, status: &'static str, bounds: bool) -> DiagnosticsMsg {
    DiagnosticsMsg {
        timestamp: JsonTime::from_ns(1_234_567_890_123),
        stage,
        phase,
        status: Cow::Borrowed(status),
        t: 0.25,
        s: 0.4,
        s_dot: 1.2,
        s_ddot: -3.5,
        gamma: 0.97,
        s_ddot_min: bounds.then_some(-120.0),
        s_ddot_max: bounds.then_some(80.5),
        s_ddot_cap: bounds.then_some(12.0),
        feasible: true,
        s_dot_r: 1.25,
        s_ddot_r: -3.0,
        p_d: Xyz::from(&Vector3::new(0.384, -0.2, 0.413)),
        q_d: Xyzw::from([0.9238795325112867, -0.3826834323650898, 0.0, 1e-17]),
        position_error: 1.5e-3,
        angle_error: 2e-2,
        torque_excess: 0.0,
    }
}

fn seeds() -> Vec<Vec<u8>> {
    let msgs = [
        message(Stage::Path, Phase::Path, "ok", true),
        message(Stage::Approach, Phase::Settling, "ok", false),
        message(
            Stage::Path,
            Phase::Done,
            "invalid measurement: dq[3]",
            false,
        ),
        message(Stage::Path, Phase::Settling, "singular", true),
    ];
    let mut out: Vec<Vec<u8>> = msgs
        .iter()
        .map(|m| {
            let mut buf = Vec::with_capacity(1024);
            m.write_json(&mut buf).unwrap();
            buf
        })
        .collect();
    // Pretty-printed, as another writer may send it.
    out.push(serde_json::to_vec_pretty(&msgs[0]).unwrap());
    out
}

/// Fragments inserted at a random place: keys of the message with odd values, nesting, escapes.
const FRAGMENTS: &[&str] = &[
    "\"stage\":\"idle\",",
    "\"phase\":\"Path\",",
    "\"phase\":1,",
    "\"status\":null,",
    "\"status\":\"\\ud800\",",
    "\"status\":\"\\u0000\",",
    "\"status\":\"\\x41\",",
    "\"p_d\":{\"x\":1,\"y\":2},",
    "\"q_d\":{\"x\":0,\"y\":0,\"z\":0,\"w\":0},",
    "\"q_d\":[0,0,0,1],",
    "\"timestamp\":{\"sec\":-1,\"nsec\":4294967295},",
    "\"timestamp\":{\"sec\":9223372036854775807,\"nsec\":999999999},",
    "\"extra\":[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[1]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]],",
    "\"s_ddot_min\":null,",
    "\"feasible\":0,",
    "\"t\":1e400,",
    "\"\":1,",
    "{",
    "}",
    "[",
    "]",
    ",",
    ":",
    "\"",
    "\\",
    "\u{feff}",
];

/// What the recorder node does with a payload of `diagnostics`: decode it, then derive the desired TCP's
/// pose and transform: accepted (decoded and derived), rejected with serde_json's error (counted
/// undecodable, recorded raw), or broken (what is wrong).
fn record(payload: &[u8]) -> Outcome {
    match derive(payload) {
        Ok(None) => Outcome::Accepted,
        Ok(Some(refused)) => Outcome::Rejected(refused),
        Err(why) => Outcome::Broken(why),
    }
}

/// `record`'s steps: `Ok(None)` decoded and derived, `Ok(Some(message))` refused by the decoder.
fn derive(payload: &[u8]) -> Result<Option<String>, String> {
    let d = match serde_json::from_slice::<DiagnosticsMsg>(payload) {
        Ok(d) => d,
        Err(e) => return Ok(Some(e.to_string())),
    };
    let floats = floats_of(&d);
    if let Some(v) = floats.iter().find(|v| !v.is_finite()) {
        return Err(format!("decoded a non-finite value {v}: {d:?}"));
    }
    // The node's derivation.
    let (p, q) = (Vector3::from(&d.p_d), d.q_d.to_array());
    let ns = 1_700_000_000_000_000_000;
    pose_in_frame_json(ns, FRAME_BASE, &p, q).map_err(|e| format!("pose: {e}"))?;
    frame_transform_json(ns, FRAME_BASE, FRAME_TCP_DESIRED, &p, q)
        .map_err(|e| format!("transform: {e}"))?;
    // What was decoded is what a writer of it sends: written again and decoded, the same message (each
    // number to within an ulp or two: serde_json's parser without its `float_roundtrip` feature is not
    // correctly rounded).
    let mut buf = Vec::new();
    d.write_json(&mut buf).map_err(|e| format!("write: {e}"))?;
    match serde_json::from_slice::<DiagnosticsMsg>(&buf) {
        Ok(back) if same(&back, &d) => Ok(None),
        other => Err(format!("does not round-trip: {d:?} -> {other:?}")),
    }
}

/// Every number of a message (the bounds that are null left out).
fn floats_of(d: &DiagnosticsMsg) -> Vec<f64> {
    let mut v = vec![
        d.t,
        d.s,
        d.s_dot,
        d.s_ddot,
        d.gamma,
        d.s_dot_r,
        d.s_ddot_r,
        d.position_error,
        d.angle_error,
        d.torque_excess,
        d.p_d.x,
        d.p_d.y,
        d.p_d.z,
        d.q_d.x,
        d.q_d.y,
        d.q_d.z,
        d.q_d.w,
    ];
    v.extend(
        [d.s_ddot_min, d.s_ddot_max, d.s_ddot_cap]
            .into_iter()
            .flatten(),
    );
    v
}

/// Within a few ulps (relative 1e-15, or 1e-300 near zero).
fn close(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-15 * a.abs().max(b.abs()) + 1e-300
}

/// The same message, the numbers within a few ulps.
fn same(a: &DiagnosticsMsg, b: &DiagnosticsMsg) -> bool {
    let bounds =
        |d: &DiagnosticsMsg| [d.s_ddot_min, d.s_ddot_max, d.s_ddot_cap].map(|x| x.is_some());
    let (fa, fb) = (floats_of(a), floats_of(b));
    a.timestamp == b.timestamp
        && a.stage == b.stage
        && a.phase == b.phase
        && a.status == b.status
        && a.feasible == b.feasible
        && bounds(a) == bounds(b)
        && fa.len() == fb.len()
        && fa.iter().zip(&fb).all(|(x, y)| close(*x, *y))
}

#[test]
fn the_diagnostics_json_survives_any_input() {
    let report = fuzz_in(
        Syntax::Json,
        "diagnostics",
        &seeds(),
        FRAGMENTS,
        CASES,
        81,
        &record,
    );
    assert!(
        report.accepted > CASES / 20 && report.rejected > CASES / 4,
        "{} decoded, {} refused",
        report.accepted,
        report.rejected
    );
}

fn accepted(text: &str) -> bool {
    matches!(record(text.as_bytes()), Outcome::Accepted)
}

fn refused(text: &str) -> bool {
    matches!(record(text.as_bytes()), Outcome::Rejected(_))
}

/// What the node takes as it comes, kept as named cases: unknown members are ignored; the timestamp's
/// `nsec` is not checked against 1e9 (the node stamps with its own clock); `q_d` is not checked to be a
/// unit quaternion (a zero quaternion reaches `/tf` as sent); a number beyond f64 and a non-finite spelling
/// are refused.
#[test]
fn what_the_decoder_takes_and_refuses() {
    let base = String::from_utf8(seeds()[0].clone()).unwrap();
    let with = |from: &str, to: &str| {
        assert!(base.contains(from), "{from}");
        base.replacen(from, to, 1)
    };
    let zero_q = with(
        "\"q_d\":{",
        "\"q_d\":{\"x\":0.0,\"y\":0.0,\"z\":0.0,\"w\":0.0},\"old\":{",
    );
    assert!(accepted(&zero_q));
    let d: DiagnosticsMsg = serde_json::from_str(&zero_q).unwrap();
    assert_eq!(d.q_d.to_array(), [0.0; 4]);
    let nsec = with("\"nsec\":", "\"nsec\":4294967295,\"was\":");
    assert!(accepted(&nsec));
    // The case that showed the parser's rounding: `w` written as 1e-97 reads back within an ulp of it
    // (9.999999999999999e-98 without serde_json's `float_roundtrip`).
    let tiny = with("\"w\":1e-17", "\"w\":1e-97");
    assert!(accepted(&tiny));
    let d: DiagnosticsMsg = serde_json::from_str(&tiny).unwrap();
    assert!(close(d.q_d.w, 1e-97), "{}", d.q_d.w);
    for bad in [
        with("\"t\":0.25", "\"t\":1e400"),
        with("\"t\":0.25", "\"t\":NaN"),
        with("\"t\":0.25", "\"t\":Infinity"),
        with("\"nsec\":", "\"nsec\":-1,\"was\":"),
        with("\"stage\":\"path\"", "\"stage\":\"idle\""),
        with("\"status\":\"ok\"", "\"status\":\"\\ud800\""),
        base.replacen("\"t\":0.25,", "\"t\":0.25,\"t\":0.5,", 1),
    ] {
        assert!(refused(&bad), "{bad}");
    }
}
