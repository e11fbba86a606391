//! DBC text for one bus, rendered from the protocol layout ([`maglev_shared::can::layout`]):
//! `host-sim dbc --magnets K` writes it, `hil-configs/maglev-k{2,4,8}.dbc` are its checked-in
//! output (a test fails when they drift).
//!
//! Each K gets its own file because the FD frames' lengths (8 + 5K, 8 + 2K padded) and the
//! classic frames present depend on K, and a strict DBC decoder (plain `cantools decode`)
//! refuses a frame whose length differs from the DBC's. Every frame is declared in the format it
//! is sent in on that bus: on an FD bus every frame, the 8-byte ones included, is an FD frame.

use std::fmt::Write as _;

use maglev_shared::MAX_MAGNETS;
use maglev_shared::can::BusMode;
use maglev_shared::can::layout::{self, Bus, Message, Node, Receivers, Signal, Value};

/// The bus a DBC is asked for is not one the protocol has.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum DbcError {
    /// K outside 1..=MAX_MAGNETS.
    #[error("--magnets {0}: the protocol carries 1..={MAX_MAGNETS} magnets")]
    MagnetCount(usize),
}

/// The file name a DBC for `k` magnets on `bus` is checked in under in `hil-configs/`.
pub fn file_name(k: usize, bus: Bus) -> String {
    match bus {
        Bus::Mode(BusMode::Fd) => format!("maglev-k{k}.dbc"),
        Bus::Mode(BusMode::Classic) => format!("maglev-k{k}-classic.dbc"),
        Bus::Reference => "maglev.dbc".to_string(),
    }
}

/// The command line that regenerates a DBC (written into its header comment).
fn command_line(k: usize, bus: Bus) -> String {
    let bus_arg = match bus {
        Bus::Mode(BusMode::Fd) => "",
        Bus::Mode(BusMode::Classic) => " --bus classic",
        Bus::Reference => " --bus reference",
    };
    format!("host-sim dbc --magnets {k}{bus_arg}")
}

/// The whole DBC for `k` magnets on `bus`.
pub fn render(k: usize, bus: Bus) -> Result<String, DbcError> {
    let msgs = layout::messages(k, bus).ok_or(DbcError::MagnetCount(k))?;
    let mut out = String::new();
    header(&mut out, k);
    for m in &msgs {
        message(&mut out, m, k);
    }
    comments(&mut out, &msgs, k, bus);
    attributes(&mut out, &msgs, bus);
    value_tables(&mut out, &msgs);
    Ok(out)
}

fn header(out: &mut String, k: usize) {
    out.push_str("VERSION \"maglev-hil 1\"\n\nNS_ :\n\tCM_\n\tBA_DEF_\n\tBA_\n\tVAL_\n\tBA_DEF_DEF_\n\nBS_:\n");
    let amps: Vec<String> = (0..k).map(|i| format!("Amp{i}")).collect();
    let _ = writeln!(
        out,
        "BU_: Controller {} AccelNode AccelFrontNode MagnetUnit LqrActuator PlantSim\n",
        amps.join(" ")
    );
}

/// `{k}` in a name or comment replaced by the index.
fn indexed(text: &str, index: Option<u8>) -> String {
    match index {
        Some(i) => text.replace("{k}", &i.to_string()),
        None => text.to_string(),
    }
}

fn signal_name(s: &Signal) -> String {
    match s.index {
        Some(i) => format!("{}{i}", s.name),
        None => s.name.to_string(),
    }
}

fn node(n: Node) -> String {
    match n {
        Node::Controller => "Controller".into(),
        Node::Amp(k) => format!("Amp{k}"),
        Node::AccelNode => "AccelNode".into(),
        Node::AccelFrontNode => "AccelFrontNode".into(),
        Node::MagnetUnit => "MagnetUnit".into(),
        Node::LqrActuator => "LqrActuator".into(),
        Node::PlantSim => "PlantSim".into(),
    }
}

fn receivers(r: Receivers, k: usize) -> String {
    match r {
        Receivers::Controller => "Controller".into(),
        Receivers::PlantSim => "PlantSim".into(),
        Receivers::Actuators => {
            let mut v: Vec<String> = (0..k).map(|i| format!("Amp{i}")).collect();
            v.push("LqrActuator".into());
            v.join(",")
        }
    }
}

/// A number as the DBC writes it: 12 significant digits, no trailing noise from the `f32`
/// factors (5e-7, not 4.99999998e-7).
fn num(x: f64) -> String {
    let rounded: f64 = format!("{x:.11e}").parse().unwrap_or(x);
    if rounded == 0.0 {
        "0".into()
    } else {
        format!("{rounded}")
    }
}

/// An `f32` factor as the decimal it was written as.
fn factor_f64(f: f32) -> f64 {
    format!("{f}").parse().unwrap_or(f64::from(f))
}

/// `(factor, min, max, signed)` of a signal in physical units.
fn scaling(v: &Value) -> (f64, f64, f64, bool) {
    match v {
        Value::Scaled(s) => {
            let f = factor_f64(s.factor);
            (
                f,
                f * f64::from(s.raw_min),
                f * f64::from(s.raw_max),
                s.signed,
            )
        }
        Value::Raw { factor, max, .. } => {
            let f = f64::from(*factor);
            (f, 0.0, f * f64::from(*max), false)
        }
    }
}

fn message(out: &mut String, m: &Message, k: usize) {
    let name = indexed(m.name, m.index);
    let _ = writeln!(out, "BO_ {} {name}: {} {}", m.id, m.len, node(m.sender));
    let rx = receivers(m.receivers, k);
    for s in &m.signals {
        let (factor, min, max, signed) = scaling(&s.value);
        let _ = writeln!(
            out,
            " SG_ {} : {}|{}@1{} ({},0) [{}|{}] \"{}\" {rx}",
            signal_name(s),
            s.start_bit,
            s.value.bits(),
            if signed { '-' } else { '+' },
            num(factor),
            num(min),
            num(max),
            s.unit,
        );
    }
    out.push('\n');
}

fn comments(out: &mut String, msgs: &[Message], k: usize, bus: Bus) {
    let what = match bus {
        Bus::Mode(BusMode::Fd) => format!("the CAN FD bus of a K = {k} scenario (can.fd = true)"),
        Bus::Mode(BusMode::Classic) => {
            format!("the classic CAN bus of a K = {k} scenario (can.fd = false)")
        }
        Bus::Reference => format!(
            "protocol reference: every message of both bus modes at K = {k} (decode a bus's \
             log with its maglev-kK.dbc instead)"
        ),
    };
    let _ = writeln!(
        out,
        "CM_ \"maglev-hil CAN protocol (docs/can-protocol.md), {what}. Generated by `{}` from \
         shared/src/can/layout.rs; do not edit.\";",
        command_line(k, bus)
    );
    for m in msgs {
        if !m.comment.is_empty() {
            let _ = writeln!(out, "CM_ BO_ {} \"{}\";", m.id, indexed(m.comment, m.index));
        }
        for s in m.signals.iter().filter(|s| !s.comment.is_empty()) {
            let _ = writeln!(
                out,
                "CM_ SG_ {} {} \"{}\";",
                m.id,
                signal_name(s),
                indexed(s.comment, s.index)
            );
        }
    }
}

fn attributes(out: &mut String, msgs: &[Message], bus: Bus) {
    out.push_str(
        "BA_DEF_ BO_ \"VFrameFormat\" ENUM \"StandardCAN\",\"ExtendedCAN\",\"reserved\",\"J1939PG\",\
         \"reserved\",\"reserved\",\"reserved\",\"reserved\",\"reserved\",\"reserved\",\"reserved\",\
         \"reserved\",\"reserved\",\"reserved\",\"StandardCAN_FD\",\"ExtendedCAN_FD\";\n\
         BA_DEF_ BO_ \"CANFD_BRS\" ENUM \"0\",\"1\";\n\
         BA_DEF_ \"BusType\" STRING ;\n\
         BA_DEF_DEF_ \"VFrameFormat\" \"StandardCAN\";\n\
         BA_DEF_DEF_ \"CANFD_BRS\" \"1\";\n\
         BA_DEF_DEF_ \"BusType\" \"CAN FD\";\n",
    );
    let bus_type = if bus == Bus::Mode(BusMode::Classic) {
        "CAN"
    } else {
        "CAN FD"
    };
    let _ = writeln!(out, "BA_ \"BusType\" \"{bus_type}\";");
    for m in msgs.iter().filter(|m| m.fd) {
        let _ = writeln!(out, "BA_ \"VFrameFormat\" BO_ {} 14;", m.id);
    }
}

fn value_tables(out: &mut String, msgs: &[Message]) {
    for m in msgs {
        for s in &m.signals {
            if let Value::Scaled(sc) = s.value {
                let _ = writeln!(
                    out,
                    "VAL_ {} {} {} \"Invalid\" ;",
                    m.id,
                    signal_name(s),
                    sc.invalid_raw()
                );
            }
        }
    }
}

/// Every DBC checked in under `hil-configs/`: `(K, bus)`.
pub const CHECKED_IN: [(usize, Bus); 7] = [
    (2, Bus::Mode(BusMode::Fd)),
    (4, Bus::Mode(BusMode::Fd)),
    (8, Bus::Mode(BusMode::Fd)),
    (2, Bus::Mode(BusMode::Classic)),
    (4, Bus::Mode(BusMode::Classic)),
    (8, Bus::Mode(BusMode::Classic)),
    (MAX_MAGNETS, Bus::Reference),
];

#[cfg(test)]
mod tests {
    use super::*;

    /// Fails when a checked-in DBC differs from the generator, naming the first differing line
    /// and the command that regenerates the file.
    #[test]
    fn checked_in_dbcs_match_the_generator() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../hil-configs");
        for (k, bus) in CHECKED_IN {
            let name = file_name(k, bus);
            let want = render(k, bus).unwrap();
            let have = std::fs::read_to_string(dir.join(&name)).unwrap_or_default();
            let first = want
                .lines()
                .zip(have.lines())
                .position(|(a, b)| a != b)
                .unwrap_or(want.lines().count().min(have.lines().count()));
            assert!(
                want == have,
                "hil-configs/{name} drifted from the layout at line {}: regenerate with `{} --out \
                 hil-configs/{name}`",
                first + 1,
                command_line(k, bus)
            );
        }
    }

    #[test]
    fn factors_print_as_written() {
        assert_eq!(num(factor_f64(5e-7)), "0.0000005");
        assert_eq!(num(factor_f64(0.02) * 32767.0), "655.34");
        assert_eq!(num(0.0), "0");
    }

    #[test]
    fn fd_dbc_declares_every_frame_fd() {
        let text = render(4, Bus::Mode(BusMode::Fd)).unwrap();
        assert!(text.contains("BO_ 368 FD_SENSOR: 32 MagnetUnit"));
        assert!(text.contains("BO_ 240 FD_COMMAND: 16 Controller"));
        assert!(text.contains("BA_ \"VFrameFormat\" BO_ 496 14;"));
        assert!(!text.contains("MAG0_SENSOR"));
        assert!(render(9, Bus::Reference).is_err());
    }
}
