//! A small co-simulation master for `HeadModel.fmu`, built on the [`fmi`] crate (the FMI
//! 2.0 importer of jondo2010/rust-fmi): it unpacks the FMU, reads modelDescription.xml,
//! dlopens `binaries/linux64/HeadModel.so` and drives it through the crate's safe API —
//! nothing here calls the C ABI itself.
//!
//! * [`HeadModelFmu::load`] imports the FMU and checks what this master relies on: FMI 2.0,
//!   Co-Simulation, `canHandleVariableCommunicationStepSize`, `canGetAndSetFMUstate`,
//!   `canSerializeFMUstate`, and no `canBeInstantiatedOnlyOncePerProcess`.
//! * [`HeadModelFmu::instantiate`] makes a [`Slave`]: fixed parameters set in the
//!   Instantiated state, then `fmi2SetupExperiment`, `fmi2EnterInitializationMode`,
//!   `fmi2ExitInitializationMode` (where the FMU meshes the head).
//! * [`Slave::do_step`] steps from the slave's communication time `t` by any `h > 0`
//!   (the master keeps `t`; `t ← t + h` after a successful step), [`Slave::get_state`] /
//!   [`Slave::set_state`] roll back, [`Slave::serialize_state`] /
//!   [`Slave::deserialize_state`] carry a state as bytes (also into another instance).
//! * [`run`] executes a schedule of [`Step`]s (step size and inputs held over it) and
//!   records chosen outputs after each step.
//!
//! Times in seconds, all values SI, as the FMU's variables.
#![warn(missing_docs)]

use std::path::{Path, PathBuf};

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, FmuState, InstanceCS};
use fmi::fmi2::schema::Fmi2ModelDescription;
use fmi::fmi2::Fmi2Error;
use fmi::traits::{FmiImport, FmiInstance, FmiStatus};

/// Errors of the master: the FMU file, the model description, or a call that the FMU
/// answered with a status worse than fmi2Warning.
#[derive(Debug, thiserror::Error)]
pub enum MasterError {
    /// The FMU file does not exist.
    #[error(
        "{}: no such FMU; build it first with `cargo run -p headmodel-fmu --release` \
         (tools/test.sh does so before `cargo test`)",
        path.display()
    )]
    Missing {
        /// The path looked at.
        path: PathBuf,
    },
    /// The `fmi` crate could not import or instantiate the FMU.
    #[error("{}: {reason}", path.display())]
    Import {
        /// The FMU.
        path: PathBuf,
        /// What the crate reported.
        reason: String,
    },
    /// The model description lacks something this master needs.
    #[error("modelDescription.xml: {0}")]
    Description(String),
    /// An fmi2 call returned Discard, Error or Fatal.
    #[error("{call} at t = {time} s returned {status}")]
    Call {
        /// The call, with its arguments.
        call: String,
        /// The slave's communication time then (s).
        time: f64,
        /// The status (from the `fmi` crate).
        status: String,
    },
}

/// The workspace root (the folder above this crate's).
fn workspace_root() -> &'static Path {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    here.parent().unwrap_or(here)
}

/// `target/fmu/HeadModel.fmu` of this workspace (where `cargo run -p headmodel-fmu
/// --release` writes it), or `$CARGO_TARGET_DIR/fmu/HeadModel.fmu` when that is set.
pub fn default_fmu_path() -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace_root().join("target"));
    target.join("fmu/HeadModel.fmu")
}

/// An imported (unpacked and parsed) HeadModel.fmu. It is `Send + Sync`: threads can
/// share it and each instantiate their own [`Slave`].
#[derive(Debug)]
pub struct HeadModelFmu {
    path: PathBuf,
    import: Fmi2Import,
}

/// The fixed parameters a run sets before initialisation (SI), and the experiment.
#[derive(Debug, Clone, PartialEq)]
pub struct Setup {
    /// `mesh.elementSize` h (m).
    pub element_size: f64,
    /// `mesh.method`: 1 voxel hexahedra, 2 conforming tetrahedra.
    pub mesh_method: i32,
    /// `mesh.order`: 1 linear elements, 2 the paper's hybrid with quadratic tetrahedra
    /// (needs `mesh_method` 2).
    pub mesh_order: i32,
    /// `solver.threads` (0 = all cores).
    pub threads: i32,
    /// Further Real parameters by name, e.g. `("impact.patchRadius", 0.02)`.
    pub reals: Vec<(String, f64)>,
    /// Start time t₀ (s).
    pub start_time: f64,
    /// Stop time (s), if any: a step past it is an error of the FMU.
    pub stop_time: Option<f64>,
}

impl Default for Setup {
    /// 6 mm hexahedra on one thread, from 0 to 10 ms (the FMU's default experiment).
    fn default() -> Self {
        Self {
            element_size: 0.006,
            mesh_method: 1,
            mesh_order: 1,
            threads: 1,
            reals: Vec::new(),
            start_time: 0.0,
            stop_time: Some(0.01),
        }
    }
}

fn call_error(call: impl Into<String>, time: f64, e: Fmi2Error) -> MasterError {
    MasterError::Call {
        call: call.into(),
        time,
        status: e.to_string(),
    }
}

impl HeadModelFmu {
    /// Imports the FMU at `path` ([`MasterError::Missing`] with the command that builds it
    /// when there is no file) and checks its model description (module doc).
    pub fn load(path: &Path) -> Result<Self, MasterError> {
        if !path.is_file() {
            return Err(MasterError::Missing {
                path: path.to_path_buf(),
            });
        }
        let import: Fmi2Import = fmi::import::from_path(path).map_err(|e| MasterError::Import {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        let md = import.model_description();
        if md.fmi_version != "2.0" {
            return Err(MasterError::Description(format!(
                "fmiVersion {:?}, expected \"2.0\"",
                md.fmi_version
            )));
        }
        let cs = md
            .co_simulation
            .as_ref()
            .ok_or_else(|| MasterError::Description("no CoSimulation element".into()))?;
        let flags = [
            (
                "canHandleVariableCommunicationStepSize",
                cs.can_handle_variable_communication_step_size,
            ),
            ("canGetAndSetFMUstate", cs.can_get_and_set_fmu_state),
            ("canSerializeFMUstate", cs.can_serialize_fmu_state),
        ];
        for (name, value) in flags {
            if value != Some(true) {
                return Err(MasterError::Description(format!(
                    "{name} is {value:?}, this master needs true"
                )));
            }
        }
        if cs.can_be_instantiated_only_once_per_process == Some(true) {
            return Err(MasterError::Description(
                "canBeInstantiatedOnlyOncePerProcess is true".into(),
            ));
        }
        Ok(Self {
            path: path.to_path_buf(),
            import,
        })
    }

    /// The FMU file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The parsed modelDescription.xml.
    pub fn model_description(&self) -> &Fmi2ModelDescription {
        self.import.model_description()
    }

    /// The value reference of the variable `name`.
    pub fn vr(&self, name: &str) -> Result<u32, MasterError> {
        self.model_description()
            .model_variable_by_name(name)
            .map(|v| v.value_reference)
            .map_err(|e| MasterError::Description(format!("variable {name:?}: {e}")))
    }

    /// Value references of `names`, in order.
    pub fn vrs(&self, names: &[&str]) -> Result<Vec<u32>, MasterError> {
        names.iter().map(|n| self.vr(n)).collect()
    }

    /// A new instance named `name`, with the parameters of `setup`, initialised (meshed)
    /// and at `setup.start_time` in stepComplete.
    pub fn instantiate(&self, name: &str, setup: &Setup) -> Result<Slave, MasterError> {
        let mut inst = self
            .import
            .instantiate_cs(name, false, false)
            .map_err(|e| MasterError::Import {
                path: self.path.clone(),
                reason: format!("fmi2Instantiate({name:?}): {e}"),
            })?;
        let t0 = setup.start_time;
        let mut reals = vec![(self.vr("mesh.elementSize")?, setup.element_size)];
        for (n, v) in &setup.reals {
            reals.push((self.vr(n)?, *v));
        }
        let (rv, rx): (Vec<u32>, Vec<f64>) = reals.into_iter().unzip();
        inst.set_real(&rv, &rx)
            .map_err(|e| call_error("fmi2SetReal(parameters)", t0, e))?;
        let iv = [
            self.vr("mesh.method")?,
            self.vr("mesh.order")?,
            self.vr("solver.threads")?,
        ];
        inst.set_integer(&iv, &[setup.mesh_method, setup.mesh_order, setup.threads])
            .map_err(|e| {
                call_error(
                    "fmi2SetInteger(mesh.method, mesh.order, solver.threads)",
                    t0,
                    e,
                )
            })?;
        FmiInstance::enter_initialization_mode(&mut inst, None, t0, setup.stop_time)
            .map_err(|e| call_error("fmi2SetupExperiment + fmi2EnterInitializationMode", t0, e))?;
        FmiInstance::exit_initialization_mode(&mut inst)
            .map_err(|e| call_error("fmi2ExitInitializationMode", t0, e))?;
        Ok(Slave { inst, time: t0 })
    }
}

/// One initialised FMU instance and the master's communication time for it. Not `Send`
/// (the `fmi` crate's instance holds the raw fmi2Component): make it in the thread that
/// uses it.
#[derive(Debug)]
pub struct Slave {
    inst: InstanceCS,
    time: f64,
}

/// An FMU state taken by [`Slave::get_state`] (owned by the instance that made it; freed
/// with it) and the communication time it belongs to.
pub struct SavedState {
    state: FmuState,
    time: f64,
}

impl std::fmt::Debug for SavedState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SavedState")
            .field("time", &self.time)
            .finish_non_exhaustive()
    }
}

impl SavedState {
    /// The communication time of the state (s).
    pub fn time(&self) -> f64 {
        self.time
    }
}

/// A serialized FMU state (fmi2SerializeFMUstate's bytes) and its communication time.
#[derive(Debug, Clone, PartialEq)]
pub struct SerializedState {
    /// The communication time (s).
    pub time: f64,
    /// The FMU's bytes.
    pub bytes: Vec<u8>,
}

impl Slave {
    /// The communication time t (s): the end of the last step.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The `fmi` crate's instance, for calls this wrapper does not cover.
    pub fn instance(&mut self) -> &mut InstanceCS {
        &mut self.inst
    }

    /// fmi2SetReal of `values` at `vrs`.
    pub fn set_reals(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), MasterError> {
        self.inst
            .set_real(vrs, values)
            .map(|_| ())
            .map_err(|e| call_error(format!("fmi2SetReal({vrs:?})"), self.time, e))
    }

    /// fmi2GetReal of `vrs`.
    pub fn get_reals(&mut self, vrs: &[u32]) -> Result<Vec<f64>, MasterError> {
        let mut out = vec![0.0; vrs.len()];
        self.inst
            .get_real(vrs, &mut out)
            .map_err(|e| call_error(format!("fmi2GetReal({vrs:?})"), self.time, e))?;
        Ok(out)
    }

    /// fmi2GetInteger of `vrs`.
    pub fn get_integers(&mut self, vrs: &[u32]) -> Result<Vec<i32>, MasterError> {
        let mut out = vec![0; vrs.len()];
        self.inst
            .get_integer(vrs, &mut out)
            .map_err(|e| call_error(format!("fmi2GetInteger({vrs:?})"), self.time, e))?;
        Ok(out)
    }

    /// fmi2DoStep(t, h), then t ← t + h. `noSetFMUStatePriorToCurrentPoint` is false: a
    /// rollback may follow.
    pub fn do_step(&mut self, h: f64) -> Result<(), MasterError> {
        self.inst
            .do_step(self.time, h, false)
            .map_err(|e| call_error(format!("fmi2DoStep(h = {h})"), self.time, e))?;
        self.time += h;
        Ok(())
    }

    /// fmi2GetFMUstate: the state now.
    pub fn get_state(&mut self) -> Result<SavedState, MasterError> {
        let state = self
            .inst
            .get_fmu_state()
            .map_err(|e| call_error("fmi2GetFMUstate", self.time, e))?;
        Ok(SavedState {
            state,
            time: self.time,
        })
    }

    /// fmi2SetFMUstate: back (or forward) to `s`, and its communication time.
    pub fn set_state(&mut self, s: &SavedState) -> Result<(), MasterError> {
        self.inst
            .set_fmu_state(&s.state)
            .ok()
            .map_err(|e| call_error("fmi2SetFMUstate", self.time, e))?;
        self.time = s.time;
        Ok(())
    }

    /// fmi2SerializedFMUstateSize + fmi2SerializeFMUstate of `s`.
    pub fn serialize_state(&mut self, s: &SavedState) -> Result<SerializedState, MasterError> {
        let bytes = self
            .inst
            .serialize_fmu_state(&s.state)
            .map_err(|e| call_error("fmi2SerializeFMUstate", self.time, e))?;
        Ok(SerializedState {
            time: s.time,
            bytes,
        })
    }

    /// fmi2DeSerializeFMUstate of `s` into a state of this instance (not yet applied:
    /// [`Slave::set_state`] does that).
    pub fn deserialize_state(&mut self, s: &SerializedState) -> Result<SavedState, MasterError> {
        let state = self
            .inst
            .deserialize_fmu_state(&s.bytes)
            .map_err(|e| call_error("fmi2DeSerializeFMUstate", self.time, e))?;
        Ok(SavedState {
            state,
            time: s.time,
        })
    }

    /// fmi2Terminate.
    pub fn terminate(&mut self) -> Result<(), MasterError> {
        FmiInstance::terminate(&mut self.inst)
            .map(|_| ())
            .map_err(|e| call_error("fmi2Terminate", self.time, e))
    }
}

/// One communication step of a schedule: the inputs set before it (held over the step by
/// the FMU) and its size h (s).
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// Step size h > 0 (s).
    pub h: f64,
    /// (value reference, value) pairs set with fmi2SetReal before the step.
    pub inputs: Vec<(u32, f64)>,
}

/// One recorded row: the communication time after a step and the outputs then.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Communication time (s).
    pub time: f64,
    /// The recorded values, in the order of the `outputs` given to [`run`].
    pub values: Vec<f64>,
}

/// Runs `steps` on `slave` from its current time: for each, set the inputs, fmi2DoStep,
/// then read `outputs` into a [`Row`].
pub fn run(slave: &mut Slave, steps: &[Step], outputs: &[u32]) -> Result<Vec<Row>, MasterError> {
    let mut rows = Vec::with_capacity(steps.len());
    for s in steps {
        if !s.inputs.is_empty() {
            let (vrs, xs): (Vec<u32>, Vec<f64>) = s.inputs.iter().copied().unzip();
            slave.set_reals(&vrs, &xs)?;
        }
        slave.do_step(s.h)?;
        rows.push(Row {
            time: slave.time(),
            values: slave.get_reals(outputs)?,
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_fmu_names_the_build_command() {
        let p = Path::new("/nonexistent/HeadModel.fmu");
        let e = HeadModelFmu::load(p).unwrap_err();
        assert!(matches!(e, MasterError::Missing { .. }));
        let m = e.to_string();
        assert!(
            m.starts_with("/nonexistent/HeadModel.fmu: no such FMU"),
            "{m}"
        );
        assert!(m.contains("cargo run -p headmodel-fmu --release"), "{m}");
    }

    #[test]
    fn the_default_path_is_the_packagers_output() {
        if std::env::var_os("CARGO_TARGET_DIR").is_none() {
            let p = default_fmu_path();
            assert!(p.ends_with("target/fmu/HeadModel.fmu"), "{}", p.display());
            assert_eq!(
                p.parent().unwrap().parent().unwrap().parent().unwrap(),
                Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap()
            );
            assert!(
                p.starts_with(workspace_root()) && workspace_root().join("Cargo.toml").is_file()
            );
        }
    }

    #[test]
    fn a_file_that_is_not_an_fmu_is_an_import_error() {
        let dir = std::env::temp_dir().join(format!("hm-master-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("broken.fmu");
        std::fs::write(&p, b"not a zip archive").unwrap();
        let e = HeadModelFmu::load(&p).unwrap_err();
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(matches!(e, MasterError::Import { .. }), "{e}");
        assert!(e.to_string().contains("broken.fmu"), "{e}");
    }
}
