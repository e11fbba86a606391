//! The one seam between the plant's physics and whatever closes the loop: the coil voltages
//! and the LQR force over a plant step come either from the command held since the last tick
//! (the rig's zero-order hold; the controller runs outside the plant) or from the paper's
//! continuous-time law ([`crate::paper_loop`]).

use crate::coils::{CoilConsts, CoilEnd, CoilStart};
use crate::paper_loop::PaperLaw;
use crate::state::CarState;

/// How the loop is closed over a plant step.
#[derive(Clone, Copy, Debug)]
pub(crate) enum LoopClosure {
    /// `sampled`: voltages and LQR force of the last command, held over the control period.
    Held,
    /// `paper`: the paper's law evaluated implicitly at the end of every plant step.
    Paper(PaperLaw),
}

impl LoopClosure {
    /// Whether commands given to `Plant::apply` take effect.
    pub fn takes_commands(&self) -> bool {
        matches!(self, LoopClosure::Held)
    }

    /// One coil over the step (Eq. 4): `held_v` is the held voltage, `bias_v` V0_k.
    #[inline]
    pub fn coil_step(
        &self,
        coil: &CoilConsts,
        h: f64,
        start: &CoilStart,
        held_v: f64,
        bias_v: f64,
    ) -> CoilEnd {
        match self {
            LoopClosure::Held => coil.held_voltage_step(h, start, held_v),
            LoopClosure::Paper(law) => law.coil_step(coil, h, start, bias_v),
        }
    }

    /// The car's end-of-step vertical acceleration ü1 (Eq. 1) for the external force `f_ext`
    /// (levitation + aerodynamics − weight) and the LQR force in effect.
    #[inline]
    pub fn vertical_acceleration(
        &self,
        c0: &CarState,
        f_ext: f64,
        held_lqr_n: f64,
        m0: f64,
        h: f64,
    ) -> (f64, f64) {
        match self {
            LoopClosure::Held => ((f_ext + held_lqr_n) / m0, held_lqr_n),
            LoopClosure::Paper(law) => law.vertical_acceleration(c0, f_ext, m0, h),
        }
    }
}
