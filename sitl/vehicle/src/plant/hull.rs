//! The form of a plant model's equations with its coefficient set: Prestero's REMUS form or
//! Healey & Lienard's NPS AUV II form. Owns the dispatch by key (get, set, rule) over the
//! forms; the model (`model.rs`) validates changes, the dynamics evaluate each form.

use super::coefficients::{CoefficientSet, Coefficients};
use super::healey_lienard::HealeyLienard;
use super::model_error::{At, ModelError};

/// The form of a model's equations, with its coefficients. A model file names it in
/// `[model] form` ("prestero", the default, or "healey-lienard").
#[derive(Debug, Clone, Copy, PartialEq)]
// One per plant, read in place at every evaluation and copied only when a model changes: the
// larger variant costs some bytes, a box would cost an indirection per evaluation.
#[allow(clippy::large_enum_variant)]
pub enum Hull {
    /// Prestero's REMUS 100 force equations, Table B.1 coefficients (docs/reference/auv-model.md §2.3).
    Prestero(Coefficients),
    /// Healey & Lienard's NPS AUV II prime derivatives with strip-theory cross-flow (§4).
    HealeyLienard(HealeyLienard),
}

impl Hull {
    /// The form's name as a model file writes it.
    pub fn form(&self) -> &'static str {
        match self {
            Self::Prestero(_) => "prestero",
            Self::HealeyLienard(_) => "healey-lienard",
        }
    }

    /// Every key of the form, in declaration order.
    pub fn keys(&self) -> &'static [&'static str] {
        match self {
            Self::Prestero(_) => Coefficients::KEYS,
            Self::HealeyLienard(_) => <HealeyLienard as CoefficientSet>::KEYS,
        }
    }

    pub(crate) fn get(&self, key: &str) -> Option<f64> {
        match self {
            Self::Prestero(k) => CoefficientSet::get(k, key),
            Self::HealeyLienard(k) => CoefficientSet::get(k, key),
        }
    }

    pub(crate) fn slot(&mut self, key: &str) -> Option<&mut f64> {
        match self {
            Self::Prestero(k) => k.slot(key),
            Self::HealeyLienard(k) => k.slot(key),
        }
    }

    pub(crate) fn check(&self, key: &str, value: f64) -> Option<Result<(), &'static str>> {
        let rule = match self {
            Self::Prestero(_) => Coefficients::rule(key),
            Self::HealeyLienard(_) => HealeyLienard::rule(key),
        };
        rule.map(|rule| rule.check(value))
    }

    pub(crate) fn unknown(&self, at: At, key: &str) -> ModelError {
        ModelError::UnknownKey {
            at,
            key: key.to_string(),
            known: self.keys().join(", "),
        }
    }
}
