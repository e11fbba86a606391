//! `mcu_vectors`: writes the test vectors that the Cortex-M image (`firmware/mcu`) replays under
//! QEMU, and that its closed-loop check compares against.
//!
//! For each case (K = 2, 4, 8 magnets: `eds-mg`, `ems-mg`, `tr06` of `hil-configs/`) it closes the
//! loop on the host: the plant's [`SensorSample`] (Eqs. 2–4 via `maglev_plant::Plant`, or the
//! built-in rigid-car model while the plant cannot levitate yet) crosses the CAN protocol as it
//! does on the MCU (`encode_sensor_sample` → the firmware's `CanNode`: `SensorAssembler` →
//! `Controller::step`, so the controller sees the same quantised values), and the host build's
//! [`CommandSample`] drives the plant for the next period. At tick 150 ([`OUTAGE_TICK`]) no
//! sensor frame is sent: the node's deadline path answers with the stale-sample hold. It records every tick's plant sample
//! (the MCU's emulated amplifiers encode it again) and the host's command:
//!
//! * `k<K>.bin` — header + one record per tick (format below, decoded by
//!   `firmware/mcu/src/vectors.rs`);
//! * `k<K>_params.rs` — the case's `ControllerParams` as a Rust expression (`{:?}` of the struct,
//!   which prints every f32 as its shortest round-trip decimal, so the image gets the same bits).
//!
//! File format (all little-endian `u32` words; f32 as their bits):
//! `MAGIC, FORMAT_VERSION, SAMPLE_VERSION, K, ticks, size_of::<SensorSample>(),
//! size_of::<CommandSample>(), bus` (bit 0 CAN FD, bit 1 accelerometer node, bit 2 truth frame,
//! bit 3 classic CAN gives the same commands, so the image replays the case on classic too),
//! outage tick (no frame sent that period; `u32::MAX` = none), and the host node's counts at the
//! end — deadline steps and lost ticks — which the image's node must reproduce,
//! then `ticks` records of the `#[repr(C)]` bytes of the `SensorSample` followed by those of the
//! expected `CommandSample`.
//!
//! Usage: `cargo run -p maglev-tests --bin mcu_vectors -- [--out DIR] [--ticks N]
//! [--source auto|plant|model]` (default `--out tests/vectors --ticks 300 --source auto`).
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use maglev_firmware::Controller;
use maglev_firmware::can_node::CanNode;
use maglev_scenario::VehicleDerived;
use maglev_scenario::{Scenario, ValidScenario};
use maglev_shared::can::{BusMode, ProtocolConfig, RawFrame, encode_sensor_sample};
use maglev_shared::params::ControllerParams;
use maglev_shared::status::sensor;
use maglev_shared::{CommandSample, GRAVITY_MPS2, MAX_MAGNETS, SAMPLE_VERSION, SensorSample};

/// First word of a vector file ("MGV1" in little-endian byte order).
const MAGIC: u32 = u32::from_le_bytes(*b"MGV1");
/// Version of the vector file layout; `firmware/mcu/src/vectors.rs` checks it.
const FORMAT_VERSION: u32 = 3;
/// The tick at which the whole bus goes silent for one period (no sensor frame arrives): the
/// node's deadline path answers it (`Controller::step_missing`, the stale-sample hold), on the
/// host and on the MCU alike.
const OUTAGE_TICK: u32 = 150;

/// The cases: scenario file (under `hil-configs/`) and its expected magnet count.
const CASES: [(&str, usize); 3] = [("eds-mg", 2), ("ems-mg", 4), ("tr06", 8)];

/// Where the sensor samples come from.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Source {
    /// `maglev_plant::Plant` (host-sim's plant).
    Plant,
    /// The built-in rigid car on a rigid guideway (Eqs. 1–4), see [`RigidCar`].
    Model,
    /// The plant if its first sample is a levitating car (gaps near h0), else the model.
    Auto,
}

fn main() {
    if let Err(e) = run() {
        eprintln!("mcu_vectors: error: {e:#}");
        std::process::exit(1);
    }
}

fn run() -> Result<()> {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    let root = manifest.parent().unwrap_or(manifest).to_path_buf();
    let mut out = root.join("tests/vectors");
    let mut ticks: u32 = 300;
    let mut source = Source::Auto;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--out" => out = PathBuf::from(args.next().context("--out needs a directory")?),
            "--ticks" => {
                let v = args.next().context("--ticks needs a number")?;
                ticks = v
                    .parse()
                    .with_context(|| format!("--ticks: `{v}` is not a tick count"))?;
                if !(10..=350).contains(&ticks) {
                    bail!(
                        "--ticks: {ticks} outside 10..=350 (3 cases of 160 bytes per tick must fit the 256 KiB flash beside the code)"
                    );
                }
            }
            "--source" => {
                source = match args.next().as_deref() {
                    Some("plant") => Source::Plant,
                    Some("model") => Source::Model,
                    Some("auto") => Source::Auto,
                    other => bail!("--source: expected plant|model|auto, got {other:?}"),
                }
            }
            "-h" | "--help" => {
                println!("usage: mcu_vectors [--out DIR] [--ticks N] [--source auto|plant|model]");
                return Ok(());
            }
            other => bail!("unknown argument `{other}` (try --help)"),
        }
    }
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create `{}`", out.display()))?;
    for (name, k) in CASES {
        let path = root.join("hil-configs").join(format!("{name}.toml"));
        let scenario = maglev_host_sim::scenario::load(&path, &[])?;
        if scenario.magnet_count() != k {
            bail!(
                "{}: vehicle.magnet_positions_m has {} entries, this case needs K = {k}",
                path.display(),
                scenario.magnet_count()
            );
        }
        let g =
            generate(&scenario, ticks, source).with_context(|| format!("case {name} (K = {k})"))?;
        let (records, used) = (&g.records, g.source);
        let cfg = protocol(&scenario)?;
        let classic = classic_agrees(&scenario, records)?;
        let bus = u32::from(cfg.mode == BusMode::Fd)
            | (u32::from(cfg.accel_node) << 1)
            | (u32::from(cfg.sim_truth) << 2)
            | (u32::from(classic) << 3);
        if !classic {
            eprintln!(
                "mcu_vectors: K={k}: classic CAN gives other commands than FD; no classic replay"
            );
        }
        write_case(
            &out,
            k,
            bus,
            &maglev_scenario::controller_params(&scenario),
            records,
            g.counts,
        )?;
        println!(
            "mcu_vectors: K={k} ({name}): {} ticks from the {used}, written to {}",
            records.len(),
            out.display()
        );
    }
    Ok(())
}

/// What one case produced.
struct Generated {
    records: Vec<(SensorSample, CommandSample)>,
    source: &'static str,
    /// The host node's deadline steps and lost ticks at the end.
    counts: [u32; 2],
}

/// Close the loop for `ticks` periods, with the bus silent at [`OUTAGE_TICK`].
fn generate(scenario: &ValidScenario, ticks: u32, source: Source) -> Result<Generated> {
    let params = maglev_scenario::controller_params(scenario);
    let use_plant = match source {
        Source::Plant => true,
        Source::Model => false,
        Source::Auto => plant_levitates(scenario)?,
    };
    let mut bus = HostBus::new(protocol(scenario)?, params);
    let mut records = Vec::with_capacity(ticks as usize);
    if use_plant {
        let mut plant = maglev_plant::Plant::new(scenario)?;
        for _ in 0..ticks {
            let sample = plant.sense();
            let command = bus.tick(&sample, records.len() as u32 == OUTAGE_TICK)?;
            plant.apply(&command);
            records.push((sample, command));
            if let Err(e) = plant.advance() {
                // The run ended (t_end or a stopping event such as contact): keep what was
                // recorded; a replay of that many ticks is still a full comparison.
                if records.len() < 50 {
                    return Err(e).context("the plant stopped within 50 ticks");
                }
                eprintln!(
                    "mcu_vectors: plant stopped after {} ticks ({e}); keeping them",
                    records.len()
                );
                break;
            }
        }
        Ok(Generated {
            records,
            source: "plant (maglev_plant::Plant)",
            counts: bus.counts(),
        })
    } else {
        let mut car = RigidCar::new(scenario);
        for _ in 0..ticks {
            let sample = car.sense();
            let command = bus.tick(&sample, records.len() as u32 == OUTAGE_TICK)?;
            car.apply(&command);
            car.advance();
            records.push((sample, command));
        }
        Ok(Generated {
            records,
            source: "built-in rigid-car model",
            counts: bus.counts(),
        })
    }
}

/// The bus of a scenario: FD or classic per `can.fd`, with the accelerometer node and the
/// simulation truth frame (the ideal-state LQR option needs it).
fn protocol(scenario: &ValidScenario) -> Result<ProtocolConfig> {
    let mode = if scenario.can.fd {
        BusMode::Fd
    } else {
        BusMode::Classic
    };
    ProtocolConfig::new(mode, scenario.magnet_count(), true, true)
        .with_context(|| format!("no CAN protocol for K = {}", scenario.magnet_count()))
}

/// The controller's CAN side exactly as the MCU runs it: the emulated amplifiers encode the
/// plant's sample into frames on a loopback endpoint, and the firmware's
/// [`CanNode`] (`poll` then `deadline`, as `firmware/mcu/src/tick.rs::control_tick`) assembles
/// them, steps the controller and transmits the command frames.
struct HostBus {
    cfg: ProtocolConfig,
    node: CanNode<Loopback>,
}

impl HostBus {
    fn new(cfg: ProtocolConfig, params: ControllerParams) -> Self {
        Self {
            cfg,
            node: CanNode::new(Loopback::default(), Controller::new(params), cfg),
        }
    }

    /// One period: `sample` on the bus (unless `silent`), the node's tick; returns the command
    /// it produced.
    fn tick(&mut self, sample: &SensorSample, silent: bool) -> Result<CommandSample> {
        // heapless::Vec<RawFrame, MAX_SENSOR_FRAMES>, named through the signature.
        let mut frames = Default::default();
        encode_sensor_sample::<RawFrame>(&self.cfg, sample, &mut frames)
            .map_err(|e| anyhow::anyhow!("tick {}: cannot encode: {e:?}", sample.tick))?;
        if !silent {
            self.node.can_mut().rx.extend(frames.iter().copied());
        }
        let _ = self.node.poll();
        let _ = self.node.deadline();
        self.node.can_mut().tx.clear();
        self.node
            .last_command()
            .copied()
            .with_context(|| format!("tick {}: the CAN node produced no command", sample.tick))
    }

    /// Deadline steps and lost ticks so far.
    fn counts(&self) -> [u32; 2] {
        [
            self.node.stats().steps_deadline,
            self.node.link_counters().lost_ticks,
        ]
    }
}

/// A host loopback CAN endpoint (the MCU's `SoftCan`): frames in, frames out, never full.
#[derive(Default)]
struct Loopback {
    rx: std::collections::VecDeque<RawFrame>,
    tx: Vec<RawFrame>,
}

/// [`Loopback`] cannot fail.
#[derive(Debug)]
struct Never;

impl embedded_can::Error for Never {
    fn kind(&self) -> embedded_can::ErrorKind {
        embedded_can::ErrorKind::Other
    }
}

impl embedded_can::nb::Can for Loopback {
    type Frame = RawFrame;
    type Error = Never;

    fn transmit(&mut self, frame: &RawFrame) -> nb::Result<Option<RawFrame>, Never> {
        self.tx.push(*frame);
        Ok(None)
    }

    fn receive(&mut self) -> nb::Result<RawFrame, Never> {
        self.rx.pop_front().ok_or(nb::Error::WouldBlock)
    }
}

/// Whether the same samples over classic CAN (one frame per amplifier, packed command frames)
/// give bit-identical commands: then the image replays the case on a classic bus too, against
/// the same expected commands (both layouts use the same scalings).
fn classic_agrees(
    scenario: &ValidScenario,
    records: &[(SensorSample, CommandSample)],
) -> Result<bool> {
    let fd = protocol(scenario)?;
    let cfg = ProtocolConfig::new(BusMode::Classic, fd.k(), fd.accel_node, fd.sim_truth)
        .context("no classic CAN protocol for this K")?;
    let mut bus = HostBus::new(cfg, maglev_scenario::controller_params(scenario));
    for (i, (sample, want)) in records.iter().enumerate() {
        let got = bus.tick(sample, i as u32 == OUTAGE_TICK)?;
        if command_bytes(&got) != command_bytes(want) {
            return Ok(false);
        }
    }
    Ok(true)
}

/// Whether the plant's first sample is a car levitating near h0 (all K gaps within ±50 % of h0).
fn plant_levitates(scenario: &ValidScenario) -> Result<bool> {
    let plant = maglev_plant::Plant::new(scenario)?;
    let s = plant.sense();
    let h0 = scenario.magnets.nominal_gap_m as f32;
    let k = scenario.magnet_count().min(MAX_MAGNETS);
    Ok(s.magnet_count as usize == k
        && s.gap_m[..k].iter().all(|h| (h - h0).abs() < 0.5 * h0)
        && s.current_a[..k].iter().any(|i| *i != 0.0))
}

/// Write `k<K>.bin` and `k<K>_params.rs` into `out`.
fn write_case(
    out: &Path,
    k: usize,
    bus: u32,
    params: &ControllerParams,
    records: &[(SensorSample, CommandSample)],
    counts: [u32; 2],
) -> Result<()> {
    let outage = if (OUTAGE_TICK as usize) < records.len() {
        OUTAGE_TICK
    } else {
        u32::MAX
    };
    let mut bytes = Vec::new();
    for w in [
        MAGIC,
        FORMAT_VERSION,
        SAMPLE_VERSION,
        k as u32,
        records.len() as u32,
        size_of::<SensorSample>() as u32,
        size_of::<CommandSample>() as u32,
        bus,
        outage,
        counts[0],
        counts[1],
    ] {
        bytes.extend_from_slice(&w.to_le_bytes());
    }
    for (s, c) in records {
        bytes.extend_from_slice(&sensor_bytes(s));
        bytes.extend_from_slice(&command_bytes(c));
    }
    let bin = out.join(format!("k{k}.bin"));
    std::fs::write(&bin, &bytes).with_context(|| format!("cannot write `{}`", bin.display()))?;
    let rs = out.join(format!("k{k}_params.rs"));
    let text = format!(
        "// Generated by `cargo run -p maglev-tests --bin mcu_vectors`; do not edit.\n{params:?}\n"
    );
    std::fs::write(&rs, text).with_context(|| format!("cannot write `{}`", rs.display()))?;
    Ok(())
}

/// The `#[repr(C)]` bytes of a sample, word by word in little-endian order (u32/f32 fields only).
fn sensor_bytes(s: &SensorSample) -> Vec<u8> {
    let mut w: Vec<u32> = vec![s.version, s.tick, s.magnet_count, s.status];
    w.extend(s.gap_m.iter().map(|x| x.to_bits()));
    w.extend(s.current_a.iter().map(|x| x.to_bits()));
    w.extend(
        [
            s.accel_mps2,
            s.truth_disp_m,
            s.truth_vel_mps,
            s.accel_front_mps2,
        ]
        .iter()
        .map(|x| x.to_bits()),
    );
    debug_assert_eq!(w.len() * 4, size_of::<SensorSample>());
    w.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// The `#[repr(C)]` bytes of a command, word by word in little-endian order.
fn command_bytes(c: &CommandSample) -> Vec<u8> {
    let mut w: Vec<u32> = vec![c.version, c.tick, c.magnet_count, c.status];
    w.extend(c.voltage_v.iter().map(|x| x.to_bits()));
    w.push(c.lqr_force_n.to_bits());
    w.extend(c.reserved.iter().map(|x| x.to_bits()));
    debug_assert_eq!(w.len() * 4, size_of::<CommandSample>());
    w.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// A rigid car (heave u, pitch θ; Eq. 1) on a rigid guideway with K magnets: gap
/// h_k = h0 + u + d_k θ (Eq. 2, u_j = r = 0), force G_k = κ0 (i_k/h_k)² (Eq. 3), coil law
/// Γ0 d(i_k/h_k)/dt + R0 i_k = V_k (Eq. 4), plus the command's LQR force. A lift of 2 % of the
/// weight acting 2 m ahead of the midpoint from tick 20 on (a gust) makes the controller work.
/// Integrated with 10 semi-implicit Euler sub-steps per control period. Used only until
/// `maglev_plant::Plant` levitates (`--source auto`).
struct RigidCar {
    k: usize,
    positions_m: Vec<f64>,
    h0_m: f64,
    r0_ohm: f64,
    kappa0: f64,
    inductance_hm: f64,
    mass_kg: f64,
    inertia_kgm2: f64,
    weight_n: f64,
    period_s: f64,
    /// Flux variable y_k = i_k/h_k [A/m].
    flux_apm: Vec<f64>,
    disp_m: f64,
    vel_mps: f64,
    pitch_rad: f64,
    pitch_rate_radps: f64,
    accel_mps2: f64,
    /// θ̈ of the last substep [rad/s²] (the front accelerometer reads ü + d_1 θ̈).
    pitch_accel_radps2: f64,
    voltage_v: Vec<f64>,
    lqr_force_n: f64,
    tick: u32,
}

impl RigidCar {
    fn new(s: &Scenario) -> Self {
        let d = VehicleDerived::from_scenario(s);
        let k = d.magnet_count.min(MAX_MAGNETS);
        Self {
            k,
            positions_m: s.vehicle.magnet_positions_m.to_vec(),
            h0_m: s.magnets.nominal_gap_m,
            r0_ohm: s.magnets.resistance_ohm,
            kappa0: d.kappa0,
            inductance_hm: d.inductance_hm,
            mass_kg: d.total_mass_kg,
            inertia_kgm2: d.pitch_inertia_kgm2,
            weight_n: d.weight_n,
            period_s: s.sim.control_period_s,
            flux_apm: vec![d.gamma0_apm; k],
            disp_m: 0.0,
            vel_mps: 0.0,
            pitch_rad: 0.0,
            pitch_rate_radps: 0.0,
            accel_mps2: 0.0,
            pitch_accel_radps2: 0.0,
            voltage_v: vec![d.bias_voltage_v; k],
            lqr_force_n: 0.0,
            tick: 0,
        }
    }

    fn gap_m(&self, j: usize) -> f64 {
        self.h0_m + self.disp_m + self.positions_m[j] * self.pitch_rad
    }

    fn sense(&self) -> SensorSample {
        let mut s = SensorSample::zeroed(self.k as u32);
        s.tick = self.tick;
        for j in 0..self.k {
            let h = self.gap_m(j);
            s.gap_m[j] = h as f32;
            s.current_a[j] = (self.flux_apm[j] * h) as f32;
        }
        s.accel_mps2 = self.accel_mps2 as f32;
        let d_front = self.positions_m.first().copied().unwrap_or(0.0);
        s.accel_front_mps2 = (self.accel_mps2 + d_front * self.pitch_accel_radps2) as f32;
        s.truth_disp_m = self.disp_m as f32;
        s.truth_vel_mps = self.vel_mps as f32;
        s.status = sensor::TRUTH_VALID
            | sensor::ACCEL_VALID
            | sensor::ACCEL_FRONT_VALID
            | (((1u32 << self.k) - 1) << sensor::MAGNET_VALID_SHIFT);
        s
    }

    fn apply(&mut self, c: &CommandSample) {
        for j in 0..self.k {
            self.voltage_v[j] = c.voltage_v[j] as f64;
        }
        self.lqr_force_n = c.lqr_force_n as f64;
    }

    fn advance(&mut self) {
        const SUB: u32 = 10;
        let dt = self.period_s / SUB as f64;
        let gust = if self.tick >= 20 {
            0.02 * self.weight_n
        } else {
            0.0
        };
        for _ in 0..SUB {
            let mut force = gust + self.lqr_force_n - self.mass_kg * GRAVITY_MPS2;
            let mut moment = gust * 2.0;
            for j in 0..self.k {
                let h = self.gap_m(j);
                let g = self.kappa0 * self.flux_apm[j] * self.flux_apm[j];
                force += g;
                moment += self.positions_m[j] * g;
                let i = self.flux_apm[j] * h;
                self.flux_apm[j] += dt * (self.voltage_v[j] - self.r0_ohm * i) / self.inductance_hm;
            }
            self.accel_mps2 = force / self.mass_kg;
            self.vel_mps += dt * self.accel_mps2;
            self.disp_m += dt * self.vel_mps;
            self.pitch_accel_radps2 = moment / self.inertia_kgm2;
            self.pitch_rate_radps += dt * self.pitch_accel_radps2;
            self.pitch_rad += dt * self.pitch_rate_radps;
        }
        self.tick += 1;
    }
}
