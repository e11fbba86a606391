//! `samples.mcap`: every [`maglev_shared::SensorSample`] and [`maglev_shared::CommandSample`]
//! of a run as JSON messages on the topics `/sensor` and `/command` (viewable in Foxglove),
//! stamped with the simulated time t = tick · Δt (so two runs of one scenario give the same
//! stamps); the same samples bit for bit on `/sensor_raw` and `/command_raw` (their 32-bit words,
//! [`super::raw_sample`], what `host-sim replay` reads); the plant's rows on `/plant`; and the
//! effective scenario (file + `--set`, designed gains included) as the metadata record
//! [`SCENARIO_METADATA`] (key `toml`).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;

use anyhow::{Result, anyhow};
use serde_json::json;

use crate::runner::TickRecord;

const SENSOR_SCHEMA: &str = r#"{"type":"object","title":"maglev SensorSample v1","properties":{"tick":{"type":"integer"},"status":{"type":"integer"},"gap_m":{"type":"array","items":{"type":"number"}},"current_a":{"type":"array","items":{"type":"number"}},"accel_mps2":{"type":"number"},"truth_disp_m":{"type":"number"},"truth_vel_mps":{"type":"number"}}}"#;
const COMMAND_SCHEMA: &str = r#"{"type":"object","title":"maglev CommandSample v1","properties":{"tick":{"type":"integer"},"status":{"type":"integer"},"voltage_v":{"type":"array","items":{"type":"number"}},"lqr_force_n":{"type":"number"},"late":{"type":"boolean"},"lateness_us":{"type":"number"}}}"#;

const SENSOR_RAW_SCHEMA: &str = r#"{"type":"object","title":"maglev SensorSample v1, raw words","properties":{"tick":{"type":"integer"},"words":{"type":"array","items":{"type":"integer"},"description":"the #[repr(C)] fields in order as u32 (f32 as bits)"}}}"#;
const COMMAND_RAW_SCHEMA: &str = r#"{"type":"object","title":"maglev CommandSample v1, raw words","properties":{"tick":{"type":"integer"},"words":{"type":"array","items":{"type":"integer"},"description":"the #[repr(C)] fields in order as u32 (f32 as bits)"}}}"#;

/// Name of the metadata record holding the run's effective scenario (key `toml`).
pub const SCENARIO_METADATA: &str = "maglev.scenario";

/// An MCAP file being written record by record (memory: one open chunk).
pub struct McapLog<W: Write + Seek> {
    w: mcap::Writer<W>,
    sensor: u16,
    command: u16,
    sensor_raw: u16,
    command_raw: u16,
    /// `/plant` and the recording's channel names (its fields), once added.
    plant: Option<(u16, Vec<String>)>,
    json: String,
    plant_seq: u32,
    control_period_s: f64,
    seq: u32,
}

fn mcap_err(e: mcap::McapError) -> anyhow::Error {
    anyhow!("samples.mcap: {e}")
}

impl<W: Write + Seek> McapLog<W> {
    /// Start the file: header, schemas and the `/sensor` and `/command` channels.
    pub fn new(out: W, control_period_s: f64) -> Result<Self> {
        let mut w = mcap::Writer::new(out).map_err(mcap_err)?;
        let s_schema = w
            .add_schema(
                "maglev.SensorSample.v1",
                "jsonschema",
                SENSOR_SCHEMA.as_bytes(),
            )
            .map_err(mcap_err)?;
        let c_schema = w
            .add_schema(
                "maglev.CommandSample.v1",
                "jsonschema",
                COMMAND_SCHEMA.as_bytes(),
            )
            .map_err(mcap_err)?;
        let meta = BTreeMap::new();
        let sensor = w
            .add_channel(s_schema, "/sensor", "json", &meta)
            .map_err(mcap_err)?;
        let command = w
            .add_channel(c_schema, "/command", "json", &meta)
            .map_err(mcap_err)?;
        let (sensor_raw, command_raw) = Self::add_raw_channels(&mut w)?;
        Ok(Self {
            w,
            sensor,
            command,
            sensor_raw,
            command_raw,
            plant: None,
            json: String::new(),
            plant_seq: 0,
            control_period_s,
            seq: 0,
        })
    }

    /// The `/sensor_raw` and `/command_raw` channels with their schemas.
    fn add_raw_channels(w: &mut mcap::Writer<W>) -> Result<(u16, u16)> {
        let meta = BTreeMap::new();
        let mut add = |schema_name: &str, schema: &str, topic: &str| -> Result<u16> {
            let id = w
                .add_schema(schema_name, "jsonschema", schema.as_bytes())
                .map_err(mcap_err)?;
            w.add_channel(id, topic, "json", &meta).map_err(mcap_err)
        };
        let s = add(
            "maglev.SensorSampleRaw.v1",
            SENSOR_RAW_SCHEMA,
            "/sensor_raw",
        )?;
        let c = add(
            "maglev.CommandSampleRaw.v1",
            COMMAND_RAW_SCHEMA,
            "/command_raw",
        )?;
        Ok((s, c))
    }

    /// Record the run's effective scenario as TOML (metadata [`SCENARIO_METADATA`], key `toml`).
    pub fn add_scenario(&mut self, toml: &str) -> Result<()> {
        let metadata = BTreeMap::from([("toml".to_string(), toml.to_string())]);
        self.w
            .write_metadata(&mcap::records::Metadata {
                name: SCENARIO_METADATA.to_string(),
                metadata,
            })
            .map_err(mcap_err)
    }

    /// Add the `/plant` topic: one JSON message per recorded row, a field per
    /// [`maglev_plant::Channel`] named by its CSV name (`Channel::mcap_name`).
    pub fn add_plant(&mut self, names: &[String]) -> Result<()> {
        let props: Vec<String> = names
            .iter()
            .map(|n| format!("{n:?}:{{\"type\":\"number\"}}"))
            .collect();
        let schema = format!(
            r#"{{"type":"object","title":"maglev plant row","properties":{{{}}}}}"#,
            props.join(",")
        );
        let id = self
            .w
            .add_schema("maglev.PlantRow.v1", "jsonschema", schema.as_bytes())
            .map_err(mcap_err)?;
        let chan = self
            .w
            .add_channel(id, "/plant", "json", &BTreeMap::new())
            .map_err(mcap_err)?;
        self.plant = Some((chan, names.to_vec()));
        Ok(())
    }

    /// Append one recorded row at time `t_s` to `/plant` (no-op before [`Self::add_plant`]).
    pub fn push_plant(&mut self, t_s: f64, row: &[f64]) -> Result<()> {
        use std::fmt::Write as _;
        let Some((chan, names)) = &self.plant else {
            return Ok(());
        };
        self.json.clear();
        self.json.push('{');
        for (i, (n, v)) in names.iter().zip(row).enumerate() {
            if i > 0 {
                self.json.push(',');
            }
            let _ = write!(self.json, "\"{n}\":");
            if v.is_finite() {
                let _ = write!(self.json, "{v:e}");
            } else {
                self.json.push_str("null");
            }
        }
        self.json.push('}');
        let t_ns = (t_s * 1e9).round().max(0.0) as u64;
        self.w
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: *chan,
                    sequence: self.plant_seq,
                    log_time: t_ns,
                    publish_time: t_ns,
                },
                self.json.as_bytes(),
            )
            .map_err(mcap_err)?;
        self.plant_seq = self.plant_seq.wrapping_add(1);
        Ok(())
    }

    /// Append one tick's sample and command.
    pub fn push(&mut self, r: &TickRecord) -> Result<()> {
        let k = (r.sample.magnet_count as usize).min(maglev_shared::MAX_MAGNETS);
        let t_ns = (r.sample.tick as f64 * self.control_period_s * 1e9).round() as u64;
        let s = json!({
            "tick": r.sample.tick,
            "status": r.sample.status,
            "gap_m": &r.sample.gap_m[..k],
            "current_a": &r.sample.current_a[..k],
            "accel_mps2": r.sample.accel_mps2,
            "truth_disp_m": r.sample.truth_disp_m,
            "truth_vel_mps": r.sample.truth_vel_mps,
        });
        let kc = (r.command.magnet_count as usize).min(maglev_shared::MAX_MAGNETS);
        let c = json!({
            "tick": r.command.tick,
            "status": r.command.status,
            "voltage_v": &r.command.voltage_v[..kc],
            "lqr_force_n": r.command.lqr_force_n,
            "late": r.command_late,
            "lateness_us": r.lateness_ns as f64 / 1e3,
        });
        let s_raw =
            json!({"tick": r.sample.tick, "words": super::raw_sample::sensor_words(&r.sample)});
        let c_raw =
            json!({"tick": r.command.tick, "words": super::raw_sample::command_words(&r.command)});
        let messages = [
            (self.sensor, s),
            (self.command, c),
            (self.sensor_raw, s_raw),
            (self.command_raw, c_raw),
        ];
        for (chan, v) in messages {
            let data = serde_json::to_vec(&v)?;
            self.w
                .write_to_known_channel(
                    &mcap::records::MessageHeader {
                        channel_id: chan,
                        sequence: self.seq,
                        log_time: t_ns,
                        publish_time: t_ns,
                    },
                    &data,
                )
                .map_err(mcap_err)?;
        }
        self.seq = self.seq.wrapping_add(1);
        Ok(())
    }

    /// Write the summary and footer; returns the underlying writer.
    pub fn finish(mut self) -> Result<W> {
        self.w.finish().map_err(mcap_err)?;
        Ok(self.w.into_inner())
    }
}

/// Write the records of a run to `path` (zstd-compressed chunks), with the run's effective
/// scenario as TOML when given (what `host-sim replay` needs).
pub fn write(
    path: &Path,
    records: &[TickRecord],
    control_period_s: f64,
    scenario_toml: Option<&str>,
) -> Result<()> {
    let file =
        File::create(path).map_err(|e| anyhow!("cannot create `{}`: {e}", path.display()))?;
    let mut log = McapLog::new(BufWriter::new(file), control_period_s)?;
    if let Some(t) = scenario_toml {
        log.add_scenario(t)?;
    }
    for r in records {
        log.push(r)?;
    }
    log.finish()?.flush()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use maglev_shared::{CommandSample, SensorSample};

    #[test]
    fn round_trips_through_the_mcap_reader() {
        let mut recs = Vec::new();
        for i in 0..50u32 {
            let mut s = SensorSample::zeroed(4);
            s.tick = i;
            s.gap_m[2] = 0.02 + i as f32 * 1e-5;
            let mut c = CommandSample::zeroed(4);
            c.tick = i;
            c.voltage_v[1] = -3.5 * i as f32;
            recs.push(TickRecord {
                sample: s,
                command: c,
                lateness_ns: 0,
                command_late: i == 7,
            });
        }
        let path = std::env::temp_dir().join(format!("mcap-test-{}.mcap", std::process::id()));
        write(&path, &recs, 1e-3, None).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let _ = std::fs::remove_file(&path);
        let mut n = (0, 0);
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            let tick = v["tick"].as_u64().unwrap();
            assert_eq!(m.log_time, tick * 1_000_000);
            match m.channel.topic.as_str() {
                "/sensor" => {
                    n.0 += 1;
                    let g = v["gap_m"][2].as_f64().unwrap() as f32;
                    assert_eq!(g, 0.02 + tick as f32 * 1e-5);
                    assert_eq!(v["gap_m"].as_array().unwrap().len(), 4);
                }
                "/command" => {
                    n.1 += 1;
                    assert_eq!(
                        v["voltage_v"][1].as_f64().unwrap() as f32,
                        -3.5 * tick as f32
                    );
                    assert_eq!(v["late"].as_bool().unwrap(), tick == 7);
                }
                "/sensor_raw" | "/command_raw" => {
                    assert!(v["words"].as_array().unwrap().len() > 10);
                }
                t => panic!("unexpected topic {t}"),
            }
        }
        assert_eq!(n, (50, 50));
    }
}
