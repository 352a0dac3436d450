//! The observer of a long run's progress, which may stop it.
//!
//! Every run of the crate ([`crate::mill::run_mill`], [`crate::ore_mill::run_ore_mill`],
//! [`crate::scene::run_scene`], [`crate::abrasion::run_abrasion_test`]) reports the fraction of
//! its steps done to a [`Progress`] between chunks of steps. A plain closure `|fraction| ...`
//! is one that never stops the run; [`Stoppable`] wraps a closure that may: when it returns
//! [`ControlFlow::Break`], the run ends at once with [`crate::DemError::Stopped`] and returns no
//! result (a front end uses it for Ctrl-C in an interpreter that must go on).

use std::ops::ControlFlow;

/// An observer of a run's progress: told the fraction of the steps done (0 to 1), it says
/// whether the run goes on.
pub trait Progress {
    /// The run has done `fraction` of its steps; [`ControlFlow::Break`] stops it.
    fn report(&mut self, fraction: f64) -> ControlFlow<()>;
}

/// Any closure of the fraction done observes a run without stopping it.
impl<F: FnMut(f64) + ?Sized> Progress for F {
    fn report(&mut self, fraction: f64) -> ControlFlow<()> {
        self(fraction);
        ControlFlow::Continue(())
    }
}

/// A closure of the fraction done that may stop the run (by returning [`ControlFlow::Break`]).
pub struct Stoppable<F>(pub F);

impl<F: FnMut(f64) -> ControlFlow<()>> Progress for Stoppable<F> {
    fn report(&mut self, fraction: f64) -> ControlFlow<()> {
        (self.0)(fraction)
    }
}

/// Reports `fraction` to `progress`: `Err(DemError::Stopped)` when it stops the run.
pub(crate) fn report(progress: &mut dyn Progress, fraction: f64) -> crate::Result<()> {
    match progress.report(fraction) {
        ControlFlow::Continue(()) => Ok(()),
        ControlFlow::Break(()) => Err(crate::DemError::Stopped { fraction_done: fraction }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plain_closure_goes_on_and_a_stoppable_one_stops_the_run() {
        let mut seen = Vec::new();
        assert!(report(&mut |f: f64| seen.push(f), 0.25).is_ok());
        assert_eq!(seen, [0.25]);
        let mut stop = Stoppable(|f: f64| if f >= 0.5 { ControlFlow::Break(()) } else { ControlFlow::Continue(()) });
        assert!(report(&mut stop, 0.4).is_ok());
        assert_eq!(report(&mut stop, 0.5), Err(crate::DemError::Stopped { fraction_done: 0.5 }));
    }
}
