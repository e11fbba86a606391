//! A bounded FIFO that keeps its length beside it: [`heapless::Deque`] with a byte count, so
//! the control tick's "anything queued?" tests (several a tick, nearly always "no") are one byte
//! load and compare instead of the deque's index arithmetic (≈ 7 instructions each on the
//! Cortex-M4F; `firmware/mcu/README.md`, "Instruction budget").

use heapless::Deque;

/// [`Deque`] of at most `N` (≤ 255) items with its length cached.
#[derive(Clone, Debug)]
pub struct CountedDeque<T, const N: usize> {
    q: Deque<T, N>,
    len: u8,
}

impl<T, const N: usize> Default for CountedDeque<T, N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T, const N: usize> CountedDeque<T, N> {
    const FITS: () = assert!(
        N <= u8::MAX as usize,
        "CountedDeque holds at most 255 items"
    );

    /// Empty.
    pub const fn new() -> Self {
        let () = Self::FITS;
        Self {
            q: Deque::new(),
            len: 0,
        }
    }

    /// Whether nothing is queued.
    #[inline(always)]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Whether `N` items are queued.
    #[inline(always)]
    pub fn is_full(&self) -> bool {
        self.len as usize >= N
    }

    /// Items queued.
    #[inline(always)]
    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// The oldest item.
    #[inline(always)]
    pub fn front(&self) -> Option<&T> {
        if self.is_empty() {
            None
        } else {
            self.q.front()
        }
    }

    /// Take the oldest item.
    #[inline]
    pub fn pop_front(&mut self) -> Option<T> {
        if self.is_empty() {
            return None;
        }
        let t = self.q.pop_front();
        self.len = self.q.len() as u8;
        t
    }

    /// Queue `t` last; `Err(t)` when full.
    #[inline]
    pub fn push_back(&mut self, t: T) -> Result<(), T> {
        let r = self.q.push_back(t);
        self.len = self.q.len() as u8;
        r
    }

    /// Queue `t` first; `Err(t)` when full.
    #[inline]
    pub fn push_front(&mut self, t: T) -> Result<(), T> {
        let r = self.q.push_front(t);
        self.len = self.q.len() as u8;
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cached length follows the deque's through every operation, full and empty included.
    #[test]
    fn length_follows_the_deque() {
        let mut c: CountedDeque<u32, 3> = CountedDeque::new();
        let mut d: Deque<u32, 3> = Deque::new();
        let ops = [0u8, 0, 1, 0, 0, 0, 2, 2, 1, 1, 1, 1, 0, 2, 1, 0, 0, 0, 0, 1];
        for (n, op) in ops.iter().enumerate() {
            let v = n as u32;
            match op {
                0 => assert_eq!(c.push_back(v), d.push_back(v)),
                1 => assert_eq!(c.pop_front(), d.pop_front()),
                _ => assert_eq!(c.push_front(v), d.push_front(v)),
            }
            assert_eq!(c.len(), d.len(), "op {n}");
            assert_eq!(c.is_empty(), d.is_empty(), "op {n}");
            assert_eq!(c.is_full(), d.is_full(), "op {n}");
            assert_eq!(c.front(), d.front(), "op {n}");
        }
    }
}
