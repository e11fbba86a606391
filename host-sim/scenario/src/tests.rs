//! Validation and loading name the field, with a typed problem.

use crate::error::{Problem, SerdeProblem};
use crate::load::{LoadError, from_toml_str};
use crate::scenario::Scenario;

/// The config error of loading `text` with `sets`.
fn config_error(text: &str, sets: &[&str]) -> crate::ConfigError {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    match from_toml_str(text, &sets) {
        Err(LoadError::Config(e)) => e,
        other => panic!("expected a config error, got {other:?}"),
    }
}

fn read_kind(e: &crate::ConfigError) -> SerdeProblem {
    match &e.problem {
        Problem::Read { kind, .. } => *kind,
        p => panic!("expected a read problem, got {p:?}"),
    }
}

#[test]
fn default_is_valid() {
    Scenario::default().validate().unwrap();
}

#[test]
fn bad_field_is_named() {
    let mut s = Scenario::default();
    s.guideway.spans = 0;
    let e = s.validate().unwrap_err();
    assert_eq!(e.path.as_str(), "guideway.spans");
    assert!(matches!(e.problem, Problem::OutOfRange { value, .. } if value == 0.0));
    let mut s = Scenario::default();
    s.wind.lift.alpha_deg = vec![0.0, -1.0, 2.0];
    let e = s.validate().unwrap_err();
    assert_eq!(e.path.as_str(), "wind.lift.alpha_deg[1]");
}

#[test]
fn seed_abc_names_seed() {
    let e = config_error("", &["seed=abc"]);
    assert_eq!(e.path.as_str(), "seed");
    assert_eq!(read_kind(&e), SerdeProblem::WrongType);
    assert!(e.to_string().contains("`seed`"), "{e}");
}

#[test]
fn bad_enum_names_the_field() {
    let e = config_error("", &["controller.loop=bogus"]);
    assert_eq!(e.path.as_str(), "controller.loop");
    assert_eq!(read_kind(&e), SerdeProblem::UnknownVariant);
    assert!(!e.to_string().contains("NaN"), "{e}");
}

#[test]
fn empty_value_names_the_field() {
    let e = config_error("", &["speed_kmh="]);
    assert_eq!(e.path.as_str(), "speed_kmh");
    assert_eq!(read_kind(&e), SerdeProblem::WrongType);
}

#[test]
fn long_name_is_too_long() {
    let name = "x".repeat(65);
    let e = config_error(&format!("name = \"{name}\""), &[]);
    assert_eq!(e.path.as_str(), "name");
    assert_eq!(e.problem, Problem::TooLong { len: 65, max: 64 });
    // 64 bytes are fine
    from_toml_str(&format!("name = \"{}\"", "x".repeat(64)), &[]).unwrap();
}

#[test]
fn string_for_a_number_names_the_path() {
    let e = config_error("[guideway]\nspan_length_m = \"long\"\n", &[]);
    assert_eq!(e.path.as_str(), "guideway.span_length_m");
    assert_eq!(read_kind(&e), SerdeProblem::WrongType);
    let e = config_error("speed_kmh = \"fast\"", &[]);
    assert_eq!(e.path.as_str(), "speed_kmh");
}

#[test]
fn overflow_names_the_path() {
    let e = config_error("", &["guideway.spans=5000000000"]);
    assert_eq!(e.path.as_str(), "guideway.spans");
    assert_eq!(read_kind(&e), SerdeProblem::InvalidValue);
    let e = config_error("", &["seed=-1"]);
    assert_eq!(e.path.as_str(), "seed");
}

#[test]
fn unknown_key_is_named() {
    let e = config_error("[guideway]\nspanz = 3\n", &[]);
    assert!(e.to_string().contains("spanz"), "{e}");
    assert_eq!(read_kind(&e), SerdeProblem::UnknownKey);
    let e = config_error("", &["controller.lqr.chii=3"]);
    assert_eq!(e.path.as_str(), "controller.lqr.chii");
    assert_eq!(e.problem, Problem::NoSuchKey);
}

#[test]
fn fault_entries_are_named() {
    let e = config_error("[[faults]]\nkind = \"amplifier_dead\"\nmagnet = 9\n", &[]);
    assert_eq!(e.path.as_str(), "faults[0].magnet");
    let e = config_error("[[faults]]\nkind = \"can_frame_loss\"\n", &[]);
    assert_eq!(e.path.as_str(), "faults[0].rate");
    assert!(matches!(e.problem, Problem::Required { .. }));
    let e = config_error("[[faults]]\nkind = \"melt\"\n", &[]);
    assert_eq!(e.path.as_str(), "faults[0].kind");
    assert_eq!(read_kind(&e), SerdeProblem::UnknownVariant);
}

#[test]
fn run_length_is_checked_with_the_field_and_the_limit() {
    let e = config_error("", &["speed_kmh=0.001"]);
    assert_eq!(e.path.as_str(), "speed_kmh");
    assert!(matches!(e.problem, Problem::TickCount { max, .. } if max == crate::MAX_TICKS));
    assert!(e.to_string().contains("ticks"), "{e}");
    from_toml_str("", &["sim.duration_s=1e5".into()]).unwrap();
}

#[test]
fn law_and_loop_error_carries_no_number() {
    let e = config_error("", &["controller.law=gap", "controller.loop=paper"]);
    assert_eq!(e.path.as_str(), "controller.law");
    assert!(matches!(e.problem, Problem::NotAllowed { .. }));
    assert!(!e.to_string().contains("NaN"), "{e}");
}

#[test]
fn fields_table_matches_the_serde_names() {
    // every declared name of every section appears in the serialised default
    let v = toml::Value::try_from(Scenario::default()).unwrap();
    let controller = v.get("controller").unwrap();
    for f in crate::ControllerConfig::FIELDS {
        assert!(controller.get(f.name).is_some(), "{}", f.name);
    }
    assert_eq!(crate::ControllerConfig::NAMES.loop_form, "loop");
}

#[test]
fn generated_inputs_beyond_their_memory_bound_are_named() {
    let e = config_error(
        "",
        &[
            "wind.enabled=true",
            "wind.time_step_s=0.001",
            "wind.frequency_step_hz=0.00025",
            "sim.duration_s=1e4",
        ],
    );
    assert_eq!(e.path.as_str(), "wind.points");
    assert!(
        matches!(e.problem, Problem::TooLarge { max, .. } if max == crate::bounds::MAX_FIELD_VALUES)
    );
    let e = config_error(
        "",
        &[
            "wind.enabled=true",
            "wind.time_step_s=0.001",
            "wind.frequency_step_hz=1e-5",
        ],
    );
    assert_eq!(e.path.as_str(), "wind.frequency_step_hz");
    let e = config_error(
        "",
        &[
            "irregularity.enabled=true",
            "irregularity.frequencies=100000",
            "irregularity.omega_min_radpm=19",
            "irregularity.omega_max_radpm=20",
        ],
    );
    assert_eq!(e.path.as_str(), "irregularity.frequencies");
    // the same numbers with the generator off are not generated, so not bounded
    from_toml_str(
        "",
        &[
            "wind.time_step_s=0.001".into(),
            "wind.frequency_step_hz=1e-5".into(),
        ],
    )
    .unwrap();
}

#[test]
fn the_fault_matrix_kinds_take_their_parameters_and_only_theirs() {
    // each kind with exactly its parameters validates
    let ok = [
        "kind = \"amplifier_saturated\"\nmagnet = 1",
        "kind = \"gap_stuck\"\nmagnet = 0",
        "kind = \"gap_offset\"\nmagnet = 2\noffset_m = -0.002",
        "kind = \"gap_noise\"\nmagnet = 3\nrms_m = 2e-4",
        "kind = \"gap_dropout\"\nmagnet = 0",
        "kind = \"accel_stuck\"",
        "kind = \"can_delay\"\ndelay_ticks = 3",
        "kind = \"can_bit_flip\"\nrate = 0.1",
        "kind = \"can_babble\"\nrate = 0.5",
        "kind = \"plant_stall\"\nduration_ticks = 20",
    ];
    for f in ok {
        from_toml_str(&format!("[[faults]]\n{f}\n"), &[]).unwrap_or_else(|e| panic!("{f}: {e}"));
    }
    // a missing, a foreign and an out-of-range parameter are named
    let cases = [
        ("kind = \"gap_offset\"\nmagnet = 0", "faults[0].offset_m"),
        (
            "kind = \"gap_noise\"\nmagnet = 0\nrms_m = 0.02",
            "faults[0].rms_m",
        ),
        (
            "kind = \"can_delay\"\ndelay_ticks = 0",
            "faults[0].delay_ticks",
        ),
        (
            "kind = \"can_delay\"\ndelay_ticks = 1001",
            "faults[0].delay_ticks",
        ),
        ("kind = \"accel_stuck\"\nrate = 0.1", "faults[0].rate"),
        (
            "kind = \"can_babble\"\nrate = 0.1\noffset_m = 0.0",
            "faults[0].offset_m",
        ),
        (
            "kind = \"gap_offset\"\nmagnet = 0\noffset_m = 0.06",
            "faults[0].offset_m",
        ),
        ("kind = \"gap_stuck\"\nmagnet = 4", "faults[0].magnet"),
    ];
    for (f, path) in cases {
        let e = config_error(&format!("[[faults]]\n{f}\n"), &[]);
        assert_eq!(e.path.as_str(), path, "{f}: {e}");
    }
    assert!(crate::FaultKind::CanDelay.is_can() && !crate::FaultKind::PlantStall.is_can());
}

#[test]
fn force_observer_bandwidth_is_checked() {
    assert_eq!(Scenario::default().controller.gap.force_observer_hz, 20.0);
    from_toml_str("", &["controller.gap.force_observer_hz=0".into()]).unwrap();
    let e = config_error("", &["controller.gap.force_observer_hz=101"]);
    assert_eq!(e.path.as_str(), "controller.gap.force_observer_hz");
    let e = config_error("", &["controller.gap.force_observer_hz=-1"]);
    assert_eq!(e.path.as_str(), "controller.gap.force_observer_hz");
}
