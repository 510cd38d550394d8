//! The fuzz driver shared by every fuzz test of the workspace (issue 10): a seeded mutator of
//! valid files, a loop that feeds the mutations to a parser and catches panics, and a counting
//! global allocator (`tracking-allocator`'s hook: the workspace forbids unsafe code) that fails
//! a case whose largest single allocation is larger than the input justifies.
//!
//! stereo-cv's `tests/fuzz_parsers.rs` includes it as `mod fuzz;`; a tool crate's fuzz test
//! includes it with `#[path = "../../stereo-cv/tests/fuzz/mod.rs"] mod fuzz;` (a test binary
//! has one global allocator, and this module declares it, so include it once per binary).
//!
//! Environment: `FUZZ_CASES` (default 1000) cases per target, or `FUZZ_SECONDS` (cases until
//! that many seconds have passed, overriding `FUZZ_CASES`); `FUZZ_SEED` (default 10).
//!
//! The allocator counts Rust allocations only (C++ code behind OpenCV allocates with its own
//! `new`); every parser fuzzed here is Rust.

#![allow(dead_code)] // each including binary uses its own subset
#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

use std::alloc::System;
use std::cell::Cell;
use std::io::Write as _;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, Once};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tracking_allocator::{AllocationGroupId, AllocationRegistry, AllocationTracker, Allocator};

/// The fixed part of the allocation bound: a parse may make one allocation of up to
/// `ALLOC_BOUND_FIXED_BYTES + ALLOC_BOUND_PER_INPUT_BYTE * input_len` bytes. The legitimate
/// inputs fuzzed here (at most a few kB) make allocations of a few kB at most, so the bound
/// leaves a margin of four orders of magnitude while refusing any size taken on trust from a
/// header or a count in the file (a 65536x65536 PFM would need 16 GiB).
pub const ALLOC_BOUND_FIXED_BYTES: usize = 64 << 20;
/// The part of the allocation bound proportional to the input's size (all files of a case).
pub const ALLOC_BOUND_PER_INPUT_BYTE: usize = 64;

/// The largest allocation a parse of `input_len` bytes may make.
pub fn alloc_bound(input_len: usize) -> usize {
    ALLOC_BOUND_FIXED_BYTES.saturating_add(ALLOC_BOUND_PER_INPUT_BYTE.saturating_mul(input_len))
}

thread_local! {
    static RECORDING: Cell<bool> = const { Cell::new(false) };
    static PEAK_BYTES: Cell<usize> = const { Cell::new(0) };
}

/// Records, on the allocating thread, the largest single allocation while recording is on
/// (other test threads' allocations are not counted).
struct PeakTracker;

impl AllocationTracker for PeakTracker {
    fn allocated(&self, _addr: usize, object_size: usize, _wrapped: usize, _g: AllocationGroupId) {
        // `try_with`: the thread-locals may be gone while a thread exits.
        if RECORDING.try_with(Cell::get).unwrap_or(false) {
            let _ = PEAK_BYTES.try_with(|p| p.set(p.get().max(object_size)));
        }
    }
    fn deallocated(
        &self,
        _addr: usize,
        _size: usize,
        _wrapped: usize,
        _source: AllocationGroupId,
        _current: AllocationGroupId,
    ) {
    }
}

#[global_allocator]
static GLOBAL: Allocator<System> = Allocator::system();

fn install_tracker() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        AllocationRegistry::set_global_tracker(PeakTracker).unwrap();
        AllocationRegistry::enable_tracking();
    });
}

/// Runs `f` and returns its result with the largest single allocation (bytes) it made on
/// this thread.
pub fn peak_alloc<T>(f: impl FnOnce() -> T) -> (T, usize) {
    install_tracker();
    PEAK_BYTES.with(|p| p.set(0));
    RECORDING.with(|r| r.set(true));
    let out = f();
    RECORDING.with(|r| r.set(false));
    (out, PEAK_BYTES.with(Cell::get))
}

fn env_number<T: std::str::FromStr>(name: &str) -> Option<T> {
    std::env::var(name).ok().and_then(|v| v.parse().ok())
}

/// The seed of every target's generator (`FUZZ_SEED`, default 10).
pub fn seed() -> u64 {
    env_number("FUZZ_SEED").unwrap_or(10)
}

/// Cases per target when neither `FUZZ_CASES` nor `FUZZ_SECONDS` is set: a second or two per
/// target in a debug build.
const DEFAULT_CASES: usize = 1000;

/// How long a target runs: a number of cases, or a time.
enum Budget {
    Cases(usize),
    Time(Duration),
}

fn budget() -> Budget {
    match env_number::<f64>("FUZZ_SECONDS") {
        Some(s) if s.is_finite() && s >= 0.0 => Budget::Time(Duration::from_secs_f64(s)),
        _ => Budget::Cases(env_number("FUZZ_CASES").unwrap_or(DEFAULT_CASES)),
    }
}

/// Values that break naive parsers: huge, negative, not finite, overflowing integers.
const EXTREMES: [&str; 12] = [
    "2147483648",
    "-2147483649",
    "18446744073709551616",
    "1e308",
    "-1e308",
    "nan",
    "inf",
    "-0",
    "0",
    "99999999999999999999999",
    "4294967295",
    "1e-320",
];

/// One mutation of `base`.
pub fn mutate(base: &[u8], rng: &mut ChaCha8Rng) -> Vec<u8> {
    let mut b = base.to_vec();
    let rounds = rng.gen_range(1..=4);
    for _ in 0..rounds {
        let len = b.len().max(1);
        match rng.gen_range(0..7) {
            0 => {
                // flip a few bits
                for _ in 0..rng.gen_range(1..=8) {
                    if !b.is_empty() {
                        let i = rng.gen_range(0..b.len());
                        b[i] ^= 1 << rng.gen_range(0..8);
                    }
                }
            }
            1 => b.truncate(rng.gen_range(0..len)),
            2 => {
                let i = rng.gen_range(0..len).min(b.len());
                let j = (i + rng.gen_range(0..64)).min(b.len());
                b.drain(i..j);
            }
            3 => {
                let i = rng.gen_range(0..len).min(b.len());
                let junk: Vec<u8> = (0..rng.gen_range(1..32)).map(|_| rng.gen()).collect();
                b.splice(i..i, junk);
            }
            4 => {
                let i = rng.gen_range(0..len).min(b.len());
                let j = (i + rng.gen_range(0..256)).min(b.len());
                let chunk = b[i..j].to_vec();
                let at = rng.gen_range(0..len).min(b.len());
                b.splice(at..at, chunk);
            }
            _ => {
                // replace the digits of one number by an extreme value
                let starts: Vec<usize> = (0..b.len())
                    .filter(|&i| b[i].is_ascii_digit() && (i == 0 || !b[i - 1].is_ascii_digit()))
                    .collect();
                if starts.is_empty() {
                    continue;
                }
                let i = starts[rng.gen_range(0..starts.len())];
                let mut j = i;
                while j < b.len() && (b[j].is_ascii_digit() || b[j] == b'.' || b[j] == b'e') {
                    j += 1;
                }
                let v = EXTREMES[rng.gen_range(0..EXTREMES.len())];
                b.splice(i..j, v.bytes());
            }
        }
    }
    b
}

/// Keeps a failing case's files in the temp folder and fails with the target, case and seed.
fn fail(name: &str, case: Option<usize>, dir: &Path, bases: &[(&str, Vec<u8>)], what: &str) -> ! {
    let label = case.map_or("unmutated".to_string(), |c| c.to_string());
    let kept = std::env::temp_dir().join(format!("fuzz-{name}-{label}"));
    let _ = std::fs::create_dir_all(&kept);
    for (file, _) in bases {
        let _ = std::fs::copy(dir.join(file), kept.join(file));
    }
    panic!(
        "{name}: case {label} (FUZZ_SEED={}) {what}; input kept in {}",
        seed(),
        kept.display()
    );
}

/// A case that runs longer than this is a hang: its input is kept and the process exits
/// (a thread cannot be stopped, and a hung target would stall a long run unseen).
pub const CASE_TIMEOUT: Duration = Duration::from_secs(20);

/// Feeds mutations of each of `bases` (file name -> bytes, written together into one folder)
/// to `parse`, which reads the folder: `FUZZ_CASES` cases, or as many as fit in
/// `FUZZ_SECONDS`. A case fails if `parse` panics, makes an allocation larger than
/// [`alloc_bound`] of the case's total input size, or runs longer than [`CASE_TIMEOUT`]; it
/// prints the target, case and seed and keeps the input. The unmutated inputs must pass the
/// same checks.
pub fn fuzz(name: &str, bases: &[(&str, Vec<u8>)], parse: impl Fn(&Path)) {
    let dir = tempfile::tempdir().unwrap();
    // The case running and since when, for the watchdog; `done` ends it.
    let current: Mutex<Option<(Option<usize>, Instant)>> = Mutex::new(None);
    let done = AtomicBool::new(false);
    std::thread::scope(|scope| {
        scope.spawn(|| {
            while !done.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(200));
                let running = *current.lock().unwrap_or_else(|e| e.into_inner());
                if let Some((case, since)) = running {
                    if since.elapsed() > CASE_TIMEOUT {
                        let what = format!("ran longer than {} s (a hang)", CASE_TIMEOUT.as_secs());
                        let msg = std::panic::catch_unwind(AssertUnwindSafe(|| {
                            fail(name, case, dir.path(), bases, &what)
                        }));
                        if let Err(m) = msg {
                            let text = m
                                .downcast_ref::<String>()
                                .cloned()
                                .unwrap_or_else(|| what.clone());
                            // To the file descriptor: the test harness's capture of
                            // `eprintln!` is lost when the process exits.
                            let _ = writeln!(std::io::stderr(), "{text}");
                        }
                        std::process::exit(1);
                    }
                }
            }
        });
        let timed = |case: Option<usize>, f: &dyn Fn() -> usize| {
            *current.lock().unwrap_or_else(|e| e.into_inner()) = Some((case, Instant::now()));
            let peak = f();
            *current.lock().unwrap_or_else(|e| e.into_inner()) = None;
            peak
        };
        fuzz_cases(name, bases, &parse, dir.path(), &timed);
        done.store(true, Ordering::Relaxed);
    });
}

/// Runs one case (its number, `None` for the unmutated input) under the watchdog; returns
/// the case's largest allocation.
type Timed<'a> = dyn Fn(Option<usize>, &dyn Fn() -> usize) -> usize + 'a;

/// The loop of [`fuzz`]; `timed` runs one case under the watchdog.
fn fuzz_cases(name: &str, bases: &[(&str, Vec<u8>)], parse: &dyn Fn(&Path), dir: &Path, timed: &Timed) {
    let run = |case: Option<usize>, input_len: usize| {
        timed(case, &|| {
            let (r, peak) = peak_alloc(|| catch_unwind(AssertUnwindSafe(|| parse(dir))));
            if r.is_err() {
                fail(name, case, dir, bases, "panicked");
            }
            let bound = alloc_bound(input_len);
            if peak > bound {
                let what = format!(
                    "made an allocation of {peak} bytes, above the bound {bound} for {input_len} input bytes"
                );
                fail(name, case, dir, bases, &what);
            }
            peak
        })
    };
    // The unmutated inputs parse within the bound.
    for (file, bytes) in bases {
        std::fs::write(dir.join(file), bytes).unwrap();
    }
    let base_len: usize = bases.iter().map(|(_, b)| b.len()).sum();
    let base_peak = run(None, base_len);
    let mut rng = ChaCha8Rng::seed_from_u64(seed() ^ name.len() as u64 ^ (name.as_bytes()[0] as u64) << 8);
    let budget = budget();
    let start = Instant::now();
    let mut case = 0;
    let mut max_peak = 0;
    loop {
        let more = match budget {
            Budget::Cases(n) => case < n,
            Budget::Time(t) => start.elapsed() < t,
        };
        if !more {
            break;
        }
        // Mutate one of the files of the set.
        let k = rng.gen_range(0..bases.len());
        let mut input_len = 0;
        for (i, (file, bytes)) in bases.iter().enumerate() {
            let data = if i == k {
                mutate(bytes, &mut rng)
            } else {
                bytes.clone()
            };
            input_len += data.len();
            std::fs::write(dir.join(file), data).unwrap();
        }
        max_peak = max_peak.max(run(Some(case), input_len));
        case += 1;
    }
    eprintln!(
        "{name}: {case} cases in {:.1} s (FUZZ_SEED={}), no panic; largest allocation \
         {max_peak} bytes (unmutated input: {base_peak} bytes of {base_len} input bytes)",
        start.elapsed().as_secs_f64(),
        seed()
    );
}
