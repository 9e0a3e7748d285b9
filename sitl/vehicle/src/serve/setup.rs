//! What a SITL starts from, for `serve` and `json-physics` alike: the world (a scenario file's
//! vehicle part, or the one given in code), the seed, and the vehicle's parameters — table
//! defaults, then the values the world implies (fin and thrust scale, buoyancy, current, baro
//! noise, DVL), then a `--params` file. Reads only those files.

use crate::autopilot::params::sitl_store;
use crate::autopilot::world::WorldConfig;
use crate::scenario::{ScenarioError, VehicleSetup};
use depthhold::params::file::{self as parm_file, FileError};
use depthhold::params::{ParamError, ParamStore};
use std::path::Path;

/// Why a SITL could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    #[error("scenario: {0}")]
    Scenario(#[from] ScenarioError),
    #[error("vehicle parameters: {0}")]
    Params(#[from] FileError),
    #[error("the world's own values do not fit the vehicle parameters: {0}")]
    WorldParams(#[from] ParamError),
    #[error("scenario: {at}faults: {source}")]
    Fault {
        at: crate::plant::Origin,
        source: ParamError,
    },
}

/// The world and the parameter values a SITL starts with.
pub fn build_setup(
    scenario: Option<&Path>,
    world: &WorldConfig,
    params: Option<&Path>,
    seed: Option<u64>,
) -> Result<(WorldConfig, ParamStore), SetupError> {
    let mut world = match scenario {
        Some(path) => WorldConfig::from(VehicleSetup::load(path)?),
        None => world.clone(),
    };
    if let Some(seed) = seed {
        world = world.with_seed(seed);
    }
    let mut store = sitl_store();
    store.set_all(&world.param_values())?;
    if let Some(path) = params {
        parm_file::load(path, &mut store)?;
    }
    // Every scheduled fault names a SITL parameter and a value its rules accept.
    for f in &world.faults {
        let mut scratch = store.clone();
        scratch
            .set(f.name.as_str(), f.value as f32)
            .map_err(|source| SetupError::Fault {
                at: f.at.clone(),
                source,
            })?;
    }
    Ok((world, store))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    #[test]
    fn a_params_file_wins_over_the_world_and_a_bad_one_names_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let good = dir.path().join("v.parm");
        std::fs::write(&good, "SIM_BUOYANCY 4.5\nSERVO9_FUNCTION 62\n").unwrap();
        let (_, store) = build_setup(None, &WorldConfig::remus100(), Some(&good), Some(3)).unwrap();
        assert_eq!(store.get("SIM_BUOYANCY"), 4.5);
        assert_eq!(store.get("SERVO9_FUNCTION"), 62.0);
        let bad = dir.path().join("bad.parm");
        let mut f = std::fs::File::create(&bad).unwrap();
        writeln!(f, "SIM_BUOYANCY 1\nSIM_NOPE 2").unwrap();
        let e = build_setup(None, &WorldConfig::remus100(), Some(&bad), None).unwrap_err();
        assert!(e.to_string().contains(":2:"), "{e}");
    }

    #[test]
    fn a_scenario_sets_the_world() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.toml");
        std::fs::write(
            &path,
            "duration_s = 10.0\n[plant]\nbuoyancy_n = 2.0\nfin_max_deg = 20.0\n\
             initial = { depth_m = 3.0 }\n",
        )
        .unwrap();
        let (world, store) =
            build_setup(Some(&path), &WorldConfig::remus100(), None, None).unwrap();
        assert_eq!(world.initial.position_ned.z, 3.0);
        assert_eq!(store.get("SIM_BUOYANCY"), 2.0);
        assert!((store.get("SIM_FIN_MAX") - 20.0).abs() < 1e-4);
    }

    #[test]
    fn a_scenarios_faults_are_set_at_their_time_and_a_bad_one_names_its_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("f.toml");
        std::fs::write(
            &path,
            "duration_s = 10.0\n[[faults]]\nat_s = 0.5\nset = { SIM_BARO_FAULT_S = 2.0, SIM_BARO_FAULT = 1 }\n\
             [[faults]]\nat_s = 0.2\nset = { SIM_PKT_LOSS = 30 }\n",
        )
        .unwrap();
        let (world, store) =
            build_setup(Some(&path), &WorldConfig::remus100(), None, None).unwrap();
        let at: Vec<(f64, &str)> = world
            .faults
            .iter()
            .map(|f| (f.at_s, f.name.as_str()))
            .collect();
        assert_eq!(
            at,
            vec![
                (0.2, "SIM_PKT_LOSS"),
                (0.5, "SIM_BARO_FAULT"),
                (0.5, "SIM_BARO_FAULT_S")
            ]
        );
        // Flown: each is set when its time comes, and the pressure fault ends after 2 s.
        let mut v = crate::autopilot::Vehicle::new(&world, store, 0).unwrap();
        let mut out = Vec::new();
        let param = |v: &crate::autopilot::Vehicle, n: &str| v.params().get(n);
        while v.time_us() < 400_000 {
            v.step(&mut out).unwrap();
        }
        assert_eq!(
            (param(&v, "SIM_PKT_LOSS"), param(&v, "SIM_BARO_FAULT")),
            (30.0, 0.0)
        );
        while v.time_us() < 600_000 {
            v.step(&mut out).unwrap();
        }
        assert_eq!(param(&v, "SIM_BARO_FAULT"), 1.0);
        while v.time_us() < 2_600_000 {
            v.step(&mut out).unwrap();
        }
        assert_eq!(
            param(&v, "SIM_BARO_FAULT"),
            0.0,
            "over after SIM_BARO_FAULT_S"
        );

        std::fs::write(
            &path,
            "duration_s = 10.0\n[[faults]]\nat_s = 1.0\nset = { SIM_NOPE = 1 }\n",
        )
        .unwrap();
        let e = build_setup(Some(&path), &WorldConfig::remus100(), None, None).unwrap_err();
        assert!(
            e.to_string().contains(":4:") && e.to_string().contains("SIM_NOPE"),
            "{e}"
        );
        std::fs::write(
            &path,
            "duration_s = 10.0\n[[faults]]\nat_s = 1.0\nset = { SIM_BARO_FAULT = 7 }\n",
        )
        .unwrap();
        let e = build_setup(Some(&path), &WorldConfig::remus100(), None, None).unwrap_err();
        assert!(e.to_string().contains("SIM_BARO_FAULT"), "{e}");
    }
}
