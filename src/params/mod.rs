//! Parameters: one static table per component (name, stable index, kind, default, range, units,
//! description, read-only flag) and a `ParamStore` that holds the live values and refuses
//! anything the table does not allow. The same machinery serves the daemon's `DH_*` table
//! (`table.rs`), the SITL vehicle's ArduPilot-style table, MAVLink PARAM_* and `.parm` files
//! (`file.rs`). Owns no I/O except `file.rs`; knows nothing of MAVLink.

mod document;
pub mod file;
pub mod table;

pub use document::render_document;
pub use table::key;

use std::fmt;

/// The kind of a parameter. Integers travel as C-cast floats on the wire (ArduPilot style).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamKind {
    Float,
    Int,
}

/// A parameter named in code: its row in its table, found by index. The daemon's keys are
/// `table::key::DH_*`, generated with the table's rows, so a misspelt name does not compile.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Key {
    index: u16,
    name: &'static str,
}

impl Key {
    pub const fn new(index: u16, name: &'static str) -> Self {
        Self { index, name }
    }

    pub const fn name(self) -> &'static str {
        self.name
    }

    pub const fn index(self) -> usize {
        self.index as usize
    }
}

/// How code names a parameter: by [`Key`] (its index, checked against the row's name) or, for
/// tables without keys and names that arrive at run time, by `&str` (searched).
pub trait ParamName: Copy + fmt::Display {
    /// The parameter's index in `store`, if it has it.
    fn locate(self, store: &ParamStore) -> Option<usize>;
}

impl ParamName for Key {
    fn locate(self, store: &ParamStore) -> Option<usize> {
        let d = store.table.defs.get(self.index())?;
        // The same &'static str when the key is of this table; else compare the text.
        (std::ptr::eq(d.name, self.name) || d.name == self.name).then_some(self.index())
    }
}

impl ParamName for &str {
    fn locate(self, store: &ParamStore) -> Option<usize> {
        store.index_of(self)
    }
}

impl ParamName for &String {
    fn locate(self, store: &ParamStore) -> Option<usize> {
        store.index_of(self)
    }
}

impl fmt::Display for Key {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.name)
    }
}

/// One row of a parameter table.
#[derive(Debug, Clone, Copy)]
pub struct ParamDef {
    /// At most 16 ASCII characters (the MAVLink `param_id` limit).
    pub name: &'static str,
    /// Stable index: equal to the row's position, which is also the MAVLink `param_index`.
    /// Rows are only ever appended, never reordered or reused.
    pub index: u16,
    pub kind: ParamKind,
    pub default: f32,
    pub min: f32,
    pub max: f32,
    pub units: &'static str,
    pub description: &'static str,
    pub read_only: bool,
}

/// A table of parameter definitions plus a consistency rule across parameters.
#[derive(Debug, Clone, Copy)]
pub struct ParamTable {
    pub defs: &'static [ParamDef],
    /// Checked on the tentative new values before a set is accepted; `Err` names the rule.
    pub check: fn(&ParamStore) -> Result<(), String>,
}

/// Why a value was refused. Every variant names the parameter.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    #[error("{name}: no such parameter")]
    Unknown { name: String },
    #[error("index {index}: no such parameter (count {count})")]
    UnknownIndex { index: usize, count: usize },
    #[error("{name}: value {value} is not a finite number")]
    NotFinite { name: &'static str, value: f32 },
    #[error("{name}: {value} is outside its range {min} .. {max}{units}")]
    OutOfRange {
        name: &'static str,
        value: f32,
        min: f32,
        max: f32,
        units: String,
    },
    #[error("{name}: {value} is not an integer, and the parameter is an integer")]
    WrongKind { name: &'static str, value: f32 },
    #[error("{name}: read-only")]
    ReadOnly { name: &'static str },
    #[error("{name}: {value} refused: {rule}")]
    Inconsistent {
        name: &'static str,
        value: f32,
        rule: String,
    },
}

/// The live values of one parameter table.
#[derive(Debug, Clone)]
pub struct ParamStore {
    table: ParamTable,
    values: Vec<f32>,
}

impl ParamStore {
    /// A store holding every parameter at its default.
    pub fn new(table: ParamTable) -> Self {
        Self {
            table,
            values: table.defs.iter().map(|d| d.default).collect(),
        }
    }

    /// The daemon's own `DH_*` table at its defaults.
    pub fn daemon() -> Self {
        Self::new(table::DAEMON)
    }

    pub fn defs(&self) -> &'static [ParamDef] {
        self.table.defs
    }

    pub fn len(&self) -> usize {
        self.values.len()
    }

    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// Index of a name (exact match, as MAVLink ids are case-sensitive).
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.table.defs.iter().position(|d| d.name == name)
    }

    pub fn def(&self, index: usize) -> Option<&'static ParamDef> {
        self.table.defs.get(index)
    }

    pub fn def_by_name(&self, name: &str) -> Option<&'static ParamDef> {
        self.index_of(name).map(|i| &self.table.defs[i])
    }

    pub fn get_index(&self, index: usize) -> Option<f32> {
        self.values.get(index).copied()
    }

    pub fn get_by_name(&self, name: &str) -> Option<f32> {
        self.index_of(name).map(|i| self.values[i])
    }

    /// Value of a parameter the caller knows exists: a [`Key`] of this store's table (read by
    /// index), or a name. Panics on a name or key of another table: a programming error.
    pub fn get(&self, name: impl ParamName) -> f32 {
        match name.locate(self) {
            Some(i) => self.values[i],
            None => panic!("parameter {name} is not in the table"),
        }
    }

    /// Integer value (for `Int` parameters; a float is truncated toward zero).
    pub fn get_int(&self, name: impl ParamName) -> i32 {
        self.get(name) as i32
    }

    /// Every value, in index order.
    pub fn values(&self) -> &[f32] {
        &self.values
    }

    /// Check a value against a parameter's own rules (not the cross-parameter rule).
    pub fn validate(def: &'static ParamDef, value: f32) -> Result<f32, ParamError> {
        if !value.is_finite() {
            return Err(ParamError::NotFinite {
                name: def.name,
                value,
            });
        }
        if def.kind == ParamKind::Int && value.fract() != 0.0 {
            return Err(ParamError::WrongKind {
                name: def.name,
                value,
            });
        }
        if value < def.min || value > def.max {
            let units = if def.units.is_empty() {
                String::new()
            } else {
                format!(" {}", def.units)
            };
            return Err(ParamError::OutOfRange {
                name: def.name,
                value,
                min: def.min,
                max: def.max,
                units,
            });
        }
        // −0 is the setting 0: stored as +0, so that the echo, the file and a reload agree
        // (a GCS would otherwise show "-0", and the file's "-0" loads back as +0).
        Ok(if value == 0.0 { 0.0 } else { value })
    }

    /// Set by index through the public rules (read-only refused). On `Err` nothing changes.
    pub fn set_index(&mut self, index: usize, value: f32) -> Result<(), ParamError> {
        let def = self.def(index).ok_or(ParamError::UnknownIndex {
            index,
            count: self.len(),
        })?;
        if def.read_only {
            return Err(ParamError::ReadOnly { name: def.name });
        }
        self.write_checked(index, value)
    }

    /// Set by key or name through the public rules. On `Err` nothing changes.
    pub fn set(&mut self, name: impl ParamName, value: f32) -> Result<(), ParamError> {
        let index = name.locate(self).ok_or_else(|| ParamError::Unknown {
            name: name.to_string(),
        })?;
        self.set_index(index, value)
    }

    /// Set a read-only parameter from inside the owning component (a measured value, a status).
    /// Range and kind still apply.
    pub fn set_internal(&mut self, name: impl ParamName, value: f32) -> Result<(), ParamError> {
        let index = name.locate(self).ok_or_else(|| ParamError::Unknown {
            name: name.to_string(),
        })?;
        self.write_checked(index, value)
    }

    fn write_checked(&mut self, index: usize, value: f32) -> Result<(), ParamError> {
        let def = &self.table.defs[index];
        let value = Self::validate(def, value)?;
        let old = self.values[index];
        self.values[index] = value;
        if let Err(rule) = (self.table.check)(self) {
            self.values[index] = old;
            return Err(ParamError::Inconsistent {
                name: def.name,
                value,
                rule,
            });
        }
        Ok(())
    }

    /// Replace all values at once (a loaded file), checking each value and then the
    /// cross-parameter rule on the whole set. On `Err` nothing changes.
    pub fn set_all(&mut self, values: &[(usize, f32)]) -> Result<(), ParamError> {
        let mut next = self.clone();
        for &(index, value) in values {
            let def = next.def(index).ok_or(ParamError::UnknownIndex {
                index,
                count: next.len(),
            })?;
            next.values[index] = Self::validate(def, value)?;
        }
        if let Err(rule) = (next.table.check)(&next) {
            let (index, value) = values.last().copied().unwrap_or((0, self.values[0]));
            let name = next.table.defs[index].name;
            return Err(ParamError::Inconsistent { name, value, rule });
        }
        *self = next;
        Ok(())
    }
}

impl fmt::Display for ParamKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Float => "float",
            Self::Int => "int",
        })
    }
}

/// Format a value the way it is written to a `.parm` file and shown to a person:
/// integers without a fraction, floats in the shortest form that reads back exactly.
pub fn format_value(kind: ParamKind, value: f32) -> String {
    match kind {
        ParamKind::Int => format!("{}", value as i64),
        ParamKind::Float => format!("{value}"),
    }
}

/// The parameter table as text, one row per parameter (for `depthhold params`).
pub fn render_text(defs: &[ParamDef]) -> String {
    let mut out = format!(
        "{:<3} {:<16} {:<5} {:>10} {:>10} {:>10} {:<8} {}\n",
        "idx", "name", "kind", "default", "min", "max", "units", "description"
    );
    for d in defs {
        let ro = if d.read_only { " (read-only)" } else { "" };
        out.push_str(&format!(
            "{:<3} {:<16} {:<5} {:>10} {:>10} {:>10} {:<8} {}{ro}\n",
            d.index,
            d.name,
            d.kind.to_string(),
            format_value(d.kind, d.default),
            format_value(d.kind, d.min),
            format_value(d.kind, d.max),
            d.units,
            d.description,
        ));
    }
    out
}

/// The parameter table as a Markdown table (the rows of `docs/parameters.md`).
pub fn render_markdown(defs: &[ParamDef]) -> String {
    let mut out = String::from(
        "| idx | name | kind | default | min | max | units | description |\n\
         |---:|---|---|---:|---:|---:|---|---|\n",
    );
    for d in defs {
        let ro = if d.read_only { " (read-only)" } else { "" };
        out.push_str(&format!(
            "| {} | `{}` | {} | {} | {} | {} | {} | {}{ro} |\n",
            d.index,
            d.name,
            d.kind,
            format_value(d.kind, d.default),
            format_value(d.kind, d.min),
            format_value(d.kind, d.max),
            d.units,
            d.description.replace('|', "\\|"),
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::key;

    #[test]
    fn minus_zero_is_stored_as_zero() {
        // Found by the param_messages fuzz target: PARAM_SET DH_LAW −0 was kept as −0, saved
        // as "-0" and loaded back as +0 (fuzz/regressions/param_messages/).
        let mut s = ParamStore::daemon();
        s.set(key::DH_LAW, -0.0).unwrap();
        assert_eq!(s.get(key::DH_LAW).to_bits(), 0.0f32.to_bits());
        s.set(key::DH_K1, -0.0).unwrap_or(());
        assert!(
            s.values()
                .iter()
                .all(|v| v.to_bits() != (-0.0f32).to_bits())
        );
    }

    #[test]
    fn refuses_non_finite_out_of_range_wrong_kind_and_read_only() {
        let mut s = ParamStore::daemon();
        let k1 = s.get(key::DH_K1);
        let e = s.set(key::DH_K1, f32::NAN).unwrap_err();
        assert!(
            e.to_string().contains("DH_K1") && e.to_string().contains("finite"),
            "{e}"
        );
        let e = s.set(key::DH_K1, 1.0e9).unwrap_err();
        assert!(
            e.to_string().contains("DH_K1") && e.to_string().contains("range"),
            "{e}"
        );
        let e = s.set(key::DH_LAW, 1.5).unwrap_err();
        assert!(
            e.to_string().contains("DH_LAW") && e.to_string().contains("integer"),
            "{e}"
        );
        let e = s.set("DH_NOPE", 1.0).unwrap_err();
        assert!(e.to_string().contains("DH_NOPE"), "{e}");
        assert_eq!(
            s.get(key::DH_K1).to_bits(),
            k1.to_bits(),
            "a refused set changed the value"
        );
        let ro = s
            .defs()
            .iter()
            .find(|d| d.read_only)
            .expect("the table has a read-only row");
        let e = s.set(ro.name, ro.default).unwrap_err();
        assert!(matches!(e, ParamError::ReadOnly { .. }), "{e}");
    }

    #[test]
    fn accepts_valid_by_name_and_index() {
        let mut s = ParamStore::daemon();
        s.set(key::DH_K3, 55.0).unwrap();
        assert_eq!(s.get(key::DH_K3).to_bits(), 55.0f32.to_bits());
        let i = s.index_of("DH_K2").unwrap();
        s.set_index(i, 3.5).unwrap();
        assert_eq!(s.get_index(i), Some(3.5));
        assert!(s.set_index(s.len(), 1.0).is_err());
    }

    #[test]
    fn a_loop_delay_is_minus_one_or_a_time_nothing_between() {
        let mut s = ParamStore::daemon();
        let e = s.set(key::DH_LAG_S, -0.5).unwrap_err();
        assert!(e.to_string().contains("must be -1"), "{e}");
        assert_eq!(s.get(key::DH_LAG_S), 0.0, "refused: the old value stands");
        s.set(key::DH_LAG_S, -1.0).unwrap();
        s.set(key::DH_LAG_S, 0.25).unwrap();
        assert!(s.set(key::DH_LAG_S, 1.5).is_err());
    }

    #[test]
    fn markdown_has_one_row_per_parameter() {
        let md = render_markdown(ParamStore::daemon().defs());
        assert_eq!(md.lines().count(), 2 + table::DAEMON.defs.len());
    }
}
