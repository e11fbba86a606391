//! FDCAN1 at the register level (RM0440 §44), as an [`embedded_can::nb::Can`] for the firmware's
//! `CanNode`: 1 Mbit/s nominal / 5 Mbit/s data with bit-rate switching, transceiver delay
//! compensation, hardware acceptance filters ([`crate::filters`] → exactly the controller's
//! frames), RX FIFO 0 and the TX FIFO read and written directly in the message RAM
//! ([`crate::frame_format`]), no intermediate buffers; a new frame in RX FIFO 0 raises
//! FDCAN1_IT0.
//!
//! Why not the `fdcan` crate's data path: 0.2.1 asserts on register reads while configuring,
//! slices its buffers with runtime lengths (panic paths in the tick), copies every frame
//! through a local buffer, and its `leave_init_mode` rewrites DBTP, clearing the TDC enable.
use crate::filters::{RxFilter, filter_word};
use crate::frame_format::{rx_frame, rx_header, tx_header};
use embedded_can::ErrorKind;
use maglev_shared::can::RawFrame;

const BASE: usize = 0x4000_6400;
const MSG_RAM: usize = 0x4000_A400;
const DBTP: usize = 0x0C;
const CCCR: usize = 0x18;
const NBTP: usize = 0x1C;
const PSR: usize = 0x44;
const TDCR: usize = 0x48;
const IR: usize = 0x50;
const IE: usize = 0x54;
const ILS: usize = 0x58;
const ILE: usize = 0x5C;
const RXGFC: usize = 0x80;
const RXF0S: usize = 0x90;
const RXF0A: usize = 0x94;
const TXBC: usize = 0xC0;
const TXFQS: usize = 0xC4;
const TXBAR: usize = 0xCC;
const CKDIV: usize = 0x100;
const CCCR_INIT: u32 = 1 << 0;
const CCCR_CCE: u32 = 1 << 1;
const CCCR_FDOE: u32 = 1 << 8;
const CCCR_BRSE: u32 = 1 << 9;
/// Message RAM (fixed on the G4): 28 standard filters, 8 extended, RX FIFO 0 at 0x0B0,
/// RX FIFO 1 at 0x188, TX event FIFO at 0x260, TX buffers at 0x278; elements of 18 words.
const RAM_WORDS: usize = 212;
const RXF0_OFFSET: usize = 0x0B0;
const TXB_OFFSET: usize = 0x278;
const ELEMENT_BYTES: usize = 72;

/// Nominal: 85 MHz / (1 + 67 + 17) tq = 1 Mbit/s, sample point 80 %.
const NOMINAL: BitTiming = BitTiming {
    prescaler: 1,
    seg1: 67,
    seg2: 17,
    sjw: 17,
};
/// Data: 85 MHz / (1 + 13 + 3) tq = 5 Mbit/s, sample point 82 %.
const DATA: BitTiming = BitTiming {
    prescaler: 1,
    seg1: 13,
    seg2: 3,
    sjw: 3,
};
/// Transceiver delay compensation offset: the data sample point, prescaler × (1 + seg1) mtq.
const TDC_OFFSET: u32 = DATA.prescaler * (1 + DATA.seg1);
/// The bit rates, checked at compile time against the kernel clock.
const _: () = {
    let nominal = NOMINAL.prescaler * (1 + NOMINAL.seg1 + NOMINAL.seg2);
    let data = DATA.prescaler * (1 + DATA.seg1 + DATA.seg2);
    assert!(crate::board::FDCAN_CLOCK_HZ / nominal == 1_000_000);
    assert!(crate::board::FDCAN_CLOCK_HZ / data == 5_000_000);
    assert!(
        crate::board::FDCAN_CLOCK_HZ % nominal == 0 && crate::board::FDCAN_CLOCK_HZ % data == 0
    );
};

struct BitTiming {
    prescaler: u32,
    seg1: u32,
    seg2: u32,
    sjw: u32,
}

fn reg(off: usize) -> *mut u32 {
    (BASE + off) as *mut u32
}

fn read(off: usize) -> u32 {
    // SAFETY: an FDCAN1 register; the driver owns FDCAN1.
    unsafe { reg(off).read_volatile() }
}

fn write(off: usize, v: u32) {
    // SAFETY: as `read`.
    unsafe { reg(off).write_volatile(v) }
}

fn ram(byte_off: usize) -> *mut u32 {
    (MSG_RAM + byte_off) as *mut u32
}

/// Errors the driver reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq, defmt::Format)]
pub enum FdcanError {
    /// RX FIFO 0 was full and a frame was lost (the received frame is still returned next).
    Overrun,
    /// A frame the hardware could not carry, or an impossible received header.
    BadFrame,
    /// Configuration mode could not be entered or left (clock missing?).
    InitTimeout,
}

impl embedded_can::Error for FdcanError {
    fn kind(&self) -> ErrorKind {
        match self {
            FdcanError::Overrun => ErrorKind::Overrun,
            _ => ErrorKind::Other,
        }
    }
}

/// FDCAN1, configured and running.
pub struct Fdcan1 {
    /// Frames lost in RX FIFO 0.
    pub rx_overruns: u32,
    /// Bus-off events.
    pub bus_offs: u32,
}

fn wait_init(set: bool) -> Result<(), FdcanError> {
    for _ in 0..1_000_000 {
        if (read(CCCR) & CCCR_INIT != 0) == set {
            return Ok(());
        }
    }
    Err(FdcanError::InitTimeout)
}

/// Configure FDCAN1 (its kernel clock must run: PLL Q, [`crate::board::init`]) with `filters`
/// and start it on the bus.
pub fn init(filters: &[RxFilter]) -> Result<Fdcan1, FdcanError> {
    const RCC_APB1ENR1: *mut u32 = 0x4002_1058 as *mut u32;
    // SAFETY: FDCANEN (bit 25); only this function touches it.
    unsafe { RCC_APB1ENR1.write_volatile(RCC_APB1ENR1.read_volatile() | 1 << 25) };
    write(CCCR, read(CCCR) | CCCR_INIT);
    wait_init(true)?;
    write(CCCR, read(CCCR) | CCCR_CCE);
    for i in 0..RAM_WORDS {
        // SAFETY: the instance's message RAM, configuration mode.
        unsafe { ram(4 * i).write_volatile(0) };
    }
    write(CKDIV, 0);
    let bt = |b: &BitTiming, sjw_shift: u32, brp_shift: u32, seg1_shift: u32, seg2_shift: u32| {
        (b.sjw - 1) << sjw_shift
            | (b.prescaler - 1) << brp_shift
            | (b.seg1 - 1) << seg1_shift
            | (b.seg2 - 1) << seg2_shift
    };
    write(NBTP, bt(&NOMINAL, 25, 16, 8, 0));
    // DBTP with TDC (bit 23), and TDCR: TDCO = the data sample point, no filter window.
    write(DBTP, bt(&DATA, 0, 16, 8, 4) | 1 << 23);
    write(TDCR, TDC_OFFSET << 8);
    // FD operation with bit-rate switching; automatic retransmission stays on (DAR = 0).
    write(CCCR, read(CCCR) | CCCR_FDOE | CCCR_BRSE);
    write(TXBC, 0); // TX FIFO mode: frames leave in the order they were queued
    let n = filters.len().min(28);
    for (i, f) in filters.iter().take(n).enumerate() {
        // SAFETY: standard filter element i < 28.
        unsafe { ram(4 * i).write_volatile(filter_word(f)) };
    }
    // LSS = n standard elements, LSE = 0; non-matching standard and extended frames rejected
    // (ANFS = ANFE = 0b10), remote frames rejected (RRFS = RRFE = 1); FIFO 0 blocking mode.
    write(RXGFC, (n as u32) << 16 | 0b10 << 4 | 0b10 << 2 | 1 << 1 | 1);
    // Interrupt on a new frame in RX FIFO 0 (RF0NE), on line 0 (FDCAN1_IT0).
    write(IE, 1);
    write(ILS, 0);
    write(ILE, 1);
    write(CCCR, read(CCCR) & !CCCR_CCE);
    write(CCCR, read(CCCR) & !CCCR_INIT);
    wait_init(false)?;
    Ok(Fdcan1 {
        rx_overruns: 0,
        bus_offs: 0,
    })
}

impl Fdcan1 {
    /// Acknowledge the "new frame in RX FIFO 0" interrupt (before draining the FIFO, so a
    /// frame arriving meanwhile raises it again).
    #[inline(always)]
    pub fn ack_rx_interrupt(&mut self) {
        write(IR, 1); // RF0N
    }

    /// Bus-off recovery: the core sets INIT on bus-off; clearing it starts the 129 × 11
    /// recessive-bit recovery (RM0440 §44.3.2). Called once per tick; returns whether it acted.
    pub fn service(&mut self) -> bool {
        const PSR_BO: u32 = 1 << 7;
        if read(PSR) & PSR_BO != 0 && read(CCCR) & CCCR_INIT != 0 {
            self.bus_offs = self.bus_offs.wrapping_add(1);
            write(CCCR, read(CCCR) & !CCCR_INIT);
            return true;
        }
        false
    }
}

/// The frame is assembled from message RAM either way: the default (`receive` by value) is
/// all there is to lend; through `HandshakeCan` the node then reads it in place.
impl maglev_firmware::can_node::CanInPlace for Fdcan1 {}

impl embedded_can::nb::Can for Fdcan1 {
    type Frame = RawFrame;
    type Error = FdcanError;

    /// Queue `frame` in the TX FIFO; `WouldBlock` while all three buffers are pending (FIFO
    /// mode never evicts, so the result is never `Some`).
    #[inline]
    fn transmit(&mut self, frame: &RawFrame) -> nb::Result<Option<RawFrame>, FdcanError> {
        const TFQF: u32 = 1 << 21;
        let q = read(TXFQS);
        let put = ((q >> 16) & 0x3) as usize;
        if q & TFQF != 0 || put > 2 {
            return Err(nb::Error::WouldBlock);
        }
        let [t0, t1] = tx_header(frame).ok_or(nb::Error::Other(FdcanError::BadFrame))?;
        let el = TXB_OFFSET + put * ELEMENT_BYTES;
        // SAFETY: TX buffer element `put` (< 3), free per TXFQS.
        unsafe {
            ram(el).write_volatile(t0);
            ram(el + 4).write_volatile(t1);
            for (i, w) in embedded_can::Frame::data(frame).chunks(4).enumerate() {
                let mut b = [0u8; 4];
                for (d, s) in b.iter_mut().zip(w) {
                    *d = *s;
                }
                ram(el + 8 + 4 * i).write_volatile(u32::from_le_bytes(b));
            }
        }
        write(TXBAR, 1 << put);
        Ok(None)
    }

    /// The oldest frame of RX FIFO 0; `WouldBlock` when empty. A FIFO overrun is reported once
    /// as `Overrun` (the frames still queued are returned by the following calls).
    #[inline]
    fn receive(&mut self) -> nb::Result<RawFrame, FdcanError> {
        const RF0L: u32 = 1 << 25;
        let s = read(RXF0S);
        if s & RF0L != 0 {
            write(IR, 1 << 2); // clear RF0L
            self.rx_overruns = self.rx_overruns.wrapping_add(1);
            return Err(nb::Error::Other(FdcanError::Overrun));
        }
        if s & 0xF == 0 {
            return Err(nb::Error::WouldBlock);
        }
        let get = ((s >> 8) & 0x3) as usize;
        let el = RXF0_OFFSET + get.min(2) * ELEMENT_BYTES;
        // SAFETY: RX FIFO 0 element `get` (< 3), filled per RXF0S.
        let (r0, r1) = unsafe { (ram(el).read_volatile(), ram(el + 4).read_volatile()) };
        let h = rx_header(r0, r1);
        let mut data = [0u8; 64];
        for (i, d) in data.chunks_exact_mut(4).take(h.len.div_ceil(4)).enumerate() {
            // SAFETY: data word i < 16 of the same element.
            let w = unsafe { ram(el + 8 + 4 * i).read_volatile() };
            d.copy_from_slice(&w.to_le_bytes());
        }
        write(RXF0A, get as u32);
        rx_frame(&h, &data).ok_or(nb::Error::Other(FdcanError::BadFrame))
    }
}
