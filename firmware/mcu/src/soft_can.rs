//! A software CAN endpoint: the emulated board's stand-in for a CAN/FDCAN peripheral.
//!
//! The controller side talks to it through the `embedded_can` traits ([`embedded_can::nb::Can`]
//! and [`embedded_can::blocking::Can`]), exactly as it would to a board's FDCAN driver; the other
//! side (the emulated magnet amplifiers and accelerometer node) injects the frames they would put
//! on the bus and collects what the controller sent. Both directions are bounded FIFOs; a full
//! FIFO is reported as an overrun error (like a peripheral's), never a panic. The frame type is
//! generic; the image uses `maglev_shared::can::RawFrame` (classic and FD, ≤ 64 bytes).
use embedded_can::{ErrorKind, Frame};
use heapless::Deque;

/// Errors of the software endpoint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SoftCanError {
    /// A FIFO was full; the frame was dropped.
    Overrun,
    /// `blocking::Can::receive` found no frame (a software bus cannot wait for one).
    Empty,
}

impl embedded_can::Error for SoftCanError {
    fn kind(&self) -> ErrorKind {
        match self {
            Self::Overrun => ErrorKind::Overrun,
            Self::Empty => ErrorKind::Other,
        }
    }
}

/// The endpoint: `N` frames of FIFO in each direction.
pub struct SoftCan<F, const N: usize> {
    to_controller: Deque<F, N>,
    from_controller: Deque<F, N>,
    /// Frames dropped because a FIFO was full.
    pub overruns: u32,
}

impl<F: Frame + Clone, const N: usize> Default for SoftCan<F, N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<F: Frame + Clone, const N: usize> SoftCan<F, N> {
    /// Empty FIFOs.
    pub const fn new() -> Self {
        Self {
            to_controller: Deque::new(),
            from_controller: Deque::new(),
            overruns: 0,
        }
    }

    /// Bus side: a frame from an amplifier or the accelerometer node arrives at the controller.
    pub fn inject(&mut self, frame: F) -> Result<(), SoftCanError> {
        self.to_controller.push_back(frame).map_err(|_| {
            self.overruns = self.overruns.saturating_add(1);
            SoftCanError::Overrun
        })
    }

    /// Bus side: the oldest frame the controller transmitted.
    pub fn take_sent(&mut self) -> Option<F> {
        self.from_controller.pop_front()
    }

    #[inline]
    fn push_sent(&mut self, frame: &F) -> Result<(), SoftCanError> {
        self.from_controller.push_back(frame.clone()).map_err(|_| {
            self.overruns = self.overruns.saturating_add(1);
            SoftCanError::Overrun
        })
    }
}

impl<F: Frame + Clone, const N: usize> embedded_can::nb::Can for SoftCan<F, N> {
    type Frame = F;
    type Error = SoftCanError;

    #[inline]
    fn transmit(&mut self, frame: &F) -> nb::Result<Option<F>, SoftCanError> {
        if self.from_controller.is_full() {
            return Err(nb::Error::WouldBlock);
        }
        self.push_sent(frame).map_err(nb::Error::Other)?;
        Ok(None)
    }

    #[inline]
    fn receive(&mut self) -> nb::Result<F, SoftCanError> {
        self.to_controller.pop_front().ok_or(nb::Error::WouldBlock)
    }
}

/// The received frame is read in its FIFO slot (no 76-byte move out of a `Result`).
impl<F: Frame + Clone, const N: usize> maglev_firmware::can_node::CanInPlace for SoftCan<F, N> {
    #[inline]
    fn receive_with<R>(&mut self, f: impl FnOnce(&F) -> R) -> nb::Result<R, SoftCanError> {
        let r = f(self.to_controller.front().ok_or(nb::Error::WouldBlock)?);
        let _ = self.to_controller.pop_front();
        Ok(r)
    }
}

impl<F: Frame + Clone, const N: usize> embedded_can::blocking::Can for SoftCan<F, N> {
    type Frame = F;
    type Error = SoftCanError;

    fn transmit(&mut self, frame: &F) -> Result<(), SoftCanError> {
        self.push_sent(frame)
    }

    fn receive(&mut self) -> Result<F, SoftCanError> {
        self.to_controller.pop_front().ok_or(SoftCanError::Empty)
    }
}
