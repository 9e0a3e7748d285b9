//! Depth set-points from SET_POSITION_TARGET_GLOBAL_INT (alt in a relative-altitude frame:
//! depth = −alt) and SET_POSITION_TARGET_LOCAL_NED (z in MAV_FRAME_LOCAL_NED: depth = z), when
//! targeted at the daemon's (sysid, compid). Pure: validation against DH_DEPTH_MAX and the
//! surface; the caller turns an accepted depth into DH_DEPTH (so the ground station sees it as
//! a PARAM_VALUE and it is persisted like any other change).

use mavlink::dialects::ardupilotmega::{MavFrame, MavMessage, PositionTargetTypemask};

/// What a message meant as a set-point.
#[derive(Debug, Clone, PartialEq)]
pub enum SetPoint {
    /// Not a set-point for us (another message, another target, or z ignored).
    NotForUs,
    Accepted {
        depth: f64,
        from: &'static str,
    },
    Refused {
        reason: String,
    },
}

/// Interpret `msg` for the daemon at (`sysid`, `compid`) with DH_DEPTH_MAX = `depth_max`.
// MAV_FRAME_GLOBAL_RELATIVE_ALT_INT is deprecated but still what many ground stations send.
#[allow(deprecated)]
pub fn parse(msg: &MavMessage, sysid: u8, compid: u8, depth_max: f64) -> SetPoint {
    let ours = |ts: u8, tc: u8| ts == sysid && tc == compid;
    let (depth, from) = match msg {
        MavMessage::SET_POSITION_TARGET_GLOBAL_INT(s)
            if ours(s.target_system, s.target_component) =>
        {
            if s.type_mask
                .contains(PositionTargetTypemask::POSITION_TARGET_TYPEMASK_Z_IGNORE)
            {
                return SetPoint::NotForUs;
            }
            if !matches!(
                s.coordinate_frame,
                MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT
                    | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
            ) {
                return SetPoint::Refused {
                    reason: format!(
                        "SET_POSITION_TARGET_GLOBAL_INT frame {:?} refused: use a relative-altitude frame",
                        s.coordinate_frame
                    ),
                };
            }
            (-f64::from(s.alt), "SET_POSITION_TARGET_GLOBAL_INT")
        }
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(s)
            if ours(s.target_system, s.target_component) =>
        {
            if s.type_mask
                .contains(PositionTargetTypemask::POSITION_TARGET_TYPEMASK_Z_IGNORE)
            {
                return SetPoint::NotForUs;
            }
            if s.coordinate_frame != MavFrame::MAV_FRAME_LOCAL_NED {
                return SetPoint::Refused {
                    reason: format!(
                        "SET_POSITION_TARGET_LOCAL_NED frame {:?} refused: use MAV_FRAME_LOCAL_NED",
                        s.coordinate_frame
                    ),
                };
            }
            (f64::from(s.z), "SET_POSITION_TARGET_LOCAL_NED")
        }
        _ => return SetPoint::NotForUs,
    };
    if !depth.is_finite() {
        return SetPoint::Refused {
            reason: format!("set-point from {from} is not a finite number"),
        };
    }
    if depth < 0.0 {
        return SetPoint::Refused {
            reason: format!("set-point {depth:.2} m refused: above the surface"),
        };
    }
    if depth > depth_max {
        return SetPoint::Refused {
            reason: format!(
                "set-point {depth:.2} m refused: deeper than DH_DEPTH_MAX {depth_max} m"
            ),
        };
    }
    SetPoint::Accepted { depth, from }
}

#[cfg(test)]
#[allow(deprecated)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::{
        SET_POSITION_TARGET_GLOBAL_INT_DATA, SET_POSITION_TARGET_LOCAL_NED_DATA,
    };

    fn global(alt: f32, frame: MavFrame, ts: u8, tc: u8) -> MavMessage {
        MavMessage::SET_POSITION_TARGET_GLOBAL_INT(SET_POSITION_TARGET_GLOBAL_INT_DATA {
            alt,
            coordinate_frame: frame,
            target_system: ts,
            target_component: tc,
            type_mask: PositionTargetTypemask::empty(),
            ..SET_POSITION_TARGET_GLOBAL_INT_DATA::DEFAULT
        })
    }

    fn local(z: f32, mask: PositionTargetTypemask) -> MavMessage {
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
            z,
            coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
            target_system: 1,
            target_component: 192,
            type_mask: mask,
            ..SET_POSITION_TARGET_LOCAL_NED_DATA::DEFAULT
        })
    }

    #[test]
    fn relative_alt_is_minus_depth_and_local_z_is_depth() {
        let g = global(-12.5, MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 1, 192);
        assert_eq!(
            parse(&g, 1, 192, 50.0),
            SetPoint::Accepted {
                depth: 12.5,
                from: "SET_POSITION_TARGET_GLOBAL_INT"
            }
        );
        let l = local(7.0, PositionTargetTypemask::empty());
        assert!(
            matches!(parse(&l, 1, 192, 50.0), SetPoint::Accepted { depth, .. } if depth == 7.0)
        );
    }

    #[test]
    fn only_for_us_and_only_with_z() {
        let g = global(-12.5, MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT, 1, 1);
        assert_eq!(
            parse(&g, 1, 192, 50.0),
            SetPoint::NotForUs,
            "aimed at the autopilot"
        );
        let l = local(
            7.0,
            PositionTargetTypemask::POSITION_TARGET_TYPEMASK_Z_IGNORE,
        );
        assert_eq!(parse(&l, 1, 192, 50.0), SetPoint::NotForUs);
    }

    #[test]
    fn too_deep_above_the_surface_or_wrong_frame_is_refused() {
        let deep = global(-60.0, MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 1, 192);
        let SetPoint::Refused { reason } = parse(&deep, 1, 192, 50.0) else {
            panic!()
        };
        assert!(reason.contains("DH_DEPTH_MAX"), "{reason}");
        let up = local(-1.0, PositionTargetTypemask::empty());
        assert!(matches!(parse(&up, 1, 192, 50.0), SetPoint::Refused { .. }));
        let amsl = global(-5.0, MavFrame::MAV_FRAME_GLOBAL_INT, 1, 192);
        assert!(matches!(
            parse(&amsl, 1, 192, 50.0),
            SetPoint::Refused { .. }
        ));
    }
}
