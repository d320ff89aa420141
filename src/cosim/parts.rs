//! Steps in parts (contract version 3): a message of grain states or fluid samples carries one part
//! of a step's per-grain arrays, `first` (the index of its first grain in the step's grain order)
//! and `total` (the step's grain count). [`Parted`] cuts a whole step into parts and [`Assembler`]
//! puts the parts of each step back together, in any order, repeats ignored and overlaps refused.

use super::messages::{FluidSampleSet, GrainStates, MessageError};
use std::collections::BTreeMap;

/// A message of the contract that carries one part of a step's per-grain arrays (contract
/// version 3): grain states and fluid samples.
pub trait Parted: Sized {
    /// Coupling step.
    fn step(&self) -> u64;
    /// Index of the part's first grain.
    fn first(&self) -> u32;
    /// Grains of the whole step.
    fn total(&self) -> u32;
    /// Grains in this part.
    fn count(&self) -> usize;
    /// Sets where the part lies in its step.
    fn place(&mut self, first: u32, total: u32);
    /// The part's grains `a..b` (indices into this part) as a part of their own; arrays that do not
    /// hold one entry a grain (the statics after step 0) stay empty.
    fn slice(&self, a: usize, b: usize) -> Self;
    /// Appends the grains of `next`, which follows this part in grain order.
    fn append(&mut self, next: Self);
    /// Makes room for `grains` more grains in every array that holds one entry a grain.
    fn reserve(&mut self, grains: usize);

    /// This message as a whole step (`first` 0, `total` its grains) cut into parts of at most
    /// `per` grains, in grain order; a message without grains is one empty part.
    fn parts(&self, per: usize) -> Vec<Self>
    where
        Self: Clone,
    {
        let (n, per) = (self.count(), per.max(1));
        if n <= per {
            let mut m = self.clone();
            m.place(0, n as u32);
            return vec![m];
        }
        (0..n)
            .step_by(per)
            .map(|a| {
                let mut m = self.slice(a, (a + per).min(n));
                m.place(a as u32, n as u32);
                m
            })
            .collect()
    }
}

fn slice_of<T: Clone>(v: &[T], n: usize, a: usize, b: usize) -> Vec<T> {
    if v.len() == n {
        v[a..b].to_vec()
    } else {
        Vec::new()
    }
}

impl Parted for GrainStates {
    fn step(&self) -> u64 {
        self.step
    }
    fn first(&self) -> u32 {
        self.first
    }
    fn total(&self) -> u32 {
        self.total
    }
    fn count(&self) -> usize {
        self.x.len()
    }
    fn place(&mut self, first: u32, total: u32) {
        (self.first, self.total) = (first, total);
    }
    fn slice(&self, a: usize, b: usize) -> Self {
        let n = self.x.len();
        let mut m = GrainStates {
            version: self.version,
            step: self.step,
            time: self.time,
            first: self.first + a as u32,
            total: self.total,
            ids: slice_of(&self.ids, n, a, b),
            ..GrainStates::default()
        };
        for (dst, src) in m.arrays_mut().into_iter().zip(self.arrays()) {
            *dst = slice_of(src, n, a, b);
        }
        m
    }
    fn append(&mut self, mut next: Self) {
        self.ids.append(&mut next.ids);
        for (dst, src) in self.arrays_mut().into_iter().zip(next.arrays_mut()) {
            dst.append(src);
        }
    }
    fn reserve(&mut self, grains: usize) {
        let n = self.x.len();
        if self.ids.len() == n {
            self.ids.reserve(grains);
        }
        for v in self.arrays_mut() {
            if v.len() == n {
                v.reserve(grains);
            }
        }
    }
}

impl Parted for FluidSampleSet {
    fn step(&self) -> u64 {
        self.step
    }
    fn first(&self) -> u32 {
        self.first
    }
    fn total(&self) -> u32 {
        self.total
    }
    fn count(&self) -> usize {
        self.u.len()
    }
    fn place(&mut self, first: u32, total: u32) {
        (self.first, self.total) = (first, total);
    }
    fn slice(&self, a: usize, b: usize) -> Self {
        let n = self.u.len();
        FluidSampleSet {
            version: self.version,
            step: self.step,
            time: self.time,
            first: self.first + a as u32,
            total: self.total,
            u: slice_of(&self.u, n, a, b),
            w: slice_of(&self.w, n, a, b),
            density: slice_of(&self.density, n, a, b),
            v: slice_of(&self.v, n, a, b),
        }
    }
    fn append(&mut self, next: Self) {
        self.u.extend(next.u);
        self.w.extend(next.w);
        self.density.extend(next.density);
        self.v.extend(next.v);
    }
    fn reserve(&mut self, grains: usize) {
        let n = self.u.len();
        for v in [&mut self.u, &mut self.w, &mut self.density, &mut self.v] {
            if v.len() == n {
                v.reserve(grains);
            }
        }
    }
}

/// The most steps an [`Assembler`] holds unfinished; beyond that the oldest is dropped (logged).
pub const ASSEMBLING_STEPS: usize = 4;

/// Puts the parts of each step back together (contract version 3): parts may come in any order
/// and repeated (a producer re-sends a step until it is answered); a step is handed out whole once
/// its parts cover all its grains, each exactly once. Parts that do not fit their step, disagree
/// on its grain count or overlap without being repeats are refused. A step completed drops the
/// unfinished older ones (repeats of steps already handed out).
#[derive(Debug)]
pub struct Assembler<M> {
    pending: BTreeMap<u64, Pending<M>>,
}

#[derive(Debug)]
struct Pending<M> {
    total: u32,
    held: usize,
    parts: BTreeMap<u32, M>,
}

impl<M> Default for Assembler<M> {
    fn default() -> Self {
        Self {
            pending: BTreeMap::new(),
        }
    }
}

impl<M: Parted> Assembler<M> {
    /// An assembler holding nothing.
    pub fn new() -> Self {
        Self::default()
    }

    /// Steps with parts held but not yet complete.
    pub fn unfinished(&self) -> usize {
        self.pending.len()
    }

    /// Takes one part; returns its step whole (`first` 0) once this part completes it, `None`
    /// while parts are missing or when the part repeats one held.
    pub fn push(&mut self, part: M) -> Result<Option<M>, MessageError> {
        let (step, first, total, count) = (part.step(), part.first(), part.total(), part.count());
        let fits = (first as usize)
            .checked_add(count)
            .is_some_and(|end| end <= total as usize);
        if !fits || (count == 0 && total > 0) {
            return Err(MessageError::PartRange {
                step,
                first,
                count,
                total,
            });
        }
        if first == 0 && count == total as usize {
            self.pending.remove(&step);
            return Ok(Some(part));
        }
        let p = self.pending.entry(step).or_insert_with(|| Pending {
            total,
            held: 0,
            parts: BTreeMap::new(),
        });
        if p.total != total {
            return Err(MessageError::PartTotal {
                step,
                expected: p.total,
                got: total,
            });
        }
        if let Some((&f, q)) = p.parts.range(..=first).next_back() {
            if f == first && q.count() == count {
                return Ok(None);
            }
            if f as usize + q.count() > first as usize {
                return Err(MessageError::PartOverlap { step, first, count });
            }
        }
        if let Some((&f, _)) = p.parts.range(first + 1..).next() {
            if first as usize + count > f as usize {
                return Err(MessageError::PartOverlap { step, first, count });
            }
        }
        p.held += count;
        p.parts.insert(first, part);
        if p.held < p.total as usize {
            while self.pending.len() > ASSEMBLING_STEPS {
                if let Some((k, dropped)) = self.pending.pop_first() {
                    tracing::warn!(
                        step = k,
                        grains = dropped.held,
                        total = dropped.total,
                        "dropped the unfinished parts of an old step"
                    );
                }
            }
            return Ok(None);
        }
        let done = self.pending.remove(&step).map(|p| p.parts);
        self.pending.retain(|&k, _| k > step);
        let mut parts = done.into_iter().flat_map(|m| m.into_values());
        let Some(mut whole) = parts.next() else {
            return Ok(None);
        };
        whole.reserve(total as usize - whole.count());
        for next in parts {
            whole.append(next);
        }
        whole.place(0, total);
        Ok(Some(whole))
    }
}
