//! Work splitting for the physics core, without threads of its own.
//!
//! A kernel that may use several cores cuts its work into jobs whose number and boundaries depend on
//! the problem only (fixed chunks of grains), never on how many workers run them, and
//! combines per-job results in job order. A [`Workers`] implementation then decides where the jobs
//! run: [`Serial`] runs them one after the other on the calling thread; the edge of the program
//! (`crate::threads`) supplies one that runs them on a pool. Either way every job does the same
//! floating-point operations in the same order, so the results are the same bits for any number of
//! threads, and the core itself stays free of threads and clocks.
//!
//! The hot loops (the DEM's pair loop and grain update, the fluid's momentum stage and direct
//! pressure solve) are compiled twice, for the build's baseline and with AVX2, and [`avx2`] is the
//! one place that decides which copy runs. Both copies do the same IEEE operations in the same
//! order (Rust never fuses a multiply and an add on its own, and AVX2 does not enable FMA), so the
//! choice never changes a bit.

use std::sync::Arc;

/// Whether a loop compiled twice takes its AVX2 copy: when the caller allows it (`allowed`; false
/// forces the baseline, for checking that the bits do not depend on the choice) and this processor
/// has AVX2. A call of an AVX2 copy is sound exactly when this returned true.
#[inline]
pub fn avx2(allowed: bool) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        allowed && std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = allowed;
        false
    }
}

/// A job: a closure run once, possibly on another thread, before [`Workers::run`] returns.
pub type Job<'a> = Box<dyn FnOnce() + Send + 'a>;

/// Something that runs independent jobs to completion.
pub trait Workers: Send + Sync + std::fmt::Debug {
    /// How many jobs may run at once (1: one after the other).
    fn count(&self) -> usize;
    /// Runs every job and returns when all have finished.
    fn run<'a>(&self, jobs: Vec<Job<'a>>);
    /// Runs `f` where jobs are cheapest to hand out (for a pool: on one of its threads), so that a
    /// loop of many small stages pays the move onto the pool once.
    fn install(&self, f: &mut (dyn FnMut() + Send)) {
        f()
    }
}

/// Runs jobs one after the other on the calling thread.
#[derive(Debug, Clone, Copy, Default)]
pub struct Serial;

impl Workers for Serial {
    fn count(&self) -> usize {
        1
    }
    fn run<'a>(&self, jobs: Vec<Job<'a>>) {
        for j in jobs {
            j();
        }
    }
}

/// Shared handle to the workers a world uses.
pub type SharedWorkers = Arc<dyn Workers>;

/// The serial workers as a shared handle.
pub fn serial() -> SharedWorkers {
    Arc::new(Serial)
}

/// Splits `s` at the ascending offsets `bounds` (first 0, last `s.len()`) into consecutive pieces.
pub fn split_at_bounds<'a, T>(mut s: &'a mut [T], bounds: &[usize]) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(bounds.len().saturating_sub(1));
    for w in bounds.windows(2) {
        let (head, tail) = s.split_at_mut(w[1] - w[0]);
        out.push(head);
        s = tail;
    }
    out
}

/// Offsets that cut `n` items into chunks of `chunk` (the last may be shorter): `[0, chunk, …, n]`.
pub fn chunk_bounds(n: usize, chunk: usize) -> Vec<usize> {
    let chunk = chunk.max(1);
    let mut b: Vec<usize> = (0..n).step_by(chunk).collect();
    b.push(n);
    if n == 0 {
        b = vec![0, 0];
    }
    b
}

/// Runs `f(first, part)` on `workers` for consecutive parts of `data`, each of `per_job` whole
/// blocks of `block` items (the last part may hold fewer), `first` being the index of the part's
/// first block: the cut depends on the sizes alone, never on the workers.
pub fn for_blocks<T: Send>(
    workers: &dyn Workers,
    data: &mut [T],
    block: usize,
    per_job: usize,
    f: impl Fn(usize, &mut [T]) + Sync,
) {
    let block = block.max(1);
    let bounds = chunk_bounds(data.len() / block, per_job);
    let cuts: Vec<usize> = bounds.iter().map(|b| b * block).collect();
    let f = &f;
    let jobs: Vec<Job<'_>> = split_at_bounds(data, &cuts)
        .into_iter()
        .zip(bounds.windows(2))
        .map(|(part, w)| -> Job<'_> {
            let first = w[0];
            Box::new(move || f(first, part))
        })
        .collect();
    workers.run(jobs);
}

/// Runs `f(job index)` for `jobs` jobs, each returning a value, and returns the values in job order.
/// With one job or one worker everything runs on the calling thread.
pub fn map<'a, R: Send + 'a>(
    workers: &dyn Workers,
    jobs: usize,
    f: impl Fn(usize) -> R + Sync + 'a,
) -> Vec<R> {
    if jobs <= 1 || workers.count() <= 1 {
        return (0..jobs).map(f).collect();
    }
    let mut out: Vec<Option<R>> = (0..jobs).map(|_| None).collect();
    {
        let f = &f;
        let list: Vec<Job<'_>> = out
            .iter_mut()
            .enumerate()
            .map(|(k, slot)| -> Job<'_> { Box::new(move || *slot = Some(f(k))) })
            .collect();
        workers.run(list);
    }
    out.into_iter().map(|r| r.expect("every job ran")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_cover_the_range_in_order() {
        assert_eq!(chunk_bounds(10, 4), vec![0, 4, 8, 10]);
        assert_eq!(chunk_bounds(8, 4), vec![0, 4, 8]);
        assert_eq!(chunk_bounds(0, 4), vec![0, 0]);
        let mut v: Vec<u32> = (0..10).collect();
        let parts = split_at_bounds(&mut v, &[0, 4, 8, 10]);
        assert_eq!(parts.iter().map(|p| p.len()).collect::<Vec<_>>(), [4, 4, 2]);
        assert_eq!(parts[2], &[8, 9]);
    }

    #[test]
    fn blocks_reach_their_jobs_whole_with_their_first_index() {
        let mut v = vec![0usize; 10];
        for_blocks(&Serial, &mut v, 2, 2, |first, part| {
            assert!(part.len() == 4 || (first == 4 && part.len() == 2));
            part.iter_mut()
                .enumerate()
                .for_each(|(k, x)| *x = first * 2 + k);
        });
        assert_eq!(v, (0..10).collect::<Vec<_>>());
    }

    #[test]
    fn map_returns_results_in_job_order() {
        assert_eq!(map(&Serial, 5, |k| k * k), vec![0, 1, 4, 9, 16]);
    }
}
