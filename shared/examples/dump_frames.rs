//! Writes frames produced by the Rust encoder, with the physical values it was asked to encode,
//! for the independent cantools cross-check (`scripts/dbc_crosscheck.py`, `hil-configs/maglev.dbc`).
//!
//! `cargo run -p maglev-shared --example dump_frames -- [--json FILE] [--candump FILE]`
//!
//! JSON lines (default: stdout): `{"id", "data" (hex), "tick", "signals": {name: value|null},
//! "steps": {name: quantisation step}}`; `null` means NaN/∞ (sent as the Invalid marker).
//! Expected values are the inputs clamped to the documented range (the encoder saturates);
//! the signal names are the DBC's. The optional candump -L log holds the same frames.
#![allow(clippy::needless_range_loop)]

use std::fmt::Write as _;
use std::io::Write;

use embedded_can::{Frame, Id};
use maglev_shared::MAX_MAGNETS;
use maglev_shared::can::RawFrame;
use maglev_shared::can::frames::{
    Accel, CYCLES_PER_COUNT, CommandStatus, CommandVoltages, ControllerStatus, FdCommand, FdSensor,
    MagnetSensor, SimTruth,
};
use maglev_shared::can::handshake::{self, ConfigSet};
use maglev_shared::can::param_change;
use maglev_shared::can::scaling::{self, Scale};
use serde_json::{Map, Value, json};

struct Rng(u64);
impl Rng {
    fn unit(&mut self) -> f32 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 40) as f32 / (1u64 << 24) as f32
    }
}

/// Values to send for one scale: limits, one step inside, zero, random, beyond the limits, NaN.
fn values(s: &Scale, rng: &mut Rng) -> Vec<f32> {
    let span = s.max() - s.min();
    let mut v = vec![
        s.min(),
        s.max(),
        s.min() + s.factor,
        s.max() - s.factor,
        if s.min() < 0.0 {
            0.0
        } else {
            s.min() + 0.5 * span
        },
        s.max() + 0.25 * span,
        s.min() - 0.25 * span,
        f32::NAN,
    ];
    for _ in 0..8 {
        v.push(s.min() + span * rng.unit());
    }
    v
}

/// The value the encoder is specified to put on the wire: clamped to the range; NaN stays NaN.
fn expected(s: &Scale, v: f32) -> Value {
    if v.is_finite() {
        json!(v.clamp(s.min(), s.max()) as f64)
    } else {
        Value::Null
    }
}

struct Out {
    json: Vec<String>,
    candump: String,
    n: u32,
}

impl Out {
    fn add(
        &mut self,
        f: &RawFrame,
        tick: u32,
        sig: Vec<(String, &Scale, f32)>,
        ints: Vec<(String, u64)>,
    ) {
        let id = match f.id() {
            Id::Standard(s) => s.as_raw() as u32,
            Id::Extended(e) => e.as_raw(),
        };
        let hex: String = f.data().iter().fold(String::new(), |mut a, b| {
            let _ = write!(a, "{b:02X}");
            a
        });
        let mut signals = Map::new();
        let mut steps = Map::new();
        for (name, s, v) in sig {
            signals.insert(name.clone(), expected(s, v));
            steps.insert(name, json!(s.factor as f64));
        }
        for (name, v) in ints {
            signals.insert(name, json!(v));
        }
        // The handshake and live parameter-change frames carry no rolling counter.
        if !(handshake::ID_CFG_REQUEST..=param_change::ID_PARAM_ACK).contains(&(id as u16)) {
            signals.insert("Counter".into(), json!(tick & 0xFF));
        }
        self.json.push(
            json!({"id": id, "data": hex, "tick": tick, "signals": signals, "steps": steps})
                .to_string(),
        );
        let sep = if f.data().len() > 8 { "##1" } else { "#" };
        let _ = writeln!(
            self.candump,
            "({}.{:06}) vcan0 {id:03X}{sep}{hex}",
            1_700_000_000 + self.n / 1000,
            (self.n % 1000) * 1000
        );
        self.n += 1;
    }
}

fn sat(s: &Scale, v: f32) -> bool {
    v.is_finite() && (v > s.max() + 0.5 * s.factor || v < s.min() - 0.5 * s.factor)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let arg = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1).cloned())
    };
    let mut out = Out {
        json: Vec::new(),
        candump: String::new(),
        n: 0,
    };
    tick_frames(&mut out)?;
    let (set, sum) = handshake_frames(&mut out)?;
    param_change_frames(&mut out, &set, &sum)?;
    let json = out.json.join("\n") + "\n";
    match arg("--json") {
        Some(p) => std::fs::write(p, json)?,
        None => std::io::stdout().write_all(json.as_bytes())?,
    }
    if let Some(p) = arg("--candump") {
        std::fs::write(p, &out.candump)?;
    }
    eprintln!("dump_frames: {} frames", out.n);
    Ok(())
}

/// The live parameter change (issue 13): items of several transfers, commits and both acks.
fn param_change_frames(
    out: &mut Out,
    set: &ConfigSet,
    sum: &handshake::Summary,
) -> Result<(), Box<dyn std::error::Error>> {
    for (n, i) in [0usize, 17, 37, handshake::ITEM_COUNT - 1]
        .into_iter()
        .enumerate()
    {
        let seq = (n as u8).wrapping_mul(97);
        let f: RawFrame =
            param_change::encode_item(seq, i as u8, set.words[i]).ok_or("param item frame")?;
        out.add(
            &f,
            0,
            vec![],
            vec![
                ("Index".into(), i as u64),
                ("ItemCount".into(), handshake::ITEM_COUNT as u64),
                ("Seq".into(), u64::from(seq)),
                ("Value".into(), u64::from(set.words[i])),
            ],
        );
    }
    for (seq, tick16) in [(0u8, 0u16), (200, 0xFFFF), (42, 1234)] {
        let f: RawFrame = param_change::encode_commit(seq, tick16, set.digest() ^ u32::from(seq))
            .ok_or("param commit frame")?;
        out.add(
            &f,
            0,
            vec![],
            vec![
                ("Seq".into(), u64::from(seq)),
                ("Tick".into(), u64::from(tick16)),
                ("Digest".into(), u64::from(set.digest() ^ u32::from(seq))),
            ],
        );
    }
    for status in [param_change::ACK_APPLIED, param_change::ACK_REJECTED] {
        let a = param_change::Ack {
            status,
            tick16: 0x8001,
            digest: sum.digest.rotate_left(u32::from(status) * 7),
        };
        let f: RawFrame = param_change::encode_ack(&a).ok_or("param ack frame")?;
        out.add(
            &f,
            0,
            vec![],
            vec![
                ("Status".into(), u64::from(a.status)),
                ("Tick".into(), u64::from(a.tick16)),
                ("Digest".into(), u64::from(a.digest)),
            ],
        );
    }
    Ok(())
}

/// The frames of every tick: sensors, accelerometer, truth, commands and controller status,
/// over values that cross each scaling's range and the 8-bit counter's wrap.
/// The values each scaling's frames are built from (crossing their ranges).
struct Values {
    gaps: Vec<f32>,
    curs: Vec<f32>,
    accs: Vec<f32>,
    volts: Vec<f32>,
    forces: Vec<f32>,
    disps: Vec<f32>,
    vels: Vec<f32>,
}

/// The frames of every tick: sensors, accelerometer, truth, commands and controller status,
/// over values that cross each scaling's range and the 8-bit counter's wrap.
fn tick_frames(out: &mut Out) -> Result<(), Box<dyn std::error::Error>> {
    let mut rng = Rng(0x5EED_CAFE_F00D_1234);
    let vals = Values {
        gaps: values(&scaling::GAP, &mut rng),
        curs: values(&scaling::CURRENT, &mut rng),
        accs: values(&scaling::ACCEL, &mut rng),
        volts: values(&scaling::VOLTAGE, &mut rng),
        forces: values(&scaling::LQR_FORCE, &mut rng),
        disps: values(&scaling::TRUTH_DISP, &mut rng),
        vels: values(&scaling::TRUTH_VEL, &mut rng),
    };
    let mut tick: u32 = 250; // crosses the 8-bit counter wrap
    for i in 0..vals.gaps.len() {
        sensor_frames(out, &vals, i, tick)?;
        command_frames(out, &vals, i, tick)?;
        status_frame(out, i, tick)?;
        tick = tick.wrapping_add(1);
    }
    Ok(())
}

/// The front accelerometer's reading of tick `i`: another value of the same table, its own
/// valid pattern.
fn front_accel(accs: &[f32], i: usize) -> (f32, bool) {
    (accs[(i + 3) % accs.len()], i % 4 != 2)
}

/// Tick `tick`'s classic sensor frames, accelerometer and plant truth.
fn sensor_frames(
    out: &mut Out,
    vals: &Values,
    i: usize,
    tick: u32,
) -> Result<(), Box<dyn std::error::Error>> {
    let Values {
        gaps,
        curs,
        accs,
        disps,
        vels,
        ..
    } = vals;
    let n = gaps.len();

    // Classic sensor frames.
    for k in 0..MAX_MAGNETS {
        let (g, c) = (gaps[(i + k) % n], curs[(i + 2 * k) % n]);
        let m = MagnetSensor::new(k, g, c).ok_or("magnet")?;
        let e = m.encode::<RawFrame>(tick)?;
        let flags = u64::from(sat(&scaling::GAP, g)) | u64::from(sat(&scaling::CURRENT, c)) << 1;
        out.add(
            &e.frame,
            tick,
            vec![
                ("Gap".into(), &scaling::GAP, g),
                ("Current".into(), &scaling::CURRENT, c),
            ],
            vec![
                ("GapSat".into(), flags & 1),
                ("CurrentSat".into(), flags >> 1),
            ],
        );
    }
    let a = accs[i];
    let valid = i % 3 != 1;
    let e = Accel::new(a, valid).encode::<RawFrame>(tick)?;
    out.add(
        &e.frame,
        tick,
        vec![("Accel".into(), &scaling::ACCEL, a)],
        vec![
            ("AccelSat".into(), u64::from(sat(&scaling::ACCEL, a))),
            ("AccelValid".into(), u64::from(valid)),
        ],
    );
    let (af, front_valid) = front_accel(accs, i);
    let e = Accel::new(af, front_valid).encode_front::<RawFrame>(tick)?;
    out.add(
        &e.frame,
        tick,
        vec![("AccelFront".into(), &scaling::ACCEL, af)],
        vec![
            ("AccelFrontSat".into(), u64::from(sat(&scaling::ACCEL, af))),
            ("AccelFrontValid".into(), u64::from(front_valid)),
        ],
    );
    let t = SimTruth {
        disp_m: disps[i],
        vel_mps: vels[(i + 5) % n],
    };
    let e = t.encode::<RawFrame>(tick)?;
    out.add(
        &e.frame,
        tick,
        vec![
            ("TruthDisp".into(), &scaling::TRUTH_DISP, t.disp_m),
            ("TruthVel".into(), &scaling::TRUTH_VEL, t.vel_mps),
        ],
        vec![],
    );
    Ok(())
}

/// Tick `tick`'s command frames: classic (K = 8) and FD (K = 1 … 8).
fn command_frames(
    out: &mut Out,
    vals: &Values,
    i: usize,
    tick: u32,
) -> Result<(), Box<dyn std::error::Error>> {
    let Values {
        gaps,
        curs,
        accs,
        volts,
        forces,
        ..
    } = vals;
    let n = volts.len();
    // The FD sensor frames carry the accelerometer readings of the classic frames.
    let (a, valid) = (accs[i], i % 3 != 1);
    let (af, front_valid) = front_accel(accs, i);

    // Classic command frames, K = 8 (all three voltage groups; group 2 has 2 voltages).
    let mut v = [0.0f32; MAX_MAGNETS];
    for (k, x) in v.iter_mut().enumerate() {
        *x = volts[(i + 3 * k) % n];
    }
    let f = forces[i];
    let status = (i as u16 * 0x0123) & 0x7FFF;
    let mut any_v_sat = false;
    for j in 0..3 {
        let g = CommandVoltages::new(j, MAX_MAGNETS, &v).ok_or("group")?;
        let e = g.encode::<RawFrame>(tick)?;
        let mut sig = Vec::new();
        for q in 0..g.count as usize {
            let idx = 3 * j + q;
            any_v_sat |= sat(&scaling::VOLTAGE, v[idx]);
            sig.push((format!("Voltage{idx}"), &scaling::VOLTAGE, v[idx]));
        }
        out.add(&e.frame, tick, sig, vec![]);
    }
    let e = CommandStatus {
        lqr_force_n: f,
        status,
    }
    .encode::<RawFrame>(tick, any_v_sat)?;
    let s_sat = any_v_sat || sat(&scaling::LQR_FORCE, f);
    out.add(
        &e.frame,
        tick,
        vec![("LqrForce".into(), &scaling::LQR_FORCE, f)],
        vec![
            ("Status".into(), u64::from(status)),
            ("EncodeSat".into(), u64::from(s_sat)),
        ],
    );
    // FD frames for K = 1 … 8.
    let k = i % MAX_MAGNETS + 1;
    let mut g = [0.0f32; MAX_MAGNETS];
    let mut c = [0.0f32; MAX_MAGNETS];
    for q in 0..MAX_MAGNETS {
        g[q] = gaps[(i + q) % n];
        c[q] = curs[(i + 5 * q) % n];
    }
    let e = FdSensor::new(k, g, c, a, valid)
        .ok_or("fd sensor")?
        .with_front(af, front_valid)
        .encode::<RawFrame>(tick)?;
    let mut sig = vec![
        ("Accel".to_string(), &scaling::ACCEL, a),
        ("AccelFront".to_string(), &scaling::ACCEL, af),
    ];
    let mut mask = 0u64;
    for q in 0..k {
        sig.push((format!("Gap{q}"), &scaling::GAP, g[q]));
        sig.push((format!("Current{q}"), &scaling::CURRENT, c[q]));
        if sat(&scaling::GAP, g[q]) || sat(&scaling::CURRENT, c[q]) {
            mask |= 1 << q;
        }
    }
    out.add(
        &e.frame,
        tick,
        sig,
        vec![
            ("MagnetCount".into(), k as u64),
            ("AccelSat".into(), u64::from(sat(&scaling::ACCEL, a))),
            ("AccelValid".into(), u64::from(valid)),
            ("AccelFrontSat".into(), u64::from(sat(&scaling::ACCEL, af))),
            ("AccelFrontValid".into(), u64::from(front_valid)),
            ("SatMask".into(), mask),
        ],
    );
    let e = FdCommand::new(k, v, f, status)
        .ok_or("fd command")?
        .encode::<RawFrame>(tick)?;
    let mut sig = vec![("LqrForce".to_string(), &scaling::LQR_FORCE, f)];
    let mut fsat = sat(&scaling::LQR_FORCE, f);
    for q in 0..k {
        sig.push((format!("Voltage{q}"), &scaling::VOLTAGE, v[q]));
        fsat |= sat(&scaling::VOLTAGE, v[q]);
    }
    out.add(
        &e.frame,
        tick,
        sig,
        vec![
            ("MagnetCount".into(), k as u64),
            ("Status".into(), u64::from(status)),
            ("EncodeSat".into(), u64::from(fsat)),
        ],
    );
    Ok(())
}

/// Tick `tick`'s controller status frame.
fn status_frame(out: &mut Out, i: usize, tick: u32) -> Result<(), Box<dyn std::error::Error>> {
    // Controller status (board images): cycle counts incl. 0, odd values, saturation.
    let cyc = |x: u32| x.wrapping_mul(2_654_435_761) % 300_000;
    let st = ControllerStatus {
        cycles_min: if i == 0 { 0 } else { cyc(i as u32) / 3 },
        cycles_mean: cyc(i as u32 + 7),
        cycles_max: if i == 1 {
            1_000_000
        } else {
            cyc(i as u32 + 13)
        },
    };
    let e = st.encode::<RawFrame>(tick)?;
    // On the wire: rounded up to whole counts of 4 cycles, saturated at 0xFFFF counts.
    let wire = |c: u32| u64::from(c.div_ceil(CYCLES_PER_COUNT).min(0xFFFF) * CYCLES_PER_COUNT);
    out.add(
        &e.frame,
        tick,
        vec![],
        vec![
            ("CyclesMin".into(), wire(st.cycles_min)),
            ("CyclesMean".into(), wire(st.cycles_mean)),
            ("CyclesMax".into(), wire(st.cycles_max)),
        ],
    );
    Ok(())
}

/// The configuration handshake: both summaries and every item of both sides.
fn handshake_frames(
    out: &mut Out,
) -> Result<(ConfigSet, handshake::Summary), Box<dyn std::error::Error>> {
    let mut set = ConfigSet {
        version: u32::from(handshake::HANDSHAKE_VERSION),
        words: [0; handshake::ITEM_COUNT],
    };
    for (i, w) in set.words.iter_mut().enumerate() {
        *w = 0x3F80_0000u32.wrapping_add(0x0101_0101u32.wrapping_mul(i as u32));
    }
    set.words[1] = 4;
    let sum = set.summary();
    for id in [handshake::ID_CFG_REQUEST, handshake::ID_CFG_RESPONSE] {
        let f: RawFrame = handshake::encode_summary(id, &sum).ok_or("summary frame")?;
        out.add(
            &f,
            0,
            vec![],
            vec![
                ("Version".into(), u64::from(sum.version)),
                ("MagnetCount".into(), u64::from(sum.magnet_count)),
                ("ItemCount".into(), u64::from(sum.item_count)),
                ("Digest".into(), u64::from(sum.digest)),
            ],
        );
    }
    for id in [
        handshake::ID_CFG_ITEM_PLANT,
        handshake::ID_CFG_ITEM_CONTROLLER,
    ] {
        for i in 0..handshake::ITEM_COUNT {
            let f: RawFrame = handshake::encode_item(id, &set, i).ok_or("item frame")?;
            out.add(
                &f,
                0,
                vec![],
                vec![
                    ("Index".into(), i as u64),
                    ("ItemCount".into(), handshake::ITEM_COUNT as u64),
                    ("Reserved".into(), 0),
                    ("Value".into(), u64::from(set.words[i])),
                ],
            );
        }
    }
    Ok((set, sum))
}
