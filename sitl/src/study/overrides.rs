//! `depthhold-sitl reproduce --set NAME=VALUE`: daemon parameters that every run of the study
//! takes after its own (the Monte-Carlo draw's DH_U0, a trajectory-map case's DH_DZ_MAX, a
//! shipped scenario's file), so that a gain or a switch can be judged on the whole evidence —
//! the paper's figures, the trajectory map, the Monte-Carlo and its linearised loop — without
//! changing a default. Owns the parsed list, its check against the parameter table, and how a
//! run's parameters and a written scenario file take it; the studies call it.
//!
//! Refused: DH_LAW and DH_U0, which are the study's own variables (it flies every law, and each
//! draw and map case at its own speed), and the read-only parameters. The parse of one
//! `NAME=VALUE` ([`parse_one`]) is every `--set` of the lab's: `sim`, `sweep`, `modes`, `demo`.

use depthhold::params::{ParamError, ParamStore, key};
use std::fmt::Write as _;

/// The overrides, in the order given (a later one of the same name wins).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    sets: Vec<(&'static str, usize, f32)>,
}

/// Why a `--set` was refused.
#[derive(Debug, thiserror::Error)]
pub enum OverrideError {
    #[error("--set {0:?}: expected NAME=VALUE")]
    Syntax(String),
    #[error("--set {spec:?}: {name} is not a daemon parameter")]
    Unknown { spec: String, name: String },
    #[error("--set {spec:?}: {value:?} is not a number")]
    Number { spec: String, value: String },
    #[error(
        "--set {0:?}: {1} is the study's own variable (it flies every law, each draw and map \
         case at its own speed)"
    )]
    Variable(String, &'static str),
    #[error("--set {0:?}: {1} is read-only")]
    ReadOnly(String, &'static str),
    #[error("--set: {0}")]
    Refused(#[from] ParamError),
}

impl Overrides {
    /// None: every run with its own parameters.
    pub fn none() -> Self {
        Self::default()
    }

    /// Parse `NAME=VALUE` specs and check each value, and the set together, against the
    /// parameter table's defaults (a run whose own parameters then refuse one fails by name).
    pub fn parse(specs: &[String]) -> Result<Self, OverrideError> {
        let table = ParamStore::daemon();
        let mut sets = Vec::new();
        for spec in specs {
            let (name, index, v) = parse_one(&table, spec)?;
            if index == key::DH_LAW.index() || index == key::DH_U0.index() {
                return Err(OverrideError::Variable(spec.clone(), name));
            }
            if table.def(index).is_some_and(|d| d.read_only) {
                return Err(OverrideError::ReadOnly(spec.clone(), name));
            }
            sets.push((name, index, v));
        }
        let o = Self { sets };
        o.apply(&mut table.clone())?;
        Ok(o)
    }

    /// The daemon's defaults with the overrides on them (what a study derives its cases'
    /// limits from).
    pub fn on_defaults(&self) -> ParamStore {
        let mut p = ParamStore::daemon();
        // `parse` checked that the defaults take them.
        let _ = self.apply(&mut p);
        p
    }

    pub fn is_empty(&self) -> bool {
        self.sets.is_empty()
    }

    /// Set them on a run's parameters, all at once (the cross-parameter rule on the whole).
    pub fn apply(&self, params: &mut ParamStore) -> Result<(), ParamError> {
        if self.is_empty() {
            return Ok(());
        }
        let values: Vec<(usize, f32)> = self.sets.iter().map(|&(_, i, v)| (i, v)).collect();
        params.set_all(&values)
    }

    /// ` --set DH_K1=0.8 --set DH_GAMMA_Z=0.2`: the command line that gives them.
    pub fn flags(&self) -> String {
        let mut t = String::new();
        for (name, _, v) in &self.sets {
            let _ = write!(t, " --set {name}={v}");
        }
        t
    }

    /// `DH_K1 = 0.8, DH_GAMMA_Z = 0.2`, for the report: the value in force of each name.
    pub fn describe(&self) -> String {
        let mut t = String::new();
        for (name, v) in self.in_force() {
            let _ = write!(t, "{}{name} = {v}", if t.is_empty() { "" } else { ", " });
        }
        t
    }

    /// Each name once, with its last value, in the order of their last mention.
    fn in_force(&self) -> impl Iterator<Item = (&'static str, f32)> + '_ {
        self.sets
            .iter()
            .enumerate()
            .filter(|(k, (name, _, _))| !self.sets[k + 1..].iter().any(|(n, _, _)| n == name))
            .map(|(_, &(name, _, v))| (name, v))
    }

    /// A generated scenario file's text with the overrides in its `[set]` table: a line of
    /// the same name replaced, the others added at the table's head (a file with no `[set]`
    /// gets one at its end).
    pub fn merged_into(&self, text: &str) -> String {
        if self.is_empty() {
            return text.to_string();
        }
        let named = |line: &str| {
            let name = line.split('=').next().unwrap_or("").trim();
            self.sets.iter().find(|(n, _, _)| *n == name)
        };
        let mut out = String::with_capacity(text.len() + 32 * self.sets.len());
        let mut in_set = false;
        let mut merged = false;
        for line in text.lines() {
            let header = line.trim_start().starts_with('[');
            if header {
                in_set = line.trim() == "[set]";
            }
            // A line an override replaces: written once, where the table starts.
            if in_set && !header && named(line).is_some() {
                continue;
            }
            out.push_str(line);
            out.push('\n');
            if in_set && header && !merged {
                out.push_str(&self.lines());
                merged = true;
            }
        }
        if !merged {
            out.push_str("\n[set]\n");
            out.push_str(&self.lines());
        }
        out
    }

    /// `NAME = VALUE` lines, the last of each name.
    fn lines(&self) -> String {
        let mut t = String::new();
        for (name, v) in self.in_force() {
            let _ = writeln!(t, "{name} = {:?}", f64::from(v));
        }
        t
    }
}

/// One `NAME=VALUE`: the parameter's name as the table spells it, its index in `table`, and a
/// finite value (the range is the table's to check when it is set).
pub fn parse_one(
    table: &ParamStore,
    spec: &str,
) -> Result<(&'static str, usize, f32), OverrideError> {
    let (name, value) = spec
        .split_once('=')
        .ok_or_else(|| OverrideError::Syntax(spec.to_string()))?;
    let (name, value) = (name.trim(), value.trim());
    let unknown = || OverrideError::Unknown {
        spec: spec.to_string(),
        name: name.to_string(),
    };
    let index = table.index_of(name).ok_or_else(unknown)?;
    let def = table.def(index).ok_or_else(unknown)?;
    let v = value
        .parse::<f32>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| OverrideError::Number {
            spec: spec.to_string(),
            value: value.to_string(),
        })?;
    Ok((def.name, index, v))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn specs(s: &[&str]) -> Vec<String> {
        s.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn a_bad_override_is_refused_with_its_reason() {
        let err = |s: &[&str]| Overrides::parse(&specs(s)).unwrap_err().to_string();
        assert!(err(&["DH_K1"]).contains("expected NAME=VALUE"));
        assert!(err(&["DH_NOPE=1"]).contains("DH_NOPE is not a daemon parameter"));
        assert!(err(&["DH_K1=fast"]).contains("\"fast\" is not a number"));
        assert!(err(&["DH_K1=NaN"]).contains("is not a number"));
        assert!(err(&["DH_LAW=1"]).contains("DH_LAW is the study's own variable"));
        assert!(err(&["DH_U0=1.2"]).contains("DH_U0 is the study's own variable"));
        assert!(err(&["DH_STATE=1"]).contains("DH_STATE is read-only"));
        // Out of the table's range: the table's own reason.
        let e = err(&["DH_K1=1000"]);
        assert!(e.contains("DH_K1"), "{e}");
        assert!(Overrides::parse(&specs(&["DH_K1 = 0.8", "DH_GAMMA_Z=0.2"])).is_ok());
    }

    #[test]
    fn the_overrides_reach_a_runs_parameters_and_its_written_file() {
        let o = Overrides::parse(&specs(&["DH_K1=0.8", "DH_K2=4", "DH_K1=0.6"])).unwrap();
        let mut p = ParamStore::daemon();
        o.apply(&mut p).unwrap();
        assert_eq!(p.get(key::DH_K1), 0.6);
        assert_eq!(p.get(key::DH_K2), 4.0);
        assert_eq!(o.describe(), "DH_K2 = 4, DH_K1 = 0.6");
        assert_eq!(o.on_defaults().get(key::DH_K1), 0.6);
        let text = "name = \"x\"\n\n[set]\nDH_LAW = 0\nDH_K2 = 3\n\n[plant]\nbuoyancy_n = 1.0\n";
        let merged = o.merged_into(text);
        assert_eq!(
            merged,
            "name = \"x\"\n\n[set]\nDH_K2 = 4.0\nDH_K1 = 0.6000000238418579\n\
             DH_LAW = 0\n\n[plant]\nbuoyancy_n = 1.0\n"
        );
        let bare = o.merged_into("name = \"x\"\n");
        assert!(bare.ends_with("[set]\nDH_K2 = 4.0\nDH_K1 = 0.6000000238418579\n"));
        assert_eq!(Overrides::none().merged_into(text), text);
    }
}
