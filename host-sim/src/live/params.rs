//! Live parameters (`--live-params`): the controller's gains and limits through the Foxglove
//! Parameters capability.
//!
//! A parameter is a scenario TOML path (`controller.kp`, `controller.gap.bandwidth_hz`,
//! `magnets.voltage_max_v`, …). A set is applied exactly like `--set PATH=VALUE`: the scenario
//! is loaded again from its file with every earlier `--set` and live change plus this one,
//! validated (`maglev-scenario`) and its gap-law gains designed; `controller_params` of that
//! scenario is the controller's new configuration. A value that does not validate is refused
//! with the validation error (a status message to the client) and nothing changes. An accepted
//! change is queued in the [`ParamInbox`]; the tick loop takes it at the start of the next tick
//! and hands it to the link (`ControllerLink::apply_params`), and the sink records it on
//! `/parameter_changes` with that tick.

use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, OnceLock, Weak};

use foxglove::WebSocketServerHandle;
use foxglove::websocket::{
    AnyClient, GetParametersResponder, Parameter, ParameterHandler, ParameterValue,
    SetParametersResponder,
};
use maglev_scenario::{ControllerConfig, GapLawConfig, LqrConfig, SafetyConfig, ValidScenario};
use maglev_shared::params::ControllerParams;

/// Why a live set was refused.
#[derive(Debug, thiserror::Error)]
pub enum ParamError {
    /// Not one of the tunable paths.
    #[error("`{0}` is not a live parameter (tunable: controller.*, magnets.voltage_min_v/max_v)")]
    NotTunable(String),
    /// The value is not a number.
    #[error("{0}: expected a number")]
    NotANumber(String),
    /// The scenario with this value does not validate (the error names the field).
    #[error("{name} = {value}: {}", crate::error_chain(source))]
    Invalid {
        /// The path.
        name: String,
        /// The value refused.
        value: f64,
        /// The loader's error.
        source: Box<ReloadError>,
    },
}

/// Why the scenario with a change does not load, or does not read back as a TOML table.
#[derive(Debug, thiserror::Error)]
pub enum ReloadError {
    /// Loading, validating or designing (the error names the file and field).
    #[error(transparent)]
    Load(#[from] crate::scenario::LoadError),
    /// The scenario cannot be written as TOML.
    #[error(transparent)]
    Write(#[from] crate::scenario::ToTomlError),
    /// The written TOML does not parse back into a table.
    #[error(transparent)]
    Read(#[from] toml::de::Error),
}

/// One accepted change, waiting for (or taken at) a tick boundary.
#[derive(Clone, Debug)]
pub struct ParamChange {
    /// The scenario TOML path.
    pub name: String,
    /// The value before.
    pub old: f64,
    /// The value now.
    pub new: f64,
    /// `--set` of the change (`name=value`), for a controller process that derives its own.
    pub set: String,
    /// The controller's configuration with the change.
    pub params: ControllerParams,
}

/// Accepted changes between the server's threads and the tick loop: queued for the next tick
/// boundary ([`ParamInbox::push`], a client's set) or for a given tick
/// ([`ParamInbox::schedule`], `host-sim run --param-at`). Checking costs the tick loop two
/// atomic loads while nothing is due.
#[derive(Debug)]
pub struct ParamInbox {
    pending: AtomicBool,
    queue: Mutex<VecDeque<ParamChange>>,
    /// The earliest scheduled tick (u64::MAX: none).
    next_due: AtomicU64,
    scheduled: Mutex<Vec<(u64, ParamChange)>>,
}

impl Default for ParamInbox {
    fn default() -> Self {
        Self {
            pending: AtomicBool::new(false),
            queue: Mutex::new(VecDeque::new()),
            next_due: AtomicU64::new(u64::MAX),
            scheduled: Mutex::new(Vec::new()),
        }
    }
}

impl ParamInbox {
    /// Queue a change for the next tick boundary.
    pub fn push(&self, c: ParamChange) {
        if let Ok(mut q) = self.queue.lock() {
            q.push_back(c);
            self.pending.store(true, Ordering::Release);
        }
    }

    /// Queue a change for the boundary of tick `tick` (or the next one, if that has passed).
    pub fn schedule(&self, tick: u64, c: ParamChange) {
        if let Ok(mut q) = self.scheduled.lock() {
            q.push((tick, c));
            q.sort_by_key(|(t, _)| *t);
            self.next_due.fetch_min(tick, Ordering::AcqRel);
        }
    }

    /// The changes due at tick `tick`'s boundary, oldest first: every one queued since the last
    /// call, then the scheduled ones for this tick or earlier (None: nothing due).
    pub fn take(&self, tick: u64) -> Option<Vec<ParamChange>> {
        if !self.pending.load(Ordering::Acquire) && tick < self.next_due.load(Ordering::Acquire) {
            return None;
        }
        self.take_due(tick)
    }

    #[cold]
    fn take_due(&self, tick: u64) -> Option<Vec<ParamChange>> {
        let mut out: Vec<ParamChange> = {
            let mut q = self.queue.lock().ok()?;
            self.pending.store(false, Ordering::Release);
            q.drain(..).collect()
        };
        if let Ok(mut s) = self.scheduled.lock() {
            let due = s.iter().take_while(|(t, _)| *t <= tick).count();
            out.extend(s.drain(..due).map(|(_, c)| c));
            let next = s.first().map_or(u64::MAX, |(t, _)| *t);
            self.next_due.store(next, Ordering::Release);
        }
        (!out.is_empty()).then_some(out)
    }
}

/// The tunable paths: every numeric field of the controller's sections, and the amplifier
/// voltage limits as the controller applies them (the emulated plant keeps the limits it
/// started with).
fn tunable_paths() -> Vec<String> {
    let sections: [(&str, &[maglev_scenario::section::Field]); 4] = [
        ("controller.", ControllerConfig::FIELDS),
        ("controller.lqr.", LqrConfig::FIELDS),
        ("controller.gap.", GapLawConfig::FIELDS),
        ("controller.safety.", SafetyConfig::FIELDS),
    ];
    let mut v: Vec<String> = sections
        .iter()
        .flat_map(|(prefix, fields)| fields.iter().map(move |f| format!("{prefix}{}", f.name)))
        .collect();
    v.push("magnets.voltage_min_v".into());
    v.push("magnets.voltage_max_v".into());
    v
}

/// The number at `path` in a scenario rendered as TOML (None: absent or not a number).
fn number_at(doc: &toml::Table, path: &str) -> Option<f64> {
    let mut parts = path.split('.');
    let mut cur = doc.get(parts.next()?)?;
    for p in parts {
        cur = cur.as_table()?.get(p)?;
    }
    match cur {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

/// The effective scenario as a TOML table (the values a client sees).
fn table_of(s: &ValidScenario) -> Result<toml::Table, ReloadError> {
    let text = crate::scenario::to_toml(s)?;
    Ok(text.parse::<toml::Table>()?)
}

struct TunerState {
    sets: Vec<String>,
    values: toml::Table,
}

/// The [`ParameterHandler`] of a live run.
pub struct Tuner {
    path: PathBuf,
    names: Vec<String>,
    state: Mutex<TunerState>,
    inbox: Arc<ParamInbox>,
    server: OnceLock<Weak<WebSocketServerHandle>>,
}

impl Tuner {
    /// A tuner for the run of `scenario` loaded from `path` with `sets`.
    pub fn new(
        path: PathBuf,
        sets: Vec<String>,
        scenario: &ValidScenario,
        inbox: Arc<ParamInbox>,
    ) -> Result<Self, ReloadError> {
        let values = table_of(scenario)?;
        let names = tunable_paths()
            .into_iter()
            .filter(|n| number_at(&values, n).is_some())
            .collect();
        Ok(Self {
            path,
            names,
            state: Mutex::new(TunerState { sets, values }),
            inbox,
            server: OnceLock::new(),
        })
    }

    /// The server to send status messages through (set once it started).
    pub fn attach(&self, server: Weak<WebSocketServerHandle>) {
        let _ = self.server.set(server);
    }

    /// The tunable paths with their current values.
    pub fn values(&self, only: &[String]) -> Vec<Parameter> {
        let Ok(st) = self.state.lock() else {
            return Vec::new();
        };
        self.names
            .iter()
            .filter(|n| only.is_empty() || only.contains(n))
            .filter_map(|n| Some(Parameter::float64(n.clone(), number_at(&st.values, n)?)))
            .collect()
    }

    /// Validate and queue one change.
    pub fn set_one(&self, name: &str, value: f64) -> Result<ParamChange, ParamError> {
        let change = self.prepare(name, value)?;
        self.inbox.push(change.clone());
        Ok(change)
    }

    /// Validate one change now and schedule it for tick `tick`'s boundary (a scripted change,
    /// `host-sim run --param-at`; later values build on earlier ones in call order).
    pub fn schedule(&self, tick: u64, name: &str, value: f64) -> Result<ParamChange, ParamError> {
        let change = self.prepare(name, value)?;
        self.inbox.schedule(tick, change.clone());
        Ok(change)
    }

    /// Validate one change (the scenario reloaded with it) and make it the current value.
    fn prepare(&self, name: &str, value: f64) -> Result<ParamChange, ParamError> {
        if !self.names.iter().any(|n| n == name) {
            return Err(ParamError::NotTunable(name.to_string()));
        }
        let mut st = self
            .state
            .lock()
            .map_err(|_| ParamError::NotTunable(name.to_string()))?;
        let set = format!("{name}={value:?}");
        let mut sets = st.sets.clone();
        sets.push(set.clone());
        let invalid = |source: ReloadError| ParamError::Invalid {
            name: name.to_string(),
            value,
            source: Box::new(source),
        };
        let s = crate::scenario::load(&self.path, &sets).map_err(|e| invalid(e.into()))?;
        let values = table_of(&s).map_err(invalid)?;
        let old = number_at(&st.values, name).unwrap_or(f64::NAN);
        let new = number_at(&values, name).unwrap_or(value);
        let change = ParamChange {
            name: name.to_string(),
            old,
            new,
            set,
            params: maglev_scenario::controller_params(&s),
        };
        st.sets = sets;
        st.values = values;
        Ok(change)
    }

    fn status(&self, level: foxglove::websocket::StatusLevel, message: String) {
        if let Some(s) = self.server.get().and_then(Weak::upgrade) {
            s.publish_status(foxglove::websocket::Status::new(level, message));
        }
    }
}

fn as_number(v: &ParameterValue) -> Option<f64> {
    match v {
        ParameterValue::Float64(f) => Some(*f),
        ParameterValue::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

impl ParameterHandler for Tuner {
    fn get(
        &self,
        _client: AnyClient,
        names: Vec<String>,
        _request_id: Option<String>,
        responder: GetParametersResponder,
    ) {
        responder.respond(self.values(&names));
    }

    fn set(
        &self,
        _client: AnyClient,
        parameters: Vec<Parameter>,
        _request_id: Option<String>,
        responder: SetParametersResponder,
    ) {
        use foxglove::websocket::StatusLevel;
        let mut names = Vec::new();
        for p in parameters {
            let result = match p.value.as_ref().and_then(as_number) {
                None => Err(ParamError::NotANumber(p.name.clone())),
                Some(v) => self.set_one(&p.name, v),
            };
            match result {
                Ok(c) => self.status(
                    StatusLevel::Info,
                    format!(
                        "{} = {} accepted (was {}); takes effect at the next tick",
                        c.name, c.new, c.old
                    ),
                ),
                Err(e) => self.status(StatusLevel::Error, format!("refused: {e}")),
            }
            names.push(p.name);
        }
        let values = self.values(&names);
        if let Some(s) = self.server.get().and_then(Weak::upgrade) {
            s.publish_parameter_values(values.clone());
        }
        responder.respond(values);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tunable_paths_name_real_fields() {
        let s = crate::scenario::load(
            std::path::Path::new(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../hil-configs/ems-mg.toml"
            )),
            &[],
        )
        .unwrap();
        let inbox = Arc::new(ParamInbox::default());
        let path = PathBuf::from(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../hil-configs/ems-mg.toml"
        ));
        let t = Tuner::new(path, Vec::new(), &s, inbox.clone()).unwrap();
        assert!(t.names.iter().any(|n| n == "controller.kp"));
        assert!(t.names.iter().any(|n| n == "magnets.voltage_max_v"));
        assert!(t.names.iter().any(|n| n == "controller.gap.bandwidth_hz"));
        // A bad value is refused naming the field; nothing is queued or changed.
        let e = t.set_one("controller.kp", -1.0).unwrap_err();
        assert!(e.to_string().contains("controller.kp"), "{e}");
        assert!(inbox.take(0).is_none());
        assert!(matches!(
            t.set_one("seed", 3.0),
            Err(ParamError::NotTunable(_))
        ));
        // A good one is queued with its derived parameters.
        let c = t.set_one("magnets.voltage_max_v", 300.0).unwrap();
        assert_eq!((c.old, c.new), (500.0, 300.0));
        assert_eq!(c.params.voltage_max_v, 300.0);
        let q = inbox.take(0).unwrap();
        assert_eq!(q.len(), 1);
        assert!(inbox.take(1).is_none());
        // A scheduled change waits for its tick.
        t.schedule(5, "magnets.voltage_max_v", 200.0).unwrap();
        assert!(inbox.take(4).is_none());
        let q = inbox.take(6).unwrap();
        assert_eq!((q.len(), q[0].old, q[0].new), (1, 300.0, 200.0));
        assert!(inbox.take(7).is_none());
        let v = t.values(&["magnets.voltage_max_v".into()]);
        assert_eq!(v.len(), 1);
    }

    #[test]
    fn the_tick_loop_applies_a_queued_change_at_the_next_tick() {
        use crate::runner::{LinkSpec, RunOptions, run_scenario};
        let path = PathBuf::from(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../hil-configs/ems-mg.toml"
        ));
        let sets = vec!["sim.duration_s=0.3".to_string()];
        let s = crate::scenario::load(&path, &sets).unwrap();
        let plain = run_scenario(&s, &RunOptions::new(LinkSpec::Inproc)).unwrap();
        let peak = |r: &crate::runner::RunResult| {
            r.records
                .iter()
                .flat_map(|t| t.command.voltage_v[..4].to_vec())
                .fold(f32::MIN, f32::max)
        };
        assert!(peak(&plain) > 40.0, "{}", peak(&plain));
        // A change queued before the run takes effect at tick 0: every command obeys it.
        let inbox = Arc::new(ParamInbox::default());
        let t = Tuner::new(path, sets, &s, inbox.clone()).unwrap();
        t.set_one("magnets.voltage_max_v", 40.0).unwrap();
        let mut opts = RunOptions::new(LinkSpec::Inproc);
        opts.live_params = Some(inbox);
        let tuned = run_scenario(&s, &opts).unwrap();
        assert!(tuned.error.is_none(), "{:?}", tuned.error);
        assert!(peak(&tuned) <= 40.0, "{}", peak(&tuned));
    }
}
