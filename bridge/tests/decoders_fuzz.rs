//! The CDR decoders of the bridge's messages and the plant's reset request against mutated and random
//! input: 100,000 cases per decoder (seeded), each decoded to a message or to a named error, never a panic.
//! The mutations: bytes flipped, truncated or appended, length fields overwritten with large or
//! off-by-one values, whole random buffers (issue 14's decoder robustness; bounded: well under a second each in
//! release).

use rand::{RngExt, SeedableRng};
use tspvc_bridge::cdr::CdrWriter;
use tspvc_bridge::msgs::{
    decode_pose, decode_twist, JointState, Joints7, PoseStamped, Time, TwistStamped,
};
use tspvc_bridge::nodes::plant::core::parse_reset;
use tspvc_controller::model::{Model, NJ};

const CASES: usize = 100_000;

fn mutate(base: &[u8], rng: &mut rand::rngs::StdRng) -> Vec<u8> {
    let mut b = base.to_vec();
    match rng.random_range(0..7) {
        0 => {
            let n = rng.random_range(0..=b.len());
            b.truncate(n);
        }
        1 => {
            for _ in 0..rng.random_range(1..8) {
                let i = rng.random_range(0..b.len().max(1));
                if let Some(x) = b.get_mut(i) {
                    *x ^= 1 << rng.random_range(0..8);
                }
            }
        }
        2 => {
            // A 4-byte field (a length or a count, aligned) set to a large, zero or off-by-one value.
            let at = 4 * rng.random_range(0..(b.len() / 4).max(1));
            let v: u32 = [0, 1, 7, 8, 0xffff_ffff, 0x7fff_ffff, 1 << 20][rng.random_range(0..7)];
            if at + 4 <= b.len() {
                b[at..at + 4].copy_from_slice(&v.to_le_bytes());
            }
        }
        3 => {
            let extra: Vec<u8> = (0..rng.random_range(1..64)).map(|_| rng.random()).collect();
            b.extend(extra);
        }
        4 => {
            // A float set to NaN or ±inf.
            let at = 8 * rng.random_range(0..(b.len() / 8).max(1));
            let v = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e308][rng.random_range(0..4)];
            if at + 8 <= b.len() {
                b[at..at + 8].copy_from_slice(&v.to_le_bytes());
            }
        }
        5 => {
            b = (0..rng.random_range(0..256))
                .map(|_| rng.random())
                .collect();
        }
        _ => {
            let i = rng.random_range(0..b.len().max(1));
            let n = rng.random_range(0..16).min(b.len().saturating_sub(i));
            b.drain(i..i + n);
        }
    }
    b
}

/// Runs `decode` on CASES mutations of `base`; every error must say what it is. Returns (ok, err).
fn fuzz<T, E: std::fmt::Display>(
    base: &[u8],
    seed: u64,
    decode: impl Fn(&[u8]) -> Result<T, E>,
) -> (usize, usize) {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let (mut ok, mut err) = (0, 0);
    assert!(decode(base).is_ok(), "the unmutated message decodes");
    for _ in 0..CASES {
        let m = mutate(base, &mut rng);
        match decode(&m) {
            Ok(_) => ok += 1,
            Err(e) => {
                let e = e.to_string();
                assert!(e.len() > 8, "an error that says nothing: {e:?} for {m:?}");
                err += 1;
            }
        }
    }
    // Both outcomes occur: the mutations reach past the header.
    assert!(ok > 0 && err > CASES / 4, "{ok} decoded, {err} refused");
    (ok, err)
}

fn names() -> Vec<String> {
    Model::panda().joint_names()
}

fn joint_state() -> Vec<u8> {
    JointState {
        header: Default::default(),
        name: names(),
        position: vec![0.1; NJ],
        velocity: vec![0.0; NJ],
        effort: vec![1.0; NJ],
    }
    .encode()
}

#[test]
fn joint_state_decoders_survive_any_input() {
    let base = joint_state();
    fuzz(&base, 1, JointState::decode);
    let n = names();
    fuzz(&base, 2, |b| Joints7::decode(b, &n));
}

#[test]
fn pose_and_twist_decoders_survive_any_input() {
    let pose = PoseStamped {
        header: Default::default(),
        position: [0.3, 0.0, 0.5],
        orientation: [1.0, 0.0, 0.0, 0.0],
    }
    .encode();
    fuzz(&pose, 3, PoseStamped::decode);
    fuzz(&pose, 4, decode_pose);
    let twist = TwistStamped {
        header: Default::default(),
        linear: [0.1, 0.0, 0.0],
        angular: [0.0, 0.0, 0.2],
    }
    .encode();
    fuzz(&twist, 5, TwistStamped::decode);
    fuzz(&twist, 6, decode_twist);
}

#[test]
fn the_reset_request_survives_any_input() {
    let model = Model::panda();
    let n = names();
    let mut w = CdrWriter::new();
    let req = Joints7 {
        stamp: Time::default(),
        position: Some(model.ready.into()),
        velocity: None,
        effort: None,
    };
    req.encode_into(&mut w, "", &n);
    let base = w.bytes().to_vec();
    fuzz(&base, 7, |b| parse_reset(b, &model, &n));
}
