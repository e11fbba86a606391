//! The own-deflection preview in the gap law (`gap_law` module docs item 7,
//! `maglev_firmware::span_bowl`): the modal gap errors the law regulates, for a car riding level
//! over its own bowl, against an independent f64 computation of the influence line.
mod common;

use maglev_firmware::gap_law::GapLaw;
use maglev_scenario::{Scenario, ValidScenario};
use maglev_shared::MAX_MAGNETS;

/// EMS-MG's geometry (4 magnets, 25 m spans, E I = 2.5e10 N·m²) under the gap law.
fn scenario(follow: f64, scale: f64) -> ValidScenario {
    let mut s: Scenario = (*common::gap_law_scenario()).clone();
    s.vehicle.magnet_positions_m = vec![9.375, 3.125, -3.125, -9.375];
    s.guideway.span_length_m = 25.0;
    s.guideway.spans = 4;
    s.guideway.flexural_rigidity_nm2 = 2.5e10;
    s.guideway.approach_length_m = 0.0;
    // Against the law without any preview (the rail preview is on by default; the bowl, when on,
    // replaces it).
    s.controller.gap.preview_scale = 0.0;
    s.controller.gap.bowl_preview_scale = scale;
    s.controller.gap.bowl_follow = follow;
    s.speed_kmh = 300.0;
    s.validate().expect("valid")
}

/// The rail height under each magnet [m] from the car's static weight, in f64: each magnet's
/// share M0 g / K (a symmetric layout: the minimum-norm split is equal), the simply supported
/// beam's influence line b x (L² − b² − x²)/(6 E I L) within a span, none across spans.
fn rail_f64(s: &Scenario, mid_m: f64, weight_n: f64) -> Vec<f64> {
    let (l, ei, n) = (
        s.guideway.span_length_m,
        s.guideway.flexural_rigidity_nm2,
        f64::from(s.guideway.spans),
    );
    let d = &s.vehicle.magnet_positions_m;
    let f = weight_n / d.len() as f64;
    let at = |x: f64| {
        let j = (x / l).floor();
        (j >= 0.0 && j < n).then_some((j, x - j * l))
    };
    d.iter()
        .map(|dk| {
            let Some((jk, pk)) = at(mid_m + dk) else {
                return 0.0;
            };
            -d.iter()
                .filter_map(|dj| at(mid_m + dj).filter(|(j, _)| *j == jk))
                .map(|(_, pj)| {
                    let (xs, xl) = (pk.min(pj), pk.max(pj));
                    let b = l - xl;
                    f * b * xs * (l * l - b * b - xs * xs) / (6.0 * ei * l)
                })
                .sum::<f64>()
        })
        .collect()
}

/// (heave, pitch) error tolerances from the table's interpolation bound per magnet (span_bowl
/// module docs: h²/8 · Σ F L/(4 E I) + h/4 · 0.0642 Σ F L²/(E I), h = L/BINS), plus 1e-8 m of
/// f32 round-off on gaps near 20 mm.
fn tolerances(s: &ValidScenario) -> (f64, f64) {
    let p = maglev_scenario::controller_params(s);
    let (l, ei) = (s.guideway.span_length_m, s.guideway.flexural_rigidity_nm2);
    let h = l / maglev_firmware::span_bowl::BINS as f64;
    let w = f64::from(p.total_mass_kg) * maglev_shared::GRAVITY_MPS2;
    let lerp = h * h / 8.0 * w * l / (4.0 * ei) + h / 4.0 * 0.0642 * w * l * l / ei + 1.0e-8;
    let d = &s.vehicle.magnet_positions_m;
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    let var: f64 = d.iter().map(|x| (x - mean).powi(2)).sum();
    let slope_sum: f64 = d.iter().map(|x| (x - mean).abs()).sum::<f64>() / var;
    (lerp, lerp * slope_sum)
}

/// The car midpoint's guideway position at `tick` (the bowl-on scenario's start and speed).
fn midpoint_m(s: &ValidScenario, tick: u32) -> f64 {
    let p = maglev_scenario::controller_params(&scenario(1.0, 1.0));
    assert_eq!(s.speed_kmh, 300.0);
    f64::from(p.gap_bowl_start_m) + s.speed_mps() * f64::from(p.period_s) * f64::from(tick)
}

/// Step the law once at `tick` with the gaps a level car at h0 over the bowl has,
/// h_k = h0 − z_k (Eq. 2 with u_v = θ_v = 0), and return its modal gap errors and the f64
/// projections of the measured ones.
fn errors_over_the_bowl(s: &ValidScenario, tick: u32) -> ([f32; 2], [f64; 2]) {
    let p = maglev_scenario::controller_params(s);
    let mut law = GapLaw::new(&p, p.period_s, 4);
    let mid = midpoint_m(s, tick);
    let z = rail_f64(
        s,
        mid,
        f64::from(p.total_mass_kg) * maglev_shared::GRAVITY_MPS2,
    );
    let mut gap = [0.0f32; MAX_MAGNETS];
    let mut cur = [0.0f32; MAX_MAGNETS];
    for k in 0..4 {
        gap[k] = (f64::from(p.nominal_gap_m) - z[k]) as f32;
        cur[k] = p.gamma0_apm * gap[k];
    }
    // The measured errors' projections (heave intercept, pitch slope) in f64.
    let d = &s.vehicle.magnet_positions_m;
    let e: Vec<f64> = z.iter().map(|z| -z).collect();
    let mean_d = d.iter().sum::<f64>() / 4.0;
    let var: f64 = d.iter().map(|x| (x - mean_d).powi(2)).sum();
    let slope = d.iter().zip(&e).map(|(x, e)| (x - mean_d) * e).sum::<f64>() / var;
    let icpt = e.iter().sum::<f64>() / 4.0 - slope * mean_d;
    let mut v = [0.0f32; MAX_MAGNETS];
    let out = law.step(tick, &gap, &cur, [0.0, 0.0], Some(0.0), None, &mut v);
    (out.gap_error, [icpt, slope])
}

/// α = 0 (ride level): the law's error is the measured one plus the bowl, i.e. zero for a level
/// car at h0 over its own bowl, on every phase of a span; with the preview off it is the bowl's
/// projection (several mm), which the law would follow.
#[test]
fn a_level_car_over_its_own_bowl_has_no_error_when_riding_level() {
    let on = scenario(0.0, 1.0);
    let off = scenario(0.0, 0.0);
    let mut largest_off = 0.0f64;
    // The midpoint from 12.5 m to 62.5 m (magnets on spans 0–2), 1 m steps: tick = x / (v T).
    let v_t = 300.0 / 3.6 * 1.0e-3;
    for x in 0..=50 {
        let tick = ((12.5 + x as f64) / v_t).round() as u32;
        let (e_on, _) = errors_over_the_bowl(&on, tick);
        let (e_off, want) = errors_over_the_bowl(&off, tick);
        // The table's interpolation bound (span_bowl module docs) on each magnet: the heave
        // weights sum to 1, the pitch weights' magnitudes to Σ|d_k − d̄|/Σ(d_k − d̄)².
        let (heave_tol, pitch_tol) = tolerances(&on);
        assert!(
            f64::from(e_on[0]).abs() < heave_tol,
            "tick {tick}: heave {}",
            e_on[0]
        );
        assert!(
            f64::from(e_on[1]).abs() < pitch_tol,
            "tick {tick}: pitch {}",
            e_on[1]
        );
        assert!(
            (f64::from(e_off[0]) - want[0]).abs() < 2.0e-8,
            "{e_off:?} {want:?}"
        );
        assert!(
            (f64::from(e_off[1]) - want[1]).abs() < 5.0e-9,
            "{e_off:?} {want:?}"
        );
        largest_off = largest_off.max(want[0].abs());
    }
    assert!(
        largest_off > 2.0e-3,
        "the bowl is several mm: {largest_off}"
    );
}

/// α = 1 (follow with preview): the error is the measured one plus z(now) − z(now + τ_p), the
/// bowl's change within the preview time, checked against the f64 influence line.
#[test]
fn following_the_bowl_shifts_the_error_by_its_change_ahead() {
    let s = scenario(1.0, 1.0);
    let p = maglev_scenario::controller_params(&s);
    let tp = f64::from(p.gap_bowl_preview_s);
    assert!(tp > 0.1 && tp < 1.0, "{tp}");
    let v = f64::from(p.gap_preview_speed_mps);
    let w = f64::from(p.total_mass_kg) * maglev_shared::GRAVITY_MPS2;
    let d = &s.vehicle.magnet_positions_m;
    let mean_d = d.iter().sum::<f64>() / 4.0;
    let var: f64 = d.iter().map(|x| (x - mean_d).powi(2)).sum();
    for tick in [200u32, 333, 555, 777] {
        let (e, _) = errors_over_the_bowl(&s, tick);
        let mid = midpoint_m(&s, tick);
        let ahead = rail_f64(&s, mid + v * tp, w);
        // e'_k = −z_k + z_k − z_k(ahead) = −z_k(ahead).
        let ek: Vec<f64> = ahead.iter().map(|z| -z).collect();
        let slope = d
            .iter()
            .zip(&ek)
            .map(|(x, e)| (x - mean_d) * e)
            .sum::<f64>()
            / var;
        let icpt = ek.iter().sum::<f64>() / 4.0 - slope * mean_d;
        let (heave_tol, pitch_tol) = tolerances(&s);
        // Two table look-ups (now and ahead).
        assert!(
            (f64::from(e[0]) - icpt).abs() < 2.0 * heave_tol,
            "tick {tick}: {e:?} vs {icpt}"
        );
        assert!(
            (f64::from(e[1]) - slope).abs() < 2.0 * pitch_tol,
            "tick {tick}: {e:?} vs {slope}"
        );
    }
}

/// A controller that joins a running plant (its first good sample is not tick 0) does not know
/// where the car is — on CAN its tick is the assembler's reconstruction from an 8-bit rolling
/// counter (≡ the plant's mod 256) — so it drops the model for good, also through a live
/// parameter change; one that started with the plant keeps it.
#[test]
fn a_controller_joining_a_running_plant_drops_the_bowl() {
    use maglev_firmware::Controller;
    let s = scenario(0.0, 1.0);
    let p = maglev_scenario::controller_params(&s);
    let plant = common::Plant::at_rest(&s);
    let mut fresh = Controller::new(p);
    fresh.step(&plant.sense(0));
    assert!(fresh.gap_law().bowl().active());
    let mut joined = Controller::new(p);
    joined.step(&plant.sense(1000));
    assert!(!joined.gap_law().bowl().active());
    let mut q = p;
    q.gap_k_gap *= 1.01;
    joined.apply_params(q);
    assert!(!joined.gap_law().bowl().active());
    fresh.apply_params(q);
    assert!(fresh.gap_law().bowl().active());
}
