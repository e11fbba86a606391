//! The tuning procedure as a library call: P-only runs, the relay test and the rule
//! (Section 6.1), on the plant with the firmware controller. [`tune`] takes a typed
//! [`TuneOptions`]; the `host-sim tune` command and the reproduction's tuning study both call it.

use anyhow::{Result, anyhow};
use maglev_firmware::Controller;
use maglev_plant::Plant;
use maglev_scenario::VehicleDerived;
use maglev_scenario::{EventAction, LoopForm, Scenario, ValidScenario};
use maglev_shared::{CommandSample, SensorSample};
use serde::Serialize;

use super::oscillation::{Oscillation, analyse};
use crate::analysis::{Gains, LinearStability, linear_stability, ziegler_nichols};

/// What to run.
#[derive(Clone, Debug, PartialEq)]
pub struct TuneOptions {
    /// Running speed of the tuning runs [km/h] (Section 6.1: 600).
    pub speed_kmh: f64,
    /// Proportional gains of the P-only runs.
    pub kp: Vec<f64>,
    /// Length of each run [s].
    pub duration_s: f64,
    /// Relay amplitude d [V] (around the bias V0).
    pub relay_v: f64,
}

impl Default for TuneOptions {
    /// The command's defaults: 600 km/h, K_p 0.5–4 in steps of 0.5, 3 s, 25 V.
    fn default() -> Self {
        Self {
            speed_kmh: 600.0,
            kp: kp_grid(0.5, 4.0, 0.5),
            duration_s: 3.0,
            relay_v: 25.0,
        }
    }
}

/// `start, start + step, …` up to `stop` (inclusive within 1e-9 of a step).
pub fn kp_grid(start: f64, stop: f64, step: f64) -> Vec<f64> {
    let n = ((stop - start) / step + 1e-9).floor() as usize + 1;
    (0..n).map(|i| start + i as f64 * step).collect()
}

/// Parse `start:stop:step` (0 ≤ start ≤ stop, step > 0, at most 1000 values).
pub fn parse_kp_range(s: &str) -> Result<Vec<f64>> {
    let parts: Vec<&str> = s.split(':').collect();
    let bad = || anyhow!("--kp `{s}`: expected start:stop:step with step > 0");
    if parts.len() != 3 {
        return Err(bad());
    }
    let v: Vec<f64> = parts
        .iter()
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| bad())?;
    let (a, b, st) = (v[0], v[1], v[2]);
    if !(a.is_finite() && b.is_finite() && st.is_finite() && st > 0.0 && b >= a && a >= 0.0) {
        return Err(bad());
    }
    let n = ((b - a) / st + 1e-9).floor() as usize + 1;
    if n > 1000 {
        return Err(anyhow!("--kp `{s}`: {n} values, at most 1000"));
    }
    Ok(kp_grid(a, b, st))
}

/// One P-only run.
#[derive(Clone, Debug, Serialize)]
pub struct PRun {
    /// K_p.
    pub kp: f64,
    /// What ē did.
    pub oscillation: Oscillation,
    /// Whether a gap reached 0 (run stopped there).
    pub contact: bool,
    /// Seconds simulated.
    pub simulated_s: f64,
    /// Linear-model largest real part [1/s].
    pub linear_growth_per_s: f64,
}

/// The report written to tune.json.
#[derive(Clone, Debug, Serialize)]
pub struct TuneReport {
    /// Scenario name.
    pub scenario: String,
    /// P-only runs.
    pub p_only: Vec<PRun>,
    /// K_cr, T_cr from the P-only runs, if a steady oscillation was found.
    pub zn_critical: Option<(f64, f64)>,
    /// Gains from the rule applied to `zn_critical`.
    pub zn_gains: Option<Gains>,
    /// Relay test: (K_u, T_u).
    pub relay_critical: Option<(f64, f64)>,
    /// Gains from the rule applied to the relay result.
    pub relay_gains: Option<Gains>,
    /// Linear stability with the scenario's own gains (Table 3 in the shipped files).
    pub scenario_gains_stability: LinearStability,
    /// Linear stability with the relay-derived gains.
    pub relay_gains_stability: Option<LinearStability>,
    /// The relay-derived gains tried in the sampled closed loop: (contact, largest |ē|).
    pub relay_gains_closed_loop: Option<(bool, f64)>,
}

/// One P-only trace: (K_p, t [s], ē).
pub type Trace = (f64, Vec<f64>, Vec<f64>);

/// ē = Σ e_k / (K γ0) with e_k = γ0 − i_k/h_k.
fn average_error(s: &SensorSample, k: usize, gamma0: f64) -> f64 {
    let mut sum = 0.0;
    for m in 0..k {
        let h = s.gap_m[m] as f64;
        let e = if h != 0.0 {
            gamma0 - s.current_a[m] as f64 / h
        } else {
            0.0
        };
        sum += e;
    }
    sum / (k as f64 * gamma0)
}

/// The law used for one tuning run.
enum Law {
    Pid(Box<Controller>),
    Relay {
        amplitude_v: f64,
        bias_v: f64,
        gamma0: f64,
        state: [f64; 8],
    },
}

impl Law {
    /// The firmware controller with the gains of `s`.
    fn pid(s: &ValidScenario) -> Self {
        Law::Pid(Box::new(Controller::new(
            maglev_scenario::controller_params(s),
        )))
    }

    fn step(&mut self, s: &SensorSample, k: usize) -> CommandSample {
        match self {
            Law::Pid(c) => c.step(s),
            Law::Relay {
                amplitude_v,
                bias_v,
                gamma0,
                state,
            } => {
                let mut cmd = CommandSample::zeroed(k as u32);
                cmd.tick = s.tick;
                for (m, st) in state.iter_mut().enumerate().take(k) {
                    let h = s.gap_m[m] as f64;
                    let e = if h > 0.0 {
                        *gamma0 - s.current_a[m] as f64 / h
                    } else {
                        0.0
                    };
                    // relay with a small hysteresis (1e-4 of γ0) against chattering on noise
                    let eps = 1e-4 * *gamma0;
                    if e > eps {
                        *st = 1.0;
                    } else if e < -eps {
                        *st = -1.0;
                    }
                    cmd.voltage_v[m] = (*bias_v + *amplitude_v * *st) as f32;
                }
                cmd
            }
        }
    }
}

/// Run `law` on the plant of `s` for `duration_s`; returns (t, ē) and whether contact happened.
fn simulate(
    s: &ValidScenario,
    mut law: Law,
    duration_s: f64,
) -> Result<(Vec<f64>, Vec<f64>, bool)> {
    let mut plant = Plant::new(s).map_err(|e| anyhow!("{e}"))?;
    let d = VehicleDerived::from_scenario(s);
    let k = d.magnet_count;
    let dt = s.sim.control_period_s;
    let n = (duration_s.min(s.duration_s()) / dt).round() as usize;
    let mut t = Vec::with_capacity(n);
    let mut e = Vec::with_capacity(n);
    let mut contact = false;
    for i in 0..n {
        let sample = plant.sense();
        t.push(i as f64 * dt);
        e.push(average_error(&sample, k, d.gamma0_apm));
        if sample
            .gap_m
            .iter()
            .take(k)
            .any(|g| g.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater))
        {
            contact = true;
            break;
        }
        let cmd = law.step(&sample, k);
        plant.apply(&cmd);
        if plant.advance().is_err() {
            contact = true;
            break;
        }
    }
    Ok((t, e, contact))
}

fn tuning_scenario(base: &Scenario, speed_kmh: f64) -> Scenario {
    let mut s = base.clone();
    s.speed_kmh = speed_kmh;
    s.wind.enabled = false; // Section 6.1: aerodynamic forces excluded
    s.controller.lqr.chi = 0.0;
    s.controller.loop_form = LoopForm::Sampled;
    s.sim.on_contact = EventAction::Stop;
    s
}

/// `s0` with the gains `g` (validated: tuned gains may leave the declared ranges).
fn with_gains(s0: &ValidScenario, g: Gains) -> Result<ValidScenario> {
    let mut s = s0.scenario().clone();
    s.controller.kp = g.kp;
    s.controller.ki = g.ki;
    s.controller.kd = g.kd;
    Ok(s.validate()?)
}

/// The P-only runs, one per K_p, and their traces.
fn p_only_runs(s0: &ValidScenario, o: &TuneOptions) -> Result<(Vec<PRun>, Vec<Trace>)> {
    let mut p_only = Vec::new();
    let mut traces = Vec::new();
    for &kp in &o.kp {
        let g = Gains {
            kp,
            ki: 0.0,
            kd: 0.0,
        };
        let s = with_gains(s0, g)?;
        let (t, e, contact) = simulate(&s, Law::pid(&s), o.duration_s)?;
        p_only.push(PRun {
            kp,
            oscillation: analyse(&t, &e, 0.2),
            contact,
            simulated_s: t.last().copied().unwrap_or(0.0),
            linear_growth_per_s: linear_stability(&s, g).max_growth_per_s(),
        });
        traces.push((kp, t, e));
    }
    Ok((p_only, traces))
}

/// K_cr, T_cr: the first K_p whose envelope neither decays nor grows: at least three cycles, no
/// faster than 10 ticks, envelope within ±5 % per second, no contact.
fn critical_point(p_only: &[PRun], control_period_s: f64) -> Option<(f64, f64)> {
    p_only.iter().find_map(|r| {
        let o = &r.oscillation;
        let steady = o.period_s.is_finite()
            && o.period_s > 10.0 * control_period_s
            && o.peaks >= 6
            && o.growth_per_s.abs() < 0.05
            && !r.contact;
        steady.then_some((r.kp, o.period_s))
    })
}

/// A time series: (t [s], value).
pub type TimeSeries = (Vec<f64>, Vec<f64>);

/// The relay test: (K_u, T_u) if a limit cycle was found, and its (t, ē).
fn relay_test(s0: &ValidScenario, o: &TuneOptions) -> Result<(Option<(f64, f64)>, TimeSeries)> {
    let d = VehicleDerived::from_scenario(s0);
    let law = Law::Relay {
        amplitude_v: o.relay_v,
        bias_v: d.bias_voltage_v,
        gamma0: d.gamma0_apm,
        state: [1.0; 8],
    };
    let (t, e, _contact) = simulate(s0, law, o.duration_s)?;
    // ē is normalised by γ0: the amplitude of e itself is a·γ0.
    let osc = analyse(&t, &e, 0.5);
    let critical = (osc.period_s.is_finite() && osc.amplitude > 0.0).then(|| {
        let a_e = osc.amplitude * d.gamma0_apm;
        (4.0 * o.relay_v / (std::f64::consts::PI * a_e), osc.period_s)
    });
    Ok((critical, (t, e)))
}

/// Run the whole procedure on `base`: the report and the P-only traces.
pub fn tune(base: &Scenario, o: &TuneOptions) -> Result<(TuneReport, Vec<Trace>)> {
    let (r, traces, _) = tune_with_relay_trace(base, o)?;
    Ok((r, traces))
}

/// [`tune`], also returning the relay test's (t, ē).
pub fn tune_with_relay_trace(
    base: &Scenario,
    o: &TuneOptions,
) -> Result<(TuneReport, Vec<Trace>, TimeSeries)> {
    let s0 = tuning_scenario(base, o.speed_kmh).validate()?;
    let (p_only, traces) = p_only_runs(&s0, o)?;
    let zn_critical = critical_point(&p_only, s0.sim.control_period_s);
    let (relay_critical, relay_trace) = relay_test(&s0, o)?;
    let relay_gains = relay_critical.map(|(k, t)| ziegler_nichols(k, t));
    let relay_gains_closed_loop = match relay_gains {
        Some(g) => {
            let s = with_gains(&s0, g)?;
            let (_, e, contact) = simulate(&s, Law::pid(&s), o.duration_s)?;
            Some((contact, e.iter().fold(0.0f64, |m, v| m.max(v.abs()))))
        }
        None => None,
    };
    let own = Gains {
        kp: base.controller.kp,
        ki: base.controller.ki,
        kd: base.controller.kd,
    };
    let report = TuneReport {
        scenario: base.name.to_string(),
        p_only,
        zn_critical,
        zn_gains: zn_critical.map(|(k, t)| ziegler_nichols(k, t)),
        relay_critical,
        relay_gains,
        scenario_gains_stability: linear_stability(&s0, own),
        relay_gains_stability: relay_gains.map(|g| linear_stability(&s0, g)),
        relay_gains_closed_loop,
    };
    Ok((report, traces, relay_trace))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kp_range_parsing() {
        assert_eq!(
            parse_kp_range("0.5:2:0.5").unwrap(),
            vec![0.5, 1.0, 1.5, 2.0]
        );
        assert!(parse_kp_range("1:0:1").is_err());
        assert!(parse_kp_range("a:b").is_err());
        assert!(parse_kp_range("0:1:0").is_err());
        assert_eq!(
            parse_kp_range("0.5:4:0.5").unwrap(),
            TuneOptions::default().kp
        );
        assert_eq!(parse_kp_range("1:3:1").unwrap(), kp_grid(1.0, 3.0, 1.0));
    }
}
