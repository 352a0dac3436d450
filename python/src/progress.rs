//! Progress of long runs, reported to Python from code that runs with the interpreter released,
//! and Ctrl-C.
//!
//! A run takes a `progress` argument (a Python callable taking the fraction done, 0 to 1, or
//! `None`; the pure-Python layer's `comminute.progress.reporter` makes one, a tqdm bar by
//! default) and reports through [`Progress::report`], which attaches to the interpreter, checks
//! for signals (Ctrl-C raises `KeyboardInterrupt` there) and calls the callable. An exception
//! raised there stops the run: `report` answers [`ControlFlow::Break`] from then on, for the run
//! to stop at its next report, and [`Progress::finish`] raises the exception instead of
//! returning the run's result.

use std::ops::ControlFlow;

use pyo3::prelude::*;

/// The progress reporter of one run (see the module's documentation).
#[derive(Debug)]
pub struct Progress {
    callback: Option<Py<PyAny>>,
    error: Option<PyErr>,
}

impl Progress {
    /// A reporter calling `callback` (none: only Ctrl-C is checked).
    pub fn new(callback: Option<Py<PyAny>>) -> Self {
        Self { callback: callback.filter(|c| Python::attach(|py| !c.is_none(py))), error: None }
    }

    /// Reports the fraction done: checks for signals and calls the callback, with the
    /// interpreter attached. `Break` once an exception was raised (Ctrl-C, or one the callback
    /// raised): the run should stop.
    pub fn report(&mut self, fraction: f64) -> ControlFlow<()> {
        if self.error.is_some() {
            return ControlFlow::Break(());
        }
        let outcome = Python::attach(|py| -> PyResult<()> {
            py.check_signals()?;
            if let Some(cb) = &self.callback {
                cb.call1(py, (fraction.clamp(0.0, 1.0),))?;
            }
            Ok(())
        });
        match outcome {
            Ok(()) => ControlFlow::Continue(()),
            Err(e) => {
                self.error = Some(e);
                ControlFlow::Break(())
            }
        }
    }

    /// Whether an exception stopped the run.
    pub fn stopped(&self) -> bool {
        self.error.is_some()
    }

    /// The run's result, or the exception that stopped it.
    pub fn finish<T>(self, result: T) -> PyResult<T> {
        match self.error {
            Some(e) => Err(e),
            None => Ok(result),
        }
    }
}

/// Runs `steps` steps of `pause_s` seconds each with the interpreter released, reporting the
/// fraction done after each through [`Progress`]: the check of the progress path (callbacks,
/// Ctrl-C, exceptions stopping a run) that the runs with progress share. Returns the number of
/// steps done.
#[pyfunction]
#[pyo3(signature = (steps, progress = None, pause_s = 0.0))]
fn _progress_probe(py: Python<'_>, steps: usize, progress: Option<Py<PyAny>>, pause_s: f64) -> PyResult<usize> {
    let mut reporter = Progress::new(progress);
    let pause = std::time::Duration::from_secs_f64(pause_s.max(0.0));
    let done = py.detach(|| {
        let mut done = 0;
        for k in 0..steps {
            std::thread::sleep(pause);
            done = k + 1;
            if reporter.report(done as f64 / steps as f64).is_break() {
                break;
            }
        }
        done
    });
    reporter.finish(done)
}

/// Registers the functions of this module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(_progress_probe, m)?)?;
    Ok(())
}
