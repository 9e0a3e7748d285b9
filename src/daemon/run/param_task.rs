//! The parameter task: the parameter server fed with PARAM_* and the core's commands, its replies
//! paced out (a list burst every LIST_PERIOD), the accepted stores handed back to the core and to
//! the logger.

use super::*;
use crate::params::{ParamName as _, key};

pub(super) enum ParamInput {
    Msg(MavHeader, Box<MavMessage>),
    Cmd(ParamCmd),
}

pub(super) struct ParamTaskConfig {
    pub(super) save: bool,
    /// Why the last parameter save failed, from the logger.
    pub(super) save_failure: watch::Receiver<Option<String>>,
    pub(super) tlog_forced: bool,
    pub(super) tlog_on: Arc<AtomicBool>,
}

pub(super) async fn param_task(
    mut server: ParamServer,
    mut rx: mpsc::UnboundedReceiver<ParamInput>,
    store_tx: mpsc::UnboundedSender<ParamStore>,
    write: mpsc::UnboundedSender<WriteItem>,
    log: std_mpsc::Sender<LogMsg>,
    cfg: ParamTaskConfig,
    mut stop: watch::Receiver<bool>,
) {
    let mut save_failure = cfg.save_failure.clone();
    let mut pace = tokio::time::interval(LIST_PERIOD);
    pace.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let send = |server: &ParamServer, msg: MavMessage| {
        let _ = write.send(WriteItem {
            msgs: vec![(header(server.sysid(), server.compid()), msg)],
            tick: None,
        });
    };
    // An accepted change: to the tick (applied at its next tick), to the file, to the tlog switch.
    let changed = |server: &ParamServer, index: usize| {
        let store = server.store();
        if let Some(def) = store.def(index) {
            info!(
                name = def.name,
                value = store.get_index(index).unwrap_or(f32::NAN),
                "parameter changed"
            );
        }
        let _ = store_tx.send(store.clone());
        if cfg.save {
            let _ = log.send(LogMsg::SaveParams(Box::new(store.clone())));
        }
        cfg.tlog_on.store(
            cfg.tlog_forced || store.get_int(key::DH_LOG_TLOG) == 1,
            Ordering::Relaxed,
        );
    };
    loop {
        tokio::select! {
            biased;
            _ = stop.wait_for(|&s| s) => break,
            input = rx.recv() => match input {
                None => break,
                Some(ParamInput::Msg(h, msg)) => {
                    let reply = server.handle(&h, &msg);
                    for m in reply.send {
                        if let MavMessage::STATUSTEXT(s) = &m {
                            warn!(text = %crate::link::messages::field_text(&s.text), "parameter request refused");
                        }
                        send(&server, m);
                    }
                    if let Some(i) = reply.changed {
                        changed(&server, i);
                    }
                }
                Some(ParamInput::Cmd(ParamCmd::Sysid(s))) => server.set_sysid(s),
                Some(ParamInput::Cmd(ParamCmd::State(v))) => {
                    let before = Some(server.store().get(key::DH_STATE));
                    if server.store_mut().set_internal(key::DH_STATE, v).is_ok()
                        && before != Some(v)
                        && let Some(i) = key::DH_STATE.locate(server.store())
                        && let Some(m) = server.value_message(i)
                    {
                        send(&server, m);
                    }
                }
                Some(ParamInput::Cmd(ParamCmd::Ident(v))) => {
                    let Some(i) = key::DH_IDENT.locate(server.store()) else {
                        continue;
                    };
                    let before = server.store().get_index(i);
                    if server.store_mut().set_index(i, v).is_ok() {
                        if let Some(m) = server.value_message(i) {
                            send(&server, m);
                        }
                        if before != Some(v) {
                            changed(&server, i);
                        }
                    }
                }
                Some(ParamInput::Cmd(ParamCmd::Depth(d))) => {
                    let Some(i) = key::DH_DEPTH.locate(server.store()) else {
                        continue;
                    };
                    let before = server.store().get_index(i);
                    match server.store_mut().set_index(i, d) {
                        Ok(()) => {
                            if let Some(m) = server.value_message(i) {
                                send(&server, m);
                            }
                            if before != Some(d) {
                                changed(&server, i);
                            }
                        }
                        Err(e) => {
                            let text = format!("DH: set-point refused: {e}");
                            warn!("{text}");
                            for m in statustext(REFUSAL_SEVERITY, &text) {
                                send(&server, m);
                            }
                        }
                    }
                }
            },
            // A save that failed (full disk, read-only file) or the first that works again.
            Ok(()) = save_failure.changed() => {
                let failure = save_failure.borrow_and_update().clone();
                let text = match failure {
                    Some(e) => format!("DH: parameters kept in memory, NOT saved: {e}"),
                    None => "DH: parameters saved again".to_string(),
                };
                for m in statustext(REFUSAL_SEVERITY, &text) {
                    send(&server, m);
                }
            }
            // Paced only while a list is being sent: no wake-ups otherwise.
            _ = pace.tick(), if server.listing().is_some() => {
                for m in server.poll(LIST_BURST) {
                    send(&server, m);
                }
            }
        }
    }
}
