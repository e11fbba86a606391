//! Open-loop replay of a recorded run: the run's sensor samples (`/sensor_raw` of its
//! `samples.mcap`) are fed to a fresh firmware [`Controller`] built from the run's effective
//! scenario (the MCAP's [`SCENARIO_METADATA`] record, optionally changed by `--set`), and every
//! command it returns must equal the recorded one (`/command_raw`) bit for bit — a regression
//! check for controller changes (`host-sim replay`).
//!
//! What is compared is what the controller produced, before any link: a replay reproduces an
//! `inproc` or `iceoryx2` lockstep run exactly. A CAN run's controller saw the quantised frames,
//! and a realtime run may have applied a late command twice; those differ by design.

use std::path::{Path, PathBuf};

use maglev_firmware::Controller;
use maglev_shared::{CommandSample, MAX_MAGNETS, SensorSample};

use crate::output::mcap_log::SCENARIO_METADATA;
use crate::output::raw_sample::{self, COMMAND_WORDS};

/// Why a replay could not run or did not reproduce the recording.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The file cannot be read.
    #[error("cannot read `{}`: {source}", path.display())]
    Read {
        /// The MCAP file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is not a readable MCAP.
    #[error("`{}` is not a readable MCAP file: {detail}", path.display())]
    Mcap {
        /// The MCAP file.
        path: PathBuf,
        /// The reader's error.
        detail: String,
    },
    /// The recording has no scenario record (written by host-sim before replay existed).
    #[error("`{}` has no `{SCENARIO_METADATA}` metadata record: record the run again with this host-sim", path.display())]
    NoScenario {
        /// The MCAP file.
        path: PathBuf,
    },
    /// The recorded scenario (with `--set`) does not load.
    #[error("the recorded scenario: {}", crate::error_chain(.0))]
    Scenario(crate::scenario::LoadError),
    /// A raw message that does not decode.
    #[error("{topic} message {index}: {detail}")]
    BadMessage {
        /// Its topic.
        topic: &'static str,
        /// Its position on the topic (0-based).
        index: usize,
        /// What is wrong.
        detail: String,
    },
    /// Not one command per sensor sample.
    #[error("{sensors} sensor samples but {commands} commands recorded")]
    Unpaired {
        /// `/sensor_raw` messages.
        sensors: usize,
        /// `/command_raw` messages.
        commands: usize,
    },
    /// Nothing to replay.
    #[error("`{}` holds no /sensor_raw samples", path.display())]
    Empty {
        /// The MCAP file.
        path: PathBuf,
    },
    /// The replayed command differs from the recorded one.
    #[error(
        "tick {tick}: {field} differs: recorded {recorded} (0x{recorded_bits:08X}), replayed \
         {replayed} (0x{replayed_bits:08X}) — the controller does not reproduce the recording"
    )]
    Mismatch {
        /// The tick.
        tick: u32,
        /// The field, e.g. `voltage_v[2]`.
        field: String,
        /// The recorded value, as text.
        recorded: String,
        /// The recorded word.
        recorded_bits: u32,
        /// The replayed value, as text.
        replayed: String,
        /// The replayed word.
        replayed_bits: u32,
    },
}

/// A replay that reproduced the recording.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Replayed {
    /// Ticks replayed (every recorded one).
    pub ticks: usize,
}

/// The recorded run: its scenario and the raw sample / command words per tick.
struct Recording {
    scenario_toml: String,
    sensors: Vec<SensorSample>,
    commands: Vec<CommandSample>,
}

/// Replay `path` with `sets` applied to the recorded scenario.
pub fn replay(path: &Path, sets: &[String]) -> Result<Replayed, ReplayError> {
    let bytes = std::fs::read(path).map_err(|source| ReplayError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let rec = read_recording(path, &bytes)?;
    let scenario =
        crate::scenario::from_toml_str(&rec.scenario_toml, sets).map_err(ReplayError::Scenario)?;
    if rec.sensors.is_empty() {
        return Err(ReplayError::Empty {
            path: path.to_path_buf(),
        });
    }
    if rec.sensors.len() != rec.commands.len() {
        return Err(ReplayError::Unpaired {
            sensors: rec.sensors.len(),
            commands: rec.commands.len(),
        });
    }
    let mut controller = Controller::new(maglev_scenario::controller_params(&scenario));
    for (s, recorded) in rec.sensors.iter().zip(&rec.commands) {
        let replayed = controller.step(s);
        compare(s.tick, recorded, &replayed)?;
    }
    Ok(Replayed {
        ticks: rec.sensors.len(),
    })
}

fn mcap_error(path: &Path, e: impl std::fmt::Display) -> ReplayError {
    ReplayError::Mcap {
        path: path.to_path_buf(),
        detail: e.to_string(),
    }
}

/// The scenario record and the raw channels of an MCAP file.
fn read_recording(path: &Path, bytes: &[u8]) -> Result<Recording, ReplayError> {
    let mut scenario_toml = None;
    for rec in mcap::read::LinearReader::new(bytes).map_err(|e| mcap_error(path, e))? {
        if let mcap::records::Record::Metadata(m) = rec.map_err(|e| mcap_error(path, e))?
            && m.name == SCENARIO_METADATA
        {
            scenario_toml = m.metadata.get("toml").cloned();
        }
    }
    let scenario_toml = scenario_toml.ok_or_else(|| ReplayError::NoScenario {
        path: path.to_path_buf(),
    })?;
    let mut sensors = Vec::new();
    let mut commands = Vec::new();
    for m in mcap::MessageStream::new(bytes).map_err(|e| mcap_error(path, e))? {
        let m = m.map_err(|e| mcap_error(path, e))?;
        match m.channel.topic.as_str() {
            "/sensor_raw" => {
                let w = words("/sensor_raw", sensors.len(), &m.data)?;
                let s = raw_sample::sensor_from_words(&w)
                    .map_err(|e| bad("/sensor_raw", sensors.len(), e))?;
                sensors.push(s);
            }
            "/command_raw" => {
                let w = words("/command_raw", commands.len(), &m.data)?;
                let c = raw_sample::command_from_words(&w)
                    .map_err(|e| bad("/command_raw", commands.len(), e))?;
                commands.push(c);
            }
            _ => {}
        }
    }
    Ok(Recording {
        scenario_toml,
        sensors,
        commands,
    })
}

fn bad(topic: &'static str, index: usize, e: impl std::fmt::Display) -> ReplayError {
    ReplayError::BadMessage {
        topic,
        index,
        detail: e.to_string(),
    }
}

/// The `words` array of a raw message.
fn words(topic: &'static str, index: usize, data: &[u8]) -> Result<Vec<u32>, ReplayError> {
    #[derive(serde::Deserialize)]
    struct Raw {
        words: Vec<u32>,
    }
    let raw: Raw = serde_json::from_slice(data).map_err(|e| bad(topic, index, e))?;
    Ok(raw.words)
}

/// The name of word `i` of a [`CommandSample`].
fn command_field(i: usize) -> String {
    match i {
        0 => "version".into(),
        1 => "tick".into(),
        2 => "magnet_count".into(),
        3 => "status".into(),
        _ if i < 4 + MAX_MAGNETS => format!("voltage_v[{}]", i - 4),
        _ if i == 4 + MAX_MAGNETS => "lqr_force_n".into(),
        _ => format!("reserved[{}]", i - 5 - MAX_MAGNETS),
    }
}

/// The first differing word of two commands, named.
fn compare(
    tick: u32,
    recorded: &CommandSample,
    replayed: &CommandSample,
) -> Result<(), ReplayError> {
    let a = raw_sample::command_words(recorded);
    let b = raw_sample::command_words(replayed);
    let Some(i) = (0..COMMAND_WORDS).find(|&i| a[i] != b[i]) else {
        return Ok(());
    };
    let text = |w: u32| {
        if i < 4 {
            w.to_string()
        } else {
            format!("{:e}", f32::from_bits(w))
        }
    };
    Err(ReplayError::Mismatch {
        tick,
        field: command_field(i),
        recorded: text(a[i]),
        recorded_bits: a[i],
        replayed: text(b[i]),
        replayed_bits: b[i],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mismatch_names_the_field() {
        let a = CommandSample::zeroed(4);
        let mut b = a;
        b.voltage_v[2] = 1.5;
        let e = compare(9, &a, &b).unwrap_err().to_string();
        assert!(e.contains("tick 9: voltage_v[2]"), "{e}");
        b = a;
        b.lqr_force_n = -0.0;
        assert!(
            compare(3, &a, &b)
                .unwrap_err()
                .to_string()
                .contains("lqr_force_n")
        );
        assert!(compare(3, &a, &a).is_ok());
    }
}
