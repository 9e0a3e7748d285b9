//! Parsing of a model file (TOML): `[model]` with `name`, `description` and `form`
//! ("prestero", the default, or "healey-lienard"), and `[coefficients]` with one
//! `KEY = { value = …, unit = "…", source = "…" }` per coefficient of that form. Strict: every
//! key of the form exactly once, nothing else, and each error names the file, the key and the
//! line. Owns the file format only; the model's meaning lives in `model.rs` and the forms'
//! coefficient sets.

use super::coefficients::{CoefficientSet, Coefficients};
use super::healey_lienard::HealeyLienard;
use super::hull::Hull;
use super::model_error::{At, CoefficientInfo, ModelError, Origin};
use serde::Deserialize;
use std::collections::BTreeMap;
use toml::Spanned;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileRepr {
    model: HeaderRepr,
    coefficients: BTreeMap<Spanned<String>, Spanned<toml::Value>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct HeaderRepr {
    name: String,
    #[serde(default)]
    description: String,
    form: Option<Spanned<String>>,
}

/// The content of a model file, before the mass-matrix check.
pub(crate) struct Parsed {
    pub name: String,
    pub description: String,
    pub hull: Hull,
    pub info: BTreeMap<String, CoefficientInfo>,
}

/// 1-based line of byte offset `offset` in `text`.
pub(crate) fn line_of(text: &str, offset: usize) -> usize {
    let end = offset.min(text.len());
    1 + text.as_bytes()[..end]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
}

pub(crate) fn parse(text: &str, file: &str) -> Result<Parsed, ModelError> {
    let origin = |offset: Option<usize>| {
        At(Some(Origin {
            file: file.to_string(),
            line: offset.map(|o| line_of(text, o)),
        }))
    };
    let repr: FileRepr = toml::from_str(text).map_err(|e| ModelError::Syntax {
        at: origin(e.span().map(|s| s.start)),
        message: e.message().to_string(),
    })?;

    let form = repr.model.form.as_ref();
    let (hull, info) = match form.map(|f| f.get_ref().as_str()) {
        None | Some("prestero") => {
            let (k, info) = coefficients::<Coefficients>(&repr, text, &origin)?;
            (Hull::Prestero(k), info)
        }
        Some("healey-lienard") => {
            let (k, info) = coefficients::<HealeyLienard>(&repr, text, &origin)?;
            (Hull::HealeyLienard(k), info)
        }
        Some(other) => {
            return Err(ModelError::UnknownForm {
                at: origin(form.map(|f| f.span().start)),
                form: other.to_string(),
            });
        }
    };
    Ok(Parsed {
        name: repr.model.name,
        description: repr.model.description,
        hull,
        info,
    })
}

type WithInfo<C> = (C, BTreeMap<String, CoefficientInfo>);

/// Every key of the set `C` from the file's `[coefficients]`, each exactly once.
fn coefficients<C: CoefficientSet>(
    repr: &FileRepr,
    text: &str,
    origin: &dyn Fn(Option<usize>) -> At,
) -> Result<WithInfo<C>, ModelError> {
    let mut coefficients = C::unset();
    let mut info = BTreeMap::new();
    for (key, entry) in &repr.coefficients {
        let at = origin(Some(key.span().start));
        let name = key.get_ref().as_str();
        let (Some(slot), Some(rule)) = (coefficients.slot(name), C::rule(name)) else {
            return Err(ModelError::UnknownKey {
                at,
                key: name.to_string(),
                known: C::KEYS.join(", "),
            });
        };
        let (value, coefficient_info) = parse_entry(name, entry.get_ref(), &at)?;
        rule.check(value).map_err(|rule| ModelError::BadValue {
            at: at.clone(),
            key: name.to_string(),
            value,
            rule: rule.to_string(),
        })?;
        *slot = value;
        info.insert(name.to_string(), coefficient_info);
    }
    if let Some(missing) = C::KEYS.iter().find(|k| !info.contains_key(**k)) {
        let section = text.find("[coefficients]");
        return Err(ModelError::MissingKey {
            at: origin(section),
            key: (*missing).to_string(),
        });
    }
    Ok((coefficients, info))
}

fn parse_entry(
    key: &str,
    entry: &toml::Value,
    at: &At,
) -> Result<(f64, CoefficientInfo), ModelError> {
    let fail = |rule: String| ModelError::Entry {
        at: at.clone(),
        key: key.to_string(),
        rule,
    };
    let toml::Value::Table(table) = entry else {
        return Err(fail(format!(
            "expected a table {{ value = …, unit = \"…\", source = \"…\" }}, found a {}",
            entry.type_str()
        )));
    };
    if let Some(extra) = table
        .keys()
        .find(|k| !matches!(k.as_str(), "value" | "unit" | "source"))
    {
        return Err(fail(format!(
            "unknown field `{extra}` (expected value, unit, source)"
        )));
    }
    let value = match table.get("value") {
        Some(toml::Value::Float(v)) => *v,
        Some(toml::Value::Integer(v)) => *v as f64,
        Some(other) => {
            return Err(fail(format!(
                "`value` must be a number, found a {}",
                other.type_str()
            )));
        }
        None => return Err(fail("`value` is missing".to_string())),
    };
    let text_field = |field: &str| match table.get(field) {
        Some(toml::Value::String(s)) if !s.trim().is_empty() => Ok(s.clone()),
        Some(toml::Value::String(_)) => Err(fail(format!("`{field}` must not be empty"))),
        Some(other) => Err(fail(format!(
            "`{field}` must be a string, found a {}",
            other.type_str()
        ))),
        None => Err(fail(format!(
            "`{field}` is missing (every coefficient states its unit and source)"
        ))),
    };
    let unit = text_field("unit")?;
    let source = text_field("source")?;
    Ok((value, CoefficientInfo { unit, source }))
}
