//! Host time of one `Controller::step` (K = 4, EMS-MG defaults) in the normal law, with the
//! measured estimator and the LQR on (the most work per tick), and on a faulty (held) tick.
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use maglev_firmware::Controller;
use maglev_scenario::{EstimatorForm, Scenario};
use maglev_shared::SensorSample;
use maglev_shared::status::sensor;

fn controller() -> Controller {
    let mut s = Scenario::default();
    s.controller.lqr.chi = 100.0;
    s.controller.estimator = EstimatorForm::Measured;
    s.controller.derivative_filter_s = 0.002;
    Controller::new(maglev_scenario::controller_params(
        &s.validate().expect("valid scenario"),
    ))
}

fn sample(tick: u32) -> SensorSample {
    let mut s = SensorSample::zeroed(4);
    s.tick = tick;
    s.status = sensor::ACCEL_VALID;
    for k in 0..4 {
        s.gap_m[k] = 0.02 + 1.0e-5 * k as f32;
        s.current_a[k] = 25.0 - 0.01 * k as f32;
    }
    s.accel_mps2 = 0.01;
    s
}

fn bench(c: &mut Criterion) {
    let mut ctl = controller();
    let mut tick = 0u32;
    c.bench_function("step_k4_normal", |b| {
        b.iter(|| {
            tick = tick.wrapping_add(1);
            black_box(ctl.step(black_box(&sample(tick))))
        })
    });
    let mut ctl = controller();
    let mut bad = sample(0);
    bad.gap_m[1] = f32::NAN;
    let mut tick = 0u32;
    c.bench_function("step_k4_faulty", |b| {
        b.iter(|| {
            tick = tick.wrapping_add(1);
            bad.tick = tick;
            black_box(ctl.step(black_box(&bad)))
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
