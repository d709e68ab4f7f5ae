#![doc = include_str!("../README.md")]
//!
//! Differences from `pin` a user meets:
//! - `q` holds one coordinate per joint (an angle, or a displacement): a continuous joint is one
//!   angle, not Pinocchio's `(cos, sin)` pair, so `model.nq == model.nv`.
//! - A frame placement is a 4 x 4 homogeneous matrix (Pinocchio's `SE3.homogeneous`); wrenches
//!   and spatial vectors are `[linear; angular]`, as Pinocchio orders them.
//! - Arguments are float64 NumPy arrays of the exact shape: anything else is a `ValueError`
//!   naming the argument and the shape expected (Pinocchio converts silently or raises a
//!   `TypeError`). A file that does not load is an `OSError` (cannot be read) or a `ValueError`
//!   naming the file, the field and the value, with the CLI's words.
//!
//! The batch functions (`rnea_batch`, `aba_batch`, `crba_batch`) release the GIL and run the
//! states on every core (rayon), one `Data` per worker.
#![warn(unreachable_pub, missing_docs)]

use std::path::PathBuf;
use std::sync::Arc;

use numpy::PyArray1;
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;
use tellegen_closed_form::{Options, codegen, print};
use tellegen_dynamics::{
    EnergyGraph, Reference, Validation, center_of_mass, forward_dynamics, forward_kinematics,
    frame_jacobian, frame_placement, gravity_torque, inverse_dynamics, inverse_dynamics_batch,
    inverse_mass_matrix, kinetic_energy, load_model as load, mass_matrix, potential_energy,
    power_balance,
};

mod arrays;
mod client;

use arrays::{Arg, array, filled, matrix, vector};

/// A dynamics error as Python sees it: a file that cannot be read is an `OSError`, everything
/// else (a bad file, field or value; a wrong argument) a `ValueError`, with the same words.
fn error(e: tellegen_dynamics::Error) -> PyErr {
    match e {
        tellegen_dynamics::Error::Io { .. } => PyOSError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// The immutable model of an arm: joints, bodies, frames and limits (Pinocchio's `Model`).
#[pyclass(frozen, name = "Model", module = "tellegen")]
struct Model {
    inner: Arc<tellegen_dynamics::Model>,
}

/// A model's workspace, every algorithm's buffers made once (Pinocchio's `Data`): make it with
/// `model.create_data()` and pass it with its model.
#[pyclass(name = "Data", module = "tellegen")]
struct Data {
    model: Arc<tellegen_dynamics::Model>,
    inner: tellegen_dynamics::Data,
}

impl Data {
    /// The workspace, if it was made for `model`.
    fn of(&mut self, model: &Model) -> PyResult<&mut tellegen_dynamics::Data> {
        if Arc::ptr_eq(&self.model, &model.inner) {
            Ok(&mut self.inner)
        } else {
            Err(PyValueError::new_err(format!(
                "argument `data` was made for the model `{}`, not for this `{}`: use \
                 model.create_data()",
                self.model.name, model.inner.name
            )))
        }
    }
}

#[pymethods]
impl Model {
    #[getter]
    fn name(&self) -> &str {
        &self.inner.name
    }

    /// Coordinates: one per joint (Pinocchio's `nq` counts two for a continuous joint).
    #[getter]
    fn nq(&self) -> usize {
        self.inner.nv()
    }

    /// Degrees of freedom.
    #[getter]
    fn nv(&self) -> usize {
        self.inner.nv()
    }

    /// The moving joints' names, in coordinate order (Pinocchio's `model.names[1:]`).
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.inner.joint_names().map(str::to_owned).collect()
    }

    /// Every named frame: the joints', the file's links and fixed joints, and the tool frame.
    #[getter]
    fn frame_names(&self) -> Vec<String> {
        self.inner.frames.iter().map(|f| f.name.clone()).collect()
    }

    /// Per joint, the lower position limit [rad or m] (`-inf`: none).
    #[getter]
    fn lower_position_limit<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.per_joint(py, |l| l.lower)
    }

    /// Per joint, the upper position limit [rad or m] (`inf`: none).
    #[getter]
    fn upper_position_limit<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.per_joint(py, |l| l.upper)
    }

    /// Per joint, the velocity limit [rad/s or m/s] (`inf`: none).
    #[getter]
    fn velocity_limit<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.per_joint(py, |l| l.velocity.unwrap_or(f64::INFINITY))
    }

    /// Per joint, the effort limit [N m or N] (`inf`: none).
    #[getter]
    fn effort_limit<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.per_joint(py, |l| l.effort.unwrap_or(f64::INFINITY))
    }

    /// What loaded but deserves a look, each naming the file, the field and the value (the CLI
    /// prints them as warnings).
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.inner.warnings.clone()
    }

    /// Gravitational acceleration in the world frame [m/s^2].
    #[getter]
    fn gravity<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.gravity.as_slice())
    }

    /// A workspace for this model's algorithms.
    fn create_data(&self) -> Data {
        Data {
            model: self.inner.clone(),
            inner: tellegen_dynamics::Data::new(&self.inner),
        }
    }

    /// The energy graph (Figure 3 of the paper): its incidence matrix (vertices x edges, +1 at an
    /// edge's tail, -1 at its head), the vertices' labels (`O0`, `C0,1`, `C1`, ...) and the edges'
    /// (branches and reaction chords by number, external chords as `[2i]`).
    fn graph<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, numpy::PyArray2<f64>>, Vec<String>, Vec<String>) {
        let g = EnergyGraph::of(&self.inner);
        (
            matrix(py, &g.incidence()),
            g.vertices.iter().map(|v| v.label()).collect(),
            g.edges.iter().map(|e| e.label()).collect(),
        )
    }

    fn __repr__(&self) -> String {
        format!(
            "tellegen.Model({:?}, {} joints: {})",
            self.inner.name,
            self.inner.nv(),
            self.joint_names().join(", ")
        )
    }
}

impl Model {
    fn per_joint<'py>(
        &self,
        py: Python<'py>,
        f: impl Fn(&tellegen_dynamics::Limits) -> f64,
    ) -> Bound<'py, PyArray1<f64>> {
        let v: Vec<f64> = self.inner.joints.iter().map(|j| f(&j.limits)).collect();
        PyArray1::from_vec(py, v)
    }

    /// The index of frame `name`, or a `ValueError` listing the frames there are.
    fn frame(&self, name: &str) -> PyResult<usize> {
        self.inner.frame(name).ok_or_else(|| {
            PyValueError::new_err(format!(
                "argument `frame`: the model `{}` has no frame `{name}` (it has: {})",
                self.inner.name,
                self.frame_names().join(", ")
            ))
        })
    }
}

/// Load a model file: URDF (`.urdf`), DH TOML (`.toml`), joint-frame JSON (`.json`), or
/// `builtin:NAME` (Pinocchio's `buildModelFromUrdf`).
#[pyfunction]
fn load_model(path: PathBuf) -> PyResult<Model> {
    let model = match path.to_str().and_then(|p| p.strip_prefix("builtin:")) {
        Some(name) => tellegen_dynamics::load::builtin(name, Validation::default()),
        None => load(&path, Validation::default()),
    }
    .map_err(error)?;
    Ok(Model {
        inner: Arc::new(model),
    })
}

/// One vector argument per name, each of the model's `nv` values.
fn vectors<'py, const K: usize>(
    model: &Model,
    args: [(&Bound<'py, PyAny>, &str); K],
) -> PyResult<[Arg<'py>; K]> {
    let n = model.inner.nv();
    let mut out = Vec::with_capacity(K);
    for (x, name) in args {
        out.push(vector(x, name, n)?);
    }
    Ok(out
        .try_into()
        .unwrap_or_else(|_| unreachable!("one per argument")))
}

/// `f` on the model, its workspace and the values of `args`, once each argument holds the
/// model's `nv` float64 values (in order: the first wrong one is the error) and `data` was made
/// for `model`: every algorithm's checks, in one place.
fn call<'py, const K: usize, T>(
    model: &Model,
    data: &mut Data,
    args: [(&Bound<'py, PyAny>, &str); K],
    f: impl FnOnce(&tellegen_dynamics::Model, &mut tellegen_dynamics::Data, [&[f64]; K]) -> PyResult<T>,
) -> PyResult<T> {
    let args = vectors(model, args)?;
    let d = data.of(model)?;
    let values = args.each_ref().map(Arg::values);
    f(&model.inner, d, values.each_ref().map(|v| v.as_ref()))
}

/// Inverse dynamics, the joint torques `tau = M(q) a + b(q, v)` (Pinocchio's `rnea`).
#[pyfunction]
fn rnea<'py>(
    py: Python<'py>,
    model: &Model,
    data: &mut Data,
    q: &Bound<'py, PyAny>,
    v: &Bound<'py, PyAny>,
    a: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    call(
        model,
        data,
        [(q, "q"), (v, "v"), (a, "a")],
        |m, d, [q, v, a]| {
            let tau = inverse_dynamics(m, d, q, v, a, None).map_err(error)?;
            Ok(PyArray1::from_slice(py, tau.as_slice()))
        },
    )
}

/// Forward dynamics, the joint accelerations `M(q)^-1 (tau - b(q, v))` (Pinocchio's `aba`).
#[pyfunction]
fn aba<'py>(
    py: Python<'py>,
    model: &Model,
    data: &mut Data,
    q: &Bound<'py, PyAny>,
    v: &Bound<'py, PyAny>,
    tau: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    call(
        model,
        data,
        [(q, "q"), (v, "v"), (tau, "tau")],
        |m, d, [q, v, tau]| {
            let a = forward_dynamics(m, d, q, v, tau, None).map_err(error)?;
            Ok(PyArray1::from_slice(py, a.as_slice()))
        },
    )
}

/// The joint-space mass matrix `M(q)`, full and symmetric (Pinocchio's `crba`, whose lower
/// triangle Python users fill from the upper).
#[pyfunction]
fn crba<'py>(
    py: Python<'py>,
    model: &Model,
    data: &mut Data,
    q: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    call(model, data, [(q, "q")], |m, d, [q]| {
        Ok(matrix(py, mass_matrix(m, d, q).map_err(error)?))
    })
}

/// The bias forces `b(q, v)`: Coriolis, centrifugal and gravity (Pinocchio's `nonLinearEffects`).
#[pyfunction]
fn nle<'py>(
    py: Python<'py>,
    model: &Model,
    data: &mut Data,
    q: &Bound<'py, PyAny>,
    v: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    call(model, data, [(q, "q"), (v, "v")], |m, d, [q, v]| {
        let b = tellegen_dynamics::bias(m, d, q, v).map_err(error)?;
        Ok(PyArray1::from_slice(py, b.as_slice()))
    })
}

/// The gravity torques `g(q)` (Pinocchio's `computeGeneralizedGravity`).
#[pyfunction]
fn compute_generalized_gravity<'py>(
    py: Python<'py>,
    model: &Model,
    data: &mut Data,
    q: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    call(model, data, [(q, "q")], |m, d, [q]| {
        let g = gravity_torque(m, d, q).map_err(error)?;
        Ok(PyArray1::from_slice(py, g.as_slice()))
    })
}

/// The inverse of the mass matrix, full and symmetric (Pinocchio's `computeMinverse`).
#[pyfunction]
fn compute_minverse<'py>(
    py: Python<'py>,
    model: &Model,
    data: &mut Data,
    q: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    call(model, data, [(q, "q")], |m, d, [q]| {
        Ok(matrix(py, inverse_mass_matrix(m, d, q).map_err(error)?))
    })
}

/// The joint reaction wrenches the graph gives beside the torques: one row `[force; moment]`
/// per joint, what body `parent` exerts on body i through joint i, in joint frame i
/// (Pinocchio's `data.f` after `rnea`).
#[pyfunction]
fn joint_reactions<'py>(
    py: Python<'py>,
    model: &Model,
    data: &mut Data,
    q: &Bound<'py, PyAny>,
    v: &Bound<'py, PyAny>,
    a: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    call(
        model,
        data,
        [(q, "q"), (v, "v"), (a, "a")],
        |m, d, [q, v, a]| {
            let w = tellegen_dynamics::joint_reactions(m, d, q, v, a, None).map_err(error)?;
            filled(py, &[m.nv(), 6], |out: &mut [f64]| {
                for (row, wrench) in out.chunks_exact_mut(6).zip(w) {
                    row.copy_from_slice(&wrench.to_array());
                }
                Ok::<_, PyErr>(())
            })
        },
    )
}

/// The orthogonality principle's edge sums [W] for the state `(q, v, a)` and torques `tau`: a
/// dict of `branches_p`, `branches_r`, `gravity`, `external`, `rotors`, `joints`, `residual`
/// and `relative` (the residual over the terms' magnitudes: about 1e-16 when `tau` is the
/// inverse dynamics').
#[pyfunction(name = "power_balance")]
fn power_balance_of<'py>(
    py: Python<'py>,
    model: &Model,
    data: &mut Data,
    q: &Bound<'py, PyAny>,
    v: &Bound<'py, PyAny>,
    a: &Bound<'py, PyAny>,
    tau: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    call(
        model,
        data,
        [(q, "q"), (v, "v"), (a, "a"), (tau, "tau")],
        |m, d, [q, v, a, tau]| {
            let p = power_balance(m, d, q, v, a, tau, None).map_err(error)?;
            let out = PyDict::new(py);
            for (k, x) in [
                ("branches_p", p.branches_p),
                ("branches_r", p.branches_r),
                ("gravity", p.gravity),
                ("external", p.external),
                ("rotors", p.rotors),
                ("joints", p.joints),
                ("residual", p.residual),
                ("relative", p.relative),
            ] {
                out.set_item(k, x)?;
            }
            Ok(out)
        },
    )
}

/// Every joint's pose for `q`, kept in `data` for `frame_placement` (Pinocchio's
/// `forwardKinematics` with `updateFramePlacements`).
#[pyfunction(name = "forward_kinematics")]
fn forward_kinematics_of(model: &Model, data: &mut Data, q: &Bound<'_, PyAny>) -> PyResult<()> {
    call(model, data, [(q, "q")], |m, d, [q]| {
        forward_kinematics(m, d, q).map_err(error)
    })
}

/// The pose of frame `name` in the world, from the last `forward_kinematics`: a 4 x 4
/// homogeneous matrix (Pinocchio's `data.oMf[model.getFrameId(name)].homogeneous`).
#[pyfunction(name = "frame_placement")]
fn frame_placement_of<'py>(
    py: Python<'py>,
    model: &Model,
    data: &mut Data,
    name: &str,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    let frame = model.frame(name)?;
    let d = data.of(model)?;
    let pose = frame_placement(&model.inner, d, frame).map_err(error)?;
    let h = pose.to_homogeneous();
    Ok(matrix(
        py,
        &nalgebra::DMatrix::from_column_slice(4, 4, h.as_slice()),
    ))
}

/// `"world"`, `"local"` or `"local_world_aligned"` (Pinocchio's `ReferenceFrame`).
fn reference(name: &str) -> PyResult<Reference> {
    match name {
        "world" => Ok(Reference::World),
        "local" => Ok(Reference::Local),
        "local_world_aligned" => Ok(Reference::LocalWorldAligned),
        other => Err(PyValueError::new_err(format!(
            "argument `reference_frame` = {other:?}: expected \"world\", \"local\" or \
             \"local_world_aligned\""
        ))),
    }
}

/// The 6 x nv Jacobian of frame `name` at `q`, rows `[linear; angular]`, in `reference_frame`
/// (Pinocchio's `computeFrameJacobian`).
#[pyfunction(name = "frame_jacobian", signature = (model, data, q, name, reference_frame = "local"))]
fn frame_jacobian_of<'py>(
    py: Python<'py>,
    model: &Model,
    data: &mut Data,
    q: &Bound<'py, PyAny>,
    name: &str,
    reference_frame: &str,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    let [q] = vectors(model, [(q, "q")])?;
    let (frame, reference) = (model.frame(name)?, reference(reference_frame)?);
    let d = data.of(model)?;
    let j = frame_jacobian(&model.inner, d, &q.values(), frame, reference).map_err(error)?;
    Ok(matrix(py, j))
}

/// The centre of mass of the whole arm in the world at `q` (Pinocchio's `centerOfMass`).
#[pyfunction(name = "center_of_mass")]
fn center_of_mass_of<'py>(
    py: Python<'py>,
    model: &Model,
    data: &mut Data,
    q: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    call(model, data, [(q, "q")], |m, d, [q]| {
        let c = center_of_mass(m, d, q).map_err(error)?;
        Ok(PyArray1::from_slice(py, c.as_slice()))
    })
}

/// The kinetic energy [J] at `(q, v)` (Pinocchio's `computeKineticEnergy`).
#[pyfunction(name = "kinetic_energy")]
fn kinetic_energy_of(
    model: &Model,
    data: &mut Data,
    q: &Bound<'_, PyAny>,
    v: &Bound<'_, PyAny>,
) -> PyResult<f64> {
    call(model, data, [(q, "q"), (v, "v")], |m, d, [q, v]| {
        kinetic_energy(m, d, q, v).map_err(error)
    })
}

/// The potential energy in gravity [J] at `q` (Pinocchio's `computePotentialEnergy`).
#[pyfunction(name = "potential_energy")]
fn potential_energy_of(model: &Model, data: &mut Data, q: &Bound<'_, PyAny>) -> PyResult<f64> {
    call(model, data, [(q, "q")], |m, d, [q]| {
        potential_energy(m, d, q).map_err(error)
    })
}

/// The closed form `A(q) q'' = B(q, q', T)` derived from the graph on symbols, as `tellegen
/// closed-form` prints it: `format` = `"latex"`, `"text"`, `"rust"` or `"c"` (C functions
/// prefixed with `prefix`, by default the model's name). Chains up to the derivation's joint
/// count.
#[pyfunction(signature = (model, format = "latex", reactions = false, prefix = None))]
fn closed_form(
    model: &Model,
    format: &str,
    reactions: bool,
    prefix: Option<&str>,
) -> PyResult<String> {
    let cf = tellegen_closed_form::derive(&model.inner, &Options::default())
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let text = match format {
        "latex" => print::print(&cf, print::Notation::Latex, reactions),
        "text" => print::print(&cf, print::Notation::Text, reactions),
        "rust" => Ok(codegen::generate(&cf, codegen::Language::Rust, "")),
        "c" => {
            let prefix = prefix.map_or_else(|| codegen::c_prefix(&cf.model), str::to_owned);
            Ok(codegen::generate(&cf, codegen::Language::C, &prefix))
        }
        other => {
            return Err(PyValueError::new_err(format!(
                "argument `format` = {other:?}: expected \"latex\", \"text\", \"rust\" or \"c\""
            )));
        }
    };
    text.map_err(|e| PyValueError::new_err(e.to_string()))
}

/// `N x nv` batch arguments, all of one `N`.
fn batch<'py, const K: usize>(
    model: &Model,
    args: [(&Bound<'py, PyAny>, &str); K],
) -> PyResult<(usize, [Arg<'py>; K])> {
    let n = model.inner.nv();
    let mut out: Vec<Arg<'py>> = Vec::with_capacity(K);
    for (x, name) in args {
        let want = [out.first().map(Arg::rows), Some(n)];
        out.push(array(x, name, &want)?);
    }
    let rows = out.first().map_or(0, Arg::rows);
    let out = out
        .try_into()
        .unwrap_or_else(|_| unreachable!("one per argument"));
    Ok((rows, out))
}

/// Per state of a batch, `each(data, state k's rows, output row)` on every core without the GIL,
/// one workspace per worker.
fn per_state<'py>(
    py: Python<'py>,
    model: &Model,
    dims: &[usize],
    inputs: &[&[f64]],
    each: impl Fn(&mut tellegen_dynamics::Data, &[&[f64]], &mut [f64]) -> tellegen_dynamics::Result<()>
    + Sync,
) -> PyResult<Bound<'py, PyAny>> {
    let n = model.inner.nv();
    let width: usize = dims.iter().skip(1).product();
    let m = &model.inner;
    filled(py, dims, |out: &mut [f64]| {
        py.detach(|| {
            out.par_chunks_mut(width.max(1))
                .enumerate()
                .with_min_len(16)
                .try_for_each_init(
                    || {
                        (
                            tellegen_dynamics::Data::new(m),
                            Vec::with_capacity(inputs.len()),
                        )
                    },
                    |(data, rows_k), (k, row)| {
                        rows_k.clear();
                        rows_k.extend(inputs.iter().map(|x| &x[k * n..(k + 1) * n]));
                        each(data, rows_k, row)
                    },
                )
        })
        .map_err(error)
    })
}

/// Tasks per worker of [`rnea_batch`]: a few, so that a worker that starts late leaves its
/// share to the others, but each a workspace made once (a `Data` per task).
const TASKS_PER_WORKER: usize = 4;

/// `rnea` over N states: `Q`, `V`, `A` of shape `(N, nv)` give `(N, nv)` torques, by the batch
/// kernel (several states per instruction) on every core without the GIL.
#[pyfunction(name = "rnea_batch")]
fn rnea_batch<'py>(
    py: Python<'py>,
    model: &Model,
    q: &Bound<'py, PyAny>,
    v: &Bound<'py, PyAny>,
    a: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let (rows, [q, v, a]) = batch(model, [(q, "Q"), (v, "V"), (a, "A")])?;
    let (q, v, a) = (q.values(), v.values(), a.values());
    let m = &model.inner;
    let n = m.nv();
    // whole passes of the kernel (LANES states each) per task
    let tasks = TASKS_PER_WORKER * rayon::current_num_threads();
    let passes = rows
        .div_ceil(tellegen_dynamics::LANES)
        .div_ceil(tasks)
        .max(1);
    let width = (passes * tellegen_dynamics::LANES * n).max(1);
    filled(py, &[rows, n], |out: &mut [f64]| {
        py.detach(|| {
            out.par_chunks_mut(width).enumerate().try_for_each_init(
                || tellegen_dynamics::Data::new(m),
                |data, (k, tau)| {
                    let span = k * width..k * width + tau.len();
                    let (q, v, a) = (&q[span.clone()], &v[span.clone()], &a[span.clone()]);
                    inverse_dynamics_batch(m, data, q, v, a, tau).map_err(|e| match e {
                        // the entry of the whole array, not of this task's part
                        tellegen_dynamics::Error::NonFinite {
                            argument,
                            index,
                            value,
                        } => tellegen_dynamics::Error::NonFinite {
                            argument,
                            index: index + span.start,
                            value,
                        },
                        e => e,
                    })
                },
            )
        })
        .map_err(error)
    })
}

/// `aba` over N states: `Q`, `V`, `TAU` of shape `(N, nv)` give `(N, nv)` accelerations.
#[pyfunction(name = "aba_batch")]
fn aba_batch<'py>(
    py: Python<'py>,
    model: &Model,
    q: &Bound<'py, PyAny>,
    v: &Bound<'py, PyAny>,
    tau: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let (rows, [q, v, tau]) = batch(model, [(q, "Q"), (v, "V"), (tau, "TAU")])?;
    let (q, v, tau) = (q.values(), v.values(), tau.values());
    let n = model.inner.nv();
    per_state(py, model, &[rows, n], &[&q, &v, &tau], |d, x, out| {
        let a = forward_dynamics(&model.inner, d, x[0], x[1], x[2], None)?;
        out.copy_from_slice(a.as_slice());
        Ok(())
    })
}

/// `crba` over N states: `Q` of shape `(N, nv)` gives `(N, nv, nv)` mass matrices.
#[pyfunction(name = "crba_batch")]
fn crba_batch<'py>(
    py: Python<'py>,
    model: &Model,
    q: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let (rows, [q]) = batch(model, [(q, "Q")])?;
    let q = q.values();
    let n = model.inner.nv();
    per_state(py, model, &[rows, n, n], &[&q], |d, x, out| {
        let m = mass_matrix(&model.inner, d, x[0])?;
        // symmetric: its column-major storage reads as rows
        out.copy_from_slice(m.as_slice());
        Ok(())
    })
}

#[pymodule(name = "tellegen")]
fn tellegen_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Model>()?;
    m.add_class::<Data>()?;
    m.add_function(wrap_pyfunction!(load_model, m)?)?;
    m.add_function(wrap_pyfunction!(rnea, m)?)?;
    m.add_function(wrap_pyfunction!(aba, m)?)?;
    m.add_function(wrap_pyfunction!(crba, m)?)?;
    m.add_function(wrap_pyfunction!(nle, m)?)?;
    m.add_function(wrap_pyfunction!(compute_generalized_gravity, m)?)?;
    m.add_function(wrap_pyfunction!(compute_minverse, m)?)?;
    m.add_function(wrap_pyfunction!(joint_reactions, m)?)?;
    m.add_function(wrap_pyfunction!(power_balance_of, m)?)?;
    m.add_function(wrap_pyfunction!(forward_kinematics_of, m)?)?;
    m.add_function(wrap_pyfunction!(frame_placement_of, m)?)?;
    m.add_function(wrap_pyfunction!(frame_jacobian_of, m)?)?;
    m.add_function(wrap_pyfunction!(center_of_mass_of, m)?)?;
    m.add_function(wrap_pyfunction!(kinetic_energy_of, m)?)?;
    m.add_function(wrap_pyfunction!(potential_energy_of, m)?)?;
    m.add_function(wrap_pyfunction!(closed_form, m)?)?;
    m.add_function(wrap_pyfunction!(rnea_batch, m)?)?;
    m.add_function(wrap_pyfunction!(aba_batch, m)?)?;
    m.add_function(wrap_pyfunction!(crba_batch, m)?)?;
    m.add_class::<client::Set>()?;
    m.add_class::<client::JointStates>()?;
    m.add_class::<client::Recording>()?;
    m.add_function(wrap_pyfunction!(client::connect, m)?)?;
    let py = m.py();
    m.add("SetError", py.get_type::<client::SetError>())?;
    m.add("TaskRejected", py.get_type::<client::TaskRejected>())?;
    m.add("TaskAborted", py.get_type::<client::TaskAborted>())?;
    Ok(())
}
