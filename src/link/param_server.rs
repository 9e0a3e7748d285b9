//! The MAVLink parameter protocol (PARAM_REQUEST_LIST / _READ / PARAM_SET → PARAM_VALUE) over a
//! `ParamStore`, as ArduPilot serves it (docs/reference/ardusub-mavlink.md §3): a pure state machine. It owns
//! the store and the list cursor; it never touches a socket, a file or a clock. The transport
//! hands it what arrived and sends what it returns; the caller persists and applies changes.
//!
//! Semantics:
//! - Requests are answered when addressed to our (sysid, compid), with 0 accepted as a wildcard
//!   for either (the spec's MAV_COMP_ID_ALL; QGC lists with compid 0). Others are ignored.
//! - PARAM_REQUEST_LIST starts a paced stream: [`ParamServer::poll`] emits at most `max`
//!   PARAM_VALUEs per call, `param_index` 0..N−1, `param_count` N. A new list request restarts it.
//! - PARAM_REQUEST_READ by name (`param_index` −1) or by index. Unknown: no PARAM_VALUE (as
//!   ArduPilot); a STATUSTEXT says so only when the request named our compid exactly, since a
//!   compid-0 read of a name we lack was meant for another component.
//! - PARAM_SET: accepted → PARAM_VALUE with the new value and `changed`; refused by the store
//!   (non-finite, out of range, not an integer, read-only, cross-parameter rule) → PARAM_VALUE
//!   with the unchanged value plus STATUSTEXT(s) at WARNING naming the parameter and the rule;
//!   unknown name → STATUSTEXT only (again only when addressed to our compid exactly).
//! - Values are C-cast: an integer parameter's value is the f32 itself, typed INT32. The
//!   incoming `param_type` is ignored (as ArduPilot); the store refuses a fractional integer.
//! - Every PARAM_VALUE carries the parameter's real index (ArduPilot puts 65535 in set echoes
//!   and by-name reads; a real index is what the spec asks for and every client accepts).
//! - FILE_TRANSFER_PROTOCOL for us (a ground station trying MAVLink FTP for the parameter file
//!   first) is refused at once (`ftp::refusal`), so it falls back to PARAM_REQUEST_LIST without
//!   waiting for its FTP timeout.

use super::ftp;
use super::messages::{
    NameError, PARAM_ID_LEN, field_text, param_id, param_value_with_id, statustext,
    statustext_continued,
};
use crate::params::{ParamError, ParamStore};
use mavlink::MavHeader;
use mavlink::dialects::ardupilotmega::{
    MavMessage, MavSeverity, PARAM_REQUEST_READ_DATA, PARAM_SET_DATA,
};
use mavlink::types::CharArray;

/// Severity of the STATUSTEXT that explains a refused or unknown request.
pub const REFUSAL_SEVERITY: MavSeverity = MavSeverity::MAV_SEVERITY_WARNING;

/// Why a store cannot be served over MAVLink.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamServerError {
    #[error("{count} parameters: MAVLink's param_count holds at most 65535")]
    TooMany { count: usize },
    #[error("parameter at position {position}: {source}")]
    BadName {
        position: usize,
        #[source]
        source: NameError,
    },
    #[error(
        "parameter {name} at position {position} has index {index}; indices must equal positions"
    )]
    IndexMismatch {
        name: &'static str,
        position: usize,
        index: u16,
    },
}

/// What one incoming message produced.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Reply {
    /// Messages to send, in order. PARAM_VALUEs are for every client (the spec: broadcast).
    pub send: Vec<MavMessage>,
    /// Index of the parameter a PARAM_SET changed (the stored value differs from before): the
    /// caller persists it and applies it at its next control tick. `None` when nothing changed.
    pub changed: Option<usize>,
}

/// A PARAM_REQUEST_LIST in progress.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Listing {
    /// Who asked (the transport may want to send the stream only to that client).
    pub requester: MavHeader,
    /// The next index [`ParamServer::poll`] will send.
    pub next: usize,
}

/// The parameter server of one component.
#[derive(Debug, Clone)]
pub struct ParamServer {
    store: ParamStore,
    ids: Vec<CharArray<PARAM_ID_LEN>>,
    count: u16,
    sysid: u8,
    compid: u8,
    listing: Option<Listing>,
}

impl ParamServer {
    /// Serve `store` as component (`sysid`, `compid`). Checks once that every name fits a
    /// `param_id`, that indices equal positions and that the count fits MAVLink's u16.
    pub fn new(store: ParamStore, sysid: u8, compid: u8) -> Result<Self, ParamServerError> {
        let count = u16::try_from(store.len())
            .ok()
            .filter(|&c| c < u16::MAX)
            .ok_or(ParamServerError::TooMany { count: store.len() })?;
        let mut ids = Vec::with_capacity(store.len());
        for (position, def) in store.defs().iter().enumerate() {
            if usize::from(def.index) != position {
                return Err(ParamServerError::IndexMismatch {
                    name: def.name,
                    position,
                    index: def.index,
                });
            }
            ids.push(
                param_id(def.name)
                    .map_err(|source| ParamServerError::BadName { position, source })?,
            );
        }
        Ok(Self {
            store,
            ids,
            count,
            sysid,
            compid,
            listing: None,
        })
    }

    pub fn store(&self) -> &ParamStore {
        &self.store
    }

    /// The live store (e.g. `set_internal` of a read-only status; broadcast
    /// [`Self::value_message`] afterwards so clients see the change).
    pub fn store_mut(&mut self) -> &mut ParamStore {
        &mut self.store
    }

    pub fn sysid(&self) -> u8 {
        self.sysid
    }

    pub fn compid(&self) -> u8 {
        self.compid
    }

    /// Adopt another system id (the daemon takes the autopilot's once it has seen it).
    pub fn set_sysid(&mut self, sysid: u8) {
        self.sysid = sysid;
    }

    /// The `param_count` every PARAM_VALUE carries.
    pub fn param_count(&self) -> u16 {
        self.count
    }

    /// The list stream in progress, if any.
    pub fn listing(&self) -> Option<Listing> {
        self.listing
    }

    /// Whether a request with these target fields is ours to answer.
    pub fn is_addressed_to_us(&self, target_system: u8, target_component: u8) -> bool {
        (target_system == self.sysid || target_system == 0)
            && (target_component == self.compid || target_component == 0)
    }

    /// PARAM_VALUE with the current value of parameter `index`.
    pub fn value_message(&self, index: usize) -> Option<MavMessage> {
        let def = self.store.def(index)?;
        let value = self.store.get_index(index)?;
        Some(param_value_with_id(self.ids[index], def, value, self.count))
    }

    /// React to one received message. Anything that is not a PARAM (or FTP) request for us
    /// gives an empty reply.
    pub fn handle(&mut self, from: &MavHeader, msg: &MavMessage) -> Reply {
        match msg {
            MavMessage::PARAM_REQUEST_LIST(r)
                if self.is_addressed_to_us(r.target_system, r.target_component) =>
            {
                self.listing = Some(Listing {
                    requester: *from,
                    next: 0,
                });
                Reply::default()
            }
            MavMessage::PARAM_REQUEST_READ(r)
                if self.is_addressed_to_us(r.target_system, r.target_component) =>
            {
                self.read(r)
            }
            MavMessage::PARAM_SET(s)
                if self.is_addressed_to_us(s.target_system, s.target_component) =>
            {
                self.set(s)
            }
            MavMessage::FILE_TRANSFER_PROTOCOL(f) => Reply {
                send: ftp::refusal(from, f, self.sysid, self.compid)
                    .into_iter()
                    .collect(),
                changed: None,
            },
            _ => Reply::default(),
        }
    }

    /// The next at most `max` PARAM_VALUEs of a list in progress (none when idle). The
    /// transport calls this at its tick, which paces the stream.
    pub fn poll(&mut self, max: usize) -> Vec<MavMessage> {
        let Some(listing) = self.listing else {
            return Vec::new();
        };
        let end = listing.next.saturating_add(max).min(self.store.len());
        let out = (listing.next..end)
            .filter_map(|i| self.value_message(i))
            .collect();
        self.listing = (end < self.store.len()).then_some(Listing {
            next: end,
            ..listing
        });
        out
    }

    fn read(&self, r: &PARAM_REQUEST_READ_DATA) -> Reply {
        let direct = r.target_component == self.compid;
        let found = match r.param_index {
            -1 => {
                let name = field_text(&r.param_id);
                self.store.index_of(&name).ok_or_else(|| {
                    ParamError::Unknown {
                        name: name.into_owned(),
                    }
                    .to_string()
                })
            }
            i => usize::try_from(i)
                .ok()
                .filter(|&i| i < self.store.len())
                .ok_or_else(|| {
                    format!(
                        "param index {i}: no such parameter (count {})",
                        self.store.len()
                    )
                }),
        };
        match found {
            Ok(index) => Reply {
                send: self.value_message(index).into_iter().collect(),
                changed: None,
            },
            Err(why) if direct => Reply {
                send: statustext(REFUSAL_SEVERITY, &why),
                changed: None,
            },
            Err(_) => Reply::default(),
        }
    }

    fn set(&mut self, s: &PARAM_SET_DATA) -> Reply {
        let name = field_text(&s.param_id);
        let Some(index) = self.store.index_of(&name) else {
            if s.target_component != self.compid {
                return Reply::default();
            }
            let why = ParamError::Unknown {
                name: name.into_owned(),
            };
            return Reply {
                send: statustext(REFUSAL_SEVERITY, &why.to_string()),
                changed: None,
            };
        };
        let old = self.store.get_index(index);
        let result = self.store.set_index(index, s.param_value);
        let mut send: Vec<MavMessage> = self.value_message(index).into_iter().collect();
        match result {
            Ok(()) => {
                let changed = (self.store.get_index(index) != old).then_some(index);
                Reply { send, changed }
            }
            Err(why) => {
                let prefix = format!("{}: ", self.store.defs()[index].name);
                send.extend(statustext_continued(
                    REFUSAL_SEVERITY,
                    &why.to_string(),
                    &prefix,
                ));
                Reply {
                    send,
                    changed: None,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{ParamDef, ParamKind, ParamTable};
    use mavlink::dialects::ardupilotmega::{
        self as apm, MavParamType, PARAM_REQUEST_LIST_DATA, PARAM_VALUE_DATA,
    };

    const fn def(
        index: u16,
        name: &'static str,
        kind: ParamKind,
        default: f32,
        min: f32,
        max: f32,
        read_only: bool,
    ) -> ParamDef {
        ParamDef {
            name,
            index,
            kind,
            default,
            min,
            max,
            units: "m",
            description: "test",
            read_only,
        }
    }

    const DEFS: &[ParamDef] = &[
        def(0, "T_GAIN", ParamKind::Float, 1.0, 0.0, 10.0, false),
        def(1, "T_MODE", ParamKind::Int, 1.0, 0.0, 3.0, false),
        def(2, "T_STATUS", ParamKind::Int, 0.0, 0.0, 2.0, true),
        def(3, "T_LO", ParamKind::Float, 1.0, 0.0, 100.0, false),
        def(4, "T_HI", ParamKind::Float, 2.0, 0.0, 100.0, false),
        def(
            5,
            "SIXTEEN_CHARS_ID",
            ParamKind::Float,
            0.5,
            -1.0,
            1.0,
            false,
        ),
    ];

    fn lo_below_hi(s: &ParamStore) -> Result<(), String> {
        let (lo, hi) = (s.get("T_LO"), s.get("T_HI"));
        if lo < hi {
            Ok(())
        } else {
            Err(format!("T_LO ({lo}) must stay below T_HI ({hi})"))
        }
    }

    const TABLE: ParamTable = ParamTable {
        defs: DEFS,
        check: lo_below_hi,
    };

    const SYS: u8 = 1;
    const COMP: u8 = 192;

    fn server() -> ParamServer {
        ParamServer::new(ParamStore::new(TABLE), SYS, COMP).unwrap()
    }

    fn gcs() -> MavHeader {
        MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: 7,
        }
    }

    fn list(ts: u8, tc: u8) -> MavMessage {
        MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
            target_system: ts,
            target_component: tc,
        })
    }

    fn read_name(name: &str, tc: u8) -> MavMessage {
        MavMessage::PARAM_REQUEST_READ(apm::PARAM_REQUEST_READ_DATA {
            param_index: -1,
            target_system: SYS,
            target_component: tc,
            param_id: CharArray::from(name),
        })
    }

    fn read_index(index: i16, tc: u8) -> MavMessage {
        MavMessage::PARAM_REQUEST_READ(apm::PARAM_REQUEST_READ_DATA {
            param_index: index,
            target_system: SYS,
            target_component: tc,
            // By index the id is ignored: put a different, valid name there.
            param_id: CharArray::from("T_HI"),
        })
    }

    fn set(name: &str, value: f32, param_type: MavParamType) -> MavMessage {
        set_to(SYS, COMP, name, value, param_type)
    }

    fn set_to(ts: u8, tc: u8, name: &str, value: f32, param_type: MavParamType) -> MavMessage {
        MavMessage::PARAM_SET(apm::PARAM_SET_DATA {
            param_value: value,
            target_system: ts,
            target_component: tc,
            param_id: CharArray::from(name),
            param_type,
        })
    }

    fn values(msgs: &[MavMessage]) -> Vec<&PARAM_VALUE_DATA> {
        msgs.iter()
            .filter_map(|m| match m {
                MavMessage::PARAM_VALUE(v) => Some(v),
                _ => None,
            })
            .collect()
    }

    fn texts(msgs: &[MavMessage]) -> Vec<(MavSeverity, String)> {
        msgs.iter()
            .filter_map(|m| match m {
                MavMessage::STATUSTEXT(t) => Some((t.severity, field_text(&t.text).into_owned())),
                _ => None,
            })
            .collect()
    }

    /// The lines of a wrapped STATUSTEXT joined back, continuation prefixes removed.
    fn rejoined(t: &[(MavSeverity, String)], name: &str) -> String {
        let prefix = format!("{name}: ");
        t.iter()
            .enumerate()
            .map(|(i, (_, l))| {
                if i == 0 {
                    l.as_str()
                } else {
                    l.strip_prefix(&prefix).unwrap_or(l)
                }
            })
            .collect::<Vec<_>>()
            .join(" ")
    }

    const REAL: MavParamType = MavParamType::MAV_PARAM_TYPE_REAL32;

    #[test]
    fn list_streams_every_index_once_paced_by_poll() {
        let mut s = ParamServer::new(ParamStore::daemon(), SYS, COMP).unwrap();
        let n = s.store().len();
        assert!(s.poll(5).is_empty(), "nothing before a request");
        let r = s.handle(&gcs(), &list(SYS, 0));
        assert!(r.send.is_empty() && r.changed.is_none());
        assert_eq!(s.listing().unwrap().requester, gcs());
        let mut seen = vec![0u32; n];
        let mut polls = 0;
        loop {
            let batch = s.poll(5);
            if batch.is_empty() {
                break;
            }
            polls += 1;
            assert!(batch.len() <= 5, "poll(5) sent {}", batch.len());
            for v in values(&batch) {
                assert_eq!(usize::from(v.param_count), n);
                seen[usize::from(v.param_index)] += 1;
                let def = s.store().def(usize::from(v.param_index)).unwrap();
                assert_eq!(field_text(&v.param_id), def.name);
                assert_eq!(
                    v.param_value,
                    s.store().get_index(def.index.into()).unwrap()
                );
            }
            assert_eq!(values(&batch).len(), batch.len(), "only PARAM_VALUEs");
        }
        assert!(
            seen.iter().all(|&c| c == 1),
            "every index exactly once: {seen:?}"
        );
        assert_eq!(polls, n.div_ceil(5));
        assert!(s.listing().is_none());
        assert!(s.poll(5).is_empty(), "the stream ends");
    }

    #[test]
    fn new_list_request_restarts_the_stream() {
        let mut s = server();
        s.handle(&gcs(), &list(SYS, COMP));
        let first = s.poll(4);
        assert_eq!(values(&first)[0].param_index, 0);
        s.handle(&gcs(), &list(0, 0));
        let again = s.poll(100);
        let idx: Vec<u16> = values(&again).iter().map(|v| v.param_index).collect();
        assert_eq!(idx, [0, 1, 2, 3, 4, 5]);
    }

    #[test]
    fn read_by_name_and_by_index() {
        let mut s = server();
        let r = s.handle(&gcs(), &read_name("T_MODE", COMP));
        let v = values(&r.send);
        assert_eq!(v.len(), 1);
        assert_eq!(
            (field_text(&v[0].param_id).as_ref(), v[0].param_index),
            ("T_MODE", 1)
        );
        assert_eq!(v[0].param_value, 1.0);
        assert_eq!(v[0].param_count, 6);

        let r = s.handle(&gcs(), &read_index(3, COMP));
        let v = values(&r.send);
        assert_eq!(v.len(), 1);
        assert_eq!(
            field_text(&v[0].param_id),
            "T_LO",
            "by index, the id field is ignored"
        );
        assert_eq!(v[0].param_index, 3);
    }

    #[test]
    fn sixteen_character_name_without_nul_is_found_and_sent_back_whole() {
        let mut s = server();
        let r = s.handle(&gcs(), &read_name("SIXTEEN_CHARS_ID", COMP));
        let v = values(&r.send);
        assert_eq!(v.len(), 1);
        assert!(v[0].param_id.iter().all(|&b| b != 0), "no room for a NUL");
        assert_eq!(field_text(&v[0].param_id), "SIXTEEN_CHARS_ID");
        let r = s.handle(&gcs(), &set("SIXTEEN_CHARS_ID", -0.25, REAL));
        assert_eq!(r.changed, Some(5));
    }

    #[test]
    fn read_unknown_gives_no_value_and_a_statustext_only_when_addressed_to_us() {
        let mut s = server();
        for msg in [
            read_name("T_NOPE", COMP),
            read_index(6, COMP),
            read_index(-2, COMP),
        ] {
            let r = s.handle(&gcs(), &msg);
            assert!(values(&r.send).is_empty(), "{msg:?}");
            let t = texts(&r.send);
            assert_eq!(t.len(), 1, "{msg:?}");
            assert_eq!(t[0].0, MavSeverity::MAV_SEVERITY_WARNING);
            assert!(t[0].1.contains("no such parameter"), "{t:?}");
        }
        let r = s.handle(&gcs(), &read_name("T_NOPE", COMP));
        assert!(texts(&r.send)[0].1.contains("T_NOPE"));
        // Broadcast to all components: someone else's parameter; stay quiet.
        let r = s.handle(&gcs(), &read_name("SERVO9_FUNCTION", 0));
        assert!(r.send.is_empty());
    }

    #[test]
    fn set_applies_echoes_new_value_and_reports_change() {
        let mut s = server();
        let r = s.handle(&gcs(), &set("T_GAIN", 2.5, REAL));
        assert_eq!(r.changed, Some(0));
        let v = values(&r.send);
        assert_eq!(v.len(), 1);
        assert_eq!(
            (v[0].param_value, v[0].param_index, v[0].param_count),
            (2.5, 0, 6)
        );
        assert_eq!(v[0].param_type, REAL);
        assert!(texts(&r.send).is_empty());
        assert_eq!(s.store().get("T_GAIN"), 2.5);
        // The same value again is echoed but changes nothing.
        let r = s.handle(&gcs(), &set("T_GAIN", 2.5, REAL));
        assert_eq!(r.changed, None);
        assert_eq!(values(&r.send).len(), 1);
    }

    #[test]
    fn int_param_is_c_cast_and_incoming_type_ignored() {
        let mut s = server();
        // Sent as REAL32 by a careless client: the type is ignored, the value counts.
        let r = s.handle(&gcs(), &set("T_MODE", 3.0, REAL));
        assert_eq!(r.changed, Some(1));
        let v = values(&r.send)[0];
        assert_eq!(v.param_type, MavParamType::MAV_PARAM_TYPE_INT32);
        assert_eq!(v.param_value, 3.0, "C-cast float, not the int's bytes");
        // Sent as INT32 with the C-cast value, as pymavlink/MAVProxy do for ArduPilot.
        let r = s.handle(
            &gcs(),
            &set("T_MODE", 2.0, MavParamType::MAV_PARAM_TYPE_INT32),
        );
        assert_eq!(r.changed, Some(1));
        assert_eq!(s.store().get("T_MODE"), 2.0);
    }

    /// Every refusal: PARAM_VALUE with the old value, a WARNING naming parameter and rule.
    #[test]
    fn refused_sets_echo_the_old_value_and_say_why() {
        let cases: [(&str, f32, &str); 6] = [
            ("T_GAIN", f32::NAN, "finite"),
            ("T_GAIN", f32::INFINITY, "finite"),
            ("T_GAIN", 11.0, "range"),
            ("T_MODE", 1.5, "integer"),
            ("T_STATUS", 1.0, "read-only"),
            ("T_LO", 50.0, "T_LO (50) must stay below T_HI (2)"),
        ];
        for (name, value, reason) in cases {
            let mut s = server();
            let before = s.store().get(name);
            let r = s.handle(&gcs(), &set(name, value, REAL));
            assert_eq!(r.changed, None, "{name}={value}");
            let v = values(&r.send);
            assert_eq!(v.len(), 1, "{name}={value}: one PARAM_VALUE");
            assert_eq!(field_text(&v[0].param_id), name);
            assert_eq!(
                v[0].param_value.to_bits(),
                before.to_bits(),
                "{name}: old value echoed"
            );
            assert_eq!(
                s.store().get(name).to_bits(),
                before.to_bits(),
                "{name} unchanged"
            );
            let t = texts(&r.send);
            assert!(!t.is_empty(), "{name}={value}: a STATUSTEXT");
            for (sev, line) in &t {
                assert_eq!(*sev, MavSeverity::MAV_SEVERITY_WARNING);
                assert!(line.len() <= 50);
                assert!(line.starts_with(&format!("{name}: ")), "{line:?}");
            }
            let all = rejoined(&t, name);
            assert!(
                all.contains(reason),
                "{name}={value}: {all:?} lacks {reason:?}"
            );
        }
    }

    #[test]
    fn out_of_range_refusal_keeps_the_range_and_its_unit_together() {
        let mut s = ParamServer::new(ParamStore::daemon(), SYS, COMP).unwrap();
        let r = s.handle(&gcs(), &set("DH_K1", 1.0e9, REAL));
        let t = texts(&r.send);
        assert_eq!(t.len(), 2, "{t:?}");
        assert!(t[0].1.starts_with("DH_K1: 1000000000 is outside"), "{t:?}");
        assert!(
            t[1].1.starts_with("DH_K1: ") && t[1].1.ends_with("0.001 .. 20 1/s"),
            "{t:?}"
        );
    }

    #[test]
    fn long_refusal_is_split_legibly() {
        let mut s = ParamServer::new(ParamStore::daemon(), SYS, COMP).unwrap();
        let r = s.handle(&gcs(), &set("DH_ALT_MIN", 20.0, REAL));
        let t = texts(&r.send);
        assert!(t.len() >= 2, "{t:?}");
        for (_, line) in &t {
            assert!(
                line.len() <= 50 && line.starts_with("DH_ALT_MIN: "),
                "{line:?}"
            );
        }
        let all = rejoined(&t, "DH_ALT_MIN");
        assert!(
            all.contains("must stay below DH_ALT (5 m): the floor would pull up"),
            "{all}"
        );
    }

    #[test]
    fn set_unknown_name_is_a_statustext_only() {
        let mut s = server();
        let before = s.store().values().to_vec();
        let r = s.handle(&gcs(), &set("T_NOPE", 1.0, REAL));
        assert_eq!(r.changed, None);
        assert!(values(&r.send).is_empty());
        let t = texts(&r.send);
        assert_eq!(t.len(), 1);
        assert!(
            t[0].1.contains("T_NOPE") && t[0].1.contains("no such parameter"),
            "{t:?}"
        );
        assert_eq!(s.store().values(), &before[..]);
        // A compid-0 set of a name we do not have is for another component: silence.
        let r = s.handle(&gcs(), &set_to(SYS, 0, "SERVO9_FUNCTION", 1.0, REAL));
        assert!(r.send.is_empty());
    }

    #[test]
    fn addressing_rules() {
        let mut s = server();
        // Another component of our system, another system: ignored.
        for msg in [
            read_name("T_GAIN", 1),
            set_to(SYS, 1, "T_GAIN", 3.0, REAL),
            set_to(2, COMP, "T_GAIN", 3.0, REAL),
            set_to(2, 0, "T_GAIN", 3.0, REAL),
            list(SYS, 1),
            list(2, 0),
        ] {
            let r = s.handle(&gcs(), &msg);
            assert!(r.send.is_empty() && r.changed.is_none(), "{msg:?}");
        }
        assert!(s.poll(10).is_empty());
        assert_eq!(s.store().get("T_GAIN"), 1.0);
        // compid 0 (all components) and sysid 0 (all systems) are answered.
        let r = s.handle(&gcs(), &set_to(SYS, 0, "T_GAIN", 3.0, REAL));
        assert_eq!(r.changed, Some(0));
        let r = s.handle(&gcs(), &set_to(0, 0, "T_GAIN", 4.0, REAL));
        assert_eq!(r.changed, Some(0));
        s.handle(&gcs(), &list(0, COMP));
        assert_eq!(s.poll(100).len(), 6);
        // After adopting another sysid, the old one is someone else.
        s.set_sysid(7);
        assert!(
            s.handle(&gcs(), &set_to(SYS, COMP, "T_GAIN", 5.0, REAL))
                .send
                .is_empty()
        );
        assert_eq!(
            s.handle(&gcs(), &set_to(7, COMP, "T_GAIN", 5.0, REAL))
                .changed,
            Some(0)
        );
    }

    #[test]
    fn other_messages_are_ignored() {
        let mut s = server();
        let hb = super::super::messages::companion_heartbeat(apm::MavState::MAV_STATE_ACTIVE);
        assert_eq!(s.handle(&gcs(), &hb), Reply::default());
        let pv = s.value_message(0).unwrap();
        assert_eq!(s.handle(&gcs(), &pv), Reply::default());
    }

    #[test]
    fn bad_tables_are_refused_at_construction() {
        const LONG: &[ParamDef] = &[def(
            0,
            "SEVENTEEN_CHARS_X",
            ParamKind::Float,
            0.0,
            0.0,
            1.0,
            false,
        )];
        const GAP: &[ParamDef] = &[def(1, "T_A", ParamKind::Float, 0.0, 0.0, 1.0, false)];
        fn ok(_: &ParamStore) -> Result<(), String> {
            Ok(())
        }
        let e = ParamServer::new(
            ParamStore::new(ParamTable {
                defs: LONG,
                check: ok,
            }),
            1,
            1,
        )
        .unwrap_err();
        assert!(e.to_string().contains("SEVENTEEN_CHARS_X"), "{e}");
        let e = ParamServer::new(
            ParamStore::new(ParamTable {
                defs: GAP,
                check: ok,
            }),
            1,
            1,
        )
        .unwrap_err();
        assert!(matches!(e, ParamServerError::IndexMismatch { .. }), "{e}");
    }
}
