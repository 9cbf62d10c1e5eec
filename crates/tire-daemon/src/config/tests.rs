//! The configuration file as an operator writes it: defaults, parse errors and validation
//! errors named by path.

use super::*;

fn parse(text: &str) -> Result<Config, ConfigFileError> {
    let c = Config::from_toml(text, Path::new("test.toml"))?;
    c.validate(&Origin::File("test.toml".into()))?;
    Ok(c)
}

const GOOD: &str = r#"
[chain]
smoothing_window = 51

[[wheel]]
name = "FL"
index = 0
source = { kind = "serial", device = "/dev/ttyUSB0" }

[[wheel]]
name = "FR"
index = 1
source = { kind = "sim", seed = 3 }
"#;

/// `GOOD` with `from` replaced by `to` is rejected with a message holding every `needles` entry.
fn assert_edit_rejected(from: &str, to: &str, needles: &[&str]) {
    let msg = parse(&GOOD.replace(from, to)).unwrap_err().to_string();
    for n in needles {
        assert!(msg.contains(n), "{n:?} not in: {msg}");
    }
}

#[test]
fn a_good_file_parses_with_defaults_filled_in() {
    let c = parse(GOOD).unwrap();
    assert_eq!(c.wheels.len(), 2);
    assert_eq!(c.chain, ChainSettings::default());
    assert_eq!(c.publish.service, SERVICE_NAME);
    assert!(matches!(
        c.wheels[0].source,
        SourceConfig::Serial {
            baud_rate: 921_600,
            ..
        }
    ));
}

#[test]
fn an_unknown_top_level_key_names_file_and_field() {
    let e = parse("[publish]\nstale_afer_ms = 200\n").unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("test.toml"), "{msg}");
    assert!(msg.contains("publish.stale_afer_ms"), "{msg}");
    assert!(matches!(e, ConfigFileError::Parse { line: 2, .. }), "{e:?}");
}

#[test]
fn an_unknown_key_in_an_inline_source_table_is_named_with_its_path() {
    assert_edit_rejected("device = ", "devise = ", &["wheel[0].source.devise"]);
}

#[test]
fn a_wrong_type_names_the_field_of_the_second_wheel() {
    assert_edit_rejected("seed = 3", "seed = \"three\"", &["wheel[1].source.seed"]);
}

#[test]
fn an_even_smoothing_window_is_rejected_by_validation() {
    let e = parse(&GOOD.replace("= 51", "= 50")).unwrap_err();
    match e {
        ConfigFileError::Invalid { field, .. } => assert_eq!(field, "chain.smoothing_window"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn an_edge_setting_out_of_range_is_named_by_its_path_under_chain() {
    let text = GOOD.replace(
        "[chain]\n",
        "[chain.edges]\ndetect_fraction = 1.5\n[chain]\n",
    );
    match parse(&text).unwrap_err() {
        ConfigFileError::Invalid { field, reason, .. } => {
            assert_eq!(field, "chain.edges.detect_fraction");
            assert!(reason.contains("1.5"), "{reason}");
        }
        other => panic!("{other:?}"),
    }
    let c = Config::from_toml(
        "[chain.edges]\nstrain_edges = false\n",
        Path::new("test.toml"),
    )
    .unwrap();
    let chain = tire_dsp::ChainConfig::from(c.chain);
    assert!(!chain.edges.strain_edges);
    assert_eq!(
        tire_dsp::ChainConfig {
            edges: tire_dsp::EdgeConfig::default(),
            ..chain
        },
        tire_dsp::ChainConfig::default(),
        "the other settings keep the chain's defaults"
    );
}

#[test]
fn a_sample_rate_no_sensor_can_send_is_rejected() {
    for rate in ["1.0", "1000000.0", "nan"] {
        let text = GOOD.replace("[chain]\n", &format!("[chain]\nsample_rate_hz = {rate}\n"));
        let e = parse(&text).unwrap_err();
        assert!(
            e.to_string().contains("chain.sample_rate_hz"),
            "{rate}: {e}"
        );
    }
    let text = GOOD.replace("[chain]\n", "[chain]\nsample_rate_hz = 4000.0\n");
    parse(&text).unwrap();
}

#[test]
fn duplicate_wheel_indices_are_rejected() {
    let e = parse(&GOOD.replace("index = 1", "index = 0")).unwrap_err();
    assert!(e.to_string().contains("wheel[1].index"), "{e}");
}

const BLE: &str = r#"
[[wheel]]
name = "FL"
index = 0
source = { kind = "ble", address = "AA:BB:CC:DD:EE:01" }

[[wheel]]
name = "FR"
index = 1
source = { kind = "ble", node_id = 0x1234, adapter = "hci1" }
"#;

#[test]
fn a_ble_source_parses_with_a_hex_node_id_and_the_default_adapter() {
    let c = Config::from_toml(BLE, Path::new("test.toml")).unwrap();
    assert_eq!(
        c.wheels[0].source,
        SourceConfig::Ble {
            address: Some("AA:BB:CC:DD:EE:01".to_owned()),
            node_id: None,
            adapter: "hci0".to_owned(),
        }
    );
    assert_eq!(
        c.wheels[1].source,
        SourceConfig::Ble {
            address: None,
            node_id: Some(0x1234),
            adapter: "hci1".to_owned(),
        }
    );
    let r = parse(BLE);
    if cfg!(feature = "ble") {
        r.unwrap();
    } else {
        let msg = r.unwrap_err().to_string();
        assert!(msg.contains("wheel[0].source.kind"), "{msg}");
        assert!(msg.contains("cargo feature `ble`"), "{msg}");
    }
}

#[test]
fn a_ble_source_needs_exactly_one_well_formed_node_reference() {
    for (from, to, field) in [
        (
            "address = \"AA:BB:CC:DD:EE:01\"",
            "address = \"AA:BB:CC:DD:EE:01\", node_id = 3",
            "wheel[0].source.address",
        ),
        (
            "address = \"AA:BB:CC:DD:EE:01\"",
            "adapter = \"hci0\"",
            "wheel[0].source.address",
        ),
        (
            "AA:BB:CC:DD:EE:01",
            "AA:BB:CC:DD:EE",
            "wheel[0].source.address",
        ),
        (
            "AA:BB:CC:DD:EE:01",
            "AA:BB:CC:DD:EE:0G",
            "wheel[0].source.address",
        ),
        (
            "adapter = \"hci1\"",
            "adapter = \"../x\"",
            // Without the feature, the first (valid) BLE wheel already stops validation.
            if cfg!(feature = "ble") {
                "wheel[1].source.adapter"
            } else {
                "wheel[0].source.kind"
            },
        ),
    ] {
        let text = BLE.replace(from, to);
        match parse(&text).unwrap_err() {
            ConfigFileError::Invalid { field: f, .. } => assert_eq!(f, field, "{to}"),
            other => panic!("{to}: {other:?}"),
        }
    }
    // One node cannot feed two wheels.
    let text = BLE.replace("node_id = 0x1234", "address = \"aa:bb:cc:dd:ee:01\"");
    let msg = parse(&text).unwrap_err().to_string();
    if cfg!(feature = "ble") {
        assert!(msg.contains("already read by wheel[0]"), "{msg}");
    }
}

#[test]
fn the_demo_configuration_is_valid() {
    Config::demo().validate(&Origin::CommandLine).unwrap();
}

#[test]
fn the_committed_example_file_is_valid() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/tire-daemon.toml");
    let c = Config::from_file(&path).unwrap();
    c.validate(&Origin::File(path)).unwrap();
}

#[test]
fn a_key_of_another_source_kind_is_unknown_for_this_kind() {
    assert_edit_rejected(
        "seed = 3",
        "seed = 3, baud_rate = 9600",
        &["wheel[1].source", "unknown field `baud_rate`"],
    );
}

#[test]
fn an_unknown_source_kind_is_named_at_its_key() {
    assert_edit_rejected(
        "kind = \"serial\"",
        "kind = \"usb\"",
        &["wheel[0].source.kind", "unknown variant `usb`"],
    );
}

#[test]
fn a_read_budget_is_taken_in_range_and_named_by_its_path_outside_it() {
    let c = parse(&format!("{GOOD}\n[input]\nread_budget_ms = 5\n")).unwrap();
    assert_eq!(c.input.read_budget(), std::time::Duration::from_millis(5));
    assert_eq!(
        Config::default().input.read_budget(),
        std::time::Duration::ZERO
    );
    for bad in ["-1", "20.5", "nan"] {
        let e = parse(&format!("{GOOD}\n[input]\nread_budget_ms = {bad}\n")).unwrap_err();
        match e {
            ConfigFileError::Invalid { field, .. } => assert_eq!(field, "input.read_budget_ms"),
            other => panic!("{bad}: {other:?}"),
        }
    }
}

#[test]
fn an_idle_hold_is_taken_in_range_and_refused_beside_a_read_budget() {
    let c = parse(&format!("{GOOD}\n[input]\nidle_hold_ms = 10\n")).unwrap();
    assert_eq!(c.input.idle_hold(), std::time::Duration::from_millis(10));
    assert_eq!(
        Config::default().input.idle_hold(),
        std::time::Duration::ZERO
    );
    for bad in [
        "idle_hold_ms = -1",
        "idle_hold_ms = 20.5",
        "idle_hold_ms = nan",
        "idle_hold_ms = 5\nread_budget_ms = 5",
    ] {
        let e = parse(&format!("{GOOD}\n[input]\n{bad}\n")).unwrap_err();
        match e {
            ConfigFileError::Invalid { field, .. } => assert_eq!(field, "input.idle_hold_ms"),
            other => panic!("{bad}: {other:?}"),
        }
    }
}

#[test]
fn only_sources_at_the_sample_rate_count_as_paced() {
    let serial = SourceConfig::Serial {
        device: "/dev/ttyUSB0".into(),
        baud_rate: 921_600,
    };
    let ble = SourceConfig::Ble {
        address: None,
        node_id: Some(7),
        adapter: "hci0".into(),
    };
    let mcap = |pace| SourceConfig::Mcap {
        path: "run.mcap".into(),
        pace,
        recorded_wheel: None,
    };
    let sim = |realtime| SourceConfig::Sim {
        scenario: SimScenario::PaperConstant,
        speed_kmh: 50.0,
        seed: 1,
        axle_offset_m: 0.0,
        repeat: false,
        realtime,
        layout: source::default_layout(),
    };
    assert!(serial.paced_in_real_time() && ble.paced_in_real_time());
    assert!(mcap(ReplayPace::Recorded).paced_in_real_time());
    assert!(!mcap(ReplayPace::Fast).paced_in_real_time());
    assert!(sim(true).paced_in_real_time());
    assert!(!sim(false).paced_in_real_time());
}
