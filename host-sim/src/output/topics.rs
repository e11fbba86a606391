//! The one declaration of every channel a run publishes: topic, schema name, JSON schema and
//! the encoder of its messages. `samples.mcap` ([`super::mcap_log`]) and the live Foxglove
//! stream ([`crate::live`]) both take their channels and payloads from here, so a file and a
//! live view of one run carry the same channels, schemas and bytes.

use maglev_shared::status::command as cmd;
use serde_json::json;

use super::float_text::Shortest;

use crate::link::LinkStats;
use crate::runner::TickRecord;

/// One channel: its topic, its schema's name and its JSON schema (encoding `json`).
#[derive(Clone, Copy, Debug)]
pub struct Topic {
    /// e.g. `/sensor`.
    pub topic: &'static str,
    /// e.g. `maglev.SensorSample.v1`.
    pub schema_name: &'static str,
    /// The `jsonschema` text.
    pub schema: &'static str,
}

/// `/sensor`: the plant's [`maglev_shared::SensorSample`] of each tick.
pub const SENSOR: Topic = Topic {
    topic: "/sensor",
    schema_name: "maglev.SensorSample.v2",
    schema: r#"{"type":"object","title":"maglev SensorSample v2","properties":{"tick":{"type":"integer"},"status":{"type":"integer"},"gap_m":{"type":"array","items":{"type":"number"}},"current_a":{"type":"array","items":{"type":"number"}},"accel_mps2":{"type":"number"},"accel_front_mps2":{"type":"number"},"truth_disp_m":{"type":"number"},"truth_vel_mps":{"type":"number"}}}"#,
};

/// `/command`: the controller's [`maglev_shared::CommandSample`] applied at each tick.
pub const COMMAND: Topic = Topic {
    topic: "/command",
    schema_name: "maglev.CommandSample.v1",
    schema: r#"{"type":"object","title":"maglev CommandSample v1","properties":{"tick":{"type":"integer"},"status":{"type":"integer"},"voltage_v":{"type":"array","items":{"type":"number"}},"lqr_force_n":{"type":"number"},"late":{"type":"boolean"},"lateness_us":{"type":"number"}}}"#,
};

/// `/sensor_raw`: the sensor sample's exact bits (what `host-sim replay` reads).
pub const SENSOR_RAW: Topic = Topic {
    topic: "/sensor_raw",
    schema_name: "maglev.SensorSampleRaw.v2",
    schema: r#"{"type":"object","title":"maglev SensorSample v2, raw words","properties":{"tick":{"type":"integer"},"words":{"type":"array","items":{"type":"integer"},"description":"the #[repr(C)] fields in order as u32 (f32 as bits)"}}}"#,
};

/// `/command_raw`: the command sample's exact bits.
pub const COMMAND_RAW: Topic = Topic {
    topic: "/command_raw",
    schema_name: "maglev.CommandSampleRaw.v1",
    schema: r#"{"type":"object","title":"maglev CommandSample v1, raw words","properties":{"tick":{"type":"integer"},"words":{"type":"array","items":{"type":"integer"},"description":"the #[repr(C)] fields in order as u32 (f32 as bits)"}}}"#,
};

/// `/link`: the controller's fault bits and mode, the link's counters and the tick's lateness.
pub const LINK: Topic = Topic {
    topic: "/link",
    schema_name: "maglev.LinkState.v1",
    schema: r#"{"type":"object","title":"maglev link and controller state","properties":{"tick":{"type":"integer"},"fault_bits":{"type":"integer","description":"command status & ANY_FAULT"},"mode":{"type":"string","enum":["off","active","holding","safe_ramp"]},"late":{"type":"boolean"},"lateness_us":{"type":"number"},"samples_sent":{"type":"integer"},"commands_received":{"type":"integer"},"commands_late":{"type":"integer"},"lost":{"type":"integer"},"repeated":{"type":"integer"},"stale":{"type":"integer"},"corrupt":{"type":"integer"}}}"#,
};

/// `/parameter_changes`: a live parameter change (`--live-params`) and the tick it took
/// effect at (the first command computed with it).
pub const PARAMETER_CHANGES: Topic = Topic {
    topic: "/parameter_changes",
    schema_name: "maglev.ParameterChange.v1",
    schema: r#"{"type":"object","title":"maglev live parameter change","properties":{"tick":{"type":"integer","description":"first tick whose command used the new value"},"name":{"type":"string","description":"scenario TOML path"},"old":{"type":"number"},"new":{"type":"number"}}}"#,
};

/// One `/parameter_changes` message.
pub fn parameter_change_json(tick: u64, name: &str, old: f64, new: f64) -> serde_json::Value {
    json!({"tick": tick, "name": name, "old": old, "new": new})
}

/// `/link` is written every this many ticks (100 Hz at a 1 ms period), in the file and live.
pub const LINK_EVERY_TICKS: u64 = 10;

/// The topic of the plant's rows (schema built from the recording's columns: [`plant_schema`]).
pub const PLANT_TOPIC: &str = "/plant";
/// The schema name of `/plant`.
pub const PLANT_SCHEMA_NAME: &str = "maglev.PlantRow.v1";

/// The per-tick channels, in the order [`tick_messages`] encodes them.
pub const TICK_TOPICS: [Topic; 4] = [SENSOR, COMMAND, SENSOR_RAW, COMMAND_RAW];

/// `/plant`'s JSON schema: a number per recording column, named by its CSV name.
pub fn plant_schema(names: &[String]) -> String {
    let props: Vec<String> = names
        .iter()
        .map(|n| format!("{n:?}:{{\"type\":\"number\"}}"))
        .collect();
    format!(
        r#"{{"type":"object","title":"maglev plant row","properties":{{{}}}}}"#,
        props.join(",")
    )
}

/// One `/plant` message into `out` (cleared first): `{"name": value, …}`, non-finite as null.
pub fn plant_json(names: &[String], row: &[f64], out: &mut String) {
    plant_json_from(names, row.iter().map(|v| Shortest::of(*v)), out);
}

/// [`plant_json`] of values whose digits are already computed (the writer prints each row's
/// values into the CSV too).
pub fn plant_json_from(
    names: &[String],
    row: impl IntoIterator<Item = Shortest>,
    out: &mut String,
) {
    out.clear();
    out.push('{');
    for (i, (n, v)) in names.iter().zip(row).enumerate() {
        if i > 0 {
            out.push(',');
        }
        out.push('"');
        out.push_str(n);
        out.push_str("\":");
        if v.value().is_finite() {
            v.push_exp(out);
        } else {
            out.push_str("null");
        }
    }
    out.push('}');
}

/// The messages of one tick on [`TICK_TOPICS`], in that order.
pub fn tick_messages(r: &TickRecord) -> [serde_json::Value; 4] {
    let k = (r.sample.magnet_count as usize).min(maglev_shared::MAX_MAGNETS);
    let kc = (r.command.magnet_count as usize).min(maglev_shared::MAX_MAGNETS);
    [
        json!({
            "tick": r.sample.tick,
            "status": r.sample.status,
            "gap_m": &r.sample.gap_m[..k],
            "current_a": &r.sample.current_a[..k],
            "accel_mps2": r.sample.accel_mps2,
            "accel_front_mps2": r.sample.accel_front_mps2,
            "truth_disp_m": r.sample.truth_disp_m,
            "truth_vel_mps": r.sample.truth_vel_mps,
        }),
        json!({
            "tick": r.command.tick,
            "status": r.command.status,
            "voltage_v": &r.command.voltage_v[..kc],
            "lqr_force_n": r.command.lqr_force_n,
            "late": r.command_late,
            "lateness_us": r.lateness_ns as f64 / 1e3,
        }),
        json!({"tick": r.sample.tick, "words": super::raw_sample::sensor_words(&r.sample)}),
        json!({"tick": r.command.tick, "words": super::raw_sample::command_words(&r.command)}),
    ]
}

/// The controller's mode as `/link` names it, from the command's status bits.
pub fn mode_name(status: u32) -> &'static str {
    if status & cmd::SAFE_RAMP != 0 {
        "safe_ramp"
    } else if status & cmd::HOLDING != 0 {
        "holding"
    } else if status & cmd::ACTIVE != 0 {
        "active"
    } else {
        "off"
    }
}

/// One `/link` message: tick `r`'s controller state and the link's counters after it.
pub fn link_json(r: &TickRecord, s: &LinkStats) -> serde_json::Value {
    json!({
        "tick": r.sample.tick,
        "fault_bits": r.command.status & cmd::ANY_FAULT,
        "mode": mode_name(r.command.status),
        "late": r.command_late,
        "lateness_us": r.lateness_ns as f64 / 1e3,
        "samples_sent": s.samples_sent,
        "commands_received": s.commands_received,
        "commands_late": s.commands_late,
        "lost": s.lost,
        "repeated": s.repeated,
        "stale": s.stale,
        "corrupt": s.corrupt,
    })
}

/// The simulated time of tick `tick` [ns] (t = tick · Δt): the stamp of every message.
pub fn tick_time_ns(tick: u32, control_period_s: f64) -> u64 {
    (f64::from(tick) * control_period_s * 1e9).round() as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_schema_is_json_and_names_the_fields_its_encoder_writes() {
        let rec = TickRecord {
            sample: maglev_shared::SensorSample::zeroed(4),
            command: maglev_shared::CommandSample::zeroed(4),
            lateness_ns: 0,
            command_late: false,
        };
        let mut msgs: Vec<(Topic, serde_json::Value)> =
            TICK_TOPICS.into_iter().zip(tick_messages(&rec)).collect();
        msgs.push((LINK, link_json(&rec, &LinkStats::default())));
        msgs.push((
            PARAMETER_CHANGES,
            parameter_change_json(3, "controller.kp", 1.0, 2.0),
        ));
        for (t, m) in msgs {
            let schema: serde_json::Value = serde_json::from_str(t.schema).unwrap();
            let props = schema["properties"].as_object().unwrap();
            let fields = m.as_object().unwrap();
            let mut a: Vec<&String> = props.keys().collect();
            let mut b: Vec<&String> = fields.keys().collect();
            a.sort();
            b.sort();
            assert_eq!(a, b, "{}", t.topic);
        }
        let s: serde_json::Value =
            serde_json::from_str(&plant_schema(&["t_s".into(), "gap1_m".into()])).unwrap();
        assert!(s["properties"]["gap1_m"].is_object());
    }

    #[test]
    fn mode_follows_the_status_bits() {
        assert_eq!(mode_name(0), "off");
        assert_eq!(mode_name(cmd::ACTIVE), "active");
        assert_eq!(mode_name(cmd::ACTIVE | cmd::HOLDING), "holding");
        assert_eq!(mode_name(cmd::ACTIVE | cmd::SAFE_RAMP), "safe_ramp");
    }
}
