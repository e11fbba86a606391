//! The in-memory CAN bus of the `can-loopback` link: two ends ([`Side`]), a bounded receive
//! queue each, the bus faults of the run and the `--can-log` on the wire; a [`MemPort`] is one
//! end as `embedded_can::nb::Can` and `blocking::Can`, as a board's FDCAN driver would be.

use std::cell::RefCell;
use std::collections::VecDeque;
use std::rc::Rc;
use std::time::Duration;

use crate::amplifier::BusFrame;
use crate::canlog::CanLog;
use crate::faults::{BusFaults, BusVerdict};

/// Frames a receive queue holds; more are dropped (and show up as lost), like a full FIFO.
pub const QUEUE_FRAMES: usize = 256;

/// Which end of the in-memory bus.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// The amplifiers, accelerometer and truth nodes (plant side).
    Amplifiers,
    /// The onboard controller.
    Controller,
}

impl Side {
    /// The end that receives what this end transmits.
    fn other(self) -> Self {
        match self {
            Self::Amplifiers => Self::Controller,
            Self::Controller => Self::Amplifiers,
        }
    }
}

/// An in-memory CAN bus between two ends: a frame one end transmits is received by the other
/// (as on a real bus, a sender does not receive its own frames).
pub struct MemBus {
    to_controller: VecDeque<BusFrame>,
    to_amplifiers: VecDeque<BusFrame>,
    log: Option<CanLog>,
    time: Duration,
    /// Frames dropped because a receive queue was full.
    pub dropped: u64,
    /// Frames carried.
    pub carried: u64,
    /// Injected bus faults (`[[faults]]` `can_frame_loss`, `can_bit_flip`, `can_delay`,
    /// `can_babble`), drawn for the tick set by [`MemBus::set_tick`].
    pub faults: Option<BusFaults<Side>>,
    /// A CAN FD bus (`can.fd`) carries every frame as FD with BRS, as a SocketCAN port in FD
    /// mode sends it: the classic-sized handshake and live-parameter frames too.
    pub fd: Option<crate::canlog::FdFlags>,
}

impl MemBus {
    /// An empty bus; `log` gets every frame.
    pub fn new(log: Option<CanLog>) -> Rc<RefCell<Self>> {
        Rc::new(RefCell::new(Self {
            to_controller: VecDeque::with_capacity(QUEUE_FRAMES),
            to_amplifiers: VecDeque::with_capacity(QUEUE_FRAMES),
            log,
            time: Duration::ZERO,
            dropped: 0,
            carried: 0,
            faults: None,
            fd: None,
        }))
    }

    /// Set the time stamp of the frames that follow (simulated time).
    pub fn set_time(&mut self, time: Duration) {
        self.time = time;
    }

    /// The tick whose frames follow: held frames due by then arrive first.
    pub fn set_tick(&mut self, tick: u32) {
        let due = match self.faults.as_mut() {
            Some(f) => {
                f.set_tick(tick);
                f.release()
            }
            None => return,
        };
        for (to, frame) in due {
            self.enqueue(to, frame);
        }
    }

    fn deliver(&mut self, from: Side, frame: &BusFrame) {
        let as_fd;
        let frame = match self.fd {
            Some(flags) if !frame.is_fd() => {
                as_fd = frame.clone().into_fd(flags);
                &as_fd
            }
            _ => frame,
        };
        if let Some(log) = self.log.as_mut() {
            log.record(self.time, frame, frame.fd_flags());
        }
        let to = from.other();
        let Some(faults) = self.faults.as_mut() else {
            self.enqueue(to, frame.clone());
            return;
        };
        // Lost frames are on the wire (logged) but no receiver gets them.
        if let BusVerdict::Deliver { frame, foreign } = faults.on_frame(to, frame) {
            if let Some(f) = foreign {
                self.enqueue(to, f);
            }
            self.enqueue(to, frame);
        }
    }

    /// Put `frame` into `to`'s receive queue (dropped and counted when it is full).
    fn enqueue(&mut self, to: Side, frame: BusFrame) {
        let q = match to {
            Side::Controller => &mut self.to_controller,
            Side::Amplifiers => &mut self.to_amplifiers,
        };
        if q.len() >= QUEUE_FRAMES {
            self.dropped += 1;
        } else {
            q.push_back(frame);
            self.carried += 1;
        }
    }

    /// Frames waiting to be received at `at`.
    pub fn pending(&self, at: Side) -> usize {
        match at {
            Side::Amplifiers => self.to_amplifiers.len(),
            Side::Controller => self.to_controller.len(),
        }
    }

    pub(super) fn take(&mut self, at: Side) -> Option<BusFrame> {
        match at {
            Side::Amplifiers => self.to_amplifiers.pop_front(),
            Side::Controller => self.to_controller.pop_front(),
        }
    }

    /// Log every frame on the wire from now on (the link opens it after the handshake).
    pub(super) fn set_log(&mut self, log: CanLog) {
        self.log = Some(log);
    }

    pub(super) fn flush_log(&mut self) -> Result<(), crate::canlog::CanLogError> {
        match self.log.as_mut() {
            Some(l) => l.flush(),
            None => Ok(()),
        }
    }
}

/// One end of a [`MemBus`].
pub struct MemPort {
    bus: Rc<RefCell<MemBus>>,
    side: Side,
}

impl MemPort {
    /// The `side` end of `bus`.
    pub fn new(bus: &Rc<RefCell<MemBus>>, side: Side) -> Self {
        Self {
            bus: bus.clone(),
            side,
        }
    }
}

/// Errors of a [`MemPort`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MemBusError {
    /// `blocking::Can::receive` on an empty queue (an in-memory bus cannot wait).
    Empty,
}

impl embedded_can::Error for MemBusError {
    fn kind(&self) -> embedded_can::ErrorKind {
        embedded_can::ErrorKind::Other
    }
}

impl embedded_can::nb::Can for MemPort {
    type Frame = BusFrame;
    type Error = MemBusError;

    fn transmit(&mut self, frame: &BusFrame) -> nb::Result<Option<BusFrame>, MemBusError> {
        self.bus.borrow_mut().deliver(self.side, frame);
        Ok(None)
    }

    fn receive(&mut self) -> nb::Result<BusFrame, MemBusError> {
        self.bus
            .borrow_mut()
            .take(self.side)
            .ok_or(nb::Error::WouldBlock)
    }
}

impl embedded_can::blocking::Can for MemPort {
    type Frame = BusFrame;
    type Error = MemBusError;

    fn transmit(&mut self, frame: &BusFrame) -> Result<(), MemBusError> {
        self.bus.borrow_mut().deliver(self.side, frame);
        Ok(())
    }

    fn receive(&mut self) -> Result<BusFrame, MemBusError> {
        self.bus
            .borrow_mut()
            .take(self.side)
            .ok_or(MemBusError::Empty)
    }
}
