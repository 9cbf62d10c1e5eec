//! Config loader, fuzz-ish (docs/reliability.md §1): the documented example file with random damage — a
//! line deleted or repeated, a value replaced by an arbitrary token, the text truncated, bytes
//! inserted — is either accepted or rejected with an error that names the file and a field
//! (or line); it never panics. Bounded case count; the cargo-fuzz target `config_loader`
//! (fuzz/) runs the same two calls for longer.

use std::path::Path;

use proptest::prelude::*;
use tire_daemon::config::{Config, ConfigFileError, Origin};

fn example() -> String {
    std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/tire-daemon.toml"),
    )
    .unwrap()
}

#[derive(Debug, Clone)]
enum Damage {
    DeleteLine(prop::sample::Index),
    RepeatLine(prop::sample::Index),
    ReplaceValue(prop::sample::Index, String),
    Truncate(prop::sample::Index),
    Insert(prop::sample::Index, Vec<u8>),
}

fn damage() -> impl Strategy<Value = Damage> {
    let token = prop_oneof![
        Just("nan".to_owned()),
        Just("inf".to_owned()),
        Just("-1".to_owned()),
        Just("0".to_owned()),
        Just("1e30".to_owned()),
        Just("18446744073709551616".to_owned()),
        Just("\"\"".to_owned()),
        Just("[]".to_owned()),
        Just("{}".to_owned()),
        Just("true".to_owned()),
        any::<i64>().prop_map(|x| x.to_string()),
        any::<f64>().prop_map(|x| format!("{x:?}")),
        "\"[ -~]{0,20}\"",
    ];
    prop_oneof![
        any::<prop::sample::Index>().prop_map(Damage::DeleteLine),
        any::<prop::sample::Index>().prop_map(Damage::RepeatLine),
        (any::<prop::sample::Index>(), token).prop_map(|(i, t)| Damage::ReplaceValue(i, t)),
        any::<prop::sample::Index>().prop_map(Damage::Truncate),
        (
            any::<prop::sample::Index>(),
            prop::collection::vec(any::<u8>(), 1..16)
        )
            .prop_map(|(i, b)| Damage::Insert(i, b)),
    ]
}

fn apply(text: &str, d: &Damage) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    if lines.is_empty() {
        return text.to_owned();
    }
    match d {
        Damage::DeleteLine(i) => {
            lines.remove(i.index(lines.len()));
        }
        Damage::RepeatLine(i) => {
            let k = i.index(lines.len());
            let l = lines[k].clone();
            lines.insert(k, l);
        }
        Damage::ReplaceValue(i, token) => {
            let with_value: Vec<usize> = (0..lines.len())
                .filter(|&k| !lines[k].trim_start().starts_with('#') && lines[k].contains(" = "))
                .collect();
            let Some(&k) = with_value.get(i.index(with_value.len().max(1))) else {
                return lines.join("\n");
            };
            let key = lines[k].split(" = ").next().unwrap().to_owned();
            lines[k] = format!("{key} = {token}");
        }
        Damage::Truncate(i) => {
            let mut s = lines.join("\n");
            let mut cut = i.index(s.len().max(1)).min(s.len());
            while !s.is_char_boundary(cut) {
                cut -= 1;
            }
            s.truncate(cut);
            return s;
        }
        Damage::Insert(i, bytes) => {
            let mut b = lines.join("\n").into_bytes();
            let at = i.index(b.len() + 1);
            b.splice(at..at, bytes.iter().copied());
            return String::from_utf8_lossy(&b).into_owned();
        }
    }
    lines.join("\n")
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn a_damaged_config_is_accepted_or_rejected_by_file_and_field(d in prop::collection::vec(damage(), 1..4)) {
        let mut text = example();
        for x in &d {
            text = apply(&text, x);
        }
        let path = Path::new("/etc/tire-daemon/fuzzed.toml");
        let origin = Origin::File(path.to_owned());
        let result = Config::from_toml(&text, path).and_then(|c| c.validate(&origin).map(|()| c));
        if let Err(e) = result {
            let msg = e.to_string();
            prop_assert!(msg.contains("/etc/tire-daemon/fuzzed.toml"), "file not named: {}", msg);
            match &e {
                // A TOML syntax error is about a position, not always a field (the message
                // then reads "field `?`"); line and column are given.
                ConfigFileError::Parse { line, column, .. } => {
                    prop_assert!(*line >= 1 && *column >= 1, "{}", msg);
                }
                ConfigFileError::Invalid { field, .. } => prop_assert!(!field.is_empty(), "{}", msg),
                other => prop_assert!(false, "unexpected {:?}", other),
            }
        }
    }
}
