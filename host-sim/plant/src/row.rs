//! One recording row per tick from the state (the plant's only call into [`crate::Recording`]).

use crate::{LOW_MODE_LIMIT_HZ, Plant};

impl Plant {
    /// Fill the workspace row from the state and append it to the recording.
    pub(crate) fn record_row(&mut self) {
        let c = &self.recording.cols;
        let st = &self.state;
        let d = &self.p.geo.d;
        let row = &mut self.ws.row;
        row[c.t] = st.t_s;
        row[c.x] = self.p.geo.v * st.t_s;
        row[c.u[0]] = st.car.u_m;
        row[c.u[1]] = st.car.du_mps;
        row[c.u[2]] = st.car.ddu_mps2;
        row[c.theta[0]] = st.car.theta_rad;
        row[c.theta[1]] = st.car.dtheta_radps;
        row[c.theta[2]] = st.car.ddtheta_radps2;
        // one block of K columns at a time (one bounds check per block, not per value)
        let k = self.p.k;
        let car = &st.car;
        let rigid = [
            (c.disp_magnet, car.u_m, car.theta_rad),
            (c.vel_magnet, car.du_mps, car.dtheta_radps),
            (c.accel_magnet, car.ddu_mps2, car.ddtheta_radps2),
        ];
        for (first, u, th) in rigid {
            if let Some(block) = row.get_mut(first..first + k) {
                for (out, di) in block.iter_mut().zip(d) {
                    *out = u + di * th;
                }
            }
        }
        for (first, values) in [
            (c.gap, &st.gap_m),
            (c.voltage, &st.voltage_v),
            (c.force, &st.force_n),
        ] {
            if let (Some(block), Some(v)) = (row.get_mut(first..first + k), values.get(..k)) {
                block.copy_from_slice(v);
            }
        }
        if let Some(block) = row.get_mut(c.current..c.current + k) {
            for ((out, g), h) in block.iter_mut().zip(&st.gamma_apm).zip(&st.gap_m) {
                *out = g * h;
            }
        }
        row[c.lqr] = st.lqr_force_n;
        row[c.aero[0]] = st.aero.lift_n;
        row[c.aero[1]] = st.aero.moment_nm;
        row[c.iter[0]] = st.last_iterations as f64;
        row[c.iter[1]] = st.last_residual;
        // the three span blocks follow each other (`Columns::new`)
        let n = self.p.geo.spans;
        debug_assert!(c.mid_acc == c.mid_disp + n && c.mid_acc_low == c.mid_acc + n);
        if let Some(spans) = row.get_mut(c.mid_disp..c.mid_disp + 3 * n) {
            let (disp, acc) = spans.split_at_mut(n);
            let (acc, acc_low) = acc.split_at_mut(n);
            let touched = st.span_touched.iter().zip(&st.spans);
            let outs = disp.iter_mut().zip(acc.iter_mut()).zip(acc_low.iter_mut());
            for (j, (((od, oa), ol), (touched, span))) in outs.zip(touched).enumerate() {
                let (d, a, a_low) = if let Some(m) = self.free.midspan(j) {
                    m
                } else if *touched {
                    self.span.midspan(span, LOW_MODE_LIMIT_HZ)
                } else {
                    (0.0, 0.0, 0.0)
                };
                (*od, *oa, *ol) = (d, a, a_low);
            }
        }
        // spans after the last one touched were never loaded: their values are 0
        let live = st
            .span_touched
            .iter()
            .rposition(|t| *t)
            .map_or(0, |j| j + 1);
        self.recording.push_row(row, live);
    }
}
