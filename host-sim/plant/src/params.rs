//! The constants of one run, derived once from the validated scenario.

use maglev_scenario::VehicleDerived;
use maglev_scenario::{EventAction, GuidewayLoadForm, LoopForm, Scenario};
use maglev_shared::params::lqr_gains;
use maglev_shared::sample::MAX_MAGNETS;

use crate::car::CarConsts;
use crate::coils::CoilConsts;
use crate::geometry::Geometry;
use crate::loop_closure::LoopClosure;
use crate::paper_loop::PaperLaw;
use crate::{PlantError, PlantOptions, Unusable};

/// Constants of one run.
#[derive(Clone, Debug)]
pub(crate) struct Params {
    /// K magnets.
    pub k: usize,
    pub geo: Geometry,
    pub car: CarConsts,
    pub coil: CoilConsts,
    /// Control period [s].
    pub period: f64,
    /// Plant step h [s].
    pub h: f64,
    pub substeps: u32,
    /// |g| limit of a command [N].
    pub lqr_limit: f64,
    /// V0_k = R0 γ0 h_k(0), the equilibrium voltages [V] (set with the initial state).
    pub v_bias: Vec<f64>,
    pub tol: f64,
    pub max_iter: u32,
    /// Gap band [m].
    pub band: (f64, f64),
    pub stop_contact: bool,
    pub stop_band: bool,
    /// The girder also carries F_y/K + M_z/d_k (NOTES #11).
    pub paper_load: bool,
}

impl Params {
    /// Derive the constants and the loop closure; errors name the scenario field.
    pub fn derive(
        s: &Scenario,
        dv: &VehicleDerived,
        opts: &PlantOptions,
    ) -> Result<(Self, LoopClosure), PlantError> {
        let k = dv.magnet_count;
        if k == 0 || k > MAX_MAGNETS {
            return Err(Unusable::MagnetCount(k).into());
        }
        let d: Vec<f64> = s.vehicle.magnet_positions_m.iter().copied().collect();
        let paper_load = s.guideway.load_form == GuidewayLoadForm::Paper;
        if paper_load && d.iter().any(|x| x.abs() < 1e-9) {
            return Err(Unusable::PaperLoadAtZero.into());
        }
        let period = s.sim.control_period_s;
        let (lqr_pos, lqr_vel) = lqr_gains(dv.total_mass_kg, s.controller.lqr.chi);
        let closure = match s.controller.loop_form {
            LoopForm::Paper => LoopClosure::Paper(PaperLaw {
                kp: s.controller.kp,
                ki: s.controller.ki,
                kd: s.controller.kd,
                lqr_pos,
                lqr_vel,
            }),
            LoopForm::Sampled => LoopClosure::Held,
        };
        let p = Params {
            k,
            geo: Geometry {
                d,
                v: s.speed_mps(),
                car_length: s.vehicle.length_m,
                approach: s.guideway.approach_length_m,
                span_length: s.guideway.span_length_m,
                spans: s.guideway.spans as usize,
                rigid: opts.rigid_guideway,
            },
            car: CarConsts {
                m0: dv.total_mass_kg,
                inertia: dv.pitch_inertia_kgm2,
                f0: dv.weight_n,
            },
            coil: CoilConsts {
                gamma0: dv.gamma0_apm,
                kappa0: dv.kappa0,
                ind: dv.inductance_hm,
                r0: s.magnets.resistance_ohm * s.plant_error.resistance_scale, // true R0
                h0: s.magnets.nominal_gap_m,
                v_min: s.magnets.voltage_min_v,
                v_max: s.magnets.voltage_max_v,
            },
            period,
            h: period / s.sim.substeps as f64,
            substeps: s.sim.substeps,
            lqr_limit: s.controller.lqr.force_limit_n,
            v_bias: vec![0.0; k],
            tol: s.sim.tolerance,
            max_iter: s.sim.max_iterations,
            band: (s.sim.gap_band_min_m, s.sim.gap_band_max_m),
            stop_contact: s.sim.on_contact == EventAction::Stop,
            stop_band: s.sim.on_gap_band == EventAction::Stop,
            paper_load,
        };
        Ok((p, closure))
    }
}
