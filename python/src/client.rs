//! `tellegen.connect(...)`: a client of a running set, through the project's own client
//! (`tellegen-client`) and message crate, so that Python has no second implementation of the
//! wire. It sends tasks and the protective stop, never torques or setpoints: one commander per
//! robot.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use numpy::PyArray1;
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyTimeoutError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use tellegen_client::Client;
use tellegen_dashboards::record;
use tellegen_msgs::{JointState, Task, TaskState};
use tellegen_transport::{
    Local, RobotId, RunDir, Subscriber, TlsConfig, TransportConfig, ZenohConfig,
};

create_exception!(
    tellegen,
    SetError,
    PyRuntimeError,
    "The set refused or could not carry out a request; the message says why."
);
create_exception!(
    tellegen,
    TaskRejected,
    SetError,
    "The planner refused the task (the reason names the minimum feasible time where there is one)."
);
create_exception!(
    tellegen,
    TaskAborted,
    SetError,
    "The task started and did not complete."
);

/// How often a blocking call lets Python handle a signal (Ctrl-C) meanwhile.
const SIGNAL_CHECK: Duration = Duration::from_millis(100);

/// `e` as Python's exception, its message followed by its causes (`cannot reach the set at ...:
/// Permission denied`).
fn set_error(e: tellegen_client::Error) -> PyErr {
    let mut message = e.to_string();
    let mut cause = std::error::Error::source(&e);
    while let Some(c) = cause {
        message.push_str(": ");
        message.push_str(&c.to_string());
        cause = c.source();
    }
    match e {
        tellegen_client::Error::Rejected { .. } => TaskRejected::new_err(message),
        tellegen_client::Error::Aborted { .. } => TaskAborted::new_err(message),
        _ => SetError::new_err(message),
    }
}

fn transport_error(e: tellegen_transport::Error) -> PyErr {
    set_error(e.into())
}

/// A connection to a running set (`tellegen.connect`).
#[pyclass(frozen, name = "Set", module = "tellegen")]
pub(crate) struct Set {
    runtime: Arc<tokio::runtime::Runtime>,
    client: Arc<Client>,
    /// How the client reached the set: a recording opens a session of its own the same way.
    zenoh: ZenohConfig,
    /// Task ids from here, after the Unix time in ms at connection (the planner keeps tasks by
    /// id).
    next_id: std::sync::atomic::AtomicU64,
}

impl Set {
    /// Run `f` on the set's runtime without the GIL, letting Python handle signals every
    /// [`SIGNAL_CHECK`] (Ctrl-C ends the wait with `KeyboardInterrupt`; the task goes on).
    fn wait<T: Send + 'static>(
        &self,
        py: Python<'_>,
        f: impl Future<Output = T> + Send + 'static,
    ) -> PyResult<T> {
        let mut handle = self.runtime.spawn(f);
        loop {
            let rt = &self.runtime;
            let done = py.detach(|| {
                rt.block_on(async { tokio::time::timeout(SIGNAL_CHECK, &mut handle).await })
            });
            match done {
                Ok(Ok(v)) => return Ok(v),
                Ok(Err(e)) => return Err(SetError::new_err(format!("the request failed: {e}"))),
                Err(_) => py.check_signals()?,
            }
        }
    }

    fn run_task(&self, py: Python<'_>, task: Task) -> PyResult<String> {
        let id = self
            .next_id
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let client = self.client.clone();
        let outcome = self.wait(py, async move {
            client
                .send(id, task)
                .await?
                .outcome(std::future::pending())
                .await
        })?;
        match outcome.map_err(set_error)? {
            TaskState::Completed => Ok("completed".into()),
            other => Err(SetError::new_err(format!(
                "task {id} ended in an unexpected state: {other:?}"
            ))),
        }
    }
}

/// Seconds as a task's duration: finite and positive.
fn task_time(s: f64) -> PyResult<f64> {
    if s.is_finite() && s > 0.0 {
        Ok(s)
    } else {
        Err(PyValueError::new_err(format!(
            "argument `seconds` = {s}: a task's time must be positive"
        )))
    }
}

#[pymethods]
impl Set {
    /// The robot's joint states from now on: an iterator of `(measured_ns, q, v)` (the time of
    /// the measurement on the bridge's monotonic bus clock [ns]; NumPy arrays). `timeout` [s]: how long `next` waits for
    /// a state before it raises `TimeoutError`.
    #[pyo3(signature = (timeout = 1.0))]
    fn joint_states(&self, py: Python<'_>, timeout: f64) -> PyResult<JointStates> {
        let client = self.client.clone();
        let states = self
            .wait(py, async move { client.joint_states().await })?
            .map_err(set_error)?;
        Ok(JointStates {
            runtime: self.runtime.clone(),
            states: Arc::new(states),
            timeout: Duration::try_from_secs_f64(timeout).map_err(|_| {
                PyValueError::new_err(format!("argument `timeout` = {timeout}: not a duration"))
            })?,
        })
    }

    /// Move the gripper to `(x, y)` [m] in the plane of motion in `seconds`; waits for the
    /// outcome: `"completed"`, or `TaskRejected` / `TaskAborted` with the planner's reason.
    fn move_to(&self, py: Python<'_>, x: f64, y: f64, seconds: f64) -> PyResult<String> {
        let duration_s = task_time(seconds)?;
        self.run_task(py, Task::MoveTo { x, y, duration_s })
    }

    /// Move the origin of `frame` (default: the tool frame) to `point` `(x, y, z)` [m] in the
    /// world frame in `seconds`, any chain; waits for the outcome as `move_to`.
    #[pyo3(signature = (point, seconds, frame = None))]
    fn reach(
        &self,
        py: Python<'_>,
        point: [f64; 3],
        seconds: f64,
        frame: Option<String>,
    ) -> PyResult<String> {
        let duration_s = task_time(seconds)?;
        self.run_task(
            py,
            Task::Reach {
                position: point,
                duration_s,
                frame,
            },
        )
    }

    /// Move the joints to `q` [rad or m] in `seconds`; waits for the outcome as `move_to`.
    fn move_joints(&self, py: Python<'_>, q: Vec<f64>, seconds: f64) -> PyResult<String> {
        let duration_s = task_time(seconds)?;
        self.run_task(py, Task::Joints { q, duration_s })
    }

    /// Stop at the current pose; waits for the outcome.
    fn stop(&self, py: Python<'_>) -> PyResult<String> {
        self.run_task(py, Task::Stop)
    }

    /// Engage the protective stop for `reason`: returns once the bridge reports it, with what
    /// the bridge says it does; `SetError` if no bridge reported it (the access control may
    /// refuse this identity).
    #[pyo3(signature = (reason = "python".to_owned()))]
    fn estop(&self, py: Python<'_>, reason: String) -> PyResult<String> {
        self.stop_state(py, true, reason)
    }

    /// Release the protective stop, confirmed as `estop` is.
    fn release(&self, py: Python<'_>) -> PyResult<String> {
        self.stop_state(py, false, "released".to_owned())
    }

    /// Record the robot's monitoring messages and torque commands to the MCAP file `path`
    /// (what `tellegen record` writes), from when this returns until `stop()`: a `Recording`.
    /// `flush_ms`: the longest time a message waits in memory before it is in the file.
    #[pyo3(signature = (path, flush_ms = 200))]
    fn record(&self, py: Python<'_>, path: PathBuf, flush_ms: u64) -> PyResult<Recording> {
        let config = record::RecordConfig {
            zenoh: self.zenoh.clone(),
            profile: record::Profile::Tellegen {
                keys: record::watched(Some(self.client.robot())),
            },
            output: path.clone(),
            flush_every: Duration::from_millis(flush_ms.clamp(10, 60_000)),
        };
        let (ready_tx, ready_rx) = tokio::sync::oneshot::channel();
        let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
        let task = self.runtime.spawn(async move {
            let ready = move || {
                let _ = ready_tx.send(());
            };
            record::run(config, ready, async move {
                let _ = stop_rx.await;
            })
            .await
        });
        if self.wait(py, ready_rx)?.is_err() {
            // it ended before it was ready: its error
            let ended = self.wait(py, task)?;
            return Err(match ended {
                Ok(Err(e)) => SetError::new_err(format!("recording to {}: {e}", path.display())),
                _ => SetError::new_err(format!("recording to {} ended at once", path.display())),
            });
        }
        Ok(Recording {
            runtime: self.runtime.clone(),
            stop: Some(stop_tx),
            task: Some(task),
            path,
        })
    }

    fn __enter__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    fn __exit__(
        &self,
        _kind: &Bound<'_, PyAny>,
        _value: &Bound<'_, PyAny>,
        _traceback: &Bound<'_, PyAny>,
    ) -> bool {
        false
    }

    fn __repr__(&self) -> String {
        format!("tellegen.Set(robot {:?})", self.client.robot().as_str())
    }
}

impl Set {
    fn stop_state(&self, py: Python<'_>, engaged: bool, reason: String) -> PyResult<String> {
        let client = self.client.clone();
        let state = self
            .wait(py, async move { client.estop(engaged, &reason).await })?
            .map_err(set_error)?;
        Ok(state.safe.unwrap_or_else(|| "following commands".into()))
    }
}

type RecordTask = tokio::task::JoinHandle<tellegen_dashboards::error::Result<record::RecordReport>>;

/// A recording under way (`Set.record`); `stop()` closes its file.
#[pyclass(name = "Recording", module = "tellegen")]
pub(crate) struct Recording {
    runtime: Arc<tokio::runtime::Runtime>,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    task: Option<RecordTask>,
    path: PathBuf,
}

#[pymethods]
impl Recording {
    /// Stop and close the file: `{"written": messages, "raw": those that did not decode}`.
    fn stop<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let (Some(stop), Some(task)) = (self.stop.take(), self.task.take()) else {
            return Err(SetError::new_err(format!(
                "the recording to {} is stopped already",
                self.path.display()
            )));
        };
        let _ = stop.send(());
        let rt = &self.runtime;
        let report = py
            .detach(|| rt.block_on(task))
            .map_err(|e| SetError::new_err(format!("the recording failed: {e}")))?
            .map_err(|e| SetError::new_err(format!("recording to {}: {e}", self.path.display())))?;
        let out = PyDict::new(py);
        out.set_item("written", report.written)?;
        out.set_item("raw", report.raw)?;
        Ok(out)
    }

    fn __enter__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    fn __exit__(
        &mut self,
        py: Python<'_>,
        _kind: &Bound<'_, PyAny>,
        _value: &Bound<'_, PyAny>,
        _traceback: &Bound<'_, PyAny>,
    ) -> PyResult<bool> {
        if self.task.is_some() {
            self.stop(py)?;
        }
        Ok(false)
    }
}

/// One joint state as Python gets it: `(measured_ns, q, v)`.
type Sample<'py> = (u64, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// The iterator `Set.joint_states()` returns.
#[pyclass(frozen, name = "JointStates", module = "tellegen")]
pub(crate) struct JointStates {
    runtime: Arc<tokio::runtime::Runtime>,
    states: Arc<Subscriber<JointState>>,
    timeout: Duration,
}

#[pymethods]
impl JointStates {
    fn __iter__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    fn __next__<'py>(&self, py: Python<'py>) -> PyResult<Sample<'py>> {
        let deadline = std::time::Instant::now() + self.timeout;
        loop {
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            if left.is_zero() {
                return Err(PyTimeoutError::new_err(format!(
                    "no joint state within {:?}",
                    self.timeout
                )));
            }
            let (rt, states) = (&self.runtime, &self.states);
            let got = py.detach(|| {
                rt.block_on(async {
                    tokio::time::timeout(left.min(SIGNAL_CHECK), states.recv()).await
                })
            });
            match got {
                Ok(Ok(s)) => {
                    return Ok((
                        s.measured_ns,
                        PyArray1::from_vec(py, s.q),
                        PyArray1::from_vec(py, s.qd),
                    ));
                }
                Ok(Err(e)) => return Err(transport_error(e)),
                Err(_) => py.check_signals()?,
            }
        }
    }
}

/// Connect to the set of `robot`: at `endpoint` (a Zenoh endpoint such as `tellegen up`
/// prints; without it the set of that robot running on this host, found in its runtime
/// directory), presenting `identity` (the certificate `<tls_dir>/<identity>.pem` on a secured
/// set's QUIC links; default `cli`).
#[pyfunction]
#[pyo3(signature = (endpoint = None, robot = "arm1", identity = None, tls_dir = None))]
pub(crate) fn connect(
    py: Python<'_>,
    endpoint: Option<String>,
    robot: &str,
    identity: Option<String>,
    tls_dir: Option<PathBuf>,
) -> PyResult<Set> {
    let robot =
        RobotId::new(robot).map_err(|e| PyValueError::new_err(format!("argument `robot`: {e}")))?;
    let endpoint = match endpoint {
        Some(e) => e,
        None => RunDir::of(&robot)
            .and_then(|d| d.endpoint())
            .map_err(transport_error)?
            .ok_or_else(|| {
                SetError::new_err(format!(
                    "no set of robot `{robot}` is running on this host: give the endpoint \
                     `tellegen up` prints"
                ))
            })?,
    };
    tellegen_client::reach(&endpoint).map_err(set_error)?;
    let zenoh = ZenohConfig {
        connect: vec![endpoint],
        identity: Some(identity.unwrap_or_else(|| "cli".into())),
        tls: tls_dir.map(|dir| TlsConfig {
            dir,
            mutual: true,
            verify_name: true,
        }),
        ..ZenohConfig::default()
    };
    let transport = TransportConfig {
        local: Local::Zenoh,
        zenoh: zenoh.clone(),
        shm: None,
    };
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(|e| SetError::new_err(format!("starting the client's runtime: {e}")))?;
    let runtime = Arc::new(runtime);
    let client = {
        let rt = runtime.clone();
        py.detach(move || rt.block_on(Client::connect(&transport, robot)))
            .map_err(set_error)?
    };
    let first_id = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(1, |d| d.as_millis() as u64);
    Ok(Set {
        runtime,
        client: Arc::new(client),
        zenoh,
        next_id: std::sync::atomic::AtomicU64::new(first_id),
    })
}
