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

use super::error::WriteError;
use super::float_text::Shortest;
use super::topics::{self, Topic};
use crate::link::LinkStats;
use crate::runner::TickRecord;

type Result<T, E = WriteError> = std::result::Result<T, E>;

/// Name of the metadata record holding the run's effective scenario (key `toml`).
pub const SCENARIO_METADATA: &str = "maglev.scenario";

/// An MCAP file being written record by record (memory: one open chunk).
pub struct McapLog<W: Write + Seek> {
    w: mcap::Writer<W>,
    /// The channels of [`topics::TICK_TOPICS`], in that order.
    tick_channels: [u16; 4],
    /// `/link`.
    link: u16,
    link_seq: u32,
    /// `/parameter_changes`.
    changes: u16,
    changes_seq: u32,
    /// `/plant` and the recording's channel names (its fields), once added.
    plant: Option<(u16, Vec<String>)>,
    json: String,
    plant_seq: u32,
    control_period_s: f64,
    seq: u32,
}

fn mcap_err(e: mcap::McapError) -> WriteError {
    WriteError::Mcap(e)
}

impl<W: Write + Seek> McapLog<W> {
    /// Start the file: header, and the channels of [`topics::TICK_TOPICS`], `/link` and
    /// `/parameter_changes` with their schemas.
    pub fn new(out: W, control_period_s: f64) -> Result<Self> {
        let mut w = write_options().create(out).map_err(mcap_err)?;
        let mut tick_channels = [0u16; 4];
        for (id, t) in tick_channels.iter_mut().zip(topics::TICK_TOPICS) {
            *id = add_topic(&mut w, &t)?;
        }
        let link = add_topic(&mut w, &topics::LINK)?;
        let changes = add_topic(&mut w, &topics::PARAMETER_CHANGES)?;
        Ok(Self {
            w,
            tick_channels,
            link,
            link_seq: 0,
            changes,
            changes_seq: 0,
            plant: None,
            json: String::new(),
            plant_seq: 0,
            control_period_s,
            seq: 0,
        })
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
        let schema = topics::plant_schema(names);
        let id = self
            .w
            .add_schema(topics::PLANT_SCHEMA_NAME, "jsonschema", schema.as_bytes())
            .map_err(mcap_err)?;
        let chan = self
            .w
            .add_channel(id, topics::PLANT_TOPIC, "json", &BTreeMap::new())
            .map_err(mcap_err)?;
        self.plant = Some((chan, names.to_vec()));
        Ok(())
    }

    /// Append one recorded row at time `t_s` to `/plant` (no-op before [`Self::add_plant`]).
    pub fn push_plant(&mut self, t_s: f64, row: &[f64]) -> Result<()> {
        self.push_plant_digits(t_s, row.iter().map(|v| Shortest::of(*v)))
    }

    /// [`Self::push_plant`] of a row whose digits are already computed.
    pub fn push_plant_digits(
        &mut self,
        t_s: f64,
        row: impl IntoIterator<Item = Shortest>,
    ) -> Result<()> {
        let Some((chan, names)) = &self.plant else {
            return Ok(());
        };
        topics::plant_json_from(names, row, &mut self.json);
        let t_ns = (t_s * 1e9).round().max(0.0) as u64;
        write_message(
            &mut self.w,
            *chan,
            self.plant_seq,
            t_ns,
            self.json.as_bytes(),
        )?;
        self.plant_seq = self.plant_seq.wrapping_add(1);
        Ok(())
    }

    /// Append one tick's messages on [`topics::TICK_TOPICS`].
    pub fn push(&mut self, r: &TickRecord) -> Result<()> {
        let t_ns = topics::tick_time_ns(r.sample.tick, self.control_period_s);
        for (chan, v) in self.tick_channels.into_iter().zip(topics::tick_messages(r)) {
            let data = serde_json::to_vec(&v)?;
            write_message(&mut self.w, chan, self.seq, t_ns, &data)?;
        }
        self.seq = self.seq.wrapping_add(1);
        Ok(())
    }

    /// Append one `/link` message: tick `r`'s controller state and the link's counters `s`.
    pub fn push_link(&mut self, r: &TickRecord, s: &LinkStats) -> Result<()> {
        let t_ns = topics::tick_time_ns(r.sample.tick, self.control_period_s);
        let data = serde_json::to_vec(&topics::link_json(r, s))?;
        write_message(&mut self.w, self.link, self.link_seq, t_ns, &data)?;
        self.link_seq = self.link_seq.wrapping_add(1);
        Ok(())
    }

    /// Append one `/parameter_changes` message: `name` went from `old` to `new` at `tick`.
    pub fn push_parameter_change(
        &mut self,
        tick: u64,
        name: &str,
        old: f64,
        new: f64,
    ) -> Result<()> {
        let t_ns = topics::tick_time_ns(tick as u32, self.control_period_s);
        let data = serde_json::to_vec(&topics::parameter_change_json(tick, name, old, new))?;
        write_message(&mut self.w, self.changes, self.changes_seq, t_ns, &data)?;
        self.changes_seq = self.changes_seq.wrapping_add(1);
        Ok(())
    }

    /// Write the summary and footer; returns the underlying writer.
    pub fn finish(mut self) -> Result<W> {
        self.w.finish().map_err(mcap_err)?;
        Ok(self.w.into_inner())
    }
}

/// zstd level of the chunks: 1, the fastest (the default, 3, made compression the largest cost
/// of `host-sim run`; lz4 was tried: no less CPU here and a file twice the size).
pub const ZSTD_LEVEL: u32 = 1;

/// The writer's options: zstd chunks at [`ZSTD_LEVEL`], compressed on the writing thread (no
/// zstd worker pool: on a loaded 2-core machine the pool competes with the tick loop). Any
/// MCAP reader with zstd reads the file; only the compressed bytes differ from the defaults.
fn write_options() -> mcap::WriteOptions {
    mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_level(ZSTD_LEVEL)
        .compression_threads(0)
}

/// Add `t`'s schema and channel (JSON).
fn add_topic<W: Write + Seek>(w: &mut mcap::Writer<W>, t: &Topic) -> Result<u16> {
    let id = w
        .add_schema(t.schema_name, "jsonschema", t.schema.as_bytes())
        .map_err(mcap_err)?;
    w.add_channel(id, t.topic, "json", &BTreeMap::new())
        .map_err(mcap_err)
}

/// One message stamped `t_ns` (log and publish time) on `channel_id`.
fn write_message<W: Write + Seek>(
    w: &mut mcap::Writer<W>,
    channel_id: u16,
    sequence: u32,
    t_ns: u64,
    data: &[u8],
) -> Result<()> {
    w.write_to_known_channel(
        &mcap::records::MessageHeader {
            channel_id,
            sequence,
            log_time: t_ns,
            publish_time: t_ns,
        },
        data,
    )
    .map_err(mcap_err)
}

/// Write the records of a run to `path` (zstd-compressed chunks), with the run's effective
/// scenario as TOML when given (what `host-sim replay` needs).
pub fn write(
    path: &Path,
    records: &[TickRecord],
    control_period_s: f64,
    scenario_toml: Option<&str>,
) -> Result<()> {
    let file = File::create(path).map_err(|e| WriteError::io("cannot create", path, e))?;
    let mut log = McapLog::new(BufWriter::new(file), control_period_s)?;
    if let Some(t) = scenario_toml {
        log.add_scenario(t)?;
    }
    for r in records {
        log.push(r)?;
    }
    log.finish()?.flush().map_err(WriteError::Flush)?;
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
                "/link" | "/parameter_changes" => {}
                t => panic!("unexpected topic {t}"),
            }
        }
        assert_eq!(n, (50, 50));
    }
}
