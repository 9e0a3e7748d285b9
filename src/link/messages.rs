//! Builders for the messages both sides send (HEARTBEAT, STATUSTEXT, COMMAND_LONG, COMMAND_ACK,
//! NAMED_VALUE_FLOAT, PARAM_VALUE), the checked conversions between names and MAVLink's fixed
//! `char[N]` fields, and a message's target (system, component) for routing.
//!
//! Pure functions only: no I/O, no clock, no state. The workspace compiles the ardupilotmega
//! dialect *with* `mav2-message-extensions` (SERVO_OUTPUT_RAW servo9..16, RC_CHANNELS_OVERRIDE
//! chan9..18); builders leave extension fields they do not need at 0 (STATUSTEXT `id` 0: long
//! text becomes several independent STATUSTEXTs, as ArduPilot sends them).

use crate::params::{ParamDef, ParamKind};
use mavlink::Message;
use mavlink::dialects::ardupilotmega::{
    self as apm, MavAutopilot, MavCmd, MavMessage, MavModeFlag, MavParamType, MavResult,
    MavSeverity, MavState, MavType,
};
use mavlink::types::CharArray;

/// Bytes in a PARAM_* `param_id` (a 16-character name carries no NUL terminator).
pub const PARAM_ID_LEN: usize = 16;
/// Bytes in a STATUSTEXT `text`.
pub const STATUSTEXT_LEN: usize = 50;
/// Bytes in a NAMED_VALUE_FLOAT `name`.
pub const NAMED_VALUE_LEN: usize = 10;
/// `MAV_COMP_ID_ONBOARD_COMPUTER2`: the daemon's default component id (BlueOS already uses 191
/// and 194; docs/reference/ardusub-mavlink.md §1.7).
pub const DAEMON_COMPID: u8 = 192;
/// `MAV_COMP_ID_AUTOPILOT1`.
pub const AUTOPILOT_COMPID: u8 = 1;

/// A name that does not fit a MAVLink `char[N]` field.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NameError {
    #[error("name is empty")]
    Empty,
    #[error("{name:?}: {len} bytes, longer than the {max}-byte MAVLink field")]
    TooLong {
        name: String,
        len: usize,
        max: usize,
    },
    #[error("{name:?}: not printable ASCII (MAVLink ids are ASCII)")]
    NotAscii { name: String },
}

/// Check a name for a `char[N]` MAVLink id field: 1..=N printable ASCII bytes, no NUL.
/// `CharArray::from(&str)` would silently cut an overlong name, so this comes first.
pub fn checked_name<const N: usize>(name: &str) -> Result<CharArray<N>, NameError> {
    if name.is_empty() {
        return Err(NameError::Empty);
    }
    if !name.bytes().all(|b| b.is_ascii_graphic()) {
        return Err(NameError::NotAscii {
            name: name.to_string(),
        });
    }
    if name.len() > N {
        return Err(NameError::TooLong {
            name: name.to_string(),
            len: name.len(),
            max: N,
        });
    }
    Ok(CharArray::from(name))
}

/// A PARAM_* `param_id` from a parameter name (≤ 16 printable ASCII characters).
pub fn param_id(name: &str) -> Result<CharArray<PARAM_ID_LEN>, NameError> {
    checked_name::<PARAM_ID_LEN>(name)
}

/// The name in a received `char[N]` field, up to the first NUL (all N bytes when there is none,
/// which is how a 16-character parameter name arrives). Invalid UTF-8 comes back lossily
/// replaced, so a refusal message can still show what was sent.
pub fn field_text<const N: usize>(field: &CharArray<N>) -> std::borrow::Cow<'_, str> {
    let bytes: &[u8; N] = field;
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(N);
    String::from_utf8_lossy(&bytes[..end])
}

/// The MAVLink type a parameter kind is announced with. Integers travel C-cast in the float
/// field (ArduPilot's encoding, docs/reference/ardusub-mavlink.md §3.2), announced as INT32.
pub fn param_type(kind: ParamKind) -> MavParamType {
    match kind {
        ParamKind::Int => MavParamType::MAV_PARAM_TYPE_INT32,
        ParamKind::Float => MavParamType::MAV_PARAM_TYPE_REAL32,
    }
}

/// PARAM_VALUE for one parameter. `value` goes into `param_value` as is (C-cast for integers).
pub fn param_value(def: &ParamDef, value: f32, count: u16) -> Result<MavMessage, NameError> {
    Ok(param_value_with_id(param_id(def.name)?, def, value, count))
}

/// PARAM_VALUE with an id the caller already checked.
pub(crate) fn param_value_with_id(
    id: CharArray<PARAM_ID_LEN>,
    def: &ParamDef,
    value: f32,
    count: u16,
) -> MavMessage {
    MavMessage::PARAM_VALUE(apm::PARAM_VALUE_DATA {
        param_value: value,
        param_count: count,
        param_index: def.index,
        param_id: id,
        param_type: param_type(def.kind),
    })
}

/// HEARTBEAT with every field given. Note `MavModeFlag::DEFAULT` is SAFETY_ARMED in the
/// generated code (so is `HEARTBEAT_DATA::DEFAULT.base_mode`): pass the flags explicitly.
pub fn heartbeat(
    mavtype: MavType,
    autopilot: MavAutopilot,
    base_mode: MavModeFlag,
    custom_mode: u32,
    system_status: MavState,
) -> MavMessage {
    MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
        custom_mode,
        mavtype,
        autopilot,
        base_mode,
        system_status,
        mavlink_version: 3,
    })
}

/// The companion computer's HEARTBEAT: MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, no
/// mode flags (docs/reference/ardusub-mavlink.md §1.7).
pub fn companion_heartbeat(system_status: MavState) -> MavMessage {
    heartbeat(
        MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        MavAutopilot::MAV_AUTOPILOT_INVALID,
        MavModeFlag::empty(),
        0,
        system_status,
    )
}

/// COMMAND_LONG, first transmission (`confirmation` 0).
pub fn command_long(
    target_system: u8,
    target_component: u8,
    command: MavCmd,
    params: [f32; 7],
) -> MavMessage {
    let [param1, param2, param3, param4, param5, param6, param7] = params;
    MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
        param1,
        param2,
        param3,
        param4,
        param5,
        param6,
        param7,
        command,
        target_system,
        target_component,
        confirmation: 0,
    })
}

/// COMMAND_ACK with no progress and no target (the extension fields left at 0).
pub fn command_ack(command: MavCmd, result: MavResult) -> MavMessage {
    MavMessage::COMMAND_ACK(apm::COMMAND_ACK_DATA {
        command,
        result,
        ..apm::COMMAND_ACK_DATA::DEFAULT
    })
}

/// NAMED_VALUE_FLOAT; the name is at most 10 printable ASCII characters.
pub fn named_value_float(
    time_boot_ms: u32,
    name: &str,
    value: f32,
) -> Result<MavMessage, NameError> {
    Ok(MavMessage::NAMED_VALUE_FLOAT(apm::NAMED_VALUE_FLOAT_DATA {
        time_boot_ms,
        value,
        name: checked_name::<NAMED_VALUE_LEN>(name)?,
    }))
}

/// One STATUSTEXT per line of `text` wrapped to 50 bytes (see [`wrap_text`]); no messages for
/// an empty text.
pub fn statustext(severity: MavSeverity, text: &str) -> Vec<MavMessage> {
    statustext_continued(severity, text, "")
}

/// Like [`statustext`], with `continuation` put in front of every line after the first, so
/// each line still says what it is about (e.g. `"DH_K1: "`).
pub fn statustext_continued(
    severity: MavSeverity,
    text: &str,
    continuation: &str,
) -> Vec<MavMessage> {
    wrap_text(text, STATUSTEXT_LEN, continuation)
        .iter()
        .map(|line| {
            MavMessage::STATUSTEXT(apm::STATUSTEXT_DATA {
                severity,
                text: CharArray::from(line.as_str()),
                ..apm::STATUSTEXT_DATA::DEFAULT
            })
        })
        .collect()
}

/// Wrap `text` into lines of at most `width` bytes at spaces, never inside a UTF-8 character.
/// Lines after the first start with `continuation` (dropped if it would leave fewer than half
/// the width). As few lines as greedy filling needs, but balanced: the lines are made as even
/// as that count allows, so no lone unit or number dangles on a last line. A range written
/// `a .. b` stays on one line when it fits. A word longer than a line is cut. Runs of
/// whitespace become one space.
pub fn wrap_text(text: &str, width: usize, continuation: &str) -> Vec<String> {
    let width = width.max(1);
    let continuation = if continuation.len() * 2 > width {
        ""
    } else {
        continuation
    };
    let words = glued_words(text);
    let greedy = wrap_greedy(&words, width, continuation);
    if greedy.len() < 2 {
        return greedy;
    }
    // The narrowest width that still needs no more lines than the full width does, and that
    // cuts no word the full width keeps whole.
    let floor = text.len() / greedy.len();
    let longest = words
        .iter()
        .map(String::len)
        .filter(|&l| l + continuation.len() <= width)
        .max();
    let narrowest = continuation.len() + longest.unwrap_or(1);
    (floor.max(narrowest)..width)
        .map(|w| wrap_greedy(&words, w, continuation))
        .find(|lines| lines.len() == greedy.len())
        .unwrap_or(greedy)
}

fn wrap_greedy(words: &[String], width: usize, continuation: &str) -> Vec<String> {
    let mut wrap = Wrap {
        width,
        continuation,
        lines: Vec::new(),
        line: String::new(),
        has_words: false,
    };
    for word in words {
        wrap.add_word(word);
    }
    if wrap.has_words {
        wrap.lines.push(wrap.line);
    }
    wrap.lines
}

/// The state of [`wrap_text`]: finished lines and the line being filled.
struct Wrap<'a> {
    width: usize,
    continuation: &'a str,
    lines: Vec<String>,
    line: String,
    has_words: bool,
}

impl Wrap<'_> {
    fn room(&self) -> usize {
        self.width.saturating_sub(self.line.len())
    }

    fn break_line(&mut self) {
        while self.line.ends_with(' ') {
            self.line.pop();
        }
        self.lines.push(std::mem::take(&mut self.line));
        self.line.push_str(self.continuation);
        self.has_words = false;
    }

    fn add_word(&mut self, word: &str) {
        let sep = usize::from(self.has_words);
        if sep + word.len() <= self.room() {
            if self.has_words {
                self.line.push(' ');
            }
            self.line.push_str(word);
            self.has_words = true;
            return;
        }
        let fresh_room = self.width - self.continuation.len();
        if self.has_words && word.len() <= fresh_room {
            self.break_line();
            self.line.push_str(word);
            self.has_words = true;
            return;
        }
        // Longer than any line: cut it, filling the current line first.
        if self.has_words {
            if self.room() > 1 {
                self.line.push(' ');
            } else {
                self.break_line();
            }
        }
        let mut rest = word;
        loop {
            let mut fit = floor_char_boundary(rest, self.room());
            if fit == 0 {
                if self.has_words {
                    self.break_line();
                    continue;
                }
                // One character wider than the whole line: take it whole.
                fit = rest.chars().next().map_or(rest.len(), char::len_utf8);
            }
            self.line.push_str(&rest[..fit]);
            self.has_words = true;
            rest = &rest[fit..];
            if rest.is_empty() {
                return;
            }
            self.break_line();
        }
    }
}

/// Whitespace-separated words, with `..` glued to its neighbours (`0.001 .. 20`).
fn glued_words(text: &str) -> Vec<String> {
    let mut words: Vec<String> = Vec::new();
    let mut glue_next = false;
    for w in text.split_whitespace() {
        if w == ".."
            && let Some(last) = words.last_mut()
        {
            last.push_str(" ..");
            glue_next = true;
            continue;
        }
        if glue_next {
            if let Some(last) = words.last_mut() {
                last.push(' ');
                last.push_str(w);
            }
            glue_next = false;
        } else {
            words.push(w.to_string());
        }
    }
    words
}

/// The largest index ≤ `max` that is a char boundary of `s`.
fn floor_char_boundary(s: &str, max: usize) -> usize {
    if max >= s.len() {
        return s.len();
    }
    (0..=max)
        .rev()
        .find(|&i| s.is_char_boundary(i))
        .unwrap_or(0)
}

/// Where a message is addressed, from its `target_system` / `target_component` fields
/// (`None`: the message has no such field). 0 means broadcast.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Target {
    pub system: Option<u8>,
    pub component: Option<u8>,
}

/// The target of a message, through the dialect's generated `target_system_id()` /
/// `target_component_id()` (MANUAL_CONTROL's `target` counts as a system).
pub fn target_of(msg: &MavMessage) -> Target {
    Target {
        system: msg.target_system_id(),
        component: msg.target_component_id(),
    }
}

/// The HEARTBEAT of an autopilot (not a GCS, not a companion, not an "invalid" autopilot).
pub fn is_autopilot_heartbeat(hb: &apm::HEARTBEAT_DATA) -> bool {
    hb.autopilot != MavAutopilot::MAV_AUTOPILOT_INVALID
        && !matches!(
            hb.mavtype,
            MavType::MAV_TYPE_GCS | MavType::MAV_TYPE_ONBOARD_CONTROLLER
        )
}

/// A header for messages we originate. The sequence is the transport's business.
pub fn header(system_id: u8, component_id: u8) -> mavlink::MavHeader {
    mavlink::MavHeader {
        system_id: u32::from(system_id),
        component_id,
        sequence: 0,
    }
}

/// The sender's system id as the `u8` that target fields use; `None` for a MAVLink 2 32-bit
/// system id above 255 (mavlink 0.21's `MavHeader.system_id` is `u32`).
pub fn sender_system(h: &mavlink::MavHeader) -> Option<u8> {
    u8::try_from(h.system_id).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn text_of(m: &MavMessage) -> (MavSeverity, String) {
        match m {
            MavMessage::STATUSTEXT(s) => (s.severity, field_text(&s.text).into_owned()),
            other => panic!("not a STATUSTEXT: {other:?}"),
        }
    }

    #[test]
    fn sixteen_char_name_round_trips_without_nul() {
        let id = param_id("ABCDEFGHIJKLMNOP").unwrap();
        assert!(id.iter().all(|&b| b != 0));
        assert_eq!(field_text(&id), "ABCDEFGHIJKLMNOP");
        assert_eq!(id.to_str().unwrap(), "ABCDEFGHIJKLMNOP");
        let e = param_id("ABCDEFGHIJKLMNOPQ").unwrap_err();
        assert!(e.to_string().contains("17 bytes"), "{e}");
        assert_eq!(param_id(""), Err(NameError::Empty));
        assert!(matches!(param_id("DH K1"), Err(NameError::NotAscii { .. })));
        assert!(matches!(param_id("DH_KÜ"), Err(NameError::NotAscii { .. })));
    }

    #[test]
    fn field_text_stops_at_nul_and_survives_bad_utf8() {
        let mut raw = [0u8; 16];
        raw[..5].copy_from_slice(b"DH_K1");
        raw[6] = b'X'; // garbage after the terminator is not part of the name
        assert_eq!(field_text(&CharArray::new(raw)), "DH_K1");
        let bad = CharArray::<16>::new([0xFF; 16]);
        assert!(field_text(&bad).contains('\u{FFFD}'));
    }

    #[test]
    fn short_statustext_is_one_message() {
        let m = statustext(MavSeverity::MAV_SEVERITY_INFO, "depthhold 0.1 started");
        assert_eq!(m.len(), 1);
        assert_eq!(
            text_of(&m[0]),
            (
                MavSeverity::MAV_SEVERITY_INFO,
                "depthhold 0.1 started".into()
            )
        );
        assert!(statustext(MavSeverity::MAV_SEVERITY_INFO, "   ").is_empty());
    }

    #[test]
    fn exactly_fifty_bytes_fill_the_field() {
        let t = "x".repeat(50);
        let m = statustext(MavSeverity::MAV_SEVERITY_INFO, &t);
        assert_eq!(m.len(), 1);
        assert_eq!(text_of(&m[0]).1, t);
    }

    #[test]
    fn long_text_wraps_at_words_with_continuation_prefix() {
        let t = "DH_TH0_WABSW: -100001 is outside its range -100000 .. 100000 kg";
        let lines = wrap_text(t, 50, "DH_TH0_WABSW: ");
        assert!(lines.len() >= 2, "{lines:?}");
        for l in &lines {
            assert!(l.len() <= 50, "{l:?}");
            assert!(l.starts_with("DH_TH0_WABSW: "), "{l:?}");
        }
        // The range is kept whole, and nothing is lost.
        assert!(
            lines.iter().any(|l| l.contains("-100000 .. 100000")),
            "{lines:?}"
        );
        let joined: String = lines
            .iter()
            .enumerate()
            .map(|(i, l)| {
                if i == 0 {
                    l.clone()
                } else {
                    l["DH_TH0_WABSW: ".len()..].to_string()
                }
            })
            .collect::<Vec<_>>()
            .join(" ");
        assert_eq!(joined, t);
    }

    #[test]
    fn overlong_word_and_multibyte_text_are_cut_safely() {
        let word = "a".repeat(120);
        let lines = wrap_text(&word, 50, "");
        assert_eq!(lines.len(), 3, "{lines:?}");
        assert!(lines.iter().all(|l| l.len() <= 50), "{lines:?}");
        assert_eq!(lines.concat(), word);
        let text = "ü".repeat(40); // 80 bytes, 2 per char
        let lines = wrap_text(&text, 50, "");
        assert!(lines.iter().all(|l| l.len() <= 50));
        assert_eq!(lines.concat(), text);
        // Width smaller than one character: the character is taken whole, no endless loop.
        let lines = wrap_text("ü ü", 1, "");
        assert_eq!(lines, ["ü", "ü"]);
        for l in statustext(MavSeverity::MAV_SEVERITY_WARNING, &text) {
            assert!(!text_of(&l).1.is_empty());
        }
    }

    proptest::proptest! {
        /// Words no longer than a line: nothing lost, nothing reordered, every line fits and
        /// carries the prefix, and no more lines than plain greedy filling would use.
        #[test]
        fn wrapping_keeps_every_word_and_fits(
            words in proptest::collection::vec("[a-zA-Z0-9_.:()*/=-]{1,20}", 0..30),
            prefix in "[A-Z_]{0,12}",
        ) {
            let prefix = if prefix.is_empty() { String::new() } else { format!("{prefix}: ") };
            let text = words.join(" ");
            let lines = wrap_text(&text, 50, &prefix);
            let glued = glued_words(&text);
            proptest::prop_assert_eq!(lines.len(), wrap_greedy(&glued, 50, &prefix).len());
            for (i, l) in lines.iter().enumerate() {
                proptest::prop_assert!(l.len() <= 50, "{:?}", l);
                if i > 0 {
                    proptest::prop_assert!(l.starts_with(&prefix), "{:?}", l);
                }
            }
            let rejoined: Vec<&str> = lines
                .iter()
                .enumerate()
                .map(|(i, l)| if i == 0 { l.as_str() } else { &l[prefix.len()..] })
                .collect();
            proptest::prop_assert_eq!(rejoined.join(" "), text);
        }
    }

    #[test]
    fn builders_fill_the_fields() {
        let hb = companion_heartbeat(MavState::MAV_STATE_ACTIVE);
        let MavMessage::HEARTBEAT(h) = hb else {
            panic!()
        };
        assert_eq!(h.mavtype, MavType::MAV_TYPE_ONBOARD_CONTROLLER);
        assert_eq!(h.autopilot, MavAutopilot::MAV_AUTOPILOT_INVALID);
        assert!(
            h.base_mode.is_empty(),
            "a companion must not claim to be armed"
        );
        assert_eq!(h.mavlink_version, 3);

        let cl = command_long(
            1,
            1,
            MavCmd::MAV_CMD_DO_SET_SERVO,
            [9.0, 1500.0, 0., 0., 0., 0., 0.],
        );
        assert_eq!(
            target_of(&cl),
            Target {
                system: Some(1),
                component: Some(1)
            }
        );
        let MavMessage::COMMAND_LONG(c) = cl else {
            panic!()
        };
        assert_eq!((c.param1, c.param2, c.confirmation), (9.0, 1500.0, 0));

        let nv = named_value_float(1234, "DH_DEPTH", 4.5).unwrap();
        let MavMessage::NAMED_VALUE_FLOAT(n) = nv else {
            panic!()
        };
        assert_eq!(
            (n.time_boot_ms, n.value, field_text(&n.name).as_ref()),
            (1234, 4.5, "DH_DEPTH")
        );
        assert!(named_value_float(0, "ELEVENCHARS", 0.0).is_err());

        // With the MAVLink 2 extension fields the ack has target fields; left at 0 they mean
        // "everyone", which routes it as before.
        let ack = command_ack(MavCmd::MAV_CMD_DO_SET_SERVO, MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(
            target_of(&ack),
            Target {
                system: Some(0),
                component: Some(0)
            }
        );
    }

    #[test]
    fn targets_of_the_messages_we_route() {
        let hb = companion_heartbeat(MavState::MAV_STATE_ACTIVE);
        assert_eq!(
            target_of(&hb),
            Target {
                system: None,
                component: None
            }
        );
        let req = MavMessage::PARAM_REQUEST_LIST(apm::PARAM_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 0,
        });
        assert_eq!(
            target_of(&req),
            Target {
                system: Some(1),
                component: Some(0)
            }
        );
        let mc = MavMessage::MANUAL_CONTROL(apm::MANUAL_CONTROL_DATA {
            target: 7,
            ..apm::MANUAL_CONTROL_DATA::DEFAULT
        });
        assert_eq!(
            target_of(&mc),
            Target {
                system: Some(7),
                component: None
            }
        );
    }

    #[test]
    fn int_param_value_is_c_cast_and_typed_int32() {
        let def = crate::params::table::DAEMON_DEFS
            .iter()
            .find(|d| d.name == "DH_RATE_HZ")
            .unwrap();
        let MavMessage::PARAM_VALUE(p) = param_value(def, 50.0, 74).unwrap() else {
            panic!()
        };
        assert_eq!(
            p.param_value, 50.0,
            "C-cast: the integer's value, not its bytes"
        );
        assert_ne!(p.param_value.to_bits(), 50u32, "not the bytewise encoding");
        assert_eq!(p.param_type, MavParamType::MAV_PARAM_TYPE_INT32);
        assert_eq!(p.param_index, def.index);
        assert_eq!(p.param_count, 74);
    }

    #[test]
    fn sender_system_rejects_32_bit_ids() {
        let mut h = header(1, 192);
        assert_eq!(sender_system(&h), Some(1));
        h.system_id = 300;
        assert_eq!(sender_system(&h), None);
    }
}
