//! A study as a plan of independent items (SPEC 6.7): the members of an ensemble (every
//! variant of member k is one item), the (point, member) pairs of a sweep, the (member,
//! level) runs of a convergence study. An item's result is a pure function of the spec and
//! the item's index, so any thread of any replica may run it; results are kept in index
//! order and reduced once, which makes the statistics independent of who ran what.
//!
//! Items are encoded for storage ([`Plan::encode`], [`Plan::decode`]) with every f64 and
//! f32 as its bit pattern, so a stored result reduces to bit-identical statistics.
//!
//! Where items run is an [`Executor`]'s choice: [`InProcess`] runs them all on this
//! process's threads (the command line, the report, benchmarks); the service's jobs run them
//! in chunks shared by its replicas (`crate::jobs::chunks::Holder`). Every study (ensemble,
//! sweep, convergence) is written once against the trait, and reports its progress one way
//! ([`Progress`]).

use std::ops::Range;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use crate::sim::Status;

/// A study's independent items and how their results are stored.
pub trait Plan: Sync {
    /// What one item leaves for the reduction.
    type Item: Send + Sync + Clone;
    /// The number of items.
    fn items(&self) -> usize;
    /// Runs item `index`; None when `cancel` stopped it.
    fn run_item(&self, index: usize, cancel: &AtomicBool) -> Option<Self::Item>;
    /// Consecutive items a thread takes at once ([`Plan::run_items`]): the members that
    /// step side by side in a batch (SPEC 6.1). 1 unless the plan batches.
    fn batch(&self) -> usize {
        1
    }
    /// Runs items `range` (at most [`Plan::batch`] of them), each result [`Plan::run_item`]'s;
    /// None for those `cancel` stopped.
    fn run_items(&self, range: Range<usize>, cancel: &AtomicBool) -> Vec<Option<Self::Item>> {
        range.map(|index| self.run_item(index, cancel)).collect()
    }
    /// Appends `item` to `out`.
    fn encode(&self, item: &Self::Item, out: &mut Writer);
    /// Reads one item written by [`Plan::encode`]; None when the bytes are not one.
    fn decode(&self, input: &mut Reader<'_>) -> Option<Self::Item>;
}

/// The shortest interval between two progress reports of a study.
pub const PROGRESS_INTERVAL: Duration = Duration::from_millis(250);

/// Told of a study's results so far (in item order, None for those not yet run) and how
/// many there are: at most four times a second while results arrive ([`PROGRESS_INTERVAL`]),
/// and once at the end with every result.
pub type Progress<'a, T> = &'a (dyn Fn(&[Option<T>], usize) + Sync);

/// What an executor left: the result of every item that ran, in item order, and whether
/// every item ran (false when the study was stopped).
pub struct Ran<T> {
    pub results: Vec<Option<T>>,
    pub complete: bool,
}

/// Where the items of a plan run.
pub trait Executor {
    /// Runs every item of `plan`, telling `progress` of the results as they arrive.
    fn execute<P: Plan>(&self, plan: &P, progress: Progress<'_, P::Item>) -> Ran<P::Item>;
}

/// Every item on `threads` threads of this process; setting `cancel` stops the study
/// between samples.
pub struct InProcess<'a> {
    pub threads: usize,
    pub cancel: &'a AtomicBool,
}

impl Executor for InProcess<'_> {
    fn execute<P: Plan>(&self, plan: &P, progress: Progress<'_, P::Item>) -> Ran<P::Item> {
        let total = plan.items();
        let results: Mutex<Vec<Option<P::Item>>> = Mutex::new(vec![None; total]);
        let done = AtomicUsize::new(0);
        let last_report = Mutex::new(Instant::now());
        let complete = run_range(plan, 0..total, self.threads, self.cancel, &|index, item| {
            let mut results = results.lock().expect("study results");
            results[index] = Some(item);
            let done = done.fetch_add(1, Ordering::Relaxed) + 1;
            // One thread reports at a time; the others go on running items.
            if let Ok(mut last) = last_report.try_lock() {
                if last.elapsed() >= PROGRESS_INTERVAL {
                    progress(&results, done);
                    *last = Instant::now();
                }
            }
        });
        let results = results.into_inner().expect("study results");
        progress(&results, done.into_inner());
        Ran { results, complete }
    }
}

/// Runs items `range` of `plan` on `threads` threads, calling `done(index, item)` as each
/// finishes (in any order). Answers false when `cancel` stopped it before every item ran.
pub fn run_range<P: Plan + ?Sized>(
    plan: &P,
    range: Range<usize>,
    threads: usize,
    cancel: &AtomicBool,
    done: &(dyn Fn(usize, P::Item) + Sync),
) -> bool {
    let next = AtomicUsize::new(range.start);
    let finished = AtomicUsize::new(0);
    let total = range.len();
    // Batches, but not so large that a thread would be left without items.
    let batch = plan.batch().min(total.div_ceil(threads.max(1))).max(1);
    std::thread::scope(|scope| {
        for _ in 0..threads.clamp(1, total.max(1)) {
            scope.spawn(|| loop {
                if cancel.load(Ordering::Relaxed) {
                    return;
                }
                let first = next.fetch_add(batch, Ordering::Relaxed);
                if first >= range.end {
                    return;
                }
                let items = first..(first + batch).min(range.end);
                let mut stopped = false;
                for (index, item) in items.clone().zip(plan.run_items(items, cancel)) {
                    let Some(item) = item else {
                        stopped = true;
                        continue;
                    };
                    done(index, item);
                    finished.fetch_add(1, Ordering::Relaxed);
                }
                if stopped {
                    return;
                }
            });
        }
    });
    finished.load(Ordering::Relaxed) == total
}

/// The items of `range` run and encoded as one chunk ([`encode_chunk`]); None when
/// cancelled.
pub fn run_chunk<P: Plan + ?Sized>(
    plan: &P,
    range: Range<usize>,
    threads: usize,
    cancel: &AtomicBool,
) -> Option<Vec<u8>> {
    let first = range.start;
    let slots: std::sync::Mutex<Vec<Option<P::Item>>> =
        std::sync::Mutex::new(vec![None; range.len()]);
    let complete = run_range(plan, range, threads, cancel, &|index, item| {
        slots.lock().expect("chunk slots")[index - first] = Some(item);
    });
    if !complete {
        return None;
    }
    let items: Vec<P::Item> = slots
        .into_inner()
        .expect("chunk slots")
        .into_iter()
        .flatten()
        .collect();
    Some(encode_chunk(plan, &items))
}

/// The results of consecutive items as one blob: each item's length (u32), then its bytes.
pub fn encode_chunk<P: Plan + ?Sized>(plan: &P, items: &[P::Item]) -> Vec<u8> {
    let mut out = Writer::default();
    let mut item = Writer::default();
    for value in items {
        item.0.clear();
        plan.encode(value, &mut item);
        out.count(item.0.len());
        out.0.extend_from_slice(&item.0);
    }
    out.0
}

/// The `count` items of a blob written by [`encode_chunk`]; None when it is not one.
pub fn decode_chunk<P: Plan + ?Sized>(
    plan: &P,
    bytes: &[u8],
    count: usize,
) -> Option<Vec<P::Item>> {
    let mut input = Reader(bytes);
    let mut items = Vec::with_capacity(count.min(1 << 16));
    for _ in 0..count {
        let len = input.count()?;
        let mut one = Reader(input.take(len)?);
        items.push(plan.decode(&mut one)?);
        if !one.0.is_empty() {
            return None;
        }
    }
    input.0.is_empty().then_some(items)
}

/// The number of items a chunk holds: about 32 chunks a study, so that it spreads over
/// replicas, at least `threads` items (a chunk's items run in parallel on a replica's
/// threads) and at most 64 (a replica's death loses at most one chunk's work).
pub fn chunk_size(items: usize, threads: usize) -> usize {
    items
        .div_ceil(32)
        .max(threads.max(1))
        .clamp(1, 64)
        .min(items.max(1))
}

/// Bytes being written: little-endian, floats by their bit pattern.
#[derive(Debug, Default)]
pub struct Writer(pub Vec<u8>);

impl Writer {
    pub fn u8(&mut self, value: u8) {
        self.0.push(value);
    }

    pub fn count(&mut self, value: usize) {
        self.0
            .extend_from_slice(&u32::try_from(value).expect("fits u32").to_le_bytes());
    }

    pub fn f64(&mut self, value: f64) {
        self.0.extend_from_slice(&value.to_bits().to_le_bytes());
    }

    pub fn f64s(&mut self, values: &[f64]) {
        self.count(values.len());
        for &value in values {
            self.f64(value);
        }
    }

    pub fn option_f64(&mut self, value: Option<f64>) {
        match value {
            None => self.u8(0),
            Some(value) => {
                self.u8(1);
                self.f64(value);
            }
        }
    }

    pub fn f32s(&mut self, values: &[f32]) {
        self.count(values.len());
        for &value in values {
            self.0.extend_from_slice(&value.to_bits().to_le_bytes());
        }
    }

    pub fn status(&mut self, status: Status) {
        self.u8(status_code(status));
    }
}

/// Bytes being read back; every read answers None past the end.
#[derive(Debug)]
pub struct Reader<'a>(pub &'a [u8]);

impl<'a> Reader<'a> {
    fn take(&mut self, count: usize) -> Option<&'a [u8]> {
        if self.0.len() < count {
            return None;
        }
        let (head, tail) = self.0.split_at(count);
        self.0 = tail;
        Some(head)
    }

    fn array<const N: usize>(&mut self) -> Option<[u8; N]> {
        self.take(N)?.try_into().ok()
    }

    pub fn u8(&mut self) -> Option<u8> {
        Some(self.array::<1>()?[0])
    }

    pub fn count(&mut self) -> Option<usize> {
        Some(u32::from_le_bytes(self.array()?) as usize)
    }

    pub fn f64(&mut self) -> Option<f64> {
        Some(f64::from_bits(u64::from_le_bytes(self.array()?)))
    }

    pub fn f64s(&mut self) -> Option<Vec<f64>> {
        let count = self.count()?;
        if self.0.len() < count.checked_mul(8)? {
            return None;
        }
        (0..count).map(|_| self.f64()).collect()
    }

    pub fn option_f64(&mut self) -> Option<Option<f64>> {
        match self.u8()? {
            0 => Some(None),
            1 => Some(Some(self.f64()?)),
            _ => None,
        }
    }

    pub fn f32s(&mut self) -> Option<Vec<f32>> {
        let count = self.count()?;
        if self.0.len() < count.checked_mul(4)? {
            return None;
        }
        (0..count)
            .map(|_| Some(f32::from_bits(u32::from_le_bytes(self.array()?))))
            .collect()
    }

    pub fn status(&mut self) -> Option<Status> {
        status_of(self.u8()?)
    }
}

const STATUSES: [Status; 5] = [
    Status::Completed,
    Status::BarrierCrossed,
    Status::Diverged,
    Status::StateViolation,
    Status::Cancelled,
];

fn status_code(status: Status) -> u8 {
    STATUSES
        .iter()
        .position(|&s| s == status)
        .expect("every status is listed") as u8
}

fn status_of(code: u8) -> Option<Status> {
    STATUSES.get(code as usize).copied()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_value_reads_back_bit_for_bit() {
        let mut out = Writer::default();
        let odd = [
            f64::NAN,
            -0.0,
            f64::MIN_POSITIVE / 3.0,
            1.0 / 3.0,
            f64::INFINITY,
        ];
        out.f64s(&odd);
        out.f32s(&[f32::NAN, -0.0, 0.1]);
        out.option_f64(None);
        out.option_f64(Some(2.5e-300));
        for status in STATUSES {
            out.status(status);
        }
        let mut input = Reader(&out.0);
        let back = input.f64s().unwrap();
        assert!(back
            .iter()
            .zip(&odd)
            .all(|(a, b)| a.to_bits() == b.to_bits()));
        let floats = input.f32s().unwrap();
        assert_eq!(floats[1].to_bits(), (-0.0f32).to_bits());
        assert!(floats[0].is_nan() && floats[2] == 0.1);
        assert_eq!(input.option_f64(), Some(None));
        assert_eq!(input.option_f64(), Some(Some(2.5e-300)));
        for status in STATUSES {
            assert_eq!(input.status(), Some(status));
        }
        assert!(input.0.is_empty());
        // Past the end, and a length longer than what follows, read as nothing.
        assert_eq!(input.u8(), None);
        let mut short = Reader(&[9, 0, 0, 0, 1, 2]);
        assert_eq!(short.f64s(), None);
    }

    #[test]
    fn chunk_sizes_spread_a_study_and_stay_bounded() {
        assert_eq!(chunk_size(1, 2), 1);
        assert_eq!(chunk_size(10, 2), 2);
        assert_eq!(chunk_size(400, 2), 13);
        assert_eq!(chunk_size(1000, 2), 32);
        assert_eq!(chunk_size(100_000, 2), 64);
        assert_eq!(chunk_size(400, 16), 16);
    }
}
