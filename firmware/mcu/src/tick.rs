//! The control tick: what the 1 kHz SysTick handler runs on the board, and nothing else.
//!
//! [`CanControlNode::tick`] works on any CAN peripheral behind [`embedded_can::nb::Can`] (a
//! board's FDCAN driver, or the emulated board's [`crate::soft_can::SoftCan`]), in three phases:
//! 1. [`CanControlNode::receive`]: drain the receive FIFO into the protocol's
//!    [`SensorAssembler`] (CRC, rolling counter, lost/repeated/stale/corrupt counting), and take
//!    this tick's [`SensorSample`]; if it is incomplete at the tick, close it (`expire`: last good
//!    values, `LINK_DEGRADED`), so the controller's safety rules see the loss;
//! 2. [`CanControlNode::step`]: [`Controller::step`] (Eqs. 5 and 14, safety reactions);
//! 3. [`CanControlNode::transmit`]: encode the [`CommandSample`] into the protocol's command
//!    frame(s) and queue them.
//!
//! It is the code whose instructions `scripts/mcu/budget.sh` counts and whose panic-freedom the
//! `tick-proof` build proves (README.md).
use embedded_can::nb::Can;
use heapless::Vec;
use maglev_firmware::Controller;
use maglev_shared::can::{
    MAX_COMMAND_FRAMES, MAX_SENSOR_FRAMES, ProtocolConfig, SensorAssembler, encode_command_sample,
};
use maglev_shared::params::ControllerParams;
use maglev_shared::{CommandSample, SensorSample};

/// Most frames read from the receive FIFO per tick (a babbling node cannot stall the tick).
pub const RX_FRAMES_PER_TICK: usize = 4 * MAX_SENSOR_FRAMES;

/// Link counts of the node itself (the assembler keeps the protocol's counts).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NodeCounters {
    /// Ticks whose sample was incomplete at the tick and was closed by `expire`.
    pub expired_ticks: u32,
    /// Command frames the peripheral refused (FIFO full or error).
    pub tx_refused: u32,
    /// Commands that could not be encoded (a protocol error; nothing was sent).
    pub encode_failed: u32,
}

/// The controller, the protocol's receive side and the last command.
pub struct CanControlNode {
    controller: Controller,
    cfg: ProtocolConfig,
    assembler: SensorAssembler,
    sample: SensorSample,
    command: CommandSample,
    counters: NodeCounters,
}

impl CanControlNode {
    /// A node whose controller is at rest for `params`, on a bus configured as `cfg`.
    pub fn new(params: ControllerParams, cfg: ProtocolConfig) -> Self {
        let k = cfg.k() as u32;
        Self {
            controller: Controller::new(params),
            cfg,
            assembler: SensorAssembler::new(cfg),
            sample: SensorSample::zeroed(k),
            command: CommandSample::zeroed(k),
            counters: NodeCounters::default(),
        }
    }

    /// One control period: [`Self::receive`], [`Self::step`], [`Self::transmit`].
    #[inline(never)]
    pub fn tick<C: Can>(&mut self, can: &mut C) {
        self.receive(can);
        self.step();
        self.transmit(can);
    }

    /// Phase 1: drain the receive FIFO and take this tick's sample.
    #[inline(never)]
    pub fn receive<C: Can>(&mut self, can: &mut C) {
        for _ in 0..RX_FRAMES_PER_TICK {
            match can.receive() {
                Ok(frame) => self.assembler.push(&frame),
                Err(_) => break,
            }
        }
        // The newest complete sample, if any arrived; else close the current tick now.
        let mut latest = None;
        while let Some(s) = self.assembler.pop_ready() {
            latest = Some(s);
        }
        self.sample = match latest {
            Some(s) => s,
            None => {
                self.counters.expired_ticks = self.counters.expired_ticks.wrapping_add(1);
                self.assembler.expire()
            }
        };
    }

    /// Phase 2: the control law on the sample of phase 1.
    #[inline(never)]
    pub fn step(&mut self) {
        self.command = self.controller.step(&self.sample);
    }

    /// Phase 3: encode the command and queue its frame(s).
    #[inline(never)]
    pub fn transmit<C: Can>(&mut self, can: &mut C) {
        let mut frames: Vec<C::Frame, MAX_COMMAND_FRAMES> = Vec::new();
        if encode_command_sample(&self.cfg, &self.command, &mut frames).is_err() {
            self.counters.encode_failed = self.counters.encode_failed.wrapping_add(1);
            return;
        }
        for f in &frames {
            if !matches!(can.transmit(f), Ok(None)) {
                self.counters.tx_refused = self.counters.tx_refused.wrapping_add(1);
            }
        }
    }

    /// The sample the controller saw this tick.
    pub fn sample(&self) -> &SensorSample {
        &self.sample
    }

    /// The command the controller produced this tick (before encoding).
    pub fn command(&self) -> &CommandSample {
        &self.command
    }

    /// The node's own counts.
    pub fn counters(&self) -> &NodeCounters {
        &self.counters
    }

    /// The protocol's receive counts.
    pub fn link(&self) -> &maglev_shared::can::LinkCounters {
        self.assembler.counters()
    }
}
