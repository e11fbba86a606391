//! The span model's unit tests: recurrences, maps, the split and lazy steps, statics.

use super::mode_map::apply2;
use super::*;

#[test]
fn sines_match_direct() {
    let mut s = [0.0; 40];
    sines(0.37, &mut s);
    for (i, v) in s.iter().enumerate() {
        let n = (i + 1) as f64;
        assert!((v - (n * 0.37).sin()).abs() < 1e-12, "n = {n}");
    }
}

#[test]
fn exact_map_matches_free_oscillator() {
    // undamped ω = 3: q = cos(3t) from q=1, v=0
    let m = ModeMap::exact(3.0, 0.0, 0.1);
    let x = apply2(&m.a, [1.0, 0.0]);
    assert!((x[0] - (0.3f64).cos()).abs() < 1e-14);
    assert!((x[1] + 3.0 * (0.3f64).sin()).abs() < 1e-13);
    // constant load f: static response q = f/ω² is a fixed point
    let f = 2.0;
    let q0 = f / 9.0;
    let q1 = m.a[0][0] * q0 + (m.b0[0] + m.b1[0]) * f;
    assert!((q1 - q0).abs() < 1e-14);
}

#[test]
fn shaped_helpers_equal_the_point_forms_and_even_catch_up_matches_stepping() {
    let sp = SpanModel::new(25.0, 2.5e10, 3760.0, 15400.0, 20, 1e-3, ModalScheme::Exact).unwrap();
    let mut scratch = vec![0.0; 20];
    let mut shape = vec![0.0; 20];
    assert!(sp.shape_at(7.3, &mut shape));
    assert!(!sp.shape_at(-1e-9, &mut shape));
    let (mut a, mut b) = (vec![0.0; 20], vec![0.0; 20]);
    sp.add_point_load(7.3, 1.0e5, &mut a, &mut scratch);
    sp.add_shaped_load(&shape, 1.0e5, &mut b);
    assert_eq!(a, b);
    let mut st = SpanState::at_rest(20);
    let prev = st.clone();
    sp.step_into(&prev, &a, &mut st);
    let prev = st.clone();
    sp.step_into(&prev, &a, &mut st);
    assert_eq!(
        sp.deflection_m(&st, 7.3, &mut scratch),
        sp.deflection_from_shape(&st, &shape)
    );
    // 777 free steps: all modes stepped vs odd stepped + even caught up
    let (mut full, mut lazy) = (st.clone(), st.clone());
    for _ in 0..777 {
        sp.step_free(&mut full);
        sp.step_free_odd(&mut lazy);
    }
    for n in (0..20).step_by(2) {
        assert_eq!(full.q_m[n], lazy.q_m[n]);
        assert_eq!(full.qd_mps[n], lazy.qd_mps[n]);
    }
    sp.catch_up_even(&mut lazy, 777);
    for n in 0..20 {
        let scale = full.q_m[n].abs().max(1e-30);
        assert!((full.q_m[n] - lazy.q_m[n]).abs() <= 1e-10 * scale, "q{n}");
        let scale = full.qd_mps[n].abs().max(1e-30);
        assert!(
            (full.qd_mps[n] - lazy.qd_mps[n]).abs() <= 1e-10 * scale,
            "v{n}"
        );
    }
    assert_eq!(full.load_mps2, lazy.load_mps2);
}

#[test]
fn unforced_then_forced_step_is_step_into_bit_for_bit() {
    for scheme in [ModalScheme::Exact, ModalScheme::Newmark] {
        let sp = SpanModel::new(25.0, 2.5e10, 3760.0, 15400.0, 20, 1e-3, scheme).unwrap();
        let mut scratch = vec![0.0; 20];
        let mut st = SpanState::at_rest(20);
        let mut load = vec![0.0; 20];
        sp.add_point_load(3.1, 2.0e5, &mut load, &mut scratch);
        let mut next = st.clone();
        sp.step_into(&st, &load, &mut next);
        st = next;
        let mut load_end = vec![0.0; 20];
        sp.add_point_load(11.9, 1.7e5, &mut load_end, &mut scratch);
        let (mut direct, mut unforced, mut split) = (st.clone(), st.clone(), st.clone());
        sp.step_into(&st, &load_end, &mut direct);
        sp.unforced_step(&st, &mut unforced);
        sp.forced_step(&unforced, &load_end, &mut split);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&direct.q_m), bits(&split.q_m));
        assert_eq!(bits(&direct.qd_mps), bits(&split.qd_mps));
        assert_eq!(bits(&direct.load_mps2), bits(&split.load_mps2));
        assert_ne!(direct.q_m, st.q_m);
    }
}

#[test]
fn static_midspan_deflection_is_pl3_48ei() {
    let (l, ei, m) = (25.0, 2.5e10, 3760.0);
    let sp = SpanModel::new(l, ei, m, 0.0, 40, 1e-3, ModalScheme::Exact).unwrap();
    let mut load = vec![0.0; 40];
    let mut scratch = vec![0.0; 40];
    sp.add_point_load(l / 2.0, 1.0e5, &mut load, &mut scratch);
    // static q_n = f_n/ω_n²
    let st = SpanState {
        q_m: load
            .iter()
            .zip(sp.omega_radps.iter())
            .map(|(f, w)| f / (w * w))
            .collect(),
        qd_mps: vec![0.0; 40],
        load_mps2: load.clone(),
    };
    let d = sp.deflection_m(&st, l / 2.0, &mut scratch);
    let exact = -1.0e5 * l * l * l / (48.0 * ei);
    assert!((d - exact).abs() < 1e-5 * exact.abs(), "{d} vs {exact}");
}

#[test]
fn free_bank_is_step_free_odd_and_midspan_bit_for_bit() {
    let sp = SpanModel::new(25.0, 2.5e10, 3760.0, 15400.0, 20, 1e-3, ModalScheme::Exact).unwrap();
    let f_lim = 100.0;
    let mut states = Vec::new();
    for (x, p) in [(3.1, 2.0e5), (12.5, 1.0e5), (20.0, 3.0e5)] {
        let (mut scratch, mut load) = (vec![0.0; 20], vec![0.0; 20]);
        sp.add_point_load(x, p, &mut load, &mut scratch);
        let mut st = SpanState::at_rest(20);
        let mut next = st.clone();
        for _ in 0..5 {
            sp.step_into(&st, &load, &mut next);
            core::mem::swap(&mut st, &mut next);
        }
        states.push(st);
    }
    // spans 0, 2 and 4 of 5 held; lanes 1 and 3 lie between them (stepped, never read)
    let lanes = [0, 2, 4];
    let mut bank = FreeBank::new(&sp, 5, f_lim);
    let mut reference = states.clone();
    for (st, &j) in reference.iter_mut().zip(&lanes) {
        sp.step_free_odd(st);
        bank.hold(&sp, j, st, f_lim);
    }
    let bits = |m: (f64, f64, f64)| (m.0.to_bits(), m.1.to_bits(), m.2.to_bits());
    for _ in 0..300 {
        bank.step(&sp);
        for (st, &j) in reference.iter_mut().zip(&lanes) {
            sp.step_free_odd(st);
            assert_eq!(bits(bank.midspan(j).unwrap()), bits(sp.midspan(st, f_lim)));
        }
    }
    assert!(bank.midspan(1).is_none() && bank.midspan(3).is_none());
    assert_ne!(bank.midspan(0).unwrap().0, 0.0);
    for ((st, &j), before) in reference.iter().zip(&lanes).zip(&states) {
        let mut out = before.clone();
        bank.release(j, &mut out);
        assert!(!bank.is_held(j));
        for n in (0..20).step_by(2) {
            assert_eq!(out.q_m[n].to_bits(), st.q_m[n].to_bits(), "q{n}");
            assert_eq!(out.qd_mps[n].to_bits(), st.qd_mps[n].to_bits(), "v{n}");
            assert_eq!(out.load_mps2[n], 0.0);
        }
    }
}

#[test]
fn shapes_four_at_a_time_are_sines_bit_for_bit() {
    use super::lanes::{LANES, sines_rows};
    let modes = 20;
    let theta = [0.37, 1.91, 2.6, 0.05];
    for count in 1..=LANES {
        // rows 1, 2, 4, 5 of 6 (ascending, with gaps that must stay untouched)
        let rows = [1, 2, 4, 5];
        let mut out = vec![7.0; 6 * modes];
        sines_rows(&theta, &rows, count, modes, &mut out);
        for l in 0..LANES {
            let mut one = vec![0.0; modes];
            sines(theta[l], &mut one);
            let row = &out[rows[l] * modes..(rows[l] + 1) * modes];
            if l < count {
                let b = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(b(row), b(&one), "lane {l} of {count}");
            } else {
                assert!(row.iter().all(|v| *v == 7.0), "lane {l} of {count} written");
            }
        }
        assert!(
            out[..modes]
                .iter()
                .chain(&out[3 * modes..4 * modes])
                .all(|v| *v == 7.0)
        );
    }
}
