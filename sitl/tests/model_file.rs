//! The model-file contract: the shipped files load, the key names scenario files rely on exist,
//! the consistent variant differs exactly where §2.5 says, and every bad file or override is an
//! error that names the file, the key and the line.

use depthhold_vehicle::plant::{Coefficients, Model, ModelError, Origin};
use std::path::{Path, PathBuf};

fn models_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("models")
}

fn default_text() -> String {
    std::fs::read_to_string(models_dir().join("remus100.toml")).expect("remus100.toml")
}

/// The default file with the line defining `key` replaced by `line`.
fn with_line(key: &str, line: &str) -> String {
    default_text()
        .lines()
        .map(|l| {
            if l.starts_with(&format!("{key} = ")) {
                line.to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn line_number(text: &str, needle: &str) -> usize {
    1 + text
        .lines()
        .position(|l| l.starts_with(needle))
        .expect("needle")
}

#[test]
fn shipped_files_load_and_match_the_built_in_models() {
    let from_disk = Model::by_name("remus100", &models_dir()).expect("load");
    assert_eq!(
        from_disk.prestero().expect("prestero form"),
        Model::remus100().prestero().expect("prestero form"),
        "the built-in copy is the file"
    );
    assert_eq!(from_disk.name(), "remus100");
    let consistent = Model::by_name("remus100-consistent", &models_dir()).expect("load");
    assert_eq!(
        consistent.prestero().expect("prestero form"),
        Model::builtin("remus100-consistent")
            .expect("built in")
            .prestero()
            .expect("prestero form")
    );
    assert!(Model::builtin("no-such-model").is_none());
}

#[test]
fn the_keys_scenarios_use_exist_with_units_and_sources() {
    let model = Model::remus100();
    for key in [
        "M_qabsq", "Z_wabsw", "Z_wdot", "M_qdot", "M_uw", "M_uq", "Z_uuds", "M_uuds", "N_uudr",
        "X_uabsu", "W", "B", "zg", "Ixx", "Iyy", "Izz", "X_wq", "X_qq", "X_vr", "X_rr", "Y_vabsv",
        "Y_rabsr", "Y_uv", "Y_wp", "Y_ur", "Y_pq", "Y_uudr", "Y_vdot", "Y_rdot", "Z_qabsq", "Z_uw",
        "Z_uq", "Z_vp", "Z_rp", "Z_qdot", "K_pabsp", "K_pdot", "K_prop", "M_wabsw", "M_rp", "M_vp",
        "M_wdot", "N_vabsv", "N_rabsr", "N_uv", "N_pq", "N_wp", "N_ur", "N_vdot", "N_rdot",
        "X_udot", "xg", "yg", "xb", "yb", "zb", "rho", "X_prop",
    ] {
        let value = model.get(key).unwrap_or_else(|e| panic!("{e}"));
        assert!(value.is_finite(), "{key}");
        let info = model.info(key).expect("info");
        assert!(!info.unit.is_empty() && !info.source.is_empty(), "{key}");
    }
    assert_eq!(Coefficients::KEYS.len(), 63);
    // A few values straight from the tables.
    let k = model.prestero().expect("prestero form");
    assert_eq!(
        (k.M_qabsq, k.M_uuds, k.Z_uw, k.Y_vabsv),
        (-188.0, -6.15, -28.6, -1310.0)
    );
    assert_eq!(k.B, k.W);
}

#[test]
fn consistent_variant_differs_in_exactly_the_three_keys_of_section_2_5() {
    let default = Model::remus100();
    let consistent = Model::builtin("remus100-consistent").expect("built in");
    let differing: Vec<_> = Coefficients::KEYS
        .iter()
        .filter(|k| default.get(k).ok() != consistent.get(k).ok())
        .copied()
        .collect();
    assert_eq!(differing, ["Y_vabsv", "Y_uv", "Z_uw"]);
    let k = consistent.prestero().expect("prestero form");
    assert_eq!((k.Y_vabsv, k.Y_uv, k.Z_uw), (-131.0, -38.2, -38.2));
}

#[test]
fn an_unknown_key_in_a_file_names_file_key_and_line() {
    let text = default_text().replace("M_qabsq = ", "M_qabq = ");
    let err = Model::parse(&text, "scenario/bad.toml").expect_err("unknown key");
    let line = line_number(&text, "M_qabq");
    let message = err.to_string();
    assert!(matches!(err, ModelError::UnknownKey { .. }), "{message}");
    assert!(
        message.starts_with(&format!("scenario/bad.toml:{line}: ")),
        "{message}"
    );
    assert!(message.contains("`M_qabq`"), "{message}");
}

#[test]
fn a_wrong_type_names_file_key_and_line() {
    let text = with_line(
        "Z_uuds",
        r#"Z_uuds = { value = "minus nine", unit = "kg/(m rad)", source = "x" }"#,
    );
    let err = Model::parse(&text, "m.toml").expect_err("wrong type");
    let message = err.to_string();
    let line = line_number(&text, "Z_uuds");
    assert!(
        message.starts_with(&format!("m.toml:{line}: ")),
        "{message}"
    );
    assert!(
        message.contains("Z_uuds") && message.contains("must be a number"),
        "{message}"
    );

    let text = with_line("Z_uuds", "Z_uuds = -9.64");
    let message = Model::parse(&text, "m.toml").expect_err("bare").to_string();
    assert!(
        message.contains("Z_uuds") && message.contains("expected a table"),
        "{message}"
    );
}

#[test]
fn a_bad_value_names_file_key_and_line() {
    let text = with_line(
        "Ixx",
        r#"Ixx = { value = -0.177, unit = "kg m^2", source = "typo" }"#,
    );
    let err = Model::parse(&text, "m.toml").expect_err("negative inertia");
    let message = err.to_string();
    let line = line_number(&text, "Ixx");
    assert!(matches!(err, ModelError::BadValue { .. }), "{message}");
    assert!(
        message.starts_with(&format!("m.toml:{line}: ")),
        "{message}"
    );
    assert!(
        message.contains("Ixx") && message.contains("greater than 0"),
        "{message}"
    );

    let text = with_line(
        "X_udot",
        r#"X_udot = { value = 100.0, unit = "kg", source = "sign error" }"#,
    );
    let message = Model::parse(&text, "m.toml")
        .expect_err("mass matrix")
        .to_string();
    assert!(
        message.contains("mass matrix must be positive definite"),
        "{message}"
    );
}

#[test]
fn missing_keys_units_and_sources_are_refused() {
    let text = with_line("N_uudr", "");
    let message = Model::parse(&text, "m.toml")
        .expect_err("missing")
        .to_string();
    assert!(message.contains("`N_uudr` is missing"), "{message}");
    // The hull length the free surface needs: a model file from before it is refused by name.
    let message = Model::parse(&with_line("L", ""), "m.toml")
        .expect_err("no L")
        .to_string();
    assert!(message.contains("`L` is missing"), "{message}");

    let text = with_line("N_uudr", "N_uudr = { value = -6.15, unit = \"kg/rad\" }");
    let message = Model::parse(&text, "m.toml")
        .expect_err("no source")
        .to_string();
    assert!(
        message.contains("N_uudr") && message.contains("`source` is missing"),
        "{message}"
    );

    let text = with_line(
        "N_uudr",
        "N_uudr = { value = -6.15, unit = \"kg/rad\", source = \"s\", note = \"n\" }",
    );
    let message = Model::parse(&text, "m.toml")
        .expect_err("extra")
        .to_string();
    assert!(message.contains("unknown field `note`"), "{message}");
}

#[test]
fn a_syntax_error_names_the_line() {
    let text = with_line(
        "M_uw",
        "M_uw = { value = 24.0 unit = \"kg\", source = \"s\" }",
    );
    let line = line_number(&text, "M_uw");
    let message = Model::parse(&text, "m.toml")
        .expect_err("syntax")
        .to_string();
    assert!(
        message.starts_with(&format!("m.toml:{line}: ")),
        "{message}"
    );
}

#[test]
fn overrides_set_and_scale_by_key() {
    let mut model = Model::remus100();
    model.set("B", 306.0).expect("set");
    model.scale("M_uuds", 2.2).expect("scale");
    assert_eq!(model.prestero().expect("prestero form").B, 306.0);
    assert!((model.prestero().expect("prestero form").M_uuds - -13.53).abs() < 1e-12);

    let err = model.set("M_qq", 1.0).expect_err("unknown");
    assert!(matches!(err, ModelError::UnknownKey { ref key, .. } if key == "M_qq"));
    assert!(err.to_string().contains("`M_qq`"));
    assert!(model.scale("nope", 2.0).is_err());

    let before = model.clone();
    assert!(matches!(
        model.set("rho", f64::NAN),
        Err(ModelError::BadValue { .. })
    ));
    assert!(matches!(
        model.set("W", 0.0),
        Err(ModelError::BadValue { .. })
    ));
    assert!(matches!(
        model.set("M_qdot", 10.0),
        Err(ModelError::MassMatrix { .. })
    ));
    assert!(model.scale("Iyy", f64::INFINITY).is_err());
    assert_eq!(
        model, before,
        "a refused override leaves the model unchanged"
    );

    let origin = Origin {
        file: "scenarios/gusty.toml".into(),
        line: Some(12),
    };
    let message = model
        .set_at("Z_wabws", 1.0, Some(origin))
        .expect_err("unknown")
        .to_string();
    assert!(
        message.starts_with("scenarios/gusty.toml:12: "),
        "{message}"
    );
}

#[test]
fn model_names_are_checked_before_any_file_is_opened() {
    assert!(matches!(
        Model::by_name("../etc/passwd", &models_dir()),
        Err(ModelError::BadName { .. })
    ));
    let err = Model::by_name("remus600", &models_dir()).expect_err("unknown");
    assert!(matches!(err, ModelError::UnknownModel { .. }));
    assert!(err.to_string().contains("remus600"));
    let err = Model::load(Path::new("/nonexistent/remus.toml")).expect_err("io");
    assert!(err.to_string().contains("/nonexistent/remus.toml"));
}
