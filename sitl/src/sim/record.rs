//! One row of a run's record per control tick — true state, estimate, reference, the law's
//! errors and commands, Θ̂ — and its CSV form (header with units, fixed precision, so the same
//! run gives the same bytes). Owns the column set; computes nothing but the row's own fields.

use super::decimal::push_fixed;
use depthhold::control::N_PHI;
use depthhold::daemon::pilot::Tick;
use depthhold_vehicle::plant::PlantState;
use std::io::{self, Write};
use std::sync::mpsc;

/// Column names with units (angles in degrees, the rest SI). The Θ̂ columns follow (36):
/// u̇, ẇ, uq, vp, vr, w, w|w|, wq, q, q|q|, rp, sin θ, cos θ cos φ; the last is the heave-bias
/// estimate d̂ of step 1 (m/s, positive down); then the true north position (m), for the path
/// in the diving plane, and the true seafloor depth under the vehicle (m; empty: none).
pub const CSV_HEADER: &str = "t_s,z_m,z_d_m,z_target_m,z_est_m,x1_m,x2_deg,x3_dps,theta_deg,theta_d_deg,\
q_dps,stern_deg,stern_cmd_deg,rudder_deg,u_mps,w_mps,thrust_n,fin_saturated,\
adaptive_moment_nm,\
thhat_udot_kgm,thhat_wdot_kgm,thhat_uq_kgm,thhat_vp_kgm,thhat_vr_kgm,thhat_w_kgm_per_s,\
thhat_wabsw_kg,thhat_wq_kgm,thhat_q_kgm2_per_s,thhat_qabsq_kgm2,thhat_rp_kgm2,\
thhat_sint_nm,thhat_ctcp_nm,d_hat_mps,x_m,seafloor_m";

/// What one control tick did (SI, radians). `Default` is every field zero (false).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Row {
    pub t: f64,
    /// True north position (m).
    pub x: f64,
    /// True depth (m).
    pub z: f64,
    /// The reference the law tracks (the generator's z_d).
    pub z_d: f64,
    /// The scenario's trajectory itself at this time.
    pub z_target: f64,
    /// The estimator's depth (NaN before the first estimate).
    pub z_est: f64,
    /// x1 of (10) as the law computed it (z_est − z_d).
    pub x1: f64,
    /// x2 = θ − α1 and x3 = q − α2 of (10) (rad, rad/s).
    pub x2: f64,
    pub x3: f64,
    /// True pitch (rad).
    pub theta: f64,
    /// Pitch command (α1 of (14), or the PID's θ_d).
    pub theta_d: f64,
    /// True pitch rate (rad/s).
    pub q: f64,
    /// Actual stern-plane angle (rad).
    pub stern: f64,
    /// Commanded stern plane (rad).
    pub stern_cmd: f64,
    pub rudder: f64,
    /// True surge and heave speed through the ground (m/s).
    pub u: f64,
    pub w: f64,
    pub thrust: f64,
    pub saturated: bool,
    /// ΦᵀΘ̂ (N m): the moment the adaptation attributes to the modelled terms (0 under the
    /// PID, which does not use it).
    pub adaptive_moment: f64,
    pub theta_hat: [f64; N_PHI],
    /// The heave-bias estimate d̂ of step 1 (m/s).
    pub d_hat: f64,
    /// The true seafloor depth under the vehicle (m; NaN: no bathymetry).
    pub seafloor: f64,
}

impl Row {
    pub(crate) fn new(
        tick: &Tick,
        truth: &PlantState,
        z_target: f64,
        seafloor: Option<f64>,
        theta_hat: &[f64; N_PHI],
        d_hat: f64,
    ) -> Self {
        Self {
            t: tick.t,
            x: truth.position_ned.x,
            z: truth.depth(),
            z_d: tick.reference.z,
            z_target,
            z_est: tick.state.map_or(f64::NAN, |s| s.z),
            x1: tick.depth.x1,
            x2: tick.depth.x2,
            x3: tick.depth.x3,
            theta: truth.pitch(),
            theta_d: tick.depth.theta_cmd,
            q: truth.nu[4],
            stern: truth.stern_rad,
            stern_cmd: tick.commands.stern,
            rudder: truth.rudder_rad,
            u: truth.nu[0],
            w: truth.nu[2],
            thrust: truth.thrust_n,
            saturated: tick.depth.saturated,
            adaptive_moment: tick.depth.adaptive_moment,
            theta_hat: *theta_hat,
            d_hat,
            seafloor: seafloor.unwrap_or(f64::NAN),
        }
    }

    /// The true state is a number (the estimate may be NaN before its first sample).
    pub fn is_finite(&self) -> bool {
        [self.z, self.theta, self.q, self.u, self.w]
            .iter()
            .all(|v| v.is_finite())
    }

    /// Depth error against the scenario's trajectory (m).
    pub fn error(&self) -> f64 {
        self.z - self.z_target
    }
}

/// A run's record as the loop fills it, a row per tick.
///
/// A long run's record is large (a 600 s run at 50 Hz: 30 001 rows of 296 bytes, 8.9 MB), and
/// memory the process has not used before costs a page fault on the first write to each 4 KB
/// (about 1.6 µs each on the development VM: 3.5 ms a run, a tenth of the loop). So for a
/// record over [`HELPER_BYTES`] a helper thread allocates the whole record and writes it
/// through once, on the other core, while the loop fills a small first buffer; the loop moves
/// its rows over when the record arrives (checked every [`CHECK_EVERY`] rows) and goes on in
/// it. The rows are the same either way; without the helper (short runs, a failed spawn, a
/// helper that has not finished by the end) the first buffer simply grows.
pub(crate) struct Recorder {
    rows: Vec<Row>,
    arriving: Option<mpsc::Receiver<Vec<Row>>>,
    /// Where a copy of every [`TAP_ROWS`] new rows goes as they are recorded (the CSV's
    /// formatter, on the other core: [`CsvFormatter`]), and how many have gone.
    tap: Option<(mpsc::SyncSender<Vec<Row>>, usize)>,
}

/// Rows a tap is sent at a time (600 kB).
const TAP_ROWS: usize = 2048;

/// Records smaller than this are filled directly.
const HELPER_BYTES: usize = 1 << 20;
/// Rows of the first buffer while the helper works (1.2 MB).
const FIRST_ROWS: usize = 4096;
/// How often the loop looks for the helper's record.
const CHECK_EVERY: usize = 256;

impl Recorder {
    /// A recorder for up to `capacity` rows.
    pub(crate) fn new(capacity: usize) -> Self {
        if capacity.saturating_mul(size_of::<Row>()) < HELPER_BYTES {
            return Self {
                rows: Vec::with_capacity(capacity),
                arriving: None,
                tap: None,
            };
        }
        let (sender, arriving) = mpsc::sync_channel(1);
        let spawned = std::thread::Builder::new()
            .name("sim-record".into())
            .spawn(move || {
                let mut record = Vec::new();
                if record.try_reserve_exact(capacity).is_err() {
                    return; // the loop's buffer grows instead
                }
                record.resize(capacity, Row::default());
                record.clear();
                // The loop may have finished without it: then the record is dropped here.
                let _ = sender.send(record);
            });
        Self {
            rows: Vec::with_capacity(FIRST_ROWS.min(capacity)),
            arriving: spawned.ok().map(|_| arriving),
            tap: None,
        }
    }

    /// Send a copy of the rows to `tap` as they are recorded, [`TAP_ROWS`] at a time, the
    /// last ones by [`Self::into_rows`].
    pub(crate) fn tapped(mut self, tap: mpsc::SyncSender<Vec<Row>>) -> Self {
        self.tap = Some((tap, 0));
        self
    }

    fn send_tap(&mut self) {
        if let Some((tap, sent)) = &mut self.tap {
            // A formatter that has gone (it failed) only loses its CSV, not the run.
            let _ = tap.send(self.rows[*sent..].to_vec());
            *sent = self.rows.len();
        }
    }

    pub(crate) fn push(&mut self, row: Row) {
        if self.rows.len().is_multiple_of(CHECK_EVERY)
            && let Some(arriving) = &self.arriving
        {
            match arriving.try_recv() {
                Ok(mut record) => {
                    record.extend_from_slice(&self.rows);
                    self.rows = record;
                    self.arriving = None;
                }
                Err(mpsc::TryRecvError::Empty) => {}
                Err(mpsc::TryRecvError::Disconnected) => self.arriving = None,
            }
        }
        self.rows.push(row);
        if self
            .tap
            .as_ref()
            .is_some_and(|(_, sent)| self.rows.len() - sent >= TAP_ROWS)
        {
            self.send_tap();
        }
    }

    pub(crate) fn into_rows(mut self) -> Vec<Row> {
        if self
            .tap
            .as_ref()
            .is_some_and(|(_, sent)| self.rows.len() > *sent)
        {
            self.send_tap();
        }
        self.rows
    }
}

/// Write the header and every row; six decimals (micro-units), deterministic. The numbers are
/// written by [`push_fixed`] (the bytes `{:.6}` writes, several times faster); a long record
/// is formatted in two halves on two threads, written in order.
pub fn write_csv(out: &mut impl Write, rows: &[Row]) -> io::Result<()> {
    writeln!(out, "{CSV_HEADER}")?;
    if rows.len() < PARALLEL_ROWS {
        return out.write_all(&format_rows(rows));
    }
    let (first, second) = rows.split_at(rows.len() / 2);
    let (a, b) = std::thread::scope(|s| {
        let later = s.spawn(|| format_rows(second));
        let a = format_rows(first);
        (a, later.join())
    });
    out.write_all(&a)?;
    match b {
        Ok(b) => out.write_all(&b),
        // The formatter only pushes bytes; a panic there is a bug, written out as an error.
        Err(_) => Err(io::Error::other("the CSV formatter failed")),
    }
}

/// The CSV of a record written while it is recorded: the rows a [`Recorder`]'s tap sends,
/// formatted and written to `out` on a thread of their own as they come (the bytes of
/// [`write_csv`], header and all, once the tap's sender is gone), through one buffer of a
/// tap's size.
pub(crate) struct CsvFormatter;

impl CsvFormatter {
    /// Format and write what arrives on `rows` until its senders are gone.
    pub(crate) fn run(rows: &mpsc::Receiver<Vec<Row>>, out: &mut impl Write) -> io::Result<()> {
        writeln!(out, "{CSV_HEADER}")?;
        let mut text = Vec::new();
        for chunk in rows {
            text.clear();
            format_rows_into(&mut text, &chunk);
            out.write_all(&text)?;
        }
        out.flush()
    }
}

/// Below this many rows the record is formatted on one thread.
const PARALLEL_ROWS: usize = 4096;

/// The CSV lines of `rows`.
fn format_rows(rows: &[Row]) -> Vec<u8> {
    let mut text = Vec::new();
    format_rows_into(&mut text, rows);
    text
}

/// The CSV lines of `rows`, after what `text` holds.
fn format_rows_into(text: &mut Vec<u8>, rows: &[Row]) {
    let deg = f64::to_degrees;
    text.reserve(rows.len() * 320);
    for r in rows {
        push_fixed(text, r.t, 4);
        for v in [
            r.z,
            r.z_d,
            r.z_target,
            r.z_est,
            r.x1,
            deg(r.x2),
            deg(r.x3),
            deg(r.theta),
            deg(r.theta_d),
            deg(r.q),
            deg(r.stern),
            deg(r.stern_cmd),
            deg(r.rudder),
            r.u,
            r.w,
            r.thrust,
        ] {
            text.push(b',');
            push_fixed(text, v, 6);
        }
        text.extend_from_slice(if r.saturated { b",1," } else { b",0," });
        push_fixed(text, r.adaptive_moment, 6);
        for th in &r.theta_hat {
            text.push(b',');
            push_fixed(text, *th, 6);
        }
        text.push(b',');
        push_fixed(text, r.d_hat, 6);
        text.push(b',');
        push_fixed(text, r.x, 4);
        text.push(b',');
        if r.seafloor.is_finite() {
            push_fixed(text, r.seafloor, 4);
        }
        text.push(b'\n');
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(k: usize) -> Row {
        Row {
            t: k as f64 * 0.02,
            z: k as f64,
            theta_hat: [k as f64; N_PHI],
            saturated: k.is_multiple_of(3),
            ..Row::default()
        }
    }

    /// The record holds every row in order whether the helper's memory arrives early, late or
    /// not at all.
    #[test]
    fn a_record_holds_every_row_in_order_wherever_the_helper_is() {
        for (capacity, pushed, pause_after) in [
            (10, 10, None),                // small: no helper
            (20_000, 20_000, Some(300)),   // the helper arrives during the run
            (20_000, 20_000, None),        // it may arrive at any point, or after the end
            (20_000, 25_000, Some(5_000)), // more rows than announced
        ] {
            let mut recorder = Recorder::new(capacity);
            for k in 0..pushed {
                if Some(k) == pause_after {
                    std::thread::sleep(std::time::Duration::from_millis(200));
                }
                recorder.push(row(k));
            }
            let rows = recorder.into_rows();
            assert_eq!(rows.len(), pushed);
            assert!(rows.iter().enumerate().all(|(k, r)| *r == row(k)));
        }
    }

    /// The CSV formatted from a tapped record while it fills is the CSV of the whole record:
    /// the same bytes, for a record shorter than a tap, one of several taps (with the helper's
    /// memory arriving mid-way) and one of an exact multiple of a tap.
    #[test]
    fn a_tapped_record_formats_to_the_bytes_of_write_csv() {
        for pushed in [5, 3 * TAP_ROWS + 17, 4 * TAP_ROWS] {
            let (tap, arriving) = mpsc::sync_channel(4);
            let formatter = std::thread::spawn(move || {
                let mut text = Vec::new();
                CsvFormatter::run(&arriving, &mut text).map(|()| text)
            });
            let mut recorder = Recorder::new(pushed).tapped(tap);
            for k in 0..pushed {
                recorder.push(Row {
                    seafloor: if k % 2 == 0 { 30.0 } else { f64::NAN },
                    ..row(k)
                });
            }
            let rows = recorder.into_rows();
            let streamed = formatter.join().unwrap().unwrap();
            let mut whole = Vec::new();
            write_csv(&mut whole, &rows).unwrap();
            assert_eq!(streamed.len(), whole.len(), "{pushed} rows");
            assert!(streamed == whole, "{pushed} rows: the bytes differ");
        }
    }
}
