//! The mutation engine of the text fuzz targets (`controller/tests/parsers_fuzz.rs`,
//! `plant-sim/tests/run_setup_fuzz.rs`, `fmu/tests/config_fuzz.rs` on TOML, `bridge/tests/diagnostics_fuzz.rs`
//! on JSON; each includes this file): a seeded loop over mutations of valid texts (bytes flipped, deleted or
//! inserted, lines or members duplicated, removed or swapped, numbers replaced with NaN, ±inf, 1e308, -0,
//! huge integers or values of another type, keys removed or renamed, values swapped, fragments of the
//! target's own schema inserted) and random input. Each case runs under `catch_unwind`: a panic, an accepted
//! text whose result breaks the target's invariants, or a rejection whose message says nothing fails the
//! target, naming the input (all such cases are gathered first, the first few of each kind shown).

#![allow(dead_code)]

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use std::cell::{Cell, RefCell};
use std::collections::BTreeMap;
use std::panic::{self, AssertUnwindSafe};
use std::sync::Once;
use std::time::{Duration, Instant};

/// Cases per target.
pub const CASES: usize = 100_000;

/// What a target made of one input.
#[derive(Debug)]
pub enum Outcome {
    /// Accepted, and the result holds the target's invariants.
    Accepted,
    /// Refused with this message (the error's `Display`).
    Rejected(String),
    /// Accepted with a result that breaks an invariant, or refused with an error that does not say what is
    /// wrong: what is wrong with it.
    Broken(String),
}

/// The counts of one target's run.
#[derive(Debug)]
pub struct Report {
    pub cases: usize,
    pub accepted: usize,
    pub rejected: usize,
    pub elapsed: Duration,
    /// The rejections' messages with their numbers replaced by `#`, and how often each occurred.
    pub shapes: BTreeMap<String, usize>,
}

/// Values a number of the text is replaced with: non-finite, extreme and signed-zero floats, integers at and
/// beyond i64's range, other TOML number forms, and values of other types.
pub const NUMBERS: &[&str] = &[
    "nan",
    "+nan",
    "-nan",
    "inf",
    "+inf",
    "-inf",
    "1e308",
    "-1e308",
    "1.7976931348623157e308",
    "1e309",
    "-1e309",
    "-0",
    "-0.0",
    "+0.0",
    "0",
    "0.0",
    "5e-324",
    "1e-320",
    "1e-9",
    "-1e-9",
    "9223372036854775807",
    "-9223372036854775808",
    "9223372036854775808",
    "18446744073709551615",
    "99999999999999999999999999",
    "4294967296",
    "4294967295",
    "65536",
    "256",
    "255",
    "-1",
    "1",
    "2",
    "3",
    "7",
    "1e100",
    "-1e100",
    "1e6",
    "0x7fffffff",
    "0o777",
    "0b1",
    "1_000",
    "3.141592653589793",
    "-3.141592653589793",
    "\"1.0\"",
    "\"\"",
    "true",
    "[]",
    "{}",
    "[1.0, 2.0]",
    "[nan, inf, -inf]",
    "1979-05-27T07:32:00Z",
];

/// Fragments every TOML target gets inserted: table headers and lines that break the syntax or a table.
const GENERIC_FRAGMENTS: &[&str] = &[
    "[[joint]]",
    "[a]",
    "[a.b]",
    "[]",
    "[[",
    "x = 1",
    "= 1",
    "x =",
    "x = \"\"\"",
    "x = '''",
    "\"\" = 1",
    "'k' = 2",
    "a.b.c = 1",
    "x = { a = 1, a = 2 }",
    "x = [1, \"a\", { b = 1 }]",
    "x = [[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[1]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]",
    "x = \"\\u0000\"",
    "x = \"\\uD800\"",
    "#",
    "\u{feff}",
    "\r",
    "\t",
];

/// Characters random insertions and random texts are made of: TOML's syntax, digits, letters, controls and
/// a few multi-byte characters.
const CHARS: &[char] = &[
    '[', ']', '{', '}', '=', '"', '\'', ',', '.', '#', '\n', ' ', '\t', '\r', '-', '+', '_', '0',
    '1', '9', 'e', 'E', 'a', 'z', 'x', 'i', 'n', 'f', 't', 'r', 'u', '\\', '\0', '\u{7f}', 'é',
    'π', '\u{2028}', '\u{feff}', '🦀',
];

thread_local! {
    static QUIET: Cell<bool> = const { Cell::new(false) };
    static LAST_PANIC: RefCell<Option<String>> = const { RefCell::new(None) };
}

static HOOK: Once = Once::new();

/// A panic hook that, on a thread running a fuzz case, records the panic's message and place instead of
/// printing it (other threads, the other tests', print as before).
fn install_hook() {
    HOOK.call_once(|| {
        let previous = panic::take_hook();
        panic::set_hook(Box::new(move |info| {
            if QUIET.with(Cell::get) {
                let msg = info
                    .payload()
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| info.payload().downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "(no message)".into());
                let at = info
                    .location()
                    .map(|l| format!("{}:{}", l.file(), l.line()))
                    .unwrap_or_default();
                LAST_PANIC.with(|p| *p.borrow_mut() = Some(format!("{msg} at {at}")));
            } else {
                previous(info);
            }
        }));
    });
}

/// Runs `f` on `input`, a panic turned into `Err(message and place)`.
pub fn guarded<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    install_hook();
    QUIET.with(|q| q.set(true));
    let r = panic::catch_unwind(AssertUnwindSafe(f));
    QUIET.with(|q| q.set(false));
    r.map_err(|_| {
        LAST_PANIC
            .with(|p| p.borrow_mut().take())
            .unwrap_or_else(|| "(panic without a message)".into())
    })
}

/// The language of a target's texts: what its tokenizers take as a number and as a `key = value` member,
/// which numbers replace a number, and how a fragment and random input are inserted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Syntax {
    /// TOML files: mutated as text, parsed in their lossy UTF-8 form (what `read_to_string` lets through).
    Toml,
    /// JSON messages: mutated as bytes, random bytes included (a payload is not checked for UTF-8 first).
    Json,
}

/// A member of a text: the key's bytes (with JSON's colon), the value's, and the end of the member (a
/// following separator included).
#[derive(Clone, Copy, Debug)]
struct Member {
    key: (usize, usize),
    value: (usize, usize),
    end: usize,
}

impl Syntax {
    fn numbers(self) -> &'static [&'static str] {
        match self {
            Syntax::Toml => NUMBERS,
            Syntax::Json => JSON_NUMBERS,
        }
    }

    /// The byte ranges of the number tokens of `t` (outside strings and comments, roughly: a token that
    /// starts with a digit, or a minus (TOML: a sign) followed by a digit, and is not part of a word).
    fn number_tokens(self, t: &[u8]) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        let mut i = 0;
        while i < t.len() {
            let c = t[i];
            match (self, c) {
                (_, b'"') => {
                    i = string_end(self, t, i);
                    continue;
                }
                (Syntax::Toml, b'#') => {
                    i = t[i..]
                        .iter()
                        .position(|&c| c == b'\n')
                        .map_or(t.len(), |p| i + p);
                    continue;
                }
                _ => {}
            }
            let signs: &[u8] = if self == Syntax::Toml { b"-+" } else { b"-" };
            let starts = c.is_ascii_digit()
                || (signs.contains(&c) && t.get(i + 1).is_some_and(u8::is_ascii_digit));
            let after_word = i > 0 && (t[i - 1].is_ascii_alphanumeric() || t[i - 1] == b'_');
            if starts && !after_word {
                let s = i;
                i += 1;
                while i < t.len()
                    && (t[i].is_ascii_alphanumeric() || matches!(t[i], b'.' | b'_' | b'+' | b'-'))
                {
                    i += 1;
                }
                out.push((s, i));
                continue;
            }
            i += 1;
        }
        out
    }

    /// The members of `t`: TOML's `key = value` entries (top-level lines and entries of inline tables),
    /// JSON's `"key":value` members at any depth.
    fn members(self, t: &[u8]) -> Vec<Member> {
        let mut out = Vec::new();
        for i in 0..t.len() {
            let key = match self {
                Syntax::Toml => toml_key(t, i),
                Syntax::Json => json_key(t, i),
            };
            let Some((ks, ke, vs)) = key else { continue };
            // The value: up to a separator or a closing bracket at depth 0.
            let (mut j, mut depth) = (vs, 0i32);
            while j < t.len() {
                let c = t[j];
                match c {
                    b'"' => {
                        j = string_end(self, t, j);
                        continue;
                    }
                    b'[' | b'{' => depth += 1,
                    b']' | b'}' if depth > 0 => depth -= 1,
                    b',' | b']' | b'}' if depth == 0 => break,
                    b'\n' | b'#' if depth == 0 && self == Syntax::Toml => break,
                    _ => {}
                }
                j += 1;
            }
            let mut end = j;
            if end < t.len() && t[end] == b',' {
                end += 1;
                while self == Syntax::Toml && end < t.len() && t[end] == b' ' {
                    end += 1;
                }
            }
            out.push(Member {
                key: (ks, ke),
                value: (vs, j),
                end,
            });
        }
        out
    }
}

/// The index after the string that opens at `t[i]` (a TOML basic string ends at its line's end too).
fn string_end(syntax: Syntax, t: &[u8], i: usize) -> usize {
    let mut j = i + 1;
    while j < t.len() {
        match t[j] {
            b'\\' if syntax == Syntax::Json => j += 1,
            b'"' => return j + 1,
            b'\n' if syntax == Syntax::Toml => return j,
            _ => {}
        }
        j += 1;
    }
    t.len()
}

/// At `t[i] == '='` after a space: the key (the word before " =") and where its value starts.
fn toml_key(t: &[u8], i: usize) -> Option<(usize, usize, usize)> {
    if !(i >= 2 && i + 2 < t.len() && t[i] == b'=' && t[i - 1] == b' ') {
        return None;
    }
    let mut ks = i - 1;
    while ks > 0 && t[ks - 1] == b' ' {
        ks -= 1;
    }
    let ke = ks;
    while ks > 0 && (t[ks - 1].is_ascii_alphanumeric() || t[ks - 1] == b'_') {
        ks -= 1;
    }
    // The value's range starts after the `=`: renaming keeps " = ", a value swap swaps what follows it.
    (ks < ke).then_some((ks, ke, i + 1))
}

/// At a `"` that opens a member (after `{`, `,` or white space) and is followed by `:`: the key with its
/// colon, and where the value starts.
fn json_key(t: &[u8], i: usize) -> Option<(usize, usize, usize)> {
    if t[i] != b'"' || (i > 0 && !matches!(t[i - 1], b'{' | b',' | b' ' | b'\n')) {
        return None;
    }
    let close = i + 1 + t[i + 1..].iter().position(|&c| c == b'"')?;
    let colon = close + 1 + t[close + 1..].iter().take_while(|&&c| c == b' ').count();
    (colon < t.len() && t[colon] == b':').then_some((i, colon + 1, colon + 1))
}

/// Values a number of a JSON message is replaced with: beyond f64, i64 and u32, negative for an unsigned
/// field, fractions for the integers, the non-JSON spellings of non-finite floats, other types.
const JSON_NUMBERS: &[&str] = &[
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

/// The byte ranges of the lines of `t` (each with its newline).
fn lines(t: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut s = 0;
    for (i, &c) in t.iter().enumerate() {
        if c == b'\n' {
            out.push((s, i + 1));
            s = i + 1;
        }
    }
    if s < t.len() {
        out.push((s, t.len()));
    }
    out
}

fn pick<T: Copy>(v: &[T], rng: &mut StdRng) -> Option<T> {
    (!v.is_empty()).then(|| v[rng.random_range(0..v.len())])
}

/// Random input: TOML's syntax characters (as UTF-8), or any bytes for JSON.
fn random_input(syntax: Syntax, rng: &mut StdRng, n: usize) -> Vec<u8> {
    match syntax {
        Syntax::Toml => (0..n)
            .map(|_| CHARS[rng.random_range(0..CHARS.len())])
            .collect::<String>()
            .into_bytes(),
        Syntax::Json => (0..n).map(|_| rng.random()).collect(),
    }
}

/// One mutation of `b` in place; `fragments` are pieces of the target's schema to insert.
fn mutate_once(syntax: Syntax, b: &mut Vec<u8>, rng: &mut StdRng, fragments: &[&str]) {
    let len = b.len();
    match rng.random_range(0..16) {
        0 => {
            // Bits flipped.
            for _ in 0..rng.random_range(1..6) {
                if len > 0 {
                    let i = rng.random_range(0..len);
                    b[i] ^= 1 << rng.random_range(0..8);
                }
            }
        }
        1 => {
            // A range deleted.
            let i = rng.random_range(0..=len);
            let n = rng.random_range(0..24).min(len - i);
            b.drain(i..i + n);
        }
        2 if syntax == Syntax::Json => {
            // A member duplicated (serde's "duplicate field"), or put inside another object.
            let ms = syntax.members(b);
            if let (Some(m), Some(at)) = (pick(&ms, rng), pick(&ms, rng)) {
                let mut text = b[m.key.0..m.end].to_vec();
                if !text.ends_with(b",") {
                    text.push(b',');
                }
                b.splice(at.key.0..at.key.0, text);
            }
        }
        2 => {
            // A line duplicated, in place or elsewhere.
            let ls = lines(b);
            if let (Some((s, e)), Some((at, _))) = (pick(&ls, rng), pick(&ls, rng)) {
                let line = b[s..e].to_vec();
                let at = if rng.random_bool(0.5) { e } else { at };
                b.splice(at..at, line);
            }
        }
        3 => {
            // A line removed.
            if let Some((s, e)) = pick(&lines(b), rng) {
                b.drain(s..e);
            }
        }
        4..=6 => {
            // Numbers replaced.
            let values = syntax.numbers();
            for _ in 0..rng.random_range(1..4) {
                if let Some((s, e)) = pick(&syntax.number_tokens(b), rng) {
                    let v = values[rng.random_range(0..values.len())];
                    b.splice(s..e, v.bytes());
                }
            }
        }
        7..=8 => {
            // A key removed (with its value).
            if let Some(m) = pick(&syntax.members(b), rng) {
                b.drain(m.key.0..m.end);
            }
        }
        9 => {
            // A key renamed as another key of the text (a duplicate, or a key of another table).
            let ms = syntax.members(b);
            if let (Some(m), Some(other)) = (pick(&ms, rng), pick(&ms, rng)) {
                let name = b[other.key.0..other.key.1].to_vec();
                b.splice(m.key.0..m.key.1, name);
            }
        }
        10 => {
            // Two lines swapped.
            let ls = lines(b);
            if let (Some(a), Some(c)) = (pick(&ls, rng), pick(&ls, rng)) {
                let (a, c) = if a.0 <= c.0 { (a, c) } else { (c, a) };
                if a.1 <= c.0 {
                    let (la, lc) = (b[a.0..a.1].to_vec(), b[c.0..c.1].to_vec());
                    b.splice(c.0..c.1, la);
                    b.splice(a.0..a.1, lc);
                }
            }
        }
        11 => {
            // Truncated.
            let n = rng.random_range(0..=len);
            b.truncate(n);
        }
        12..=13 => {
            // A fragment of the schema (or, for TOML, a generic one) inserted: TOML as a line, JSON mostly
            // as a member of the outermost object.
            let generic = if syntax == Syntax::Toml {
                GENERIC_FRAGMENTS
            } else {
                &[]
            };
            let all = fragments.len() + generic.len();
            let k = rng.random_range(0..all.max(1));
            let f = match fragments.get(k) {
                Some(f) => *f,
                None if generic.is_empty() => return,
                None => generic[(k - fragments.len()) % generic.len()],
            };
            let mut ins = f.as_bytes().to_vec();
            let at = match syntax {
                Syntax::Toml => {
                    ins.push(b'\n');
                    pick(&lines(b), rng).map_or(0, |(s, _)| s)
                }
                Syntax::Json if rng.random_bool(0.7) => {
                    b.iter().position(|&c| c == b'{').map_or(0, |p| p + 1)
                }
                Syntax::Json => rng.random_range(0..=len),
            };
            b.splice(at..at, ins);
        }
        14 => {
            // Random input inserted.
            let i = rng.random_range(0..=len);
            let n = rng.random_range(1..12);
            b.splice(i..i, random_input(syntax, rng, n));
        }
        _ => {
            // A value replaced by another value of the text.
            let ms = syntax.members(b);
            if let (Some(m), Some(other)) = (pick(&ms, rng), pick(&ms, rng)) {
                let v = b[other.value.0..other.value.1].to_vec();
                b.splice(m.value.0..m.value.1, v);
            }
        }
    }
}

/// A mutation of `base` (one to several mutations stacked), or now and then random input.
pub fn mutate_bytes(syntax: Syntax, base: &[u8], rng: &mut StdRng, fragments: &[&str]) -> Vec<u8> {
    if rng.random_range(0..40) == 0 {
        let n = rng.random_range(0..200);
        return random_input(syntax, rng, n);
    }
    let mut b = base.to_vec();
    let n = match rng.random_range(0..10) {
        0..=5 => 1,
        6..=8 => 2,
        _ => rng.random_range(3..8),
    };
    for _ in 0..n {
        mutate_once(syntax, &mut b, rng, fragments);
    }
    b
}

/// A mutation of the TOML text `base`, in the lossy UTF-8 form a parser sees: a file that is not UTF-8 is
/// refused by the reader (`read_to_string`) before any parser sees it.
pub fn mutate(base: &str, rng: &mut StdRng, fragments: &[&str]) -> String {
    lossy(mutate_bytes(Syntax::Toml, base.as_bytes(), rng, fragments))
}

fn lossy(b: Vec<u8>) -> String {
    match String::from_utf8(b) {
        Ok(s) => s,
        Err(e) => String::from_utf8_lossy(e.as_bytes()).into_owned(),
    }
}

/// The message with its numbers and quoted parts replaced, to group the rejections by kind.
fn shape(msg: &str) -> String {
    let mut out = String::new();
    let mut last_hash = false;
    for c in msg.chars() {
        if c.is_ascii_digit() {
            if !last_hash {
                out.push('#');
            }
            last_hash = true;
        } else {
            last_hash = false;
            out.push(c);
        }
    }
    out.chars().take(160).collect()
}

/// Runs `run` on `cases` mutations of the `seeds` (drawn in turn) with the rng seeded by `seed`: every case
/// must be accepted or rejected with a message (more than 8 characters) — never a panic, never a broken
/// outcome. Both outcomes must occur (the mutations reach past the parser's first check). Prints the counts
/// and the time; with `FUZZ_SHAPES=1` also the kinds of rejection message.
pub fn fuzz(
    name: &str,
    seeds: &[String],
    fragments: &[&str],
    cases: usize,
    seed: u64,
    run: &dyn Fn(&str) -> Outcome,
) -> Report {
    let seeds: Vec<Vec<u8>> = seeds.iter().map(|s| s.clone().into_bytes()).collect();
    let run_lossy = |b: &[u8]| run(&String::from_utf8_lossy(b));
    fuzz_in(
        Syntax::Toml,
        name,
        &seeds,
        fragments,
        cases,
        seed,
        &run_lossy,
    )
}

/// [`fuzz`] for any syntax, on bytes.
pub fn fuzz_in(
    syntax: Syntax,
    name: &str,
    seeds: &[Vec<u8>],
    fragments: &[&str],
    cases: usize,
    seed: u64,
    run: &dyn Fn(&[u8]) -> Outcome,
) -> Report {
    for (k, s) in seeds.iter().enumerate() {
        match guarded(|| run(s)) {
            Ok(Outcome::Accepted) => {}
            other => panic!(
                "{name}: seed {k} is not accepted: {other:?}\n{}",
                String::from_utf8_lossy(s)
            ),
        }
    }
    let mut rng = StdRng::seed_from_u64(seed);
    let mut failures: Vec<(usize, String, Vec<u8>)> = Vec::new();
    let mut failure_count = 0usize;
    let mut report = Report {
        cases,
        accepted: 0,
        rejected: 0,
        elapsed: Duration::ZERO,
        shapes: BTreeMap::new(),
    };
    let start = Instant::now();
    for case in 0..cases {
        let base = &seeds[case % seeds.len()];
        let input = mutate_bytes(syntax, base, &mut rng, fragments);
        let what = match guarded(|| run(&input)) {
            Ok(Outcome::Accepted) => {
                report.accepted += 1;
                continue;
            }
            Ok(Outcome::Rejected(msg)) => {
                if msg.trim().chars().count() > 8 {
                    report.rejected += 1;
                    *report.shapes.entry(shape(&msg)).or_default() += 1;
                    continue;
                }
                format!("a rejection that says nothing: {msg:?}")
            }
            Ok(Outcome::Broken(why)) => why,
            Err(panic) => format!("panicked: {panic}"),
        };
        failure_count += 1;
        // The first case of each kind (the message up to its first digit), at most 8.
        let kind = shape(&what);
        if failures.len() < 8 && !failures.iter().any(|(_, w, _)| shape(w) == kind) {
            failures.push((case, what, input));
        }
    }
    report.elapsed = start.elapsed();
    println!(
        "{name}: {cases} cases, {} accepted, {} rejected, {} failed, {:.2} s",
        report.accepted,
        report.rejected,
        failure_count,
        report.elapsed.as_secs_f64()
    );
    if std::env::var_os("FUZZ_SHAPES").is_some() {
        for (s, n) in &report.shapes {
            println!("  {n:7} {s}");
        }
    }
    if !failures.is_empty() {
        let mut msg =
            format!("{name}: {failure_count} of {cases} cases failed; the first of each kind:\n");
        for (case, what, input) in &failures {
            msg.push_str(&format!(
                "\n--- case {case} (seed {seed}): {what}\n--- input:\n{:?}\n",
                String::from_utf8_lossy(input)
            ));
        }
        panic!("{msg}");
    }
    assert!(
        report.accepted > 0 && report.rejected > cases / 10,
        "{name}: {} accepted, {} rejected: the mutations do not reach both outcomes",
        report.accepted,
        report.rejected
    );
    report
}
