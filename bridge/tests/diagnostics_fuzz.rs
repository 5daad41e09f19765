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

use nalgebra::Vector3;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use std::borrow::Cow;
use std::cell::{Cell, RefCell};
use std::panic::{self, AssertUnwindSafe};
use tspvc_controller::controller::Phase;
use tspvc_record::{
    frame_transform_json, pose_in_frame_json, DiagnosticsMsg, JsonTime, Stage, Xyz, Xyzw,
    FRAME_BASE, FRAME_TCP_DESIRED,
};

const CASES: usize = 100_000;

thread_local! {
    static QUIET: Cell<bool> = const { Cell::new(false) };
    static LAST_PANIC: RefCell<Option<String>> = const { RefCell::new(None) };
}

/// `f` under `catch_unwind`, a panic turned into its message and place (not printed: the test names the
/// input instead).
fn guarded<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        let previous = panic::take_hook();
        panic::set_hook(Box::new(move |info| {
            if QUIET.with(Cell::get) {
                let msg = info
                    .payload()
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| info.payload().downcast_ref::<String>().cloned())
                    .unwrap_or_default();
                let at = info.location().map(|l| l.to_string()).unwrap_or_default();
                LAST_PANIC.with(|p| *p.borrow_mut() = Some(format!("{msg} at {at}")));
            } else {
                previous(info);
            }
        }));
    });
    QUIET.with(|q| q.set(true));
    let r = panic::catch_unwind(AssertUnwindSafe(f));
    QUIET.with(|q| q.set(false));
    r.map_err(|_| {
        LAST_PANIC
            .with(|p| p.borrow_mut().take())
            .unwrap_or_default()
    })
}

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

/// Values a number of the message is replaced with: beyond f64, i64 and u32, negative for the unsigned
/// `nsec`, fractions for the integers, the non-JSON spellings of non-finite floats, other types.
const NUMBERS: &[&str] = &[
    "1e400",
    "-1e400",
    "1e-400",
    "1.7976931348623157e308",
    "5e-324",
    "-0",
    "-0.0",
    "0",
    "4294967295",
    "4294967296",
    "-1",
    "9223372036854775807",
    "9223372036854775808",
    "-9223372036854775809",
    "18446744073709551616",
    "1.5",
    "1e3",
    "NaN",
    "Infinity",
    "-Infinity",
    "nan",
    "inf",
    "0x10",
    "01",
    "+1",
    ".5",
    "1.",
    "null",
    "true",
    "\"1.0\"",
    "[]",
    "{}",
    "[1,2]",
    "\"\"",
];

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

/// The byte ranges of the number tokens of a JSON text (outside strings).
fn numbers(t: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let (mut i, mut in_string) = (0, false);
    while i < t.len() {
        let c = t[i];
        if in_string {
            if c == b'\\' {
                i += 1;
            } else if c == b'"' {
                in_string = false;
            }
            i += 1;
            continue;
        }
        if c == b'"' {
            in_string = true;
            i += 1;
            continue;
        }
        if c.is_ascii_digit() || c == b'-' {
            let s = i;
            while i < t.len() && (t[i].is_ascii_digit() || b"-+.eE".contains(&t[i])) {
                i += 1;
            }
            out.push((s, i));
            continue;
        }
        i += 1;
    }
    out
}

/// The byte ranges of the `"key":value` members of a JSON text (a following comma included), at any depth.
fn members(t: &[u8]) -> Vec<(usize, usize, usize)> {
    // (start of the key, end of the key with its colon, end of the member)
    let mut out = Vec::new();
    for i in 0..t.len() {
        if t[i] != b'"' || (i > 0 && !matches!(t[i - 1], b'{' | b',' | b' ' | b'\n')) {
            continue;
        }
        let Some(close) = t[i + 1..]
            .iter()
            .position(|&c| c == b'"')
            .map(|p| i + 1 + p)
        else {
            continue;
        };
        let mut colon = close + 1;
        while colon < t.len() && t[colon] == b' ' {
            colon += 1;
        }
        if colon >= t.len() || t[colon] != b':' {
            continue;
        }
        let (mut j, mut depth, mut in_string) = (colon + 1, 0i32, false);
        while j < t.len() {
            let c = t[j];
            if in_string {
                if c == b'\\' {
                    j += 1;
                } else if c == b'"' {
                    in_string = false;
                }
            } else {
                match c {
                    b'"' => in_string = true,
                    b'{' | b'[' => depth += 1,
                    b'}' | b']' if depth == 0 => break,
                    b'}' | b']' => depth -= 1,
                    b',' if depth == 0 => break,
                    _ => {}
                }
            }
            j += 1;
        }
        let end = if j < t.len() && t[j] == b',' {
            j + 1
        } else {
            j
        };
        out.push((i, colon + 1, end.min(t.len())));
    }
    out
}

fn pick<T: Copy>(v: &[T], rng: &mut StdRng) -> Option<T> {
    (!v.is_empty()).then(|| v[rng.random_range(0..v.len())])
}

fn mutate_once(b: &mut Vec<u8>, rng: &mut StdRng) {
    let len = b.len();
    match rng.random_range(0..12) {
        0 => {
            for _ in 0..rng.random_range(1..6) {
                if len > 0 {
                    let i = rng.random_range(0..len);
                    b[i] ^= 1 << rng.random_range(0..8);
                }
            }
        }
        1 => {
            let i = rng.random_range(0..=len);
            let n = rng.random_range(0..16).min(len - i);
            b.drain(i..i + n);
        }
        2..=4 => {
            for _ in 0..rng.random_range(1..4) {
                if let Some((s, e)) = pick(&numbers(b), rng) {
                    b.splice(s..e, NUMBERS[rng.random_range(0..NUMBERS.len())].bytes());
                }
            }
        }
        5 => {
            // A member removed.
            if let Some((s, _, e)) = pick(&members(b), rng) {
                b.drain(s..e);
            }
        }
        6 => {
            // A member duplicated (serde's "duplicate field"), or put inside another object.
            let ms = members(b);
            if let (Some((s, _, e)), Some((at, _, _))) = (pick(&ms, rng), pick(&ms, rng)) {
                let mut m = b[s..e].to_vec();
                if !m.ends_with(b",") {
                    m.push(b',');
                }
                b.splice(at..at, m);
            }
        }
        7 => {
            // A value replaced by another member's value.
            let ms = members(b);
            if let (Some((_, k, e)), Some((_, k2, e2))) = (pick(&ms, rng), pick(&ms, rng)) {
                let strip = |x: &[u8]| x.strip_suffix(b",").unwrap_or(x).to_vec();
                let v = strip(&b[k2..e2]);
                let end = if b[k..e].ends_with(b",") { e - 1 } else { e };
                b.splice(k..end, v);
            }
        }
        8 => {
            // A key renamed as another key (a missing field and a duplicate, or an unknown field).
            let ms = members(b);
            if let (Some((s, k, _)), Some((s2, k2, _))) = (pick(&ms, rng), pick(&ms, rng)) {
                let key = b[s2..k2].to_vec();
                b.splice(s..k, key);
            }
        }
        9 => {
            let f = FRAGMENTS[rng.random_range(0..FRAGMENTS.len())];
            let at = if rng.random_bool(0.7) {
                // After the opening brace: a member of the message.
                b.iter().position(|&c| c == b'{').map_or(0, |p| p + 1)
            } else {
                rng.random_range(0..=len)
            };
            b.splice(at..at, f.bytes());
        }
        10 => {
            let n = rng.random_range(0..=len);
            b.truncate(n);
        }
        _ => {
            let i = rng.random_range(0..=len);
            let extra: Vec<u8> = (0..rng.random_range(1..16)).map(|_| rng.random()).collect();
            b.splice(i..i, extra);
        }
    }
}

fn mutate(base: &[u8], rng: &mut StdRng) -> Vec<u8> {
    if rng.random_range(0..40) == 0 {
        return (0..rng.random_range(0..300))
            .map(|_| rng.random())
            .collect();
    }
    let mut b = base.to_vec();
    let n = match rng.random_range(0..10) {
        0..=5 => 1,
        6..=8 => 2,
        _ => rng.random_range(3..8),
    };
    for _ in 0..n {
        mutate_once(&mut b, rng);
    }
    b
}

/// What the recorder node does with a payload of `diagnostics`: decode it, then derive the desired TCP's
/// pose and transform. `Ok(true)`: decoded and derived; `Ok(false)`: refused with a serde_json error with a
/// message (counted undecodable, recorded raw); `Err`: what is wrong.
fn record(payload: &[u8]) -> Result<bool, String> {
    let d = match serde_json::from_slice::<DiagnosticsMsg>(payload) {
        Ok(d) => d,
        Err(e) => {
            let m = e.to_string();
            return if m.trim().len() > 8 {
                Ok(false)
            } else {
                Err(format!("an error that says nothing: {m:?}"))
            };
        }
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
        Ok(back) if same(&back, &d) => Ok(true),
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
    let seeds = seeds();
    for s in &seeds {
        assert_eq!(record(s), Ok(true), "{}", String::from_utf8_lossy(s));
    }
    let mut rng = StdRng::seed_from_u64(81);
    let (mut ok, mut err) = (0usize, 0usize);
    let start = std::time::Instant::now();
    for case in 0..CASES {
        let m = mutate(&seeds[case % seeds.len()], &mut rng);
        match guarded(|| record(&m)) {
            Ok(Ok(true)) => ok += 1,
            Ok(Ok(false)) => err += 1,
            Ok(Err(why)) => panic!(
                "case {case}: {why}\ninput: {:?}",
                String::from_utf8_lossy(&m)
            ),
            Err(p) => panic!(
                "case {case}: panicked: {p}\ninput: {:?}",
                String::from_utf8_lossy(&m)
            ),
        }
    }
    println!(
        "diagnostics: {CASES} cases, {ok} decoded, {err} refused, {:.2} s",
        start.elapsed().as_secs_f64()
    );
    assert!(
        ok > CASES / 20 && err > CASES / 4,
        "{ok} decoded, {err} refused"
    );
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
    assert_eq!(record(zero_q.as_bytes()), Ok(true));
    let d: DiagnosticsMsg = serde_json::from_str(&zero_q).unwrap();
    assert_eq!(d.q_d.to_array(), [0.0; 4]);
    let nsec = with("\"nsec\":", "\"nsec\":4294967295,\"was\":");
    assert_eq!(record(nsec.as_bytes()), Ok(true));
    // The case that showed the parser's rounding: `w` written as 1e-97 reads back within an ulp of it
    // (9.999999999999999e-98 without serde_json's `float_roundtrip`).
    let tiny = with("\"w\":1e-17", "\"w\":1e-97");
    assert_eq!(record(tiny.as_bytes()), Ok(true));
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
        assert_eq!(record(bad.as_bytes()), Ok(false), "{bad}");
    }
}
