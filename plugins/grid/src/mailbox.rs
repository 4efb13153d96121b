//! Mailboxing (Amanatides and Woo 1987; Kirk and Arvo's hashed variant): a triangle listed in
//! several cells is tested once per ray, or once per packet.
//!
//! Instead of a stamp per triangle in the grid (which a shared `&Grid` traced by many threads
//! cannot write), each thread keeps a small open-addressing hash set of the triangles the
//! current ray or packet has tested. Entries carry a generation, so starting a new ray is one
//! increment, not a clear; the set grows (once per thread, rarely) when a ray or packet
//! touches more triangles than it holds, so it is exact: no triangle is tested twice.

use std::cell::RefCell;

/// Initial slots (16 K of `u64`s: 128 KB, in L2).
const INITIAL_BITS: u32 = 12;

/// The set of triangles tested by the current ray or packet.
#[derive(Debug)]
pub(crate) struct Mailbox {
    /// `generation << 32 | prim`; a slot of another generation is empty.
    slots: Vec<u64>,
    bits: u32,
    generation: u32,
    len: usize,
}

impl Mailbox {
    fn new() -> Self {
        Self {
            slots: vec![0; 1 << INITIAL_BITS],
            bits: INITIAL_BITS,
            generation: 0,
            len: 0,
        }
    }

    /// Starts a new ray or packet: forgets every triangle.
    #[inline(always)]
    pub fn reset(&mut self) {
        self.generation = self.generation.wrapping_add(1);
        self.len = 0;
        if self.generation == 0 {
            self.slots.fill(0);
            self.generation = 1;
        }
    }

    #[inline(always)]
    fn home(&self, prim: u32) -> usize {
        (prim.wrapping_mul(0x9E37_79B1) >> (32 - self.bits)) as usize
    }

    /// Records `prim`; true when it was not recorded yet (the caller tests it).
    #[inline(always)]
    pub fn insert(&mut self, prim: u32) -> bool {
        let tag = (u64::from(self.generation) << 32) | u64::from(prim);
        let mask = self.slots.len() - 1;
        let mut i = self.home(prim);
        loop {
            let s = self.slots[i];
            if s == tag {
                return false;
            }
            if (s >> 32) as u32 != self.generation {
                self.slots[i] = tag;
                self.len += 1;
                if 2 * self.len > self.slots.len() {
                    self.grow();
                }
                return true;
            }
            i = (i + 1) & mask;
        }
    }

    #[cold]
    #[inline(never)]
    fn grow(&mut self) {
        let live: Vec<u32> = self
            .slots
            .iter()
            .filter(|&&s| (s >> 32) as u32 == self.generation)
            .map(|&s| s as u32)
            .collect();
        self.bits += 1;
        self.slots = vec![0; 1 << self.bits];
        self.len = 0;
        let generation = self.generation;
        self.reset_to(generation);
        for p in live {
            self.insert(p);
        }
    }

    fn reset_to(&mut self, generation: u32) {
        self.generation = generation;
        self.len = 0;
    }
}

thread_local! {
    static MAILBOX: RefCell<Mailbox> = RefCell::new(Mailbox::new());
}

/// Runs `f` with this thread's mailbox, reset for a new ray or packet.
///
/// # Panics
///
/// When called from inside `f` (the mailbox is borrowed once per walk).
#[inline(always)]
pub(crate) fn with_mailbox<R>(f: impl FnOnce(&mut Mailbox) -> R) -> R {
    MAILBOX.with(|m| {
        let mut m = m.borrow_mut();
        m.reset();
        f(&mut m)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_prim_is_new_once_per_generation_even_after_growing() {
        let mut m = Mailbox::new();
        for round in 0..3u32 {
            m.reset();
            // More than the initial capacity, so the set grows in the first round.
            for p in 0..20_000u32 {
                assert!(m.insert(p * 7 + round), "first insert of {p}");
            }
            for p in 0..20_000u32 {
                assert!(!m.insert(p * 7 + round), "second insert of {p}");
            }
        }
    }

    #[test]
    fn generation_wrap_clears_old_entries() {
        let mut m = Mailbox::new();
        m.reset();
        assert!(m.insert(5));
        m.generation = u32::MAX;
        m.reset();
        assert!(
            m.insert(5),
            "a new generation after the wrap has not seen 5"
        );
        assert!(!m.insert(5));
    }
}
