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
        for i in 0..self.p.k {
            row[c.disp_magnet + i] = st.car.u_m + d[i] * st.car.theta_rad;
            row[c.vel_magnet + i] = st.car.du_mps + d[i] * st.car.dtheta_radps;
            row[c.accel_magnet + i] = st.car.ddu_mps2 + d[i] * st.car.ddtheta_radps2;
            row[c.gap + i] = st.gap_m[i];
            row[c.current + i] = st.gamma_apm[i] * st.gap_m[i];
            row[c.voltage + i] = st.voltage_v[i];
            row[c.force + i] = st.force_n[i];
        }
        row[c.lqr] = st.lqr_force_n;
        row[c.aero[0]] = st.aero.lift_n;
        row[c.aero[1]] = st.aero.moment_nm;
        row[c.iter[0]] = st.last_iterations as f64;
        row[c.iter[1]] = st.last_residual;
        for j in 0..self.p.geo.spans {
            let (d, a, a_low) = if let Some(m) = self.free.midspan(j) {
                m
            } else if st.span_touched[j] {
                self.span.midspan(&st.spans[j], LOW_MODE_LIMIT_HZ)
            } else {
                (0.0, 0.0, 0.0)
            };
            row[c.mid_disp + j] = d;
            row[c.mid_acc + j] = a;
            row[c.mid_acc_low + j] = a_low;
        }
        self.recording.push_row(row);
    }
}
