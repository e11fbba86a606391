//! Linear stability of the literal model with the Table 3 gains (NOTES #19): the poles of the
//! loop linearised on a rigid guideway (`crate::analysis`). It opens the report because it
//! explains the EDS-MG results; its verdict counts the EDS-MG contacts over every study's runs.

use std::path::Path;

use crate::studies::StudyError;

type Result<T, E = StudyError> = std::result::Result<T, E>;

use super::stats::contacts;
use super::{Finding, Outcome, Plan, ResultSet, Section, Study, Vehicle, Verdict};
use crate::analysis::{Gains, Pole, linear_stability};
use crate::report::Table;

/// The stability study.
pub struct Stability;

fn poles(p: &[Pole]) -> String {
    p.iter()
        .map(|z| format!("{:.3}{:+.3}i", z.re, z.im))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The finding: the Table 3 gains control the EDS-MG if its linear loop is stable.
fn finding(eds_stable: bool, eds_contacts: usize) -> Finding {
    Finding {
        figure: "EDS-MG stability".into(),
        claim: "Table 3 gains control the EDS-MG".into(),
        observed: format!(
            "linear model {}; {eds_contacts} EDS-MG runs reached contact",
            if eds_stable {
                "stable"
            } else {
                "unstable (NOTES #19)"
            }
        ),
        verdict: Verdict::from_bool(eds_stable),
    }
}

impl Study for Stability {
    fn evaluate(&self, plan: &Plan, runs: &ResultSet, _out: &Path) -> Result<Outcome> {
        let mut section = Section::new("Stability of the literal model (NOTES #19)");
        let mut table = Table::new([
            "vehicle",
            "gains (Kp, Ki, Kd)",
            "vertical poles [1/s]",
            "pitch poles [1/s]",
            "stable",
        ]);
        let mut eds_stable = true;
        for v in Vehicle::COMPARED {
            let s = plan.scenario(v);
            let g = Gains {
                kp: s.controller.kp,
                ki: s.controller.ki,
                kd: s.controller.kd,
            };
            let st = linear_stability(s, g);
            if v == Vehicle::EdsMg {
                eds_stable = st.is_stable();
            }
            table.row([
                v.name().to_string(),
                format!("{}, {}, {}", g.kp, g.ki, g.kd),
                poles(&st.vertical),
                poles(&st.pitch),
                if st.is_stable() { "yes" } else { "**no**" }.to_string(),
            ]);
        }
        section.table(table);
        section.paragraph(
            "Linearised on a rigid guideway (Eqs. 1–6 with Γ0 = 2κ0): the loop is stable only if \
             M0 (K_p + R0 h0) K_i > 2 (Γ0 + K_d) f0 R0. With h0 = 0.15 m the EDS-MG coil's Γ0 ≈ 18.7 is \
             100× the EMS-MG's, and the Table 3 gains leave a slow divergent oscillation: every EDS-MG \
             figure below is the transient of an unstable loop, long runs (low speeds) reach contact.",
        );
        let eds_contacts = contacts(runs.ok_of(Vehicle::EdsMg));
        Ok(Outcome {
            section,
            findings: vec![finding(eds_stable, eds_contacts)],
        })
    }

    fn opens_report(&self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::studies::RunKind;
    use crate::studies::testing::{contact, out_dir, plan, point, set, verdicts};

    #[test]
    fn verdict_flips_with_the_eds_gains() {
        let mut plan = plan();
        let runs = set(vec![
            (
                RunKind::NoWind,
                Vehicle::EdsMg,
                150.0,
                point(|m| m.events.push(contact())),
            ),
            (RunKind::NoWind, Vehicle::EdsMg, 300.0, point(|_| {})),
            (
                RunKind::NoWind,
                Vehicle::EmsMg,
                150.0,
                point(|m| m.events.push(contact())),
            ),
        ]);
        let out = out_dir("stability");
        // Table 3 gains: unstable (NOTES #19)
        let o = Stability.evaluate(&plan, &runs, &out).unwrap();
        assert_eq!(verdicts(&o), vec![Verdict::Differs]);
        assert!(
            o.findings[0]
                .observed
                .contains("1 EDS-MG runs reached contact")
        );
        // relay-tuned gains (tests/tests/studies.rs): stable
        let mut eds = plan.eds.clone().into_inner();
        (eds.controller.kp, eds.controller.ki, eds.controller.kd) = (1384.0, 53307.0, 14.98);
        plan.eds = eds.validate().unwrap();
        let o = Stability.evaluate(&plan, &runs, &out).unwrap();
        assert_eq!(verdicts(&o), vec![Verdict::Agrees]);
        assert!(Stability.opens_report());
    }
}
