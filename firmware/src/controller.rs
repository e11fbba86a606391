//! The controller (skeleton; filled in by issue 2).
use maglev_shared::params::ControllerParams;
use maglev_shared::{CommandSample, SensorSample};

/// Per-magnet PID + LQR + estimator + safety.
pub struct Controller {
    params: ControllerParams,
}

impl Controller {
    /// A controller at rest for these parameters.
    pub fn new(params: ControllerParams) -> Self {
        Self { params }
    }

    /// One control period: the command answering `sample`.
    pub fn step(&mut self, sample: &SensorSample) -> CommandSample {
        let mut c = CommandSample::zeroed(self.params.magnet_count as u32);
        c.tick = sample.tick;
        c
    }
}
